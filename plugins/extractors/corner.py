"""Corner extractor: every concave skin–stringer corner, located per cross-section.

1. Skin model (``_skin``): the panel's principal plane and a lower-envelope height
   field, so any scan orientation, curvature, sag or twist is handled.
2. Coarse detection (``_chains``): wall-foot points just above the skin, rasterised,
   linked into thin fragments and chained across gaps. Measured from the skin, the
   band never holds a stringer's internal (flange-to-web) corners.
3. Fine location (``_sections``): stations every ``step_mm``; per station the skin and
   the wall are fitted beside and above the fillet zone and intersected: the corner
   point and both face normals (pointing into the air). Two passes: the first (on
   every k-th point, ~0.75 points/mm² left) places the stations; chains that found
   one seam are joined and get fresh stations along their corners, extended 100 mm
   beyond their ends (``_restation``); the second pass, on all points, with wall
   slabs widened where walls are sparsely sampled, gives the result. Where its valid
   corners run out to a chain's last station, the seam is followed on, 100 mm at a
   time (``_extend_ends``). Stations whose fits are thin, off their neighbours or leaning unlike
   their wall are dropped. Where a step's face holds no points at all (too steep for
   the passes' view), the raster also marks skin cells bordering the flange
   (``_chains.step_edge_cells``) and the corner is taken at the flange's edge over the
   skin (``_sections.edge_bracket``), for stretches longer than 10 mm; such seams
   carry a warning (~0.1 mm instead of ~0.01 mm).
4. Selection by wall height (``min_wall_mm``/``max_wall_mm``), stable ids
   (``_labels``), short gaps bridged and recorded, long gaps split with a warning.
"""

from __future__ import annotations

import numpy as np
from gluekit_plugins.extractors import _assemble, _chains, _labels, _restation
from gluekit_plugins.extractors._chains import PointGrid
from gluekit_plugins.extractors._locate import FOOT_LO_MM, Located, locate
from gluekit_plugins.extractors._skin import SkinModel, fit_skin
from pydantic import Field

from gluekit.api import (
    Cloud,
    Params,
    Plugin,
    RunContext,
    SeamPoints,
    StageError,
    group_means,
    voxel_groups,
)

CELL_MM = 1.0
# stations run this far beyond the detected fragments; the fits decide where data is
EXTEND_MM = 100.0
# stretches without wall points shorter than twice this are bridged, longer ones are
# located from the step's edge (``_sections.edge_bracket``)
EDGE_ONLY_BEYOND_MM = 5.0
# pass 1 runs on every k-th point, k chosen to leave about this density (points/mm²);
# the counts a valid station needs scale with it (``_locate.MIN_COUNTS``)
PASS1_POINTS_PER_MM2 = 0.75
# the end stations of a chain are tested against the line of their inner neighbours
# for errors above this (mm; the line is extrapolated, and sags and bows bend it by
# ~0.01 mm over those 5 mm)
END_JUMP_MM = 0.12
# a seam running on past its stations is followed for up to this many more EXTEND_MMs
MAX_EXTENSIONS = 5


class CornerParams(Params):
    min_wall_mm: float = Field(
        1.5,
        ge=0.3,
        le=500.0,
        description="Seal only corners whose wall stands at least this high above the skin.",
    )
    max_wall_mm: float = Field(
        1000.0,
        gt=0.0,
        description="Seal only corners whose wall is at most this high (5: steps only).",
    )
    wall_tolerance_mm: float = Field(
        0.1,
        ge=0.0,
        le=1.0,
        description="Allowance on the measured wall height when comparing it with min/max_wall_mm.",
    )
    web_height_mm: float = Field(
        10.0, gt=0.0, description="Walls at least this high are kind 'web', lower ones 'step'."
    )
    max_gap_mm: float = Field(
        30.0,
        ge=0.0,
        description="Gaps in the data up to this long are bridged; longer ones split the seam.",
    )
    min_gap_mm: float = Field(
        3.0,
        gt=0.0,
        description="Spacing between seam points above which a stretch counts as a bridged gap.",
    )
    step_mm: float = Field(
        1.0, ge=0.2, le=5.0, description="Spacing of the cross-sections along the seam."
    )
    window_mm: float = Field(
        1.5,
        ge=0.2,
        le=10.0,
        description="Half-length along the seam of the skin slab of each cross-section.",
    )
    wall_window_mm: float = Field(
        4.0,
        ge=0.2,
        le=20.0,
        description="Half-length along the seam of the wall slab (low steps have few wall points).",
    )
    fillet_clear_mm: float = Field(
        0.5,
        ge=0.0,
        le=3.0,
        description="Points this close to the corner (fillet, squeeze-out) stay out of the fits.",
    )
    skin_width_mm: float = Field(
        5.0, gt=1.0, le=30.0, description="Width of skin beside the corner used for the skin fit."
    )
    wall_fit_height_mm: float = Field(
        4.0, gt=0.5, le=30.0, description="Height of wall above the corner used for the wall fit."
    )
    min_length_mm: float = Field(
        20.0,
        ge=1.0,
        description="Seams (parts) with less than this length backed by data (bridged gaps "
        "not counted) are dropped.",
    )
    skin_voxel_mm: float = Field(
        2.0,
        gt=0.2,
        le=20.0,
        description="Voxel size of the coarse cloud the skin model is fitted to.",
    )
    skin_knot_mm: float = Field(
        100.0,
        ge=20.0,
        description="Knot spacing of the skin height field (scale of panel deformation).",
    )
    max_stringer_width_mm: float = Field(
        200.0, gt=0.0, description="Largest distance between the two seams of one stringer."
    )


def _coarse(points: np.ndarray, voxel: float) -> np.ndarray:
    """(M, 3) centroids of the points in each ``voxel`` mm cube (the skin model's input;
    gluekit's own grouping: no open3d import on the run's path)."""
    return group_means(points, *voxel_groups(points, voxel, points.min(0)))


def _stations(q: np.ndarray, params: CornerParams, foot_hi: float) -> tuple[np.ndarray, ...]:
    raster = PointGrid.of(q, CELL_MM, margin=2)
    cells, edges, base = _chains.foot_raster(raster, q[:, 2], FOOT_LO_MM, foot_hi)
    min_len = min(params.min_length_mm, 10.0)
    frags = _chains.fragments(cells, base, CELL_MM, min_len, 1.5)
    frags += _chains.along_seams(_chains.fragments(edges, base, CELL_MM, min_len, 1.5), frags)
    uv, chain, s, has = [], [], [], []
    for ci, ch in enumerate(_chains.chains(frags)):
        st = _chains.chain_stations(ch, params.step_mm, 3.0, EXTEND_MM)
        uv.append(st.uv)
        chain.append(np.full(len(st.s_mm), ci))
        s.append(st.s_mm)
        has.append(st.has_data)
    if not uv:
        return np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0), np.zeros(0, bool)
    return np.concatenate(uv), np.concatenate(chain), np.concatenate(s), np.concatenate(has)


def _wall_windows(count: np.ndarray, chain: np.ndarray, params: CornerParams) -> np.ndarray:
    """Per-station wall slab half-length for the second pass: widened where the first
    pass saw few wall points (sparse line pitch, grazing views), to hold ~8, at most 10 mm."""
    base = max(params.wall_window_mm, params.window_mm)
    n = np.zeros(len(chain))
    for c in np.unique(chain):
        idx = np.flatnonzero(chain == c)
        n[idx] = _assemble.running_median(count[idx].astype(float), 5)
    return np.clip(base * 8.0 / np.maximum(n, 1.0), base, 10.0)


def _prefer_fitted(valid, from_edge, s_mm, chain, reach_mm: float) -> np.ndarray:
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


def _drop_crowded(corner: np.ndarray, valid: np.ndarray, chain: np.ndarray, min_step: float):
    """Drop valid corners closer than ``min_step`` to the previous valid one of their chain."""
    out = valid.copy()
    for c in np.unique(chain):
        idx = np.flatnonzero((chain == c) & valid)
        last = None
        for i in idx:
            if last is not None and np.linalg.norm(corner[i] - corner[last]) < min_step:
                out[i] = False
            else:
                last = i
    return out


def _reject_jumps(corner: np.ndarray, valid: np.ndarray, chain: np.ndarray) -> np.ndarray:
    """Drop stations that stand off the running median of their neighbours."""
    out = valid.copy()
    for c in np.unique(chain):
        idx = np.flatnonzero((chain == c) & valid)
        if len(idx) < 5:
            continue
        p = corner[idx]
        med = np.stack([_assemble.running_median(p[:, j], 5) for j in range(3)], 1)
        dev = np.linalg.norm(p - med, axis=1)
        lim = np.full(len(idx), max(0.06, 6.0 * 1.4826 * float(np.median(dev))))
        if len(idx) >= 16:
            # the 5 stations at each end have no centred window (the edge-padded median
            # is the end value itself): test them against the line of their inner
            # neighbours' medians, for errors over END_JUMP_MM (the line is extrapolated)
            k = np.arange(len(idx))
            for ends, inner in ((k[:5], k[5:11]), (k[-5:], k[-11:-5])):
                c0 = med[inner].mean(0)
                d = np.linalg.svd(med[inner] - c0)[2][0]  # the seam's local direction
                r = p[ends] - c0
                dev[ends] = np.linalg.norm(r - np.outer(r @ d, d), axis=1)
                lim[ends] = np.maximum(lim[ends], END_JUMP_MM)
        out[idx[dev > lim]] = False
    return out


def _sorted(
    loc: Located, chain: np.ndarray, s_mm: np.ndarray, wall_win: np.ndarray
) -> tuple[Located, np.ndarray, np.ndarray, np.ndarray]:
    """Stations re-sorted along each chain by their corners (which sit at their slab's
    mean along-position, not at the station)."""
    perm = np.lexsort((s_mm + loc.along, chain))
    return loc.take(perm), chain[perm], s_mm[perm], wall_win[perm]


def _extend_ends(
    points: np.ndarray,
    q: np.ndarray,
    grid: PointGrid,
    skin: SkinModel,
    loc: Located,
    chain: np.ndarray,
    s_mm: np.ndarray,
    wall_win: np.ndarray,
    params: CornerParams,
    foot_hi: float,
) -> tuple[Located, np.ndarray, np.ndarray, np.ndarray]:
    """Follow seams past the ends of their stations: where pass 2 found valid corners
    out to a chain's last station (pass 1 saw the seam end more than ``EXTEND_MM``
    short of where it is), lay stations another ``EXTEND_MM`` on along the corners' line
    and fit them, until an end is found (at most ``MAX_EXTENSIONS`` times). Each
    extension is fitted as a chain of its own (its tilt prior and neighbour heights
    come from its own stations), the wall side taken from the end it continues."""
    for _ in range(MAX_EXTENSIONS):
        valid = _reject_jumps(loc.corner, loc.valid, chain)
        uv, grp, s_new, ref = _restation.extension(
            skin.local(loc.corner)[:, :2], s_mm, valid, chain, params.step_mm, EXTEND_MM
        )
        if len(uv) == 0:
            break
        win = np.array(
            [np.median(wall_win[chain == chain[r]]) for r in ref]  # the chain's typical slab
        )[grp]
        more = locate(
            points, q, skin, uv, grp, params, foot_hi, win, toward=loc.across[ref][grp], grid=grid
        )
        loc = loc.extended(more)
        chain = np.r_[chain, chain[ref][grp]]
        s_mm, wall_win = np.r_[s_mm, s_new], np.r_[wall_win, win]
        loc, chain, s_mm, wall_win = _sorted(loc, chain, s_mm, wall_win)
    return loc, chain, s_mm, wall_win


def _part_points(loc: Located, part, along: np.ndarray):
    """Points, normals and gaps of one part, ordered along ``along``; the corner line is
    carried out to the first and last wall point of the end stations, at most
    ``_locate.END_REACH_MM`` (no extrapolation beyond the data, but the slab's mean
    position would fall short by ~1–2 mm)."""
    ix = part.index
    pts, s_n, w_n = loc.corner[ix], loc.skin_n[ix], loc.wall_n[ix]
    gaps = part.gaps
    if len(ix) >= 2:
        d = pts[1] - pts[0]
        first, last = loc.ends[ix[0], 0], loc.ends[ix[-1], 1]
        if (first - pts[0]) @ d < -0.3 * np.linalg.norm(d):
            shift = float(np.linalg.norm(first - pts[0]))
            pts, s_n, w_n = np.r_[first[None], pts], np.r_[s_n[:1], s_n], np.r_[w_n[:1], w_n]
            gaps = gaps + shift
        if (last - pts[-1]) @ (pts[-1] - pts[-2]) > 0.3 * np.linalg.norm(pts[-1] - pts[-2]):
            pts, s_n, w_n = np.r_[pts, last[None]], np.r_[s_n, s_n[-1:]], np.r_[w_n, w_n[-1:]]
    if (pts[-1] - pts[0]) @ along < 0:
        total = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        gaps = (total - gaps[::-1, ::-1]) if len(gaps) else gaps
        pts, s_n, w_n = pts[::-1], s_n[::-1], w_n[::-1]
    return pts, s_n, w_n, gaps


def _seam_parts(corner, valid, chain, height, across, skin: SkinModel, params: CornerParams):
    """Per chain: wall height, kind, parts split at long gaps, labels."""
    parts, geoms = [], []
    for c in np.unique(chain):
        idx = np.flatnonzero((chain == c) & valid)
        if len(idx) < 3:
            continue
        h = float(np.median(height[idx]))
        for part in _assemble.split_parts(corner[idx], idx, params.min_gap_mm, params.max_gap_mm):
            p = corner[part.index]
            length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
            bridged = float(np.sum(part.gaps[:, 1] - part.gaps[:, 0])) if len(part.gaps) else 0.0
            # a part must be backed by data over min_length_mm, not only span it
            if length - bridged < params.min_length_mm:
                continue
            d = p[-1] - p[0]
            parts.append((part, h))
            geoms.append(
                _labels.SeamGeom(
                    p.mean(0), d / np.linalg.norm(d), across[part.index].mean(0), int(c)
                )
            )
    names = _labels.label(geoms, skin.axes[2], params.max_stringer_width_mm)
    return parts, geoms, names


def run(cloud: Cloud, params: CornerParams, ctx: RunContext) -> list[SeamPoints]:
    """Extract skin–stringer corner seams from a (filtered) scan cloud, scan frame, mm."""
    points = cloud.points
    if len(points) < 1000:
        raise StageError(f"corner: only {len(points)} points in the cloud; need a panel scan")
    # the skin model needs coverage, not density: about half a million points are plenty
    coarse = _coarse(points[:: max(1, len(points) // 500_000)], params.skin_voxel_mm)
    skin = fit_skin(coarse, params.skin_knot_mm)
    # points per mm² of panel, roughly: the coarse cloud holds about one centroid per
    # skin_voxel_mm square of skin (walls and tops add a few: the estimate runs low)
    density = len(points) / (len(coarse) * params.skin_voxel_mm**2)
    q = skin.local(points)
    foot_hi = min(1.5, max(0.5, params.min_wall_mm - 0.3))
    uv, chain, s_mm, _ = _stations(q, params, foot_hi)
    if len(uv) == 0:
        ctx.warn("corner: no skin–stringer corner found in the scan")
        return []
    # pass 1 only places and joins the chains: a thinned cloud is plenty
    stride = max(1, int(density / PASS1_POINTS_PER_MM2 + 0.01))
    sub = np.arange(0, len(points), stride)
    grid = PointGrid.of(q, 2.0)  # for the fits' point search (``_locate.near_points``)
    loc = locate(
        points[sub],
        q[sub],
        skin,
        uv,
        chain,
        params,
        foot_hi,
        fraction=1.0 / stride,
        grid=grid.take(sub),
    )
    valid = _reject_jumps(loc.corner, loc.valid, chain)
    roots = _restation.join(loc.corner, valid, chain)
    uv, chain, s_mm, count, toward = _restation.restation(
        skin.local(loc.corner)[:, :2],
        loc.corner,
        valid,
        chain,
        roots,
        stride * loc.counts[:, 1],
        loc.across,
        params.step_mm,
        EXTEND_MM,
    )
    if len(uv) == 0:
        ctx.warn("corner: no skin–stringer corner found in the scan")
        return []
    wall_win = _wall_windows(count, chain, params)
    loc = locate(points, q, skin, uv, chain, params, foot_hi, wall_win, toward=toward, grid=grid)
    loc, chain, s_mm, wall_win = _sorted(loc, chain, s_mm, wall_win)
    loc, chain, s_mm, wall_win = _extend_ends(
        points, q, grid, skin, loc, chain, s_mm, wall_win, params, foot_hi
    )
    valid = _reject_jumps(loc.corner, loc.valid, chain)
    valid = _drop_crowded(loc.corner, valid, chain, 0.3 * params.step_mm)
    valid = _prefer_fitted(valid, loc.from_edge, s_mm, chain, EDGE_ONLY_BEYOND_MM)
    parts, geoms, names = _seam_parts(
        loc.corner, valid, chain, loc.height, loc.across, skin, params
    )
    n_parts: dict[int, int] = {}
    for g in geoms:
        n_parts[g.chain] = n_parts.get(g.chain, 0) + 1
    along = _labels.panel_axes(geoms, skin.axes[2])[0]
    seen: dict[int, int] = {}
    out = []
    for i in sorted(range(len(parts)), key=lambda i: (names[i][2], names[i][0], names[i][1])):
        part, h = parts[i]
        stringer, side, _ = names[i]
        ch = geoms[i].chain
        lo, hi = params.min_wall_mm - params.wall_tolerance_mm, params.max_wall_mm
        if h < lo or h > hi + params.wall_tolerance_mm:
            continue
        kind = "web" if h >= params.web_height_mm else "step"
        sid = f"{stringer}-{side}-{kind}"
        seen[ch] = seen.get(ch, 0) + 1
        if n_parts[ch] > 1:
            sid += f"-p{seen[ch]}"
            if part.gap_before_mm > 0:
                ctx.warn(
                    f"corner: seam {sid} starts after a {part.gap_before_mm:.0f} mm gap "
                    f"(> max_gap_mm {params.max_gap_mm:g}); seam split"
                )
        n_edge = int(np.count_nonzero(loc.from_edge[part.index]))
        if n_edge:
            ctx.warn(
                f"corner: seam {sid}: {n_edge} of {len(part.index)} points located from "
                "the step's edge (its face was not seen); expect ~0.1 mm there, not ~0.01"
            )
        pts, s_n, w_n, gaps = _part_points(loc, part, along)
        out.append(
            SeamPoints(
                id=sid,
                kind=kind,
                points=pts,
                skin_normals=s_n,
                wall_normals=w_n,
                frame=cloud.frame,
                stringer=stringer,
                side=side,
                ordered=True,
                wall_height_mm=h,
                gaps_mm=gaps,
            )
        )
    return out


plugin = Plugin(
    kind="extractor",
    name="corner",
    summary="Skin–stringer corners: per-section face fits, intersected (sub-point precision).",
    params=CornerParams,
    run=run,
    example={"min_wall_mm": 1.5, "max_gap_mm": 30.0},
)
