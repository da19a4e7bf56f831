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

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

Arr = NDArray[np.float64]
Idx = NDArray[np.int64]


# the highest step (flange thickness) whose edge alone marks a corner, mm
STEP_MAX_MM = 8.0


@dataclass(frozen=True)
class Fragment:
    """A connected run of foot cells. uv : (M, 2) cell centres, mm."""

    uv: Arr
    centre: Arr
    direction: Arr
    lo: float
    hi: float


@dataclass(frozen=True)
class Stations:
    """Cross-section stations along one chain, in panel (u, v) coordinates.

    uv : (K, 2) mm; s_mm : (K,) along-chain coordinate; has_data : (K,) bool, a foot
    cell lies within ``reach`` of the station.
    """

    uv: Arr
    s_mm: Arr
    has_data: NDArray[np.bool_]


@dataclass(frozen=True)
class PointGrid:
    """Each point's cell on a (u, v) raster of ``cell`` mm over the points in the
    height band (c within −1…100 mm of the skin), built once per run and raster size.
    base : (2,) mm, the raster's corner, ``margin`` cells below the band's points;
    shape : (2,) cells; flat : (N,) row-major cell index, or shape[0] * shape[1] for
    points off the band."""

    base: np.ndarray
    shape: np.ndarray
    cell: float
    flat: np.ndarray

    @classmethod
    def of(cls, q: Arr, cell: float, margin: int = 1) -> PointGrid:
        """The grid of points in panel coordinates q (N, 3) mm."""
        band = (q[:, 2] > -1.0) & (q[:, 2] < 100.0) & np.isfinite(q[:, :2]).all(1)
        if not band.any():
            return cls(np.zeros(2), np.ones(2, np.int64), cell, np.ones(len(q), np.int64))
        base = q[band, :2].min(0) - margin * cell
        shape = np.floor((q[band, :2].max(0) - base) / cell).astype(np.int64) + 2
        flat = np.floor((q[:, 0] - base[0]) / cell).astype(np.int64) * shape[1]
        flat += np.floor((q[:, 1] - base[1]) / cell).astype(np.int64)
        flat[~band] = shape[0] * shape[1]
        return cls(base, shape, cell, flat)

    @property
    def size(self) -> int:
        """Cells on the raster (the value ``flat`` holds for points off the band)."""
        return int(self.shape[0] * self.shape[1])

    def take(self, idx: np.ndarray) -> PointGrid:
        """The grid of the points ``idx``."""
        return PointGrid(self.base, self.shape, self.cell, self.flat[idx])


def foot_raster(
    grid: PointGrid, r: Arr, lo: float, hi: float, min_count: int = 1
) -> tuple[Idx, Idx, Arr]:
    """Cells (integer (P, 2) indices on ``grid``) holding ``min_count`` wall-foot
    points (``lo``–``hi`` mm over the skin, ``r`` (N,)), and the step-edge cells
    (``step_edge_cells``) farther than 3 cells from any of them: (foot cells, edge
    cells, the grid's base)."""
    none = np.zeros((0, 2), np.int64)
    n, shape = grid.size, grid.shape
    if not (grid.flat < n).any():
        return none, none, np.zeros(2)
    foot = (r >= lo) & (r <= hi)
    counts = np.bincount(grid.flat[foot], minlength=n + 1)[:n]
    occupied = np.flatnonzero(counts >= min_count)
    cells = np.c_[occupied // shape[1], occupied % shape[1]]
    edges = step_edge_cells(grid.flat, r, shape, lo, hi)
    if len(edges) and len(cells):
        # where a foot line exists the face was seen; a second, offset line beside it
        # (e.g. a shadow's edge) would only disturb it
        near_foot = np.zeros(shape, bool)
        near_foot[cells[:, 0], cells[:, 1]] = True
        near_foot = ndimage.binary_dilation(near_foot, structure=np.ones((7, 7)))
        edges = edges[~near_foot[edges[:, 0], edges[:, 1]]]
    return cells, edges, grid.base


def along_seams(edge_frags: list[Fragment], foot_frags: list[Fragment], tol_deg: float = 10.0):
    """The edge fragments running along the panel's seams (within ``tol_deg`` of the
    foot fragments' length-weighted main direction): a flange's end meets the skin
    across the stringer, and is not a seam to seal. All of them when no foot fragment
    gives a direction."""
    if not foot_frags:
        return edge_frags
    d = np.array([f.direction * (f.hi - f.lo) for f in foot_frags])
    main = np.linalg.eigh(d.T @ d)[1][:, -1]
    cos = np.cos(np.deg2rad(tol_deg))
    return [f for f in edge_frags if abs(float(f.direction @ main)) >= cos]


def step_edge_cells(
    flat: Idx, r: Arr, shape: Idx, skin_hi: float, top_lo: float, step_hi: float = STEP_MAX_MM
) -> Idx:
    """Skin cells (a point below ``skin_hi`` mm over the skin) next to a raised cell (two
    or more points ``top_lo``–``step_hi`` mm up, none lower): where a step's face was
    not seen — too steep for the passes' view, or shadowed — the skin still ends at the
    flange it carries. Internal corners stand on a flange, not on the skin, and a top
    flange overhanging the skin is higher than ``step_hi``: neither qualifies.

    flat : (N,) each point's cell, row-major in ``shape`` (the value shape[0] * shape[1]
    for points to ignore); returns the edge cells as (P, 2) indices."""
    n = int(shape[0] * shape[1])
    skin = np.zeros(n + 1, bool)
    skin[flat[r < skin_hi]] = True
    below = np.zeros(n + 1, bool)
    below[flat[r < top_lo]] = True
    up = (r >= top_lo) & (r <= step_hi)
    raised = (np.bincount(flat[up], minlength=n + 1) >= 2) & ~below
    raised = ndimage.binary_dilation(raised[:n].reshape(shape), structure=np.ones((3, 3)))
    edge = np.flatnonzero(skin[:n] & raised.ravel())
    return np.c_[edge // shape[1], edge % shape[1]]


def fragments(
    cells: Idx, base: Arr, cell: float, min_length: float, max_width: float
) -> list[Fragment]:
    """Connected thin, long groups of foot cells (8-connected after a 7x7 closing)."""
    if len(cells) == 0:
        return []
    shape = cells.max(0) + 3
    grid = np.zeros(shape, dtype=bool)
    grid[cells[:, 0], cells[:, 1]] = True
    closed = ndimage.binary_closing(grid, structure=np.ones((7, 7)), iterations=1) | grid
    labels, _ = ndimage.label(closed, structure=np.ones((3, 3)))
    lab = labels[cells[:, 0], cells[:, 1]]
    order = np.argsort(lab, kind="stable")
    splits = np.flatnonzero(np.diff(lab[order])) + 1
    out = []
    for grp in np.split(order, splits):
        uv = (cells[grp] + 0.5) * cell + base
        frag = _line_fragment(uv, min_length, max_width)
        if frag is not None:
            out.append(frag)
    return out


def _line_fragment(uv: Arr, min_length: float, max_width: float) -> Fragment | None:
    if len(uv) < 4:
        return None
    centre = uv.mean(0)
    _, _, vt = np.linalg.svd(uv - centre, full_matrices=False)
    d = vt[0]
    s = (uv - centre) @ d
    lo, hi = float(s.min()), float(s.max())
    if hi - lo < min_length:
        return None
    perp = (uv - centre) @ np.array([-d[1], d[0]])
    # thin about its own centre line (medians of 10 mm bins): a long seam may bow by
    # several millimetres in any smooth shape, a blob of cells is wide everywhere
    bins = np.floor((s - lo) / 10.0).astype(np.int64)
    order = np.argsort(bins, kind="stable")
    keys, start = np.unique(bins[order], return_index=True)
    mids = np.array([np.median(s[g]) for g in np.split(order, start[1:])])
    meds = np.array([np.median(perp[g]) for g in np.split(order, start[1:])])
    res = perp - (np.interp(s, mids, meds) if len(keys) > 1 else meds[0])
    if np.percentile(np.abs(res), 90) > max_width:
        return None
    return Fragment(uv, centre, d, lo, hi)


def _linked(a: Fragment, b: Fragment, lateral: float, span: float = 30.0) -> bool:
    """True when b continues a: the ends facing each other (``span`` mm of each) lie on
    one line along the fragments' mean direction, within ``lateral`` mm (+1 % of the
    gap). Medians, because the cells quantise positions to the raster size."""
    db = b.direction if b.direction @ a.direction >= 0 else -b.direction
    if abs(float(a.direction @ db)) < np.cos(np.deg2rad(10.0)):
        return False
    d = (a.hi - a.lo) * a.direction + (b.hi - b.lo) * db
    d /= np.linalg.norm(d)
    n = np.array([-d[1], d[0]])
    first, second = (a, b) if a.centre @ d <= b.centre @ d else (b, a)
    s1, s2 = first.uv @ d, second.uv @ d
    tail = first.uv[s1 >= s1.max() - span]
    head = second.uv[s2 <= s2.min() + span]
    gap = max(0.0, float(s2.min() - s1.max()))
    mid = 0.5 * (float(s1.max()) + float(s2.min()))
    off = abs(_end_offset(tail, d, n, mid) - _end_offset(head, d, n, mid))
    return off <= lateral + 0.02 * gap


def _end_offset(pts: Arr, d: Arr, n: Arr, at: float) -> float:
    """Lateral offset (along n) of a fragment end, extrapolated linearly to ``at`` along d."""
    s, p = pts @ d, pts @ n
    if len(pts) < 5 or s.max() - s.min() < 15.0:
        return float(np.median(p))
    slope, icpt = np.polyfit(s, p, 1)
    return float(slope * at + icpt)


def chains(frags: list[Fragment], lateral: float = 1.0) -> list[list[Fragment]]:
    """Group fragments of one seam (cut by gaps or occlusion) into chains."""
    parent = list(range(len(frags)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(frags)):
        for j in range(i + 1, len(frags)):
            if root(i) != root(j) and _linked(frags[i], frags[j], lateral):
                parent[root(j)] = root(i)
    groups: dict[int, list[Fragment]] = {}
    for i, f in enumerate(frags):
        groups.setdefault(root(i), []).append(f)
    return list(groups.values())


def _extrapolate(st: Arr, bs: Arr, bp: Arr, span: float = 30.0) -> Arr:
    """Lateral offsets at stations st: interpolated inside the bins, linear beyond."""
    off = np.interp(st, bs, bp)
    for end, sel in ((bs[0], bs <= bs[0] + span), (bs[-1], bs >= bs[-1] - span)):
        out = st < bs[0] if end == bs[0] else st > bs[-1]
        if out.any() and np.count_nonzero(sel) >= 2:
            slope, icpt = np.polyfit(bs[sel], bp[sel], 1)
            off[out] = slope * st[out] + icpt
    return off


def chain_stations(chain: list[Fragment], step: float, reach: float, extend: float) -> Stations:
    """Stations every ``step`` mm along a chain, ``extend`` mm beyond both ends (the fine
    fits decide whether data is there); lateral offsets from 5 mm bins of foot cells."""
    uv = np.concatenate([f.uv for f in chain])
    centre = uv.mean(0)
    _, _, vt = np.linalg.svd(uv - centre, full_matrices=False)
    d = vt[0]
    n = np.array([-d[1], d[0]])
    s, perp = (uv - centre) @ d, (uv - centre) @ n
    bins = np.floor((s - s.min()) / 5.0).astype(np.int64)
    order = np.argsort(bins, kind="stable")
    _, start = np.unique(bins[order], return_index=True)
    groups = np.split(order, start[1:])
    bs = np.array([np.median(s[g]) for g in groups])
    bp = np.array([np.median(perp[g]) for g in groups])
    st = np.arange(s.min() - extend, s.max() + extend + 0.5 * step, step)
    off = _extrapolate(st, bs, bp)
    s_sorted = np.sort(s)
    pos = np.clip(np.searchsorted(s_sorted, st), 1, len(s_sorted) - 1)
    near = np.minimum(np.abs(s_sorted[pos] - st), np.abs(s_sorted[pos - 1] - st))
    return Stations(centre + st[:, None] * d + off[:, None] * n, st - st[0], near <= reach)
