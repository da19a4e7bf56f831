"""Sub-point-spacing corner location: per cross-section, fit the skin and the wall
near the corner (away from any fillet) and intersect them.

Each station has a frame (t along the seam, w across towards the wall, n the skin
normal into the air) and a slab of points within ``window_mm`` along t. In station
coordinates (a, b, c) the skin is fitted as ``c = α0 + α1 a + α2 b`` on points beside
the corner, the wall as ``b = β0 + β1 a + β2 c`` on points above the fillet zone;
the corner is their intersection at the wall points' mean a. All stations are solved
at once from grouped normal equations (``_grouped``: no per-station Python loop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gluekit_plugins.extractors._grouped import (
    chain_median,
    chain_running_median,
    grouped_lsq,
    plane,
    robust_sigma,
)
from gluekit_plugins.extractors._shiny import (
    over_seen_skin,
    skin_end,
    start_layers,
    suspect_share,
)
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gluekit.api import FloatArray

Idx = NDArray[np.int64]

# a valid corner lies at most this far across its station (b): stations follow the
# coarse chains (1 mm raster cells) or pass 1's corners, so a larger offset is a bad fit
CORNER_OFF_STATION_MM = 1.5
# a valid corner lies at most this far above or below its station's skin (c)
CORNER_OFF_SKIN_MM = 0.5
# a station's wall (or a flange's edge) lies within this across it: a corner up to
# CORNER_OFF_STATION_MM off the station and the wall's first 1.5 mm beyond it
WALL_ACROSS_MM = 3.0
# the face fits see points up to this far on the wall side (a corner up to
# CORNER_OFF_STATION_MM off, and 1 mm of wall: an inclined wall leaves it higher up)
WALL_SIDE_CUT_MM = 2.5
# and from this far below the skin to this far above the wall band's top (a valid
# corner is within CORNER_OFF_SKIN_MM of the skin; 0.1 mm more for noise)
HEIGHT_MARGIN_MM = 0.6
# the wall band ends this far below the wall's top (the top's rounded edge)
TOP_CLEAR_MM = 0.3
# points farther than this (u, v) from every station are in no slab: it holds the fit
# zone's skin side (``skin_width_mm`` + 2 mm, ``_locate.slabs``) at the default 5 mm
REACH_MM = 8.0
# a station's wall height is replaced by its neighbours' median (± this many
# stations) where unknown or above FACTOR × median + MARGIN: a dropped stretch left
# only an overhang in its height column
HEIGHT_MEDIAN_HALF = 8
HEIGHT_OUTLIER_FACTOR = 1.5
HEIGHT_OUTLIER_MARGIN_MM = 0.5
# skin and wall fits alternate with their point selections this many times at most
FIT_ITERATIONS = 4
# a face's points lie within this many robust σ of its fit, the band clipped to the
# ranges below: the lower limits are 3-4 σ of 20 µm scanner noise, the upper ones the
# first iteration's bands (around the skin model, and around the station for the wall)
BAND_SIGMAS = 3.5
SKIN_BAND_MM = (0.06, 0.25)
WALL_BAND_MM = (0.08, 1.5)
# a station's wall gives its own tilt when its band spans this much height (c) ...
TILT_SPREAD_MM = 0.3
# ... with at least this many points; a chain with fewer than TILT_MIN_STATIONS such
# stations takes its faces perpendicular to the skin (as ``edge_bracket`` does)
TILT_MIN_POINTS = 8
TILT_MIN_STATIONS = 10
# the wall's tilt prior weighs as much as this many points TILT_SPREAD_MM apart ...
PRIOR_POINTS = 5.0
# ... and its turn along the seam (β1 → 0) a tenth of that many spread over the slab
ALONG_PRIOR_SHARE = 0.1
# a station's tangent shorter than this (its neighbours on one spot, or along the skin
# normal) is no direction: the station takes a fixed one across the normal instead
MIN_TANGENT_NORM = 1e-9


@dataclass(frozen=True)
class SectionConfig:
    """Geometry of the cross-section fits, mm (from the corner plugin's Params)."""

    window_mm: float
    """Half-length along the seam of the skin slab (the wall's: ``Stations``)."""
    skin_width_mm: float
    """Width of skin beside the corner fitted."""
    fillet_clear_mm: float
    """Points this close to the corner stay out of the fits."""
    wall_fit_height_mm: float
    """Height of wall above the corner fitted."""
    foot_hi_mm: float
    """Top of the wall-foot band over the skin (``_chains``); the top starts there."""
    top_clear_mm: float = TOP_CLEAR_MM
    """The wall band ends this far below the wall's top."""
    reach_mm: float = REACH_MM
    """Points farther than this (u, v) from every station are in no slab."""


@dataclass(frozen=True)
class StationFrames:
    """Per-station frames, K stations, scan frame: origin (K, 3) mm on the skin;
    tangent, across, normal (K, 3) unit rows t, w, n (w towards the wall once the side
    is known, n into the air)."""

    origin: FloatArray
    tangent: FloatArray
    across: FloatArray
    normal: FloatArray

    def matrix(self) -> FloatArray:
        """(K, 3, 3) rows t, w, n: station coordinates = matrix @ (p - origin)."""
        return np.stack([self.tangent, self.across, self.normal], 1)


@dataclass(frozen=True)
class SectionFits:
    """Per-station face fits, K stations, in station coordinates (a, b, c), mm."""

    alpha: FloatArray
    """(K, 3) skin plane c = α0 + α1 a + α2 b."""
    beta: FloatArray
    """(K, 3) wall plane b = β0 + β1 a + β2 c."""
    corner_abc: FloatArray
    """(K, 3) the corner: the planes' intersection at the wall points' mean a."""
    counts: FloatArray
    """(K, 2) skin and wall points fitted."""
    rms_mm: FloatArray
    """(K,) the worse of the two fits' RMS."""
    span_mm: FloatArray
    """(K, 2) first and last a of the wall points (the corner's a where none)."""
    suspect: FloatArray
    """(K,) share of the fit zone's points behind a face or hovering over seen skin
    (``_shiny.suspect_share``)."""


def frames(origin: FloatArray, normal: FloatArray, chain: Idx) -> StationFrames:
    """Station frames from station origins and skin normals (K, 3), tangents per chain
    (consecutive stations); ``across`` = normal × tangent, its sign not yet chosen."""
    tan = np.zeros_like(origin)
    for c in np.unique(chain):
        sel = np.flatnonzero(chain == c)
        tan[sel] = np.gradient(origin[sel], axis=0) if len(sel) > 1 else [1.0, 0.0, 0.0]
    tan -= np.sum(tan * normal, 1, keepdims=True) * normal
    norm = np.linalg.norm(tan, axis=1, keepdims=True)
    fallback = np.cross(normal, [0.0, 0.0, 1.0]) + np.cross(normal, [0.0, 1.0, 0.0])
    tan = np.where(norm > MIN_TANGENT_NORM, tan / np.maximum(norm, 1e-12), fallback)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    return StationFrames(origin, tan, np.cross(normal, tan), normal)


def nearest_station(station_uv: FloatArray, uv: FloatArray, reach_mm: float) -> tuple[Idx, Idx]:
    """(point index, station index) of every point within ``reach_mm`` of a station (u, v)."""
    dist, near = cKDTree(station_uv).query(uv, distance_upper_bound=reach_mm, workers=-1)
    pts = np.flatnonzero(np.isfinite(dist))
    return pts, near[pts]


def replicate(pts: Idx, st: Idx, chain: Idx, m: NDArray[np.int64]) -> tuple[Idx, Idx]:
    """Pair each point also with the ``m[i]`` stations on either side along its chain
    (the input pairs come first, in their order)."""
    pi, si = [pts], [st]
    for off in range(1, int(m.max(initial=0)) + 1):
        for sgn in (-1, 1):
            tgt = st + sgn * off
            ok = (m >= off) & (tgt >= 0) & (tgt < len(chain))
            ok[ok] &= chain[tgt[ok]] == chain[st[ok]]
            pi.append(pts[ok])
            si.append(tgt[ok])
    return np.concatenate(pi), np.concatenate(si)


def _wall_points(
    abc: FloatArray,
    si: Idx,
    beta: FloatArray,
    c0: FloatArray,
    top: FloatArray,
    tol: FloatArray,
    clear: float,
    pool: Idx,
) -> Idx:
    """Indices (ascending) of the points in each station's wall band: ``clear`` to
    ``top`` above the corner height ``c0`` and within ``tol`` of the wall fit ``beta``.
    Only the ``pool`` points (ascending) are tested."""
    a, b, c = abc[pool].T
    s = si[pool]
    dc = c - c0[s]
    ok = (dc >= clear) & (dc <= top[s])
    ok &= np.abs(b - plane(beta, s, a, c)) <= tol[s]
    return pool[ok]


def _band_top(wall_height: FloatArray, chain: Idx, cfg: SectionConfig) -> FloatArray:
    """(K,) mm: where each station's wall band ends above the corner.

    Below its wall's top: its own height, unless that is unknown or far above its
    neighbours' median (then the median). A height lifted where the column's foot went
    unseen (a dropped stretch leaves only an overhang, e.g. a Z's top flange at 28 mm)
    would open its band onto the step's top face, whose points fake a steeply leaning
    wall there (and could set a low step's chain tilt prior: its true band spans too
    little to pass for that). Only far above: at a seam's end the window holds
    stations past it, and a plain cap would cut the last walls short."""
    med = chain_running_median(wall_height, chain, HEIGHT_MEDIAN_HALF)
    lifted = wall_height > HEIGHT_OUTLIER_FACTOR * med + HEIGHT_OUTLIER_MARGIN_MM
    own = np.isfinite(wall_height) & ~lifted
    height = np.where(own, wall_height, med)
    return np.minimum(np.nan_to_num(height, nan=0.0) - cfg.top_clear_mm, cfg.wall_fit_height_mm)


class _Solver:
    """The alternating point selections and face fits of ``fit_sections``, K stations.

    From the third iteration on (the wall prior is set after the first), a station
    whose point selection comes out as last time keeps its fits, and so would select
    the same points ever after: it is done. Later iterations visit the others only
    (the same result as iterating every station, in less time)."""

    def __init__(
        self,
        abc: FloatArray,
        si: Idx,
        top: FloatArray,
        chain: Idx,
        cfg: SectionConfig,
        win: FloatArray,
    ):
        k = len(top)
        self.k, self.top, self.chain, self.cfg, self.wall_win = k, top, chain, cfg, win
        self.abc, self.si = abc, si
        self.a, self.b, self.c = abc.T
        # skin points lie within the (short) skin slab: fit them from that subset only
        near = np.flatnonzero(np.abs(self.a) <= cfg.window_mm)
        self.sa, self.sb, self.sc, self.ssi = (v[near] for v in (self.a, self.b, self.c, si))
        self.a0, self.b0, self.c0 = np.zeros(k), np.zeros(k), np.zeros(k)
        self.alpha, self.beta = np.zeros((k, 3)), np.zeros((k, 3))
        self.tol_s, self.tol_w = np.full(k, SKIN_BAND_MM[1]), np.full(k, WALL_BAND_MM[1])
        # wall candidates (most points are skin): a valid corner lies within
        # CORNER_OFF_SKIN_MM of the station's skin, its wall points ``clear`` above it
        # wall points do not hover over the skin their station saw (``_shiny``)
        self.skin_end = skin_end(self.sb, self.sc, self.ssi, k)
        pool = np.flatnonzero(self.c >= cfg.fillet_clear_mm - CORNER_OFF_SKIN_MM)
        self.pool = pool[~over_seen_skin(self.b[pool], self.c[pool], si[pool], self.skin_end)]
        self.xs = np.column_stack([np.ones_like(self.sa), self.sa, self.sb])
        self.xw = np.column_stack([np.ones_like(self.a), self.a, self.c])
        self.prior, self.ridge = np.zeros((k, 3)), np.zeros((k, 3))
        self.ns, self.nw, self.rs, self.rw = (np.zeros(k) for _ in range(4))
        self.skin_sel, self.wall_sel = np.zeros(len(self.ssi), bool), np.zeros(len(self.a), bool)
        self.cand_s, self.cand_w = np.arange(len(self.ssi)), self.pool

    def select(self, it: int) -> NDArray[np.bool_]:
        """Select each candidate station's skin and wall points; (K,) the stations
        whose selection changed (all in the first two iterations)."""
        cfg, cand_s, cand_w = self.cfg, self.cand_s, self.cand_w
        g = self.ssi[cand_s]
        cs = plane(self.alpha, g, self.sa[cand_s], self.sb[cand_s])
        db = self.sb[cand_s] - self.b0[g]
        new_s = (db <= -cfg.fillet_clear_mm) & (db >= -cfg.skin_width_mm)
        new_s &= np.abs(self.sc[cand_s] - cs) <= self.tol_s[g]
        new_w = np.zeros(len(cand_w), bool)
        band = _wall_points(
            self.abc, self.si, self.beta, self.c0, self.top, self.tol_w, cfg.fillet_clear_mm, cand_w
        )
        new_w[np.searchsorted(cand_w, band)] = True
        upd = np.zeros(self.k, bool)
        if it <= 1:  # the wall fits' prior is set after the first
            upd[:] = True
        else:
            upd[g[new_s != self.skin_sel[cand_s]]] = True
            upd[self.si[cand_w[new_w != self.wall_sel[cand_w]]]] = True
        self.skin_sel[cand_s], self.wall_sel[cand_w] = new_s, new_w
        return upd

    def fit(self, it: int, upd: NDArray[np.bool_]) -> None:
        """Refit the stations ``upd`` on their selected points."""
        k, ssi, si = self.k, self.ssi, self.si
        sk = np.flatnonzero(self.skin_sel & upd[ssi])
        wl = np.flatnonzero(self.wall_sel & upd[si])
        skin = grouped_lsq(ssi[sk], self.xs[sk], self.sc[sk], None, k)
        wall = grouped_lsq(si[wl], self.xw[wl], self.b[wl], None, k, self.ridge, self.prior)
        if it == 0:
            self._set_prior(wall.coef, wall.weight, wall.spread)
        for mine, new in ((self.alpha, skin.coef), (self.ns, skin.weight), (self.rs, skin.rms)):
            mine[upd] = new[upd]
        for mine, new in ((self.beta, wall.coef), (self.nw, wall.weight), (self.rw, wall.rms)):
            mine[upd] = new[upd]
        self.a0[upd] = (np.bincount(si[wl], self.a[wl], k) / np.maximum(self.nw, 1.0))[upd]
        # robust scales (clipped RMS): one stray point among a sparse wall's few
        # cannot hold the tolerance open for itself
        res_s = self.sc[sk] - plane(self.alpha, ssi[sk], self.sa[sk], self.sb[sk])
        res_w = self.b[wl] - plane(self.beta, si[wl], self.a[wl], self.c[wl])
        sig_s = robust_sigma(ssi[sk], res_s, self.rs, self.ns)
        sig_w = robust_sigma(si[wl], res_w, self.rw, self.nw)
        self.tol_s[upd] = np.clip(BAND_SIGMAS * sig_s, *SKIN_BAND_MM)[upd]
        self.tol_w[upd] = np.clip(BAND_SIGMAS * sig_w, *WALL_BAND_MM)[upd]
        if it == 0:
            self._start_on_layers(sk, wl)
        self._corner()
        self.cand_s, self.cand_w = np.flatnonzero(upd[ssi]), self.pool[upd[si[self.pool]]]

    def _corner(self) -> None:
        """The faces' intersection (b0, c0) at the wall points' mean along-position a0."""
        alpha, beta, a0 = self.alpha, self.beta, self.a0
        det = 1.0 - beta[:, 2] * alpha[:, 2]
        self.b0 = (
            beta[:, 0] + beta[:, 1] * a0 + beta[:, 2] * (alpha[:, 0] + alpha[:, 1] * a0)
        ) / det
        self.c0 = alpha[:, 0] + alpha[:, 1] * a0 + alpha[:, 2] * self.b0

    def _start_on_layers(self, sk: Idx, wl: Idx) -> None:
        """After the first fits: restart each face on the densest layer of its points,
        parallel to the skin model (skin) or at the chain's tilt (wall), with a band
        from that layer's own spread (``_shiny.start_layers``: a fit through a cluster
        of ghosts behind a face lies between the two). Stations with few points keep
        their fits."""
        si = self.si
        bands = np.array([SKIN_BAND_MM[1], WALL_BAND_MM[1]])
        start = start_layers(
            (self.ssi[sk], self.sc[sk]), (si[wl], self.b[wl], self.c[wl]), self.prior[:, 2],
            self.k, bands,
        )  # fmt: skip
        ok_s, ok_w = np.isfinite(start.skin_sigma), np.isfinite(start.wall_sigma)
        self.alpha[ok_s], self.beta[ok_w] = start.skin[ok_s], start.wall[ok_w]
        self.tol_s[ok_s] = np.clip(BAND_SIGMAS * start.skin_sigma, *SKIN_BAND_MM)[ok_s]
        self.tol_w[ok_w] = np.clip(BAND_SIGMAS * start.wall_sigma, *WALL_BAND_MM)[ok_w]

    def _set_prior(self, beta: FloatArray, n_wall: FloatArray, spread: FloatArray) -> None:
        """A wall seen in one or two scan rows cannot give its own tilt: borrow the
        chain's typical tilt (the median over its stations whose wall band spans
        TILT_SPREAD_MM), as informative as PRIOR_POINTS points that far apart. A low
        step's band is too short for that (the few that pass hold fillet or noise), so
        a chain with fewer than TILT_MIN_STATIONS takes the face perpendicular to the
        skin, as a flange's edge is (``edge_bracket`` assumes the same)."""
        chain = self.chain
        good = (spread[:, 2] >= TILT_SPREAD_MM) & (n_wall >= TILT_MIN_POINTS)
        n_good = np.bincount(chain[good], minlength=chain.max(initial=0) + 1)[chain]
        tilt = chain_median(beta[:, 2], good, chain)
        self.prior[:, 2] = np.where(n_good >= TILT_MIN_STATIONS, tilt, 0.0)
        self.ridge[:, 1] = PRIOR_POINTS * self.wall_win**2 / 3.0 * ALONG_PRIOR_SHARE
        self.ridge[:, 2] = PRIOR_POINTS * TILT_SPREAD_MM**2

    def result(self) -> SectionFits:
        """The fits, with the along range of each station's wall points and the share of
        its points that look like shiny-part artefacts."""
        wall = np.flatnonzero(self.wall_sel)
        a_lo, a_hi = np.full(self.k, np.inf), np.full(self.k, -np.inf)
        np.minimum.at(a_lo, self.si[wall], self.a[wall])
        np.maximum.at(a_hi, self.si[wall], self.a[wall])
        span = np.c_[np.minimum(a_lo, self.a0), np.maximum(a_hi, self.a0)]
        cfg = self.cfg
        zone = np.c_[
            np.full(self.k, cfg.skin_width_mm), np.full(self.k, cfg.fillet_clear_mm), self.top
        ]
        suspect = suspect_share(
            self.abc, self.si, self.alpha, self.beta, np.c_[self.b0, self.c0], zone,
            self.skin_end,
        )  # fmt: skip
        return SectionFits(
            self.alpha,
            self.beta,
            np.c_[self.a0, self.b0, self.c0],
            np.c_[self.ns, self.nw],
            np.maximum(self.rs, self.rw),
            span,
            suspect,
        )


def fit_sections(
    abc: FloatArray,
    si: Idx,
    wall_height: FloatArray,
    chain: Idx,
    cfg: SectionConfig,
    wall_win: FloatArray,
    skin_curvature: FloatArray | None = None,
) -> SectionFits:
    """Skin and wall fits per station, K stations.

    abc : (M, 3) station coordinates of the slab points, si : (M,) their stations;
    wall_height : (K,) mm (NaN: unknown); wall_win : (K,) wall slab half-lengths, mm;
    skin_curvature : (K,) 1/mm, the skin model's curvature across each station (``b``),
    taken out of the skin points' heights (``c - κ b² / 2``) before the skin plane is
    fitted: a plane through a curved skin beside the corner misses the skin's tangent at
    the corner by ``κ (m² - h²/3) / 2`` (m, h: the fitted band's centre and half-width;
    2-3 µm at R 1.2 m). The term at the corner itself (``κ b0² / 2``, b0 within
    ``CORNER_OFF_STATION_MM`` of the station) is left out: under 1 µm at R 1.2 m.
    The corner is taken at the mean along-coordinate of the wall points, so no fit is
    extrapolated along the seam (slabs at seam ends and gap edges are one-sided).
    """
    top = _band_top(wall_height, chain, cfg)
    b, c = abc[:, 1], abc[:, 2]
    pre = (b >= -cfg.skin_width_mm - CORNER_OFF_STATION_MM) & (b <= WALL_SIDE_CUT_MM)
    pre &= (c >= -HEIGHT_MARGIN_MM) & (c <= top[si] + HEIGHT_MARGIN_MM)
    abc = abc[pre]
    if skin_curvature is not None:
        abc[:, 2] -= 0.5 * skin_curvature[si[pre]] * np.minimum(abc[:, 1], 0.0) ** 2
    solver = _Solver(abc, si[pre], top, chain, cfg, wall_win)
    for it in range(FIT_ITERATIONS):
        upd = solver.select(it)
        if not upd.any():
            break
        solver.fit(it, upd)
    return solver.result()
