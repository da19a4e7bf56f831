"""Which fitted stations to trust, beyond each station's own tests (``_locate``): those
that agree with their neighbours along the chain.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from gluekit_plugins.extractors._grouped import running_median
from numpy.typing import NDArray

from gluekit.api import FloatArray

if TYPE_CHECKING:
    from gluekit_plugins.extractors._locate import Located

Idx = NDArray[np.int64]
Mask = NDArray[np.bool_]

# stretches without wall points shorter than twice this are bridged, longer ones are
# located from the step's edge (``_edge.edge_bracket``)
EDGE_ONLY_BEYOND_MM = 5.0
# corners closer than this share of ``step_mm`` to their predecessor repeat it
CROWDED_SHARE = 0.3

# a station is tested against the running median of its chain over ± this many
# stations ...
JUMP_MEDIAN_HALF = 5
# ... on chains with at least this many valid stations (fewer give no median)
JUMP_MIN_STATIONS = 5
# it is off when farther than this many σ from the median ...
JUMP_SIGMAS = 6.0
# ... σ estimated as this factor (the normal distribution's MAD to σ) times the median
# deviation (3-D distances, so a rough scale) ...
MAD_TO_SIGMA = 1.4826
# ... but never less than this (precise seams would reject their own noise)
JUMP_MIN_MM = 0.06
# the JUMP_MEDIAN_HALF stations at each end have no centred window (the edge-padded
# median is the end value itself): they are tested against the line of the medians of
# this many inner neighbours, on chains long enough for both ends and those
END_INNER = 6
END_TEST_MIN = 2 * JUMP_MEDIAN_HALF + END_INNER
# for errors above this (mm; the line is extrapolated, and sags and bows bend it by
# ~0.01 mm over those 5 mm)
END_JUMP_MM = 0.12


def trusted(loc: Located, step_mm: float) -> Mask:
    """The valid stations (sorted along their chains) that also agree with their
    neighbours: off the running median (``reject_jumps``), crowding a predecessor
    (``drop_crowded``) or edge-located beside fitted ones (``prefer_fitted``) are not."""
    st = loc.stations
    valid = reject_jumps(loc.corner, loc.valid, st.chain)
    valid = drop_crowded(loc.corner, valid, st.chain, CROWDED_SHARE * step_mm)
    return prefer_fitted(valid, loc.from_edge, st.s_mm, st.chain, EDGE_ONLY_BEYOND_MM)


def prefer_fitted(
    valid: Mask, from_edge: Mask, s_mm: FloatArray, chain: Idx, reach_mm: float
) -> Mask:
    """Keep an edge-located station (``Located.from_edge``) only farther than
    ``reach_mm`` along its chain from every station fitted on its wall: short stretches
    without wall points are bridged from fitted stations, which is more precise."""
    out = valid.copy()
    for c in np.unique(chain):
        sel = chain == c
        fit_s = np.sort(s_mm[sel & valid & ~from_edge])
        edge = np.flatnonzero(sel & valid & from_edge)
        if len(edge) == 0 or len(fit_s) == 0:
            continue
        pos = np.searchsorted(fit_s, s_mm[edge])
        after = fit_s[np.minimum(pos, len(fit_s) - 1)]
        before = fit_s[np.maximum(pos - 1, 0)]
        near = np.minimum(np.abs(after - s_mm[edge]), np.abs(before - s_mm[edge]))
        out[edge[near <= reach_mm]] = False
    return out


def drop_crowded(corner: FloatArray, valid: Mask, chain: Idx, min_step_mm: float) -> Mask:
    """Drop valid corners closer than ``min_step_mm`` to the previous valid one of
    their chain."""
    out = valid.copy()
    for c in np.unique(chain):
        idx = np.flatnonzero((chain == c) & valid)
        last = None
        for i in idx:
            if last is not None and np.linalg.norm(corner[i] - corner[last]) < min_step_mm:
                out[i] = False
            else:
                last = i
    return out


def _end_deviations(p: FloatArray, med: FloatArray, dev: FloatArray, lim: FloatArray) -> None:
    """Test a chain's end stations (rows of p (M, 3), their running medians med) against
    the line of their inner neighbours' medians: their ``dev`` and ``lim`` (M,) set in
    place, the limit at least ``END_JUMP_MM`` (the line is extrapolated)."""
    k = np.arange(len(p))
    h, n = JUMP_MEDIAN_HALF, END_INNER
    for ends, inner in ((k[:h], k[h : h + n]), (k[-h:], k[-h - n : -h])):
        c0 = med[inner].mean(0)
        d = np.linalg.svd(med[inner] - c0)[2][0]  # the seam's local direction
        r = p[ends] - c0
        dev[ends] = np.linalg.norm(r - np.outer(r @ d, d), axis=1)
        lim[ends] = np.maximum(lim[ends], END_JUMP_MM)


def chain_frame(p: FloatArray) -> FloatArray:
    """A chain's corners (M, 3) in its own principal axes: along the chain first, then
    the two directions across it (centred; a rotation, so distances are kept)."""
    c = p - p.mean(0)
    return c @ np.linalg.svd(c, full_matrices=False)[2].T


def reject_jumps(corner: FloatArray, valid: Mask, chain: Idx) -> Mask:
    """Drop stations that stand off the running median of their neighbours, measured
    across the chain (its principal axes, ``chain_frame``): in the scan's axes a seam
    running obliquely advances by up to a station spacing per station in every
    coordinate, and a per-coordinate median follows a spike up to that far (a 0.73 mm
    spike on a 2.4 m panel in a random tracker frame passed); along the chain a corner
    may sit anywhere in its slab (``Located.along_mm``), which is no error."""
    out = valid.copy()
    for c in np.unique(chain):
        idx = np.flatnonzero((chain == c) & valid)
        if len(idx) < JUMP_MIN_STATIONS:
            continue
        p = chain_frame(corner[idx])
        med = np.stack([running_median(p[:, j], JUMP_MEDIAN_HALF) for j in range(3)], 1)
        dev = np.linalg.norm((p - med)[:, 1:], axis=1)
        scale = JUMP_SIGMAS * MAD_TO_SIGMA * float(np.median(dev))
        lim = np.full(len(idx), max(JUMP_MIN_MM, scale))
        if len(idx) >= END_TEST_MIN:
            _end_deviations(p, med, dev, lim)
        out[idx[dev > lim]] = False
    return out
