"""Skin model: the dominant smooth surface of a panel scan, as a height field.

The panel frame comes from the principal axes of a coarse voxel cloud: ``e1`` along
the longest extent, ``e2`` across, ``n`` the skin normal pointing to the side the
stringers stand on (into the air). Heights above the skin are ``h = (p - o)·n -
S(u, v)`` with ``S`` a penalised bicubic tensor B-spline fitted to the *lower
envelope* of the cloud: the skin is the lowest smooth layer, every stringer surface
lies above it.

Why a lower envelope and not a plane: fuselage panels are curved (hoop radius down to
~1.5 m), doubly curved, sagging or twisted, and the stringers cover a large part of
the skin. The start is a quadratic found by RANSAC on per-cell low heights, for both
sides of the principal plane: the stringer side is the one where one smooth surface
holds most cells with few below it. Asymmetric least squares passes on finer cells
then follow the skin through all of that while ignoring flange tops, hats and webs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy import sparse
from scipy.interpolate import BSpline
from scipy.sparse import csr_matrix
from scipy.sparse.linalg import spsolve

from gluekit.api import FloatArray

_CHUNK = 1 << 16  # points per block in SkinModel.local (blocks that stay in cache)

# half-width of the band around the start surface that counts a cell as skin, mm (a
# quadratic is within ~1 mm of a 1.5 m hoop radius over 800 mm)
SKIN_BAND_MM = 1.0

# (cell size mm, low quantile, window below, window above, ALS weight above, trim above
# mm); the first pass trusts only cells the start counted as skin: a flange top 2 mm
# up where no skin is seen beside it must not lift the surface. Its layer reaches no
# higher than that band either: a 20 mm cell holding skin and a foot flange beside it
# (skin strips between wide hats are hardly wider) would average them into a false
# skin up to a flange thickness high, which the fit climbs from cell to cell.
# The finer passes (quantile None) take each cell's median height within the window
# about the surface so far, not a layer above its low quantile: inter-reflection
# ghosts lie up to 1.5 mm under the skin beside every corner they cluster at, and a
# low quantile there is a ghost (8 % ghosts near the corners put the surface 0.1-1.5
# mm under the skin along them, and the skin beside the corners into the foot band)
_PASSES = (
    (20.0, 0.10, -1.0, SKIN_BAND_MM, 0.10, SKIN_BAND_MM),
    (10.0, None, -0.3, 0.3, 0.05, 0.8),
    (5.0, None, -0.15, 0.15, 0.05, 0.4),
)
# the principal axes come from at most about this many points (a plane needs few)
SVD_POINTS = 200_000
# which side the stringers stand on: cells this large, their layer around this low
# quantile of heights (within SIDE_LAYER_MM of it), for both sides of the plane
SIDE_CELL_MM = 20.0
SIDE_QUANTILE = 0.05
SIDE_LAYER_MM = (-0.5, 0.5)
# RANSAC over quadratic height fields: this many random 6-cell samples, scored this
# many at a time (one matrix product each)
RANSAC_TRIALS = 400
RANSAC_BATCH = 100
# a sample's score: cells within SKIN_BAND_MM of it, minus this many times those more
# than BELOW_BANDS × SKIN_BAND_MM below it (the skin is the lowest layer)
BELOW_PENALTY = 3
BELOW_BANDS = 2
# least-squares refinements of the best sample on its inliers
REFINE_ITERATIONS = 3
# a cell's layer needs at least this many points to count
MIN_LAYER_POINTS = 3
# asymmetric least squares: reweighted fits per pass; cells more than this many trims
# below the fit get no weight (holes, stray points under the skin)
ALS_ITERATIONS = 6
BELOW_TRIM_FACTOR = 4.0
# weight of the height field's curvature penalty, relative to the data's mean weight
# per coefficient: light, the knot spacing sets the deformation followed; it steadies
# the coefficients that little data reaches
SMOOTHING = 1e-3
# and a ridge this share of that weight on every coefficient, so that the system stays
# positive definite where neither data nor the curvature penalty fixes a coefficient
RIDGE_SHARE = 1e-9
# the height field's knots are at least this far apart (panel deformation, not detail)
MIN_KNOT_MM = 20.0
# the spline starts as the quadratic sampled on a grid this fine
START_GRID_MM = 10.0
# the height field's box reaches this far beyond the points
BOX_MARGIN_MM = 1.0
# the height field is sampled this finely for bilinear look-ups (error h²κ/8 < 1 µm
# on a 1.5 m hoop radius)
HEIGHT_GRID_MM = 2.0


@dataclass(frozen=True)
class SkinModel:
    """Height field of the skin over the panel's principal plane.

    origin : (3,) mm, scan frame. axes : (3, 3) rows e1, e2, n (n into the air).
    grid_u_mm, grid_v_mm : (Gu,), (Gv,) mm; grid_s_mm : (Gu, Gv) skin height S(u, v), mm
    (above the principal plane through ``origin``).
    """

    origin: FloatArray
    axes: FloatArray
    grid_u_mm: FloatArray
    grid_v_mm: FloatArray
    grid_s_mm: FloatArray

    def local(self, points: FloatArray) -> FloatArray:
        """(N, 3) scan-frame points -> (N, 3) panel coordinates (u, v, height above skin)."""
        q = points @ self.axes.T
        q -= self.origin @ self.axes.T
        coef = self._cell_coef()
        for lo in range(0, len(q), _CHUNK):  # blocks that stay in cache
            q[lo : lo + _CHUNK, 2] -= self._bilinear(q[lo : lo + _CHUNK, :2], coef)
        return q

    def surface_point(self, uv: FloatArray) -> FloatArray:
        """(M, 2) panel (u, v) -> (M, 3) scan-frame points on the skin."""
        s = self._interp(self.grid_s_mm, uv)
        return self.origin + uv @ self.axes[:2] + s[:, None] * self.axes[2]

    def normal_at(self, uv: FloatArray) -> FloatArray:
        """(M, 2) -> (M, 3) unit skin normals (into the air), scan frame."""
        du, dv = np.gradient(self.grid_s_mm, self.grid_u_mm, self.grid_v_mm)
        gu, gv = self._interp(du, uv), self._interp(dv, uv)
        n = self.axes[2] - gu[:, None] * self.axes[0] - gv[:, None] * self.axes[1]
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def curvature_along(self, uv: FloatArray, direction: FloatArray) -> FloatArray:
        """(M,) normal curvature of the skin, 1/mm, at (M, 2) panel (u, v) along (M, 3)
        scan-frame unit tangents: the skin rises ``κ s² / 2`` along the normal (into the
        air) at arc length s from its tangent plane (κ > 0: bending towards the air)."""
        du, dv = np.gradient(self.grid_s_mm, self.grid_u_mm, self.grid_v_mm)
        duu, duv = np.gradient(du, self.grid_u_mm, self.grid_v_mm)
        dvv = np.gradient(dv, self.grid_v_mm, axis=1)
        tu, tv = direction @ self.axes[0], direction @ self.axes[1]
        gu, gv = self._interp(du, uv), self._interp(dv, uv)
        second = (
            self._interp(duu, uv) * tu**2
            + 2.0 * self._interp(duv, uv) * tu * tv
            + self._interp(dvv, uv) * tv**2
        )
        return second / np.sqrt(1.0 + gu**2 + gv**2)

    def _cell_coef(self) -> FloatArray:
        """((Gu-1)(Gv-1), 4) per-cell bilinear coefficients of ``grid_s_mm``."""
        g = self.grid_s_mm
        g00, g10, g01, g11 = g[:-1, :-1], g[1:, :-1], g[:-1, 1:], g[1:, 1:]
        return np.stack([g00, g10 - g00, g01 - g00, g11 - g10 - g01 + g00], -1).reshape(-1, 4)

    def _bilinear(self, uv: FloatArray, coef: FloatArray) -> FloatArray:
        """``_interp(grid_s_mm, uv)`` for many points: one gather of per-cell coefficients
        ``s = c0 + c1 tu + c2 tv + c3 tu tv`` (``coef`` from ``_cell_coef``)."""
        tu = (uv[:, 0] - self.grid_u_mm[0]) / (self.grid_u_mm[1] - self.grid_u_mm[0])
        tv = (uv[:, 1] - self.grid_v_mm[0]) / (self.grid_v_mm[1] - self.grid_v_mm[0])
        iu = np.clip(tu.astype(np.int64), 0, len(self.grid_u_mm) - 2)  # floor where it matters
        iv = np.clip(tv.astype(np.int64), 0, len(self.grid_v_mm) - 2)
        tu -= iu
        tv -= iv
        c = coef[iu * (len(self.grid_v_mm) - 1) + iv]
        return c[:, 0] + tu * (c[:, 1] + tv * c[:, 3]) + tv * c[:, 2]

    def _interp(self, values: FloatArray, uv: FloatArray) -> FloatArray:
        """Bilinear interpolation of a (Gu, Gv) grid at (M, 2) points (linear beyond)."""
        fu = (uv[:, 0] - self.grid_u_mm[0]) / (self.grid_u_mm[1] - self.grid_u_mm[0])
        fv = (uv[:, 1] - self.grid_v_mm[0]) / (self.grid_v_mm[1] - self.grid_v_mm[0])
        iu = np.clip(np.floor(fu).astype(np.int64), 0, len(self.grid_u_mm) - 2)
        iv = np.clip(np.floor(fv).astype(np.int64), 0, len(self.grid_v_mm) - 2)
        tu, tv = fu - iu, fv - iv
        return (
            values[iu, iv] * (1 - tu) * (1 - tv)
            + values[iu + 1, iv] * tu * (1 - tv)
            + values[iu, iv + 1] * (1 - tu) * tv
            + values[iu + 1, iv + 1] * tu * tv
        )


def _basis(x: FloatArray, lo: float, hi: float, spacing_mm: float) -> csr_matrix:
    """Cubic B-spline design matrix at x (clamped to lo…hi), knots ~``spacing_mm`` apart."""
    n_int = max(1, int(np.ceil((hi - lo) / spacing_mm)))
    t = np.r_[[lo] * 3, np.linspace(lo, hi, n_int + 1), [hi] * 3]
    return BSpline.design_matrix(np.clip(x, lo, hi), t, 3).tocsr()


def _tensor(bu: csr_matrix, bv: csr_matrix) -> csr_matrix:
    """Row-wise Kronecker product of two cubic design matrices (4 entries per row)."""
    m, nv = bu.shape[0], bv.shape[1]
    iu, du = bu.indices.reshape(m, 4), bu.data.reshape(m, 4)
    iv, dv = bv.indices.reshape(m, 4), bv.data.reshape(m, 4)
    cols = (iu[:, :, None] * nv + iv[:, None, :]).reshape(m, 16)
    vals = (du[:, :, None] * dv[:, None, :]).reshape(m, 16)
    indptr = np.arange(0, 16 * m + 1, 16)
    return csr_matrix((vals.ravel(), cols.ravel(), indptr), shape=(m, bu.shape[1] * nv))


def _second_diff(n: int) -> FloatArray:
    return np.diff(np.eye(n), 2, axis=0) if n > 2 else np.zeros((0, n))


class _Surface:
    """Penalised bicubic B-spline height field over a (u, v) box."""

    def __init__(self, box: FloatArray, knot_mm: float) -> None:
        self.box, self.knot_mm = box, knot_mm
        self.coef: FloatArray | None = None

    def design(self, uv: FloatArray) -> csr_matrix:
        (u0, v0), (u1, v1) = self.box
        return _tensor(
            _basis(uv[:, 0], u0, u1, self.knot_mm), _basis(uv[:, 1], v0, v1, self.knot_mm)
        )

    def fit(
        self, uv: FloatArray, z: FloatArray, w: FloatArray, b: csr_matrix | None = None
    ) -> None:
        """Weighted penalised fit; ``b`` is ``design(uv)`` when the caller has it."""
        (u0, v0), (u1, v1) = self.box
        nu = _basis(np.array([u0]), u0, u1, self.knot_mm).shape[1]
        nv = _basis(np.array([v0]), v0, v1, self.knot_mm).shape[1]
        b = self.design(uv) if b is None else b
        bw = b.multiply(w[:, None]).tocsr()
        lhs = (bw.T @ b).tocsc()
        du, dv = _second_diff(nu), _second_diff(nv)
        pen = sparse.kron(du.T @ du, sparse.eye(nv)) + sparse.kron(sparse.eye(nu), dv.T @ dv)
        lam = SMOOTHING * max(float(lhs.diagonal().mean()), 1e-12)
        lhs = lhs + lam * pen + RIDGE_SHARE * lam * sparse.eye(nu * nv)
        # sparse (banded) solve: a dense LAPACK solve of this small system can take
        # ~0.2 s when multithreaded OpenBLAS competes with other processes for the cores
        self.coef = spsolve(lhs.tocsc(), bw.T @ z)

    def __call__(self, uv: FloatArray) -> FloatArray:
        return np.asarray(self.design(uv) @ self.coef)


def _cell_layer(
    uv: FloatArray, h: FloatArray, cell_mm: float, q: float, lo_mm: float, hi_mm: float
) -> tuple[FloatArray, FloatArray]:
    """Per (u, v) cell of ``cell_mm``: mean position (M, 2) and height (M,) of the layer
    from ``lo_mm`` below to ``hi_mm`` above the q-quantile of its heights h."""
    ij = np.floor((uv - uv.min(0)) / cell_mm).astype(np.int64)
    key = ij[:, 0] * (ij[:, 1].max() + 1) + ij[:, 1]
    order = np.lexsort((h, key))
    ks, hs, uvs = key[order], h[order], uv[order]
    _, start, counts = np.unique(ks, return_index=True, return_counts=True)
    qv = hs[start + (q * (counts - 1)).astype(np.int64)]
    grp = np.repeat(np.arange(counts.size), counts)
    sel = (hs >= qv[grp] + lo_mm) & (hs <= qv[grp] + hi_mm)
    cnt = np.bincount(grp[sel], minlength=counts.size)
    ok = cnt >= MIN_LAYER_POINTS
    mean = (
        np.stack(
            [np.bincount(grp[sel], uvs[sel, k], counts.size) for k in (0, 1)]
            + [np.bincount(grp[sel], hs[sel], counts.size)],
            axis=1,
        )[ok]
        / cnt[ok, None]
    )
    return mean[:, :2], mean[:, 2]


def _cell_median(
    uv: FloatArray, h: FloatArray, cell_mm: float, lo_mm: float, hi_mm: float
) -> tuple[FloatArray, FloatArray]:
    """Per (u, v) cell of ``cell_mm``: mean position (M, 2) and median height (M,) of its
    points with heights h from ``lo_mm`` to ``hi_mm`` (about the surface so far)."""
    sel = (h >= lo_mm) & (h <= hi_mm)
    uv, h = uv[sel], h[sel]
    if len(h) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    ij = np.floor((uv - uv.min(0)) / cell_mm).astype(np.int64)
    key = ij[:, 0] * (ij[:, 1].max() + 1) + ij[:, 1]
    order = np.lexsort((h, key))
    ks, hs, uvs = key[order], h[order], uv[order]
    _, start, counts = np.unique(ks, return_index=True, return_counts=True)
    grp = np.repeat(np.arange(counts.size), counts)
    mean_uv = np.stack([np.bincount(grp, uvs[:, k], counts.size) for k in (0, 1)], 1)
    mean_uv /= counts[:, None]
    median = 0.5 * (hs[start + (counts - 1) // 2] + hs[start + counts // 2])
    ok = counts >= MIN_LAYER_POINTS
    return mean_uv[ok], median[ok]


def _als_weights(r: FloatArray, p_above: float, trim_mm: float) -> FloatArray:
    """Weights of residuals r: ``p_above`` above the fit, 1 − that below, none beyond
    ``trim_mm`` above or ``BELOW_TRIM_FACTOR`` × that below."""
    w = np.where(r > 0.0, p_above, 1.0 - p_above)
    w[r > trim_mm] = 0.0
    w[r < -BELOW_TRIM_FACTOR * trim_mm] = 0.0
    return w


def _als_fit(surf: _Surface, uv: FloatArray, z: FloatArray, p_above: float, trim_mm: float) -> None:
    """Asymmetric least squares: cells above the fit get weight p, far off none.

    Starts from the current surface when there is one (coarse-to-fine passes).
    """
    b = surf.design(uv)
    if surf.coef is None:
        w = np.ones_like(z)
    else:
        w = _als_weights(z - b @ surf.coef, p_above, trim_mm)
    for _ in range(ALS_ITERATIONS):
        surf.fit(uv, z, w, b)
        w = _als_weights(z - b @ surf.coef, p_above, trim_mm)


#: Coefficients of a quadratic surface h(u, v) (``_quadratic``): also the fewest points
#: that fix one, so a RANSAC sample's size.
QUADRATIC_TERMS = 6


def _quadratic(uv: FloatArray, scale: float) -> FloatArray:
    """(N, QUADRATIC_TERMS) the quadratic's terms 1, u, v, u², uv, v² at uv / scale."""
    u, v = uv[:, 0] / scale, uv[:, 1] / scale
    return np.column_stack([np.ones_like(u), u, v, u * u, u * v, v * v])


def _lower_quadratic(
    uv: FloatArray, h: FloatArray, scale: float, trials: int = RANSAC_TRIALS
) -> tuple[FloatArray, float]:
    """The smooth surface under most of the per-cell low heights: RANSAC over quadratic
    height fields, scoring cells within ``SKIN_BAND_MM`` of the surface minus
    ``BELOW_PENALTY`` times those more than ``BELOW_BANDS × SKIN_BAND_MM`` below it (the
    skin is the lowest layer: a flange-top layer has skin under it), then least
    squares on the inliers.

    Asymmetric least squares is not enough here: with the skin seen only beside the
    stringers, a quadratic can bend under it around a hat and still be a lower
    envelope. Returns the coefficients and the score as a fraction of the cells (high
    for the skin side, low for the stringers' tops)."""
    x = _quadratic(uv, scale)
    n = len(h)
    if n < QUADRATIC_TERMS:
        return np.zeros(QUADRATIC_TERMS), 0.0
    rng = np.random.default_rng(0)
    picks = np.array([rng.choice(n, QUADRATIC_TERMS, replace=False) for _ in range(trials)])
    best, best_score = np.zeros(QUADRATIC_TERMS), -np.inf
    for lo in range(0, trials, RANSAC_BATCH):
        sub = picks[lo : lo + RANSAC_BATCH]
        coefs = np.array([np.linalg.lstsq(x[p], h[p], rcond=None)[0] for p in sub])
        r = h[None, :] - coefs @ x.T
        below = np.sum(r < -BELOW_BANDS * SKIN_BAND_MM, 1)
        score = np.sum(np.abs(r) <= SKIN_BAND_MM, 1) - BELOW_PENALTY * below
        k = int(np.argmax(score))
        if score[k] > best_score:
            best, best_score = coefs[k], float(score[k])
    for _ in range(REFINE_ITERATIONS):  # refine on the inliers
        inl = np.abs(h - x @ best) <= SKIN_BAND_MM
        if np.count_nonzero(inl) >= QUADRATIC_TERMS:
            best = np.linalg.lstsq(x[inl], h[inl], rcond=None)[0]
    return best, best_score / n


class _PanelAxes(NamedTuple):
    """The panel frame of a cloud and the quadratic lower envelope of its skin."""

    origin: FloatArray
    """(3,) mm, scan frame, the cloud's mean."""
    axes: FloatArray
    """(3, 3) rows e1, e2, n (n towards the stringers)."""
    q: FloatArray
    """(N, 3) mm, the points in that frame."""
    coef: FloatArray
    """(6,) the quadratic (``_quadratic``) under the skin, in that frame."""
    scale: float
    """The quadratic's coordinate scale, mm."""


def _panel_axes(points: FloatArray) -> _PanelAxes:
    """Principal axes of the cloud, n turned to the side whose lower envelope is a
    smooth surface (the skin) rather than the stringers' flange tops and crowns."""
    origin = points.mean(0)
    _, _, vt = np.linalg.svd(
        points[:: max(1, len(points) // SVD_POINTS)] - origin, full_matrices=False
    )
    axes = vt.copy()
    axes[2] = np.cross(axes[0], axes[1])
    q = (points - origin) @ axes.T
    scale = float(np.abs(q[:, :2]).max()) + 1.0
    best = None
    for sign in (1.0, -1.0):
        uv_c, z_c = _cell_layer(
            q[:, :2], sign * q[:, 2], SIDE_CELL_MM, SIDE_QUANTILE, *SIDE_LAYER_MM
        )
        coef, fit = _lower_quadratic(uv_c, z_c, scale)
        if best is None or fit > best[0]:
            best = (fit, sign, coef)
    _, sign, coef = best
    if sign < 0:
        axes[1:] *= -1.0  # turn n (and e2, to stay right-handed) towards the stringers
        q = (points - origin) @ axes.T
        coef = coef * np.array([1.0, 1.0, -1.0, 1.0, -1.0, 1.0])  # v changed sign
    return _PanelAxes(origin, axes, q, coef, scale)


def fit_skin(points: FloatArray, knot_mm: float, grid_mm: float = HEIGHT_GRID_MM) -> SkinModel:
    """Fit the skin model to a coarse cloud.

    points : (N, 3) float64, mm, scan frame (a voxel-downsampled cloud is enough).
    knot_mm : knot spacing of the bicubic height field (panel deformation scale).

    The principal plane of the cloud gives the panel axes; the side the stringers
    stand on is the one whose lower envelope is a smooth surface (the skin) rather
    than the stringers' flange tops and crowns. A quadratic under most per-cell low
    heights (``_lower_quadratic``) starts the spline, so tall, wide or many stringers
    covering much of the skin cannot pull the start onto their tops.
    """
    pa = _panel_axes(points)
    q = pa.q
    box = np.array([q[:, :2].min(0) - BOX_MARGIN_MM, q[:, :2].max(0) + BOX_MARGIN_MM])
    surf = _Surface(box, max(knot_mm, MIN_KNOT_MM))
    # start the spline as the quadratic envelope
    axes_uv = (np.arange(box[0, k], box[1, k] + START_GRID_MM, START_GRID_MM) for k in (0, 1))
    gu, gv = np.meshgrid(*axes_uv)
    g = np.column_stack([gu.ravel(), gv.ravel()])
    surf.fit(g, _quadratic(g, pa.scale) @ pa.coef, np.ones(len(g)))
    bq = surf.design(q[:, :2])
    for cell, quant, lo, hi, p_above, trim in _PASSES:
        h = q[:, 2] - bq @ surf.coef
        if quant is None:
            uv_c, z_c = _cell_median(q[:, :2], h, cell, lo, hi)
        else:
            uv_c, z_c = _cell_layer(q[:, :2], h, cell, quant, lo, hi)
        _als_fit(surf, uv_c, z_c + surf(uv_c), p_above, trim)
    gu = np.arange(box[0, 0], box[1, 0] + grid_mm, grid_mm)
    gv = np.arange(box[0, 1], box[1, 1] + grid_mm, grid_mm)
    bu = _basis(gu, box[0, 0], box[1, 0], surf.knot_mm).toarray()
    bv = _basis(gv, box[0, 1], box[1, 1], surf.knot_mm).toarray()
    grid = bu @ surf.coef.reshape(bu.shape[1], bv.shape[1]) @ bv.T
    return SkinModel(pa.origin, pa.axes, gu, gv, grid)
