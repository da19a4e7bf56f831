"""Numbers the QA report draws: downsampling, height over skin, seam deviation, colours.

All lengths are mm and all coordinates are in the scan frame unless a name
says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gluekit.api import Curve, FloatArray, arc_length_mm, invert_transform

# Viridis, sampled at 6 stops (matplotlib's table), for height over skin.
_VIRIDIS = np.array(
    [
        [0.267, 0.005, 0.329],
        [0.254, 0.265, 0.530],
        [0.164, 0.471, 0.558],
        [0.135, 0.659, 0.518],
        [0.478, 0.821, 0.318],
        [0.993, 0.906, 0.144],
    ]
)
NO_DATA_RGB = np.array([0.55, 0.55, 0.55])


def colormap(values: FloatArray, lo: float, hi: float, stops: FloatArray) -> FloatArray:
    """Map (N,) values linearly from [lo, hi] onto colour ``stops`` (K, 3); NaN → grey."""
    v = np.asarray(values, dtype=float)
    t = np.clip((v - lo) / max(hi - lo, 1e-12), 0.0, 1.0) * (len(stops) - 1)
    t = np.nan_to_num(t, nan=0.0)
    k = np.minimum(t.astype(int), len(stops) - 2)
    f = (t - k)[:, None]
    out = stops[k] * (1.0 - f) + stops[k + 1] * f
    out[~np.isfinite(v)] = NO_DATA_RGB
    return out


def height_rgb(heights_mm: FloatArray) -> FloatArray:
    """(N,) heights over skin (mm) → (N, 3) RGB in [0, 1], viridis from 0 to the p99.5."""
    top = float(np.percentile(heights_mm, 99.5)) if heights_mm.size else 1.0
    return colormap(heights_mm, 0.0, max(top, 1e-3), _VIRIDIS)


def downsample_index(n: int, max_points: int, seed: int = 0) -> NDArray[np.int64]:
    """Sorted indices of at most ``max_points`` of ``n`` points, uniformly at random."""
    if n <= max_points:
        return np.arange(n)
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(n, size=max_points, replace=False))


def _quadric_basis(uv: FloatArray) -> FloatArray:
    u, v = uv[:, 0], uv[:, 1]
    return np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=1)


def skin_heights(
    points: FloatArray, air_hint: FloatArray | None = None
) -> tuple[FloatArray, FloatArray]:
    """Height (mm) of each point over a robust quadric fitted to the skin.

    points : (N, 3) mm. air_hint : optional (3,) direction pointing into the air
    (e.g. the mean skin normal of the seams), used to orient the heights.
    Returns (N,) heights, positive on the air side where the stringers stand,
    and the (3,) unit panel normal pointing into the air.

    Why a quadric in the PCA frame: skins may be curved (hoop radius ≥ ~1.5 m)
    and doubly curved; a plane would colour the sag, not the stringers.
    """
    if len(points) < 10:
        return np.zeros(len(points)), np.array([0.0, 0.0, 1.0])
    sub = points[:: max(1, len(points) // 20000)]  # the fit needs few points
    centre = sub.mean(axis=0)
    _, _, vt = np.linalg.svd(sub - centre, full_matrices=False)
    local_sub = (sub - centre) @ vt.T
    scale = max(float(np.abs(local_sub[:, :2]).max()), 1.0)
    basis = _quadric_basis(local_sub[:, :2] / scale)
    inlier = np.ones(len(sub), dtype=bool)
    coef = np.zeros(6)
    for _ in range(5):
        coef, *_ = np.linalg.lstsq(basis[inlier], local_sub[inlier, 2], rcond=None)
        r_sub = local_sub[:, 2] - basis @ coef
        band = max(0.5, 3.0 * float(np.median(np.abs(r_sub[inlier]))))
        if (np.abs(r_sub) < band).sum() < 10:
            break
        inlier = np.abs(r_sub) < band
    local = (points - centre) @ vt.T
    resid = local[:, 2] - _quadric_basis(local[:, :2] / scale) @ coef
    if air_hint is not None and np.all(np.isfinite(air_hint)) and np.linalg.norm(air_hint) > 0:
        sign = 1.0 if float(np.dot(vt[2], air_hint)) >= 0 else -1.0
    else:
        sign = 1.0 if np.percentile(resid, 99) >= -np.percentile(resid, 1) else -1.0
    return sign * resid, sign * vt[2]


@dataclass(frozen=True)
class SeamDeviation:
    """Deviation of a seam's support points from its fitted curve.

    s_mm, points : (M,) arc length and (M, 3) samples of the curve, scan frame.
    dev_mm : (M,) deviation at each sample (max of the bin it falls in; NaN
        where no support point projects, e.g. a bridged gap).
    bin_s_mm, bin_max_mm, bin_rms_mm : (B,) per-bin centre, max and RMS.
    """

    seam_id: str
    s_mm: FloatArray
    points: FloatArray
    dev_mm: FloatArray
    bin_s_mm: FloatArray
    bin_max_mm: FloatArray
    bin_rms_mm: FloatArray


def project_to_polyline(poly: FloatArray, pts: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Distance (mm) and arc length of the foot point of each of ``pts`` (N, 3) on ``poly``."""
    seg_len = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s_vert = np.concatenate([[0.0], np.cumsum(seg_len)])
    _, near = cKDTree(poly).query(pts)
    best_d = np.full(len(pts), np.inf)
    best_s = np.zeros(len(pts))
    for off in (-1, 0):
        seg = np.clip(near + off, 0, len(poly) - 2)
        a, b = poly[seg], poly[seg + 1]
        ab = b - a
        t = np.einsum("ij,ij->i", pts - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
        t = np.clip(t, 0.0, 1.0)
        d = np.linalg.norm(a + t[:, None] * ab - pts, axis=1)
        better = d < best_d
        best_d[better] = d[better]
        best_s[better] = s_vert[seg[better]] + t[better] * seg_len[seg[better]]
    return best_d, best_s


def seam_deviation(
    seam_id: str, poly: FloatArray, support: FloatArray | None, bin_mm: float
) -> SeamDeviation:
    """Bin the distances of ``support`` (N, 3) points to the polyline ``poly`` (M, 3) along s."""
    s = arc_length_mm(poly)
    nb = max(1, int(np.ceil(s[-1] / bin_mm)))
    centres = (np.arange(nb) + 0.5) * s[-1] / nb
    bmax = np.full(nb, np.nan)
    brms = np.full(nb, np.nan)
    if support is not None and len(support) and len(poly) >= 2:
        d, sp = project_to_polyline(poly, support)
        b = np.minimum((sp / max(s[-1], 1e-9) * nb).astype(int), nb - 1)
        cnt = np.bincount(b, minlength=nb)
        sq = np.bincount(b, weights=d * d, minlength=nb)
        mx = np.full(nb, -np.inf)
        np.maximum.at(mx, b, d)
        has = cnt > 0
        bmax[has] = mx[has]
        brms[has] = np.sqrt(sq[has] / cnt[has])
    sample_bin = np.minimum((s / max(s[-1], 1e-9) * nb).astype(int), nb - 1)
    return SeamDeviation(seam_id, s, poly, bmax[sample_bin], centres, bmax, brms)


def curve_polyline(curve: Curve, step_mm: float = 1.0) -> FloatArray:
    """(M, 3) samples of ``curve`` at most ``step_mm`` apart, in the curve's frame."""
    return curve.sample(step_mm)[2]


def scan_from_robot(calibration: dict) -> FloatArray:
    """``scan_from_robot`` from the run's calibration (identity when absent)."""
    robot_from_tracker = calibration.get("robot_from_tracker") if calibration else None
    if robot_from_tracker is None:
        return np.eye(4)
    return invert_transform(np.asarray(robot_from_tracker, dtype=float))


def interp_along(positions: FloatArray, s_mm: FloatArray, s_query: float) -> FloatArray | None:
    """Point at arc length ``s_query`` along (M, 3) ``positions`` with (M,) ``s_mm``."""
    if len(positions) == 0 or not np.isfinite(s_query):
        return None
    order = np.argsort(s_mm, kind="stable")
    s_sorted = np.asarray(s_mm)[order]
    return np.array([np.interp(s_query, s_sorted, positions[order, k]) for k in range(3)])
