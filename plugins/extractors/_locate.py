"""Per-station cross-section fits of the corner extractor (one pass over all stations)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from gluekit_plugins.extractors import _sections
from gluekit_plugins.extractors._chains import PointGrid
from gluekit_plugins.extractors._skin import SkinModel

FOOT_LO_MM = 0.2
END_REACH_MM = 5.0
# points a valid station needs at full density (and at least, however thinned): skin
# beside the corner, wall above it, or (no wall points) raised points across the edge
MIN_COUNTS = {"skin": (15, 4), "wall": (3, 2), "top": (5, 2)}


def wall_side(abc: np.ndarray, si: np.ndarray, chain: np.ndarray, foot_hi: float) -> np.ndarray:
    """+1/−1 per station: which way along w the wall rises (majority per chain)."""
    b, c = abc[:, 1], abc[:, 2]
    # raised points beside the face vote for the wall's side, skin-level points against
    # it; the face's own points do not vote (a station placed on it splits them evenly)
    beside = (np.abs(b) < 3.0) & (np.abs(b) > 0.5)
    sel = beside & (c > foot_hi + 0.2) & (c < 4.0)
    low = beside & (np.abs(c) < 0.15)
    vote = np.bincount(chain[si[sel]], np.sign(b[sel]), chain.max() + 1)
    vote -= np.bincount(chain[si[low]], np.sign(b[low]), chain.max() + 1)
    return np.where(vote[chain] < 0, -1.0, 1.0)


@dataclass(frozen=True)
class Located:
    """Per-station corner fits (K stations). corner, skin_n, wall_n, across : (K, 3) scan
    frame; along : (K,) mm offset of the corner along the station tangent; height : (K,)
    wall height mm; valid : (K,) bool; counts : (K, 2) skin/wall points; rms : (K,) mm;
    ends : (K, 2, 3) the corner line at the first and last wall point along the slab
    (at most ``END_REACH_MM`` from the corner);
    from_edge : (K,) bool, located by ``_sections.edge_bracket`` (no wall points)."""

    corner: np.ndarray
    skin_n: np.ndarray
    wall_n: np.ndarray
    across: np.ndarray
    along: np.ndarray
    height: np.ndarray
    valid: np.ndarray
    counts: np.ndarray
    rms: np.ndarray
    ends: np.ndarray
    from_edge: np.ndarray

    def take(self, idx: np.ndarray) -> Located:
        """The stations ``idx`` (reordered)."""
        return Located(*(getattr(self, f.name)[idx] for f in fields(self)))

    def extended(self, more: Located) -> Located:
        """These stations followed by ``more``."""
        return Located(
            *(np.concatenate([getattr(self, f.name), getattr(more, f.name)]) for f in fields(self))
        )


def near_points(grid: PointGrid, uv: np.ndarray, reach: float) -> np.ndarray:
    """Indices of points whose (u, v) may lie within ``reach`` of a station: a superset,
    the points in raster cells marked around the stations with a disc (cells that hold
    a point within ``reach`` of a station in the centre cell)."""
    cell, (ni, nj) = grid.cell, grid.shape
    mark = np.zeros(ni * nj + 1, dtype=bool)  # the last entry: points off the band
    ij = np.floor((uv - grid.base) / cell).astype(np.int64)
    r = int(np.ceil(reach / cell))
    for di in range(-r, r + 1):
        for dj in range(-r, r + 1):
            gap = cell * np.maximum(np.abs([di, dj]) - 1, 0)
            if gap @ gap <= reach**2:
                i, j = ij[:, 0] + di, ij[:, 1] + dj
                on = (i >= 0) & (i < ni) & (j >= 0) & (j < nj)
                mark[i[on] * nj + j[on]] = True
    return np.flatnonzero(mark[grid.flat])


def to_station(points: np.ndarray, origin: np.ndarray, frame: np.ndarray, si: np.ndarray):
    """(M, 3) station coordinates (a, b, c) of ``points`` (M, 3) at stations ``si`` (M,);
    origin (K, 3), frame (K, 3, 3) rows t, w, n. Same values as one (M, 3, 3) einsum,
    ~3x faster: one frame row is gathered at a time, in blocks that stay in cache."""
    out = np.empty_like(points)
    rows = [np.ascontiguousarray(frame[:, k, :]) for k in range(3)]
    for lo in range(0, len(points), 1 << 16):
        s = si[lo : lo + (1 << 16)]
        d = points[lo : lo + (1 << 16)] - origin[s]
        for k in range(3):
            np.einsum("ij,ij->i", d, rows[k][s], out=out[lo : lo + len(s), k])
    return out


def slabs(
    points, grid: PointGrid, q, skin: SkinModel, uv, chain, cfg, step: float, wall_win, toward
):
    """Station frames; (a, b, c) station coordinates of every nearby point at its nearest
    station (``abc0, si0``: for wall heights) and of the points the face fits may use,
    repeated over the stations whose slab they fall in (``abc, si``). With ``toward``
    (K, 3) the wall side is known: ``across`` is turned to agree with it and only the
    skin side is kept wide; without, both sides are (``wall_side`` decides later)."""
    origin, normal = skin.surface_point(uv), skin.normal_at(uv)
    tan, across = _sections.frames(origin, normal, chain)
    if toward is not None:
        across *= np.where(np.sum(across * toward, 1) < 0.0, -1.0, 1.0)[:, None]
    near = near_points(grid, uv, cfg.reach)
    pi, si0 = _sections.nearest_station(uv, q[near, :2], cfg.reach)
    pi = near[pi]
    frame = np.stack([tan, across, normal], 1)
    abc0 = to_station(points[pi], origin, frame, si0)
    b, c = abc0[:, 1], abc0[:, 2]
    # the skin fit reaches skin_width beyond a corner up to 1.5 mm off the station, the
    # wall side is cut at 2.5 mm (``fit_sections``)
    fit_zone = (b > -cfg.skin_width - 2.0) & (c < cfg.wall_fit_height + 1.0)
    fit_zone &= b < (3.0 if toward is not None else cfg.skin_width + 2.0)
    wall_like = (np.abs(b) < 3.0) & (c > 0.2)
    m = np.where(wall_like, wall_win[si0], cfg.window) / step - 0.5
    pj, sj = _sections.replicate(
        pi[fit_zone], si0[fit_zone], chain, np.ceil(m[fit_zone]).astype(np.int64)
    )
    # the first len(base) pairs are the points at their nearest station: abc0 has them
    base = abc0[fit_zone]
    rest = to_station(points[pj[len(base) :]], origin, frame, sj[len(base) :])
    abc = np.concatenate([base, rest])
    keep = np.abs(abc[:, 0]) <= wall_win[sj]
    return origin, normal, tan, across, abc[keep], sj[keep], abc0, si0


def locate(
    points,
    q,
    skin: SkinModel,
    uv,
    chain,
    params: Any,
    foot_hi: float,
    wall_win=None,
    fraction: float = 1.0,
    toward: np.ndarray | None = None,
    grid: PointGrid | None = None,
) -> Located:
    """Fit every station's cross-section; see ``_sections``. ``wall_win`` : (K,) wall
    slab half-lengths (default ``wall_window_mm``); ``fraction``: the share of the
    cloud's points given (pass 1 thins dense scans), which scales the points a valid
    station needs (``MIN_COUNTS``); ``toward`` : (K, 3) directions (scan frame) the wall side
    must agree with (default: voted from the points, per chain); ``grid``: the points'
    ``PointGrid`` (default: made from q)."""
    cfg = _sections.SectionConfig(
        window=params.window_mm,
        wall_window=max(params.wall_window_mm, params.window_mm),
        skin_width=params.skin_width_mm,
        clear=params.fillet_clear_mm,
        wall_fit_height=params.wall_fit_height_mm,
        foot_hi=foot_hi,
    )
    if wall_win is None:
        wall_win = np.full(len(uv), cfg.wall_window)
    if grid is None:
        grid = PointGrid.of(q, 2.0)
    origin, normal, tan, across, abc, si, abc0, si0 = slabs(
        points, grid, q, skin, uv, chain, cfg, params.step_mm, wall_win, toward
    )
    if toward is None:
        side = wall_side(abc, si, chain, foot_hi)
        across = across * side[:, None]
        abc[:, 1] *= side[si]
        abc0[:, 1] *= side[si0]
    column = (abc0[:, 1] > -0.3) & (abc0[:, 1] < 1.5) & (abc0[:, 2] > FOOT_LO_MM)
    height = _sections.grouped_rise(si0[column], abc0[column, 2], 3.0, len(uv))
    alpha, beta, bc, counts, rms, span = _sections.fit_sections(
        abc, si, height, chain, cfg, wall_win
    )
    # stations without wall points: the face's foot bracketed from the skin and the top
    need = {k: max(lo, int(np.ceil(n * fraction))) for k, (n, lo) in MIN_COUNTS.items()}
    bare = counts[:, 1] < need["wall"]
    mine = bare[si]  # only those stations' points
    b_edge, edge_ok, h_edge = _sections.edge_bracket(
        abc[mine], si[mine], alpha, len(uv), cfg, need["skin"], need["top"]
    )
    from_edge = edge_ok & bare
    beta[from_edge] = np.c_[b_edge, np.zeros((len(b_edge), 2))][from_edge]
    bc[from_edge] = np.c_[np.zeros(len(b_edge)), b_edge, alpha[:, 0] + alpha[:, 2] * b_edge][
        from_edge
    ]
    # the wall's height measured along the fitted wall (inclined hat walls leave the column)
    bw = beta[si0, 0] + beta[si0, 1] * abc0[:, 0] + beta[si0, 2] * abc0[:, 2]
    on_wall = (np.abs(abc0[:, 1] - bw) < 0.6) & (abc0[:, 2] > FOOT_LO_MM)
    along_wall = _sections.grouped_rise(si0[on_wall], abc0[on_wall, 2], 3.0, len(uv))
    height = np.fmax(height, along_wall)
    height[from_edge] = np.fmax(height, h_edge)[from_edge]

    def corner_at(a: np.ndarray) -> np.ndarray:
        b = (beta[:, 0] + beta[:, 1] * a + beta[:, 2] * (alpha[:, 0] + alpha[:, 1] * a)) / (
            1.0 - beta[:, 2] * alpha[:, 2]
        )
        c = alpha[:, 0] + alpha[:, 1] * a + alpha[:, 2] * b
        return origin + a[:, None] * tan + b[:, None] * across + c[:, None] * normal

    corner = corner_at(bc[:, 0])
    # the corner line out to the slab's first and last wall point, but no farther than
    # END_REACH_MM from the corner: a wide slab's few wall points leave the line's slope
    # along the seam loose (0.2 mm off at a sparse end became 0.53 mm 7.7 mm out)
    a0 = bc[:, :1]
    reach = np.clip(np.where(np.isfinite(span), span, a0), a0 - END_REACH_MM, a0 + END_REACH_MM)
    ends = np.stack([corner_at(reach[:, j]) for j in (0, 1)], 1)
    sn = normal - alpha[:, 1:2] * tan - alpha[:, 2:3] * across
    wn = beta[:, 1:2] * tan - across + beta[:, 2:3] * normal
    sn /= np.linalg.norm(sn, axis=1, keepdims=True)
    wn /= np.linalg.norm(wn, axis=1, keepdims=True)
    cos = np.sum(sn * wn, 1)
    valid = (counts[:, 0] >= need["skin"]) & ((counts[:, 1] >= need["wall"]) | from_edge)
    valid &= rms < 0.15
    valid &= (np.abs(bc[:, 1]) < 1.5) & (np.abs(bc[:, 2]) < 0.5) & (cos > -0.3) & (cos < 0.8)
    valid &= np.isfinite(height) & (height > 2.0 * FOOT_LO_MM)
    # a wall leans the same way all along its seam: a station whose wall fit leans
    # > ~8° off its chain's median (a few stray wall points) is not trusted
    lean = _sections.chain_median(beta[:, 2], valid, chain)
    valid &= np.abs(beta[:, 2] - lean) < 0.14
    return Located(corner, sn, wn, across, bc[:, 0], height, valid, counts, rms, ends, from_edge)
