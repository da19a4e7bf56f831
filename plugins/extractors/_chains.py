"""Coarse seam detection: wall-foot points rasterised over the skin, linked into chains.

A wall foot is where a surface leaves the skin: points a few tenths of a millimetre
above the skin model (``foot_lo``–``foot_hi`` mm), or, where a step's face was not seen
at all, skin cells bordering a raised surface (``step_edge_cells``). Measured from the
*skin*, this band never contains a stringer's internal corners (those stand on a
flange top, at least a flange thickness above the skin). The foot points are
rasterised on the skin's (u, v) plane, connected into thin fragments, and collinear
fragments are chained across gaps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from gluekit.api import FloatArray

Idx = NDArray[np.int64]


# the highest step (flange thickness) whose edge alone marks a corner, mm
STEP_MAX_MM = 8.0
# points this far below to this far above the skin model are rasterised: the skin and
# the stringers on it, not far outliers under it or fixtures high above
BAND_MM = (-1.0, 100.0)
# step-edge cells within this many cells of a foot cell are dropped (the face was seen)
EDGE_CLEAR_CELLS = 3
# a cell is raised (``step_edge_cells``) with at least this many points up the step
RAISED_MIN_POINTS = 2
# foot cells this many cells apart (square closing) still form one fragment: sparse
# scan lines and short dropouts leave such holes
CLOSING_CELLS = 7
# a fragment has at least this many cells ...
MIN_FRAGMENT_CELLS = 4
# ... and is thin: 90 % of its cells lie within ``max_width_mm`` of its centre line,
# the medians of BOW_BIN_MM bins (a long seam may bow by several mm in any smooth shape)
WIDTH_PERCENTILE = 90.0
# ... or this share of them, the others dropped (``_line_fragment``)
THIN_SHARE = 0.75
BOW_BIN_MM = 10.0
# a component that is not one thin line is split into the lines it holds (``_split_lines``):
# its cells' lateral offsets from its main axis, in bins this wide, ...
SPLIT_BIN_MM = 1.0
# ... hold a line where a bin has at least this many cells: a line along the axis
# 12 mm or longer does; a bridge across it (such as a foot line along the skin's cut
# end, joining neighbouring seams at a panel end), one or two cells wide and more than
# ~10° (LINK_ANGLE_DEG) off the axis, leaves fewer. A count, not a share of the
# fullest bin: that would grow with the seams' length and drop short pieces beside a
# long seam on long panels
SPLIT_MIN_CELLS = 12
# ... and dense bins this many bins apart or less are one line (a bowed seam spreads)
SPLIT_JOIN_BINS = 2
# fragments link into one chain when they run within this angle ...
LINK_ANGLE_DEG = 10.0
# ... and their facing ends (END_SPAN_MM of each) lie on one line, within
# LINK_LATERAL_MM plus this share of the gap (the ends' directions are uncertain)
LINK_SLOPE = 0.02
LINK_LATERAL_MM = 1.0
END_SPAN_MM = 30.0
# ... but never more than this: a longer gap is left to pass 1's precise joins
# (``_restation.join``); a line of 1 mm cells carried far errs by metres × 0.006, and
# one link merges two seams' chains for good
LINK_MAX_MM = 4.0
# fragments overlapping along their direction by more than this are compared where
# they overlap: carried from their far ends over a long overlap, the end lines (slope
# error of 1 mm cells over END_SPAN_MM ~0.02) would pass a seam beside them (the two
# feet of an L, ~20 mm apart, were linked on a 2.4 m panel)
LINK_OVERLAP_MM = 5.0
# an end's lateral offset is extrapolated along a fitted line only from this many
# cells over this length; fewer, shorter ends give their median offset
END_FIT_CELLS = 5
END_FIT_SPAN_MM = 15.0
# stations follow the medians of the foot cells' lateral offsets in bins this long
OFFSET_BIN_MM = 5.0
# edge fragments this close in direction to the foot fragments run along the seams
ALONG_SEAM_TOL_DEG = 10.0


@dataclass(frozen=True)
class Fragment:
    """A connected run of foot cells, panel (u, v) coordinates. uv : (M, 2) cell
    centres, mm; centre : (2,) mm; direction : (2,) unit, its main axis; lo_mm, hi_mm :
    its extent along ``direction`` from ``centre``."""

    uv: FloatArray
    centre: FloatArray
    direction: FloatArray
    lo_mm: float
    hi_mm: float


class FootRaster(NamedTuple):
    """The wall-foot cells of a scan (``foot_raster``), integer raster indices."""

    cells: Idx
    """(P, 2) cells holding wall-foot points."""
    edges: Idx
    """(E, 2) step-edge cells (``step_edge_cells``) away from every foot cell."""
    base: FloatArray
    """(2,) mm, (u, v) of the raster's corner."""


class ChainStations(NamedTuple):
    """Cross-section stations along one chain, in panel (u, v) coordinates."""

    uv: FloatArray
    """(K, 2) mm, the stations."""
    s_mm: FloatArray
    """(K,) mm, position along the chain from its first station."""


@dataclass(frozen=True)
class PointGrid:
    """Each point's cell on a (u, v) raster of ``cell_mm`` over the points in the
    height band (``BAND_MM`` over the skin), built once per run and raster size.
    base : (2,) mm, the raster's corner, ``margin`` cells below the band's points;
    shape : (2,) cells; flat : (N,) row-major cell index, or shape[0] * shape[1] for
    points off the band."""

    base: np.ndarray
    shape: np.ndarray
    cell_mm: float
    flat: np.ndarray

    @classmethod
    def of(cls, q: FloatArray, cell_mm: float, margin: int = 1) -> PointGrid:
        """The grid of points in panel coordinates q (N, 3) mm. (One pass per column,
        bounds without copies of the band's points: this runs over every point.)"""
        cell = cell_mm
        u, v, h = (np.ascontiguousarray(q[:, k]) for k in range(3))
        band = (h > BAND_MM[0]) & (h < BAND_MM[1]) & np.isfinite(u) & np.isfinite(v)
        if not band.any():
            return cls(np.zeros(2), np.ones(2, np.int64), cell, np.ones(len(q), np.int64))
        lo = np.array([c.min(where=band, initial=np.inf) for c in (u, v)])
        hi = np.array([c.max(where=band, initial=-np.inf) for c in (u, v)])
        base = lo - margin * cell
        shape = np.floor((hi - base) / cell).astype(np.int64) + 2
        u -= base[0]
        u /= cell
        v -= base[1]
        v /= cell
        flat = np.floor(u, out=u).astype(np.int64)
        flat *= shape[1]
        flat += np.floor(v, out=v).astype(np.int64)
        flat[~band] = shape[0] * shape[1]
        return cls(base, shape, cell, flat)

    def coarser(self, factor: int) -> PointGrid:
        """The grid of cells ``factor`` times as large with the same corner (the grid
        ``of`` makes with that cell and a margin of the same mm, where cell sizes and
        the corner are exact in binary, as 1 and 2 mm are), from the cell indices."""
        n = self.size
        shape = (self.shape - 2) // factor + 2
        off = self.flat >= n
        i, j = np.divmod(self.flat, self.shape[1])
        i //= factor
        j //= factor
        i *= shape[1]
        i += j
        i[off] = shape[0] * shape[1]
        return PointGrid(self.base, shape, self.cell_mm * factor, i)

    @property
    def size(self) -> int:
        """Cells on the raster (the value ``flat`` holds for points off the band)."""
        return int(self.shape[0] * self.shape[1])

    def take(self, idx: np.ndarray) -> PointGrid:
        """The grid of the points ``idx``."""
        return PointGrid(self.base, self.shape, self.cell_mm, self.flat[idx])


def foot_raster(
    grid: PointGrid, r: FloatArray, lo_mm: float, hi_mm: float, min_count: int = 1
) -> FootRaster:
    """Cells on ``grid`` holding ``min_count`` wall-foot points (``lo_mm``–``hi_mm``
    over the skin, ``r`` (N,)), and the step-edge cells (``step_edge_cells``) farther
    than ``EDGE_CLEAR_CELLS`` from any of them."""
    none = np.zeros((0, 2), np.int64)
    n, shape = grid.size, grid.shape
    if not (grid.flat < n).any():
        return FootRaster(none, none, np.zeros(2))
    foot = (r >= lo_mm) & (r <= hi_mm)
    counts = np.bincount(grid.flat[foot], minlength=n + 1)[:n]
    occupied = np.flatnonzero((counts >= min_count) & _beside_skin(grid.flat, r, shape, lo_mm))
    cells = np.c_[occupied // shape[1], occupied % shape[1]]
    edges = step_edge_cells(grid.flat, r, shape, lo_mm, hi_mm)
    if len(edges) and len(cells):
        # where a foot line exists the face was seen; a second, offset line beside it
        # (e.g. a shadow's edge) would only disturb it
        near_foot = np.zeros(shape, bool)
        near_foot[cells[:, 0], cells[:, 1]] = True
        clear = np.ones((2 * EDGE_CLEAR_CELLS + 1,) * 2)
        near_foot = ndimage.binary_dilation(near_foot, structure=clear)
        edges = edges[~near_foot[edges[:, 0], edges[:, 1]]]
    return FootRaster(cells, edges, grid.base)


def _beside_skin(flat: Idx, r: FloatArray, shape: Idx, skin_hi_mm: float) -> NDArray[np.bool_]:
    """(cells,) bool: the raster cells within one cell of a skin point (``|r|`` below
    ``skin_hi_mm``). A wall's foot stands on skin seen beside it; inter-reflection
    ghosts behind a flange's top face near a stringer's internal corner lie in the foot
    band's height too, but on the flange, a heel's width from any seen skin."""
    n = int(shape[0] * shape[1])
    skin = np.zeros(n + 1, bool)
    skin[flat[np.abs(r) < skin_hi_mm]] = True
    near = ndimage.binary_dilation(skin[:n].reshape(shape), structure=np.ones((3, 3)))
    return near.ravel()


def along_seams(
    edge_frags: list[Fragment], foot_frags: list[Fragment], tol_deg: float = ALONG_SEAM_TOL_DEG
) -> list[Fragment]:
    """The edge fragments running along the panel's seams (within ``tol_deg`` of the
    foot fragments' length-weighted main direction): a flange's end meets the skin
    across the stringer, and is not a seam to seal. All of them when no foot fragment
    gives a direction."""
    if not foot_frags:
        return edge_frags
    d = np.array([f.direction * (f.hi_mm - f.lo_mm) for f in foot_frags])
    main = np.linalg.eigh(d.T @ d)[1][:, -1]
    cos = np.cos(np.deg2rad(tol_deg))
    return [f for f in edge_frags if abs(float(f.direction @ main)) >= cos]


def step_edge_cells(
    flat: Idx,
    r: FloatArray,
    shape: Idx,
    skin_hi_mm: float,
    top_lo_mm: float,
    step_hi_mm: float = STEP_MAX_MM,
) -> Idx:
    """Skin cells (a point below ``skin_hi_mm`` over the skin) next to a raised cell
    (``RAISED_MIN_POINTS`` or more points ``top_lo_mm``–``step_hi_mm`` up, none lower):
    where a step's face was not seen — too steep for the passes' view, or shadowed —
    the skin still ends at the flange it carries. Internal corners stand on a flange,
    not on the skin, and a top flange overhanging the skin is higher than
    ``step_hi_mm``: neither qualifies.

    flat : (N,) each point's cell, row-major in ``shape`` (the value shape[0] * shape[1]
    for points to ignore); returns the edge cells as (P, 2) indices."""
    n = int(shape[0] * shape[1])
    skin = np.zeros(n + 1, bool)
    skin[flat[r < skin_hi_mm]] = True
    below = np.zeros(n + 1, bool)
    below[flat[r < top_lo_mm]] = True
    up = (r >= top_lo_mm) & (r <= step_hi_mm)
    raised = (np.bincount(flat[up], minlength=n + 1) >= RAISED_MIN_POINTS) & ~below
    raised = ndimage.binary_dilation(raised[:n].reshape(shape), structure=np.ones((3, 3)))
    edge = np.flatnonzero(skin[:n] & raised.ravel())
    return np.c_[edge // shape[1], edge % shape[1]]


def fragments(
    cells: Idx, base: FloatArray, cell_mm: float, min_length_mm: float, max_width_mm: float
) -> list[Fragment]:
    """Connected thin, long groups of foot cells (8-connected after a square closing of
    ``CLOSING_CELLS``)."""
    if len(cells) == 0:
        return []
    shape = cells.max(0) + 3
    grid = np.zeros(shape, dtype=bool)
    grid[cells[:, 0], cells[:, 1]] = True
    square = np.ones((CLOSING_CELLS, CLOSING_CELLS))
    closed = ndimage.binary_closing(grid, structure=square, iterations=1) | grid
    labels, _ = ndimage.label(closed, structure=np.ones((3, 3)))
    lab = labels[cells[:, 0], cells[:, 1]]
    order = np.argsort(lab, kind="stable")
    splits = np.flatnonzero(np.diff(lab[order])) + 1
    out = []
    for grp in np.split(order, splits):
        uv = (cells[grp] + 0.5) * cell_mm + base
        frag = _line_fragment(uv, min_length_mm, max_width_mm)
        if frag is not None:
            out.append(frag)
        else:
            out += _split_lines(uv, min_length_mm, max_width_mm)
    return out


def _split_lines(uv: FloatArray, min_length_mm: float, max_width_mm: float) -> list[Fragment]:
    """The thin lines along its main axis in a component of cells uv (M, 2) mm that is
    not one (``_line_fragment`` refused it): groups of cells whose lateral offsets fill
    dense ``SPLIT_BIN_MM`` bins, each a fragment if ``_line_fragment`` takes it.

    Why: one bridge of foot cells across the seams (a foot line along the skin's cut
    end, 6 m x 12 stringer panel) joins two neighbouring seams into one component over
    their whole length, which is no thin line, and both seams vanished. A blob (its
    offsets dense over a wide range) stays refused."""
    if len(uv) < MIN_FRAGMENT_CELLS:
        return []
    centre = uv.mean(0)
    d = np.linalg.svd(uv - centre, full_matrices=False)[2][0]
    perp = (uv - centre) @ np.array([-d[1], d[0]])
    bins = np.floor((perp - perp.min()) / SPLIT_BIN_MM).astype(np.int64)
    counts = np.bincount(bins)
    dense = np.flatnonzero(counts >= SPLIT_MIN_CELLS)
    if len(dense) == 0:
        return []
    # runs of dense bins, gaps of up to SPLIT_JOIN_BINS bins within a run
    breaks = np.flatnonzero(np.diff(dense) > SPLIT_JOIN_BINS)
    starts, ends = np.r_[dense[0], dense[breaks + 1]], np.r_[dense[breaks], dense[-1]]
    out = []
    for lo, hi in zip(starts, ends, strict=True):
        sel = (bins >= lo) & (bins <= hi)
        if np.count_nonzero(sel) == len(uv):
            continue  # one run over every cell: this component is no set of lines
        frag = _line_fragment(uv[sel], min_length_mm, max_width_mm)
        if frag is not None:
            out.append(frag)
    return out


def _line_fragment(
    uv: FloatArray, min_length_mm: float, max_width_mm: float, trim: bool = True
) -> Fragment | None:
    """The cells uv (M, 2) as a fragment, if long and thin enough; with ``trim``, a
    line that is thin but for a few cells beside it (``THIN_SHARE`` within
    ``max_width_mm`` of its centre line) is the fragment of those cells: ghosts in a
    stringer's internal corner (inside the flange, in the foot band's height) mark
    cells a heel's width off the seam's foot line, and the closing joins them to it."""
    if len(uv) < MIN_FRAGMENT_CELLS:
        return None
    centre = uv.mean(0)
    _, _, vt = np.linalg.svd(uv - centre, full_matrices=False)
    d = vt[0]
    s = (uv - centre) @ d
    lo, hi = float(s.min()), float(s.max())
    if hi - lo < min_length_mm:
        return None
    perp = (uv - centre) @ np.array([-d[1], d[0]])
    # thin about its own centre line: a long seam may bow, a blob is wide everywhere
    bins = np.floor((s - lo) / BOW_BIN_MM).astype(np.int64)
    order = np.argsort(bins, kind="stable")
    keys, start = np.unique(bins[order], return_index=True)
    mids = np.array([np.median(s[g]) for g in np.split(order, start[1:])])
    meds = np.array([np.median(perp[g]) for g in np.split(order, start[1:])])
    res = perp - (np.interp(s, mids, meds) if len(keys) > 1 else meds[0])
    if np.percentile(np.abs(res), WIDTH_PERCENTILE) > max_width_mm:
        thin = np.abs(res) <= max_width_mm
        if not trim or np.mean(thin) < THIN_SHARE:
            return None
        return _line_fragment(uv[thin], min_length_mm, max_width_mm, trim=False)
    return Fragment(uv, centre, d, lo, hi)


def _linked(a: Fragment, b: Fragment, lateral_mm: float, span_mm: float = END_SPAN_MM) -> bool:
    """True when b continues a: the ends facing each other (``span_mm`` of each) lie on
    one line along the fragments' mean direction, within ``lateral_mm`` (+``LINK_SLOPE``
    of the gap, at most ``LINK_MAX_MM``). Medians, because the cells quantise positions
    to the raster size. Each end's line is carried at most ``span_mm`` towards the other
    (then held): over a long gap its slope error would decide. Fragments side by side
    over more than ``LINK_OVERLAP_MM`` are compared where both are."""
    db = b.direction if b.direction @ a.direction >= 0 else -b.direction
    if abs(float(a.direction @ db)) < np.cos(np.deg2rad(LINK_ANGLE_DEG)):
        return False
    d = (a.hi_mm - a.lo_mm) * a.direction + (b.hi_mm - b.lo_mm) * db
    d /= np.linalg.norm(d)
    n = np.array([-d[1], d[0]])
    first, second = (a, b) if a.centre @ d <= b.centre @ d else (b, a)
    s1, s2 = first.uv @ d, second.uv @ d
    lo, hi = max(s1.min(), s2.min()), min(s1.max(), s2.max())
    if hi - lo > LINK_OVERLAP_MM:
        p1, p2 = first.uv[(s1 >= lo) & (s1 <= hi)] @ n, second.uv[(s2 >= lo) & (s2 <= hi)] @ n
        return bool(abs(float(np.median(p1)) - float(np.median(p2))) <= lateral_mm)
    tail = first.uv[s1 >= s1.max() - span_mm]
    head = second.uv[s2 <= s2.min() + span_mm]
    gap = max(0.0, float(s2.min() - s1.max()))
    mid = 0.5 * (float(s1.max()) + float(s2.min()))
    at_tail, at_head = min(mid, float(s1.max()) + span_mm), max(mid, float(s2.min()) - span_mm)
    off = abs(_end_offset(tail, d, n, at_tail) - _end_offset(head, d, n, at_head))
    return off <= min(lateral_mm + LINK_SLOPE * gap, LINK_MAX_MM)


def _end_offset(pts: FloatArray, d: FloatArray, n: FloatArray, at: float) -> float:
    """Lateral offset (along n) of a fragment end, extrapolated linearly to ``at`` along d."""
    s, p = pts @ d, pts @ n
    if len(pts) < END_FIT_CELLS or s.max() - s.min() < END_FIT_SPAN_MM:
        return float(np.median(p))
    slope, icpt = np.polyfit(s, p, 1)
    return float(slope * at + icpt)


def chains(frags: list[Fragment], lateral_mm: float = LINK_LATERAL_MM) -> list[list[Fragment]]:
    """Group fragments of one seam (cut by gaps or occlusion) into chains."""
    parent = list(range(len(frags)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(frags)):
        for j in range(i + 1, len(frags)):
            if root(i) != root(j) and _linked(frags[i], frags[j], lateral_mm):
                parent[root(j)] = root(i)
    groups: dict[int, list[Fragment]] = {}
    for i, f in enumerate(frags):
        groups.setdefault(root(i), []).append(f)
    return list(groups.values())


def _extrapolate(
    st: FloatArray, bs: FloatArray, bp: FloatArray, span_mm: float = END_SPAN_MM
) -> FloatArray:
    """Lateral offsets at stations st: interpolated inside the bins (at bs, offsets bp),
    beyond them along the line through the last ``span_mm`` of bins."""
    off = np.interp(st, bs, bp)
    for end, sel in ((bs[0], bs <= bs[0] + span_mm), (bs[-1], bs >= bs[-1] - span_mm)):
        out = st < bs[0] if end == bs[0] else st > bs[-1]
        if out.any() and np.count_nonzero(sel) >= 2:
            slope, icpt = np.polyfit(bs[sel], bp[sel], 1)
            off[out] = slope * st[out] + icpt
    return off


def chain_stations(chain: list[Fragment], step_mm: float, extend_mm: float) -> ChainStations:
    """Stations every ``step_mm`` along a chain, ``extend_mm`` beyond both ends (the fine
    fits decide whether data is there); lateral offsets from ``OFFSET_BIN_MM`` bins of
    foot cells."""
    uv = np.concatenate([f.uv for f in chain])
    centre = uv.mean(0)
    _, _, vt = np.linalg.svd(uv - centre, full_matrices=False)
    d = vt[0]
    n = np.array([-d[1], d[0]])
    s, perp = (uv - centre) @ d, (uv - centre) @ n
    bins = np.floor((s - s.min()) / OFFSET_BIN_MM).astype(np.int64)
    order = np.argsort(bins, kind="stable")
    _, start = np.unique(bins[order], return_index=True)
    groups = np.split(order, start[1:])
    bs = np.array([np.median(s[g]) for g in groups])
    bp = np.array([np.median(perp[g]) for g in groups])
    st = np.arange(s.min() - extend_mm, s.max() + extend_mm + 0.5 * step_mm, step_mm)
    off = _extrapolate(st, bs, bp)
    return ChainStations(centre + st[:, None] * d + off[:, None] * n, st - st[0])
