"""Corner extractor: every concave skin–stringer corner, located per cross-section.

1. Skin model (``_skin``): the panel's principal plane and a lower-envelope height
   field, so any scan orientation, curvature, sag or twist is handled.
2. Coarse detection (``_chains``): wall-foot points just above the skin, rasterised,
   linked into thin fragments (a component bridged across seams split into its lines)
   and chained across gaps. Measured from the skin, the
   band never holds a stringer's internal (flange-to-web) corners.
3. Fine location (``_locate``, ``_sections``): cross-section ``Stations``
   (``_stations``) every ``step_mm``; per station the skin and the wall are fitted
   beside and above the fillet zone and intersected: the corner point and both face
   normals (pointing into the air). Two passes: the first (on every k-th point, ~0.75
   points/mm² left) places the stations; chains that found one seam are joined and get
   fresh stations along their corners, extended 100 mm beyond their ends
   (``_restation``); the second pass, on all points, with wall slabs widened where
   walls are sparsely sampled, gives the result. Where its valid corners run out to a
   chain's last station, the seam is followed on, 100 mm at a time (``_extend_ends``).
   Stations whose fits are thin, off their neighbours (``_screen``) or leaning unlike
   their wall are dropped. Where a step's face holds no points at all (too steep for
   the passes' view), the raster also marks skin cells bordering the flange
   (``_chains.step_edge_cells``) and the corner is taken at the flange's edge over the
   skin (``_edge.edge_bracket``), for stretches longer than 10 mm; such seams
   carry a warning (~0.1 mm instead of ~0.01 mm).
4. Selection by wall height (``min_wall_mm``/``max_wall_mm``), stable ids
   (``_labels``), short gaps bridged and recorded, long gaps split with a warning
   (``_assemble``).

Every threshold is a named module constant with its reason, in the module that uses it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from gluekit_plugins.extractors import _assemble, _chains, _restation, _screen, _second
from gluekit_plugins.extractors._chains import PointGrid
from gluekit_plugins.extractors._locate import (
    FOOT_LO_MM,
    SEARCH_CELL_MM,
    Located,
    Scene,
    locate,
    sorted_along,
)
from gluekit_plugins.extractors._parallel import locate_split
from gluekit_plugins.extractors._second import Expected
from gluekit_plugins.extractors._skin import SkinModel, fit_skin
from gluekit_plugins.extractors._stations import Stations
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

# cell of the coarse wall-foot raster (``_chains``): a wall's foot line is a cell or
# two wide (MAX_FRAGMENT_WIDTH_MM), the closing bridges holes of a few mm
CELL_MM = 1.0
# the raster reaches this many cells beyond the points (the closings need room)
RASTER_MARGIN_CELLS = 2
# the fits' search grid has cells this many times as large and the same corner (its
# own one-cell margin is the raster's RASTER_MARGIN_CELLS): it is made from the
# raster's cell indices (tests/plugins/extractors/test_stations.py checks the sizes agree)
SEARCH_FACTOR = round(SEARCH_CELL_MM / CELL_MM)
# fragments shorter than this (or than ``min_length_mm``) are not chained
MIN_FRAGMENT_MM = 10.0
# fragments wider than this about their centre line are blobs, not a wall's foot
MAX_FRAGMENT_WIDTH_MM = 1.5
# stations run this far beyond the detected fragments; the fits decide where data is
EXTEND_MM = 100.0
# pass 1 runs on every k-th point, k chosen to leave about this density (points/mm²);
# the counts a valid station needs scale with it (``_locate.MIN_COUNTS``)
PASS1_POINTS_PER_MM2 = 0.75
# ... k rounded down unless the density is within this of the next multiple
STRIDE_ROUNDING = 0.01
# a seam running on past its stations is followed for up to this many more EXTEND_MMs
MAX_EXTENSIONS = 5
# a scan with fewer points is no panel scan
MIN_POINTS = 1000
# Newton steps solving for the points per voxel of the skin cloud (``_density``)
DENSITY_ITERATIONS = 30
# the skin model needs coverage, not density: about this many points are plenty
SKIN_POINTS = 500_000
# the wall-foot band's top: this far below the lowest wall to seal (whose top face
# stays out of the band) ...
FOOT_BELOW_WALL_MM = 0.3
# ... within these bounds: high enough over FOOT_LO_MM to hold a wall's foot points,
# below the thinnest flange (internal corners stand on a flange, not on the skin)
FOOT_HI_MM = (0.5, 1.5)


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


def _coarse(points: np.ndarray, voxel_mm: float) -> np.ndarray:
    """(M, 3) centroids of the points in each ``voxel_mm`` cube (the skin model's input;
    gluekit's own grouping: no open3d import on the run's path)."""
    return group_means(points, *voxel_groups(points, voxel_mm, points.min(0)))


def _stations(sc: Scene, params: CornerParams) -> Stations:
    """Pass 1's stations along the chains of wall-foot fragments, every ``step_mm``,
    ``EXTEND_MM`` beyond their ends."""
    raster, q, foot_hi_mm = sc.raster, sc.q, sc.foot_hi_mm
    foot = _chains.foot_raster(raster, q[:, 2], FOOT_LO_MM, foot_hi_mm)
    min_len = min(params.min_length_mm, MIN_FRAGMENT_MM)
    frags = _chains.fragments(foot.cells, foot.base, CELL_MM, min_len, MAX_FRAGMENT_WIDTH_MM)
    edge_frags = _chains.fragments(foot.edges, foot.base, CELL_MM, min_len, MAX_FRAGMENT_WIDTH_MM)
    frags += _chains.along_seams(edge_frags, frags)
    lines = [_chains.chain_stations(ch, params.step_mm, EXTEND_MM) for ch in _chains.chains(frags)]
    if not lines:
        return Stations.empty()
    return Stations(
        np.concatenate([ln.uv for ln in lines]),
        np.concatenate([np.full(len(ln.s_mm), ci) for ci, ln in enumerate(lines)]),
        np.concatenate([ln.s_mm for ln in lines]),
        np.full(sum(len(ln.s_mm) for ln in lines), _base_wall_window(params)),
    )


def _base_wall_window(params: CornerParams) -> float:
    """Half-length of a station's wall slab before any widening, mm."""
    return max(params.wall_window_mm, params.window_mm)


def _pass1(sc: Scene, params: CornerParams) -> Stations:
    """Pass 1 on a thinned cloud places and joins the chains: pass 2's stations, along
    their corners, wall slabs sized by the wall points seen (``_restation``); none when
    the scan holds no corner."""
    first = _stations(sc, params)
    if len(first) == 0:
        return first
    stride = max(1, int(sc.density / PASS1_POINTS_PER_MM2 + STRIDE_ROUNDING))
    sub = np.arange(0, len(sc.points), stride)
    thinned = (sc.points[sub], sc.q[sub], sc.grid.take(sub))
    loc = locate_split(sc, first, params, 1.0 / stride, thinned, locate)
    valid = _screen.reject_jumps(loc.corner, loc.valid, first.chain)
    roots = _restation.join(loc.corner, valid, first.chain)
    corner_uv = sc.skin.local(loc.corner)[:, :2]
    return _restation.restation(
        loc, corner_uv, valid, roots, stride * loc.counts[:, 1], params.step_mm, EXTEND_MM,
        _base_wall_window(params),
    )  # fmt: skip


def _extend_ends(
    points: np.ndarray,
    q: np.ndarray,
    grid: PointGrid,
    skin: SkinModel,
    loc: Located,
    params: CornerParams,
    foot_hi_mm: float,
) -> Located:
    """Follow seams past the ends of their stations: where pass 2 found valid corners
    out to a chain's last station (pass 1 saw the seam end more than ``EXTEND_MM``
    short of where it is), lay stations another ``EXTEND_MM`` on along the corners' line
    and fit them, until an end is found (at most ``MAX_EXTENSIONS`` times). Each
    extension is fitted as a chain of its own (its tilt prior and neighbour heights
    come from its own stations), the wall side taken from the end it continues."""
    for _ in range(MAX_EXTENSIONS):
        st = loc.stations
        valid = _screen.reject_jumps(loc.corner, loc.valid, st.chain)
        ext = _restation.extension(
            skin.local(loc.corner)[:, :2], st.s_mm, valid, st.chain, params.step_mm, EXTEND_MM
        )
        if len(ext.uv) == 0:
            break
        typical = [np.median(st.wall_window_mm[st.chain == st.chain[r]]) for r in ext.ref]
        ref = ext.ref[ext.group]  # per new station, the station whose chain it continues
        fit_at = Stations(
            ext.uv, ext.group, ext.s_mm, np.array(typical)[ext.group], loc.across[ref]
        )
        more = locate(points, q, skin, fit_at, params, foot_hi_mm, grid=grid)
        # kept on the chain they continue
        more = replace(more, stations=replace(fit_at, chain=st.chain[ref]))
        loc = sorted_along(loc.extended(more))
    return loc


def _density(n: int, n_sub: int, n_voxels: int, voxel_mm: float) -> float:
    """Points per mm² of panel, roughly, from the ``n_voxels`` voxels of ``voxel_mm`` that
    ``n_sub`` of the ``n`` points occupy: about one per voxel_mm square of skin (walls
    and tops add a few: the estimate runs low). A thinned cloud (``SKIN_POINTS``)
    leaves voxels empty: with λ of its points in each, the occupied share is 1 − e^−λ
    (Poisson), so the points per occupied voxel m = λ / (1 − e^−λ) give λ, and the
    voxels the whole cloud fills n_sub / λ. (Taken as occupied, 40 M points of a 2.4 m
    panel read as 10.5 points/mm², not 3.3: pass 1 ran on a third of its density.)"""
    m = n_sub / max(n_voxels, 1)
    lam = m  # m = λ / (1 − e^−λ) ≥ 1; Newton from above converges monotonically
    for _ in range(DENSITY_ITERATIONS):
        e = np.exp(-lam)
        f = lam / (1.0 - e) - m
        df = (1.0 - e - lam * e) / (1.0 - e) ** 2
        lam = max(lam - f / df, 1e-6)
    return n / (n_sub / lam * voxel_mm**2)


def _scene(cloud: Cloud, params: CornerParams) -> Scene:
    """The cloud with its skin model, panel coordinates and point search grid."""
    points = cloud.points
    if len(points) < MIN_POINTS:
        raise StageError(f"corner: only {len(points)} points in the cloud; need a panel scan")
    sub = points[:: max(1, len(points) // SKIN_POINTS)]
    coarse = _coarse(sub, params.skin_voxel_mm)
    skin = fit_skin(coarse, params.skin_knot_mm)
    density = _density(len(points), len(sub), len(coarse), params.skin_voxel_mm)
    q = skin.local(points)
    foot_hi = min(FOOT_HI_MM[1], max(FOOT_HI_MM[0], params.min_wall_mm - FOOT_BELOW_WALL_MM))
    # the foot raster (``_chains``) and the fits' point search grid (``_locate``)
    raster = PointGrid.of(q, CELL_MM, margin=RASTER_MARGIN_CELLS)
    grid = raster.coarser(SEARCH_FACTOR)
    return Scene(points, q, grid, skin, density, foot_hi, raster)


def run(cloud: Cloud, params: CornerParams, ctx: RunContext) -> list[SeamPoints]:
    """Extract skin–stringer corner seams from a (filtered) scan cloud, scan frame, mm."""
    sc = _scene(cloud, params)
    stations = _pass1(sc, params)
    if len(stations) == 0:
        ctx.warn("corner: no skin–stringer corner found in the scan")
        return []
    loc = sorted_along(locate_split(sc, stations, params, fit_with=locate))
    loc = _extend_ends(sc.points, sc.q, sc.grid, sc.skin, loc, params, sc.foot_hi_mm)
    valid = _screen.trusted(loc, params.step_mm)
    return _assemble.seams(loc, valid, sc.skin.axes[2], params, cloud.frame, ctx)


def second_look(
    cloud: Cloud, params: CornerParams, ctx: RunContext, expected: Sequence[Expected]
) -> list[SeamPoints]:
    """Search again around the uncovered stretches of ``expected`` seams (design seams
    placed in the scan frame: ``gluekit.types.ExpectedSeam`` or anything with its
    attributes), with relaxed thresholds; see ``_second``. Returns the seams found,
    ids from the expected ones."""
    return _second.look(_scene(cloud, params), params, ctx, list(expected), cloud.frame)


plugin = Plugin(
    kind="extractor",
    name="corner",
    summary="Skin–stringer corners: per-section face fits, intersected (sub-point precision).",
    params=CornerParams,
    run=run,
    example={"min_wall_mm": 1.5, "max_gap_mm": 30.0},
    extras={"second_look": second_look},
)
