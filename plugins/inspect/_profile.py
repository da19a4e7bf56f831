"""Profiles ρ(φ) per station on a grid of view angles, from scan points (mm).

Each station's section is cut into angle bins; a bin's value is the mean distance
of the nearest cluster of its points (``band_mm`` deep, holding ``FRONT_SHARE`` of
them): what the view point sees, robust to a stray point in front and to points
behind the surface (inter-reflection ghosts, the far face of a thin web), computed for every
(station, bin) at once with one sort; a bin far from the median of its neighbours
(a stray point alone in it) is dropped. A station with little data of its own takes
its neighbours' (the section slab widens to ±1 station where a scan's lines are
sparse), then short holes are interpolated along φ.
"""

from __future__ import annotations

import numpy as np
from gluekit_plugins.inspect._stations import Assigned
from numpy.typing import NDArray

from gluekit.api import FloatArray

_SCALE = 4096.0  # > any ρ kept (mm): (station, bin) key · _SCALE + ρ sorts by both
#: Stations with fewer of their bins filled than this borrow their neighbours' data.
OWN_SHARE = 0.3
#: Neighbouring stations agree on a bin when this close (mm).
AGREE_MM = 0.2
#: A bin's surface is the nearest cluster holding this share of its points.
FRONT_SHARE = 0.3


def angle_grid(phi_lo: float, phi_hi: float, bin_rad: float) -> FloatArray:
    """Bin centres (B,) from ``phi_lo`` to ``phi_hi``, about ``bin_rad`` wide."""
    n = max(8, int(np.ceil((phi_hi - phi_lo) / bin_rad)))
    edges = np.linspace(phi_lo, phi_hi, n + 1)
    return 0.5 * (edges[1:] + edges[:-1])


def binned(
    a: Assigned, n_stations: int, grid: FloatArray, band_mm: float, keep: NDArray[np.bool_]
) -> tuple[FloatArray, FloatArray]:
    """(M, B) robust mean ρ and the mean φ of the same points, per station and bin;
    NaN where a bin holds no point. ``keep`` (K,) selects the points that take part.
    """
    nb = len(grid)
    width = (grid[-1] - grid[0]) / (nb - 1) if nb > 1 else 1.0
    cell = np.floor((a.phi - grid[0]) / width + 0.5).astype(np.int64)
    ok = keep & (cell >= 0) & (cell < nb) & (a.rho < _SCALE - 1)
    key = a.station[ok] * nb + cell[ok]
    rho, phi = a.rho[ok], a.phi[ok]
    out = np.full(n_stations * nb, np.nan)
    out_phi = np.full(n_stations * nb, np.nan)
    if key.size == 0:
        return out.reshape(n_stations, nb), out_phi.reshape(n_stations, nb)
    comp = key * _SCALE + rho
    order = np.argsort(comp)
    cs, rs, ks, ps = comp[order], rho[order], key[order], phi[order]
    starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    counts = np.diff(np.r_[starts, len(ks)])
    group = np.repeat(np.arange(len(starts)), counts)
    # the nearest cluster: the first point with a FRONT_SHARE of its bin within band_mm
    within = np.searchsorted(cs, cs + band_mm, side="right") - np.arange(len(cs))
    need = np.maximum(1, np.ceil(FRONT_SHARE * counts))
    idx = np.where(within >= need[group], np.arange(len(cs)), len(cs))
    lo = np.minimum.reduceat(idx, starts)
    lo = np.where(lo < starts + counts, lo, starts)
    hi = np.searchsorted(cs, cs[lo] + band_mm, side="right")
    n = np.maximum(hi - lo, 1)
    csum, psum = np.r_[0.0, np.cumsum(rs)], np.r_[0.0, np.cumsum(ps)]
    out[ks[starts]] = (csum[hi] - csum[lo]) / n
    out_phi[ks[starts]] = (psum[hi] - psum[lo]) / n
    return out.reshape(n_stations, nb), out_phi.reshape(n_stations, nb)


def resample(rho: FloatArray, phi: FloatArray, grid: FloatArray) -> FloatArray:
    """ρ at the bin centres (M, B) from the samples (φ̄, ρ̄) of each bin: linear between a
    bin's sample and its nearest sampled neighbour on the centre's side.

    Why: a bin's points need not straddle its centre; where ρ changes quickly with φ
    (a bead's flank) their mean ρ belongs to their mean φ, not to the centre.
    """
    m, nb = rho.shape
    finite = np.isfinite(rho) & np.isfinite(phi)
    col = np.broadcast_to(np.arange(nb), (m, nb))
    prev = np.maximum.accumulate(np.where(finite, col, -1), axis=1)
    nxt = np.flip(np.minimum.accumulate(np.flip(np.where(finite, col, nb), axis=1), axis=1), axis=1)
    left = np.r_["1", np.full((m, 1), -1), prev[:, :-1]]
    right = np.r_["1", nxt[:, 1:], np.full((m, 1), nb)]
    other = np.where(phi < grid[None, :], right, left)
    ok = finite & (other >= 0) & (other < nb)
    rows = np.broadcast_to(np.arange(m)[:, None], (m, nb))
    oc = np.clip(other, 0, nb - 1)
    p2, r2 = phi[rows, oc], rho[rows, oc]
    with np.errstate(invalid="ignore", divide="ignore"):
        f = (grid[None, :] - phi) / (p2 - phi)
        lin = rho + f * (r2 - rho)
    return np.where(ok & np.isfinite(lin) & (np.abs(f) <= 1.0), lin, rho)


def pool_neighbours(grid: FloatArray, own_share: float = OWN_SHARE) -> FloatArray:
    """Empty bins take the mean of the same bin at the stations either side: where both
    neighbours have it and agree within ``AGREE_MM``, or, at a station with little data
    of its own (fewer than ``own_share`` of its bins), where either has it.

    Why agreement: a bin borrowed across a change of the bead (a gap's end) would mix
    two cross-sections; a station without data of its own has nothing better.
    """
    prev = np.vstack([np.full((1, grid.shape[1]), np.nan), grid[:-1]])
    nxt = np.vstack([grid[1:], np.full((1, grid.shape[1]), np.nan)])
    both = np.stack([prev, nxt])
    n = np.sum(np.isfinite(both), axis=0)
    mean = np.where(n > 0, np.nansum(both, axis=0) / np.maximum(n, 1), np.nan)
    sparse = (np.isfinite(grid).mean(axis=1) < own_share)[:, None]
    with np.errstate(invalid="ignore"):
        agree = (n == 2) & (np.abs(prev - nxt) <= AGREE_MM)
    return np.where(np.isfinite(grid) | ~(sparse | agree), grid, mean)


def fill_holes(grid: FloatArray, max_bins: int) -> FloatArray:
    """Interpolate along φ over holes of at most ``max_bins`` bins (not past the ends)."""
    m, nb = grid.shape
    finite = np.isfinite(grid)
    col = np.broadcast_to(np.arange(nb), (m, nb))
    left = np.maximum.accumulate(np.where(finite, col, -1), axis=1)
    right = np.flip(
        np.minimum.accumulate(np.flip(np.where(finite, col, nb), axis=1), axis=1), axis=1
    )
    hole = ~finite & (left >= 0) & (right < nb) & (right - left - 1 <= max_bins)
    rows = np.broadcast_to(np.arange(m)[:, None], (m, nb))
    lv = grid[rows, np.clip(left, 0, nb - 1)]
    rv = grid[rows, np.clip(right, 0, nb - 1)]
    frac = (col - left) / np.maximum(right - left, 1)
    return np.where(hole, lv + frac * (rv - lv), grid)


#: A sorting network for 9 values (25 compare-exchanges; checked on all 0/1 inputs).
SORT9 = (
    (0, 1), (3, 4), (6, 7), (1, 2), (4, 5), (7, 8), (0, 1), (3, 4), (6, 7), (0, 3), (3, 6),
    (0, 3), (1, 4), (4, 7), (1, 4), (2, 5), (5, 8), (2, 5), (1, 3), (5, 7), (2, 6), (4, 6),
    (2, 4), (2, 3), (5, 6),
)  # fmt: skip


def despike(grid: FloatArray, tol_mm: float) -> FloatArray:
    """Bins further than ``tol_mm`` from the median of their 3 × 3 neighbourhood (stations
    × bins) become NaN: a stray point alone in it. A median keeps edges (a step's
    top, a bead's steep flank): a bin there has most of its neighbours on its own side.

    The 9 neighbours are sorted elementwise by ``SORT9`` (empty bins as +inf, last),
    several times faster than ``np.sort`` along a short axis.
    """
    m, nb = grid.shape
    pad = np.full((m + 2, nb + 2), np.inf)
    pad[1:-1, 1:-1] = np.where(np.isnan(grid), np.inf, grid)
    v = [pad[i : i + m, j : j + nb].copy() for i in range(3) for j in range(3)]
    for i, j in SORT9:
        low = np.minimum(v[i], v[j])
        np.maximum(v[i], v[j], out=v[j])
        v[i] = low
    stack = np.stack(v)
    n = np.sum(np.isfinite(stack), axis=0)  # empty bins sort last
    lo = np.take_along_axis(stack, np.maximum((n - 1) // 2, 0)[None], 0)[0]
    hi = np.take_along_axis(stack, np.maximum(n // 2, 0)[None], 0)[0]
    med = np.where(n > 0, 0.5 * (lo + hi), np.nan)
    with np.errstate(invalid="ignore"):
        return np.where(np.abs(grid - med) > tol_mm, np.nan, grid)
