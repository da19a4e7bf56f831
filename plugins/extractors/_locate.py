"""Per-station cross-section fits of the corner extractor (one pass over all stations).

``locate`` cuts every station's slab out of the cloud (``slabs``), decides which side
its wall is on, measures the wall's height, fits the faces (``_sections``), brackets
faces without points from their edge, and intersects the faces: one ``Located`` per
station, with the tests a trusted corner passes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np
from gluekit_plugins.extractors._chains import PointGrid
from gluekit_plugins.extractors._edge import edge_bracket
from gluekit_plugins.extractors._grouped import chain_median, grouped_rise, plane
from gluekit_plugins.extractors._sections import (
    CORNER_OFF_SKIN_MM,
    CORNER_OFF_STATION_MM,
    WALL_ACROSS_MM,
    SectionConfig,
    SectionFits,
    StationFrames,
    fit_sections,
    frames,
    nearest_station,
    replicate,
)
from gluekit_plugins.extractors._skin import SkinModel
from gluekit_plugins.extractors._stations import Stations
from numpy.typing import NDArray

from gluekit.api import FloatArray

Idx = NDArray[np.int64]

# the wall-foot band starts this far above the skin model (skin noise, σ up to 60 µm,
# stays below it); points above it can be wall
FOOT_LO_MM = 0.2
# a corner line is carried at most this far along the seam from its corner (``ends``):
# a wide slab's few wall points leave its slope along the seam loose (0.2 mm off at a
# sparse end became 0.53 mm 7.7 mm out)
END_REACH_MM = 5.0
# points a valid station needs at full density (and at least, however thinned): skin
# beside the corner, wall above it, or (no wall points) raised points across the edge
MIN_COUNTS = {"skin": (15, 4), "wall": (3, 2), "top": (5, 2)}
# cell of the raster that finds the points near the stations (``near_points``): a few
# cells span the stations' reach, and the superset it marks holds few points beyond it
SEARCH_CELL_MM = 2.0
# points converted to station coordinates per block (blocks stay in cache)
BLOCK = 1 << 16
# wall side vote (``wall_side``): points this close across the station are the face's
# own (a station placed on it splits them evenly) and do not vote
VOTE_FACE_MM = 0.5
# raised points vote from this far above the foot band up to VOTE_TOP_MM (the wall's
# lower part); skin-level points, within VOTE_SKIN_MM of the skin, vote against
VOTE_ABOVE_FOOT_MM = 0.2
VOTE_TOP_MM = 4.0
VOTE_SKIN_MM = 0.15
# the slab's skin side reaches this far beyond ``skin_width_mm``, its top this far above
# ``wall_fit_height_mm``: the fits' own cuts (``_sections.fit_sections``) and some room
SLAB_SKIN_EXTRA_MM = 2.0
SLAB_TOP_EXTRA_MM = 1.0
# the wall-height column: points from this far on the skin side to this far on the
# wall side of the station (a valid corner lies up to CORNER_OFF_STATION_MM across)
COLUMN_MM = (-0.3, 1.5)
# a height column's run of points ends at a jump larger than this (an overhang above)
RISE_GAP_MM = 3.0
# points within this of the fitted wall measure its height along it (an inclined hat
# wall leaves the column)
ON_WALL_MM = 0.6
# a valid station's worse face fit has at most this RMS (scanner noise is σ 10-60 µm:
# more is a fit across two surfaces)
MAX_RMS_MM = 0.15
# and its skin and wall normals have a cosine in this range: the corner opens between
# ~73° (an overhanging wall) and ~143° (a wall leaning 53° back) in the air
FACE_COS = (-0.3, 0.8)
# and its wall rises at least this high above the skin
MIN_WALL_RISE_MM = 2.0 * FOOT_LO_MM
# a wall leans the same way all along its seam: a station whose wall fit leans more
# than this (tan, ~8°) off its chain's median holds a few stray wall points
MAX_LEAN_OFF = 0.14


@dataclass(frozen=True)
class Located:
    """Per-station corner fits, K stations, scan frame, mm.

    stations : the K stations fitted (``Stations``); corner : (K, 3) the corner point;
    skin_normals, wall_normals : (K, 3) unit face normals into the air; across : (K, 3)
    unit, from the corner towards the wall; along_mm : (K,) the corner's offset along
    the station tangent (the wall points' mean); wall_height_mm : (K,) the wall's
    height above the skin; valid : (K,) bool, passed every test; counts : (K, 2) skin
    and wall points fitted; rms_mm : (K,) the worse face fit's RMS; ends : (K, 2, 3)
    the corner line at the first and last wall point along the slab (at most
    ``END_REACH_MM`` from the corner); from_edge : (K,) bool, located by
    ``_edge.edge_bracket`` (no wall points); suspect : (K,) share of the fit zone's
    points that look like shiny-part artefacts (``_shiny.suspect_share``).
    """

    stations: Stations
    corner: FloatArray
    skin_normals: FloatArray
    wall_normals: FloatArray
    across: FloatArray
    along_mm: FloatArray
    wall_height_mm: FloatArray
    valid: NDArray[np.bool_]
    counts: FloatArray
    rms_mm: FloatArray
    ends: FloatArray
    from_edge: NDArray[np.bool_]
    suspect: FloatArray

    def _arrays(self) -> list[str]:
        return [f.name for f in fields(self) if f.name != "stations"]

    def take(self, idx: NDArray[np.integer]) -> Located:
        """The stations ``idx`` (reordered)."""
        arrays = {name: getattr(self, name)[idx] for name in self._arrays()}
        return Located(stations=self.stations.take(idx), **arrays)

    def extended(self, more: Located) -> Located:
        """These stations followed by ``more``."""
        arrays = {
            name: np.concatenate([getattr(self, name), getattr(more, name)])
            for name in self._arrays()
        }
        return Located(stations=self.stations.extended(more.stations), **arrays)


class Scene(NamedTuple):
    """What the fits search: a cloud, its skin model and point search grid."""

    points: FloatArray
    """(N, 3) mm, scan frame."""
    q: FloatArray
    """(N, 3) the same in panel coordinates (``SkinModel.local``)."""
    grid: PointGrid
    """The points' ``PointGrid`` of ``SEARCH_CELL_MM``."""
    skin: SkinModel
    """The skin model."""
    density: float
    """Points per mm² of panel, roughly."""
    foot_hi_mm: float
    """Top of the wall-foot band over the skin."""
    raster: PointGrid
    """The points' 1 mm ``PointGrid`` of the coarse detection (``_chains``)."""


def sorted_along(loc: Located) -> Located:
    """Stations re-sorted along each chain by their corners (which sit at their slab's
    mean along-position, not at the station)."""
    st = loc.stations
    return loc.take(np.lexsort((st.s_mm + loc.along_mm, st.chain)))


class Slabs(NamedTuple):
    """The points of every station's cross-section, in station coordinates (a, b, c)."""

    frames: StationFrames
    """The stations' frames (``across`` towards the wall once its side is known)."""
    fit_abc: FloatArray
    """(M, 3) mm, the points the face fits may use, at every station whose slab holds them."""
    fit_si: Idx
    """(M,) the station of each row of ``fit_abc``."""
    near_abc: FloatArray
    """(P, 3) mm, every point within reach of a station, at its nearest station."""
    near_si: Idx
    """(P,) that nearest station (wall heights are measured from these)."""


def wall_side(abc: FloatArray, si: Idx, chain: Idx, foot_hi_mm: float) -> FloatArray:
    """+1/−1 per station: which way along w the wall rises (majority per chain)."""
    b, c = abc[:, 1], abc[:, 2]
    # raised points beside the face vote for the wall's side, skin-level points against it
    beside = (np.abs(b) < WALL_ACROSS_MM) & (np.abs(b) > VOTE_FACE_MM)
    sel = beside & (c > foot_hi_mm + VOTE_ABOVE_FOOT_MM) & (c < VOTE_TOP_MM)
    low = beside & (np.abs(c) < VOTE_SKIN_MM)
    # (float: bincount of empty weights is int64)
    vote = np.bincount(chain[si[sel]], np.sign(b[sel]), chain.max() + 1).astype(float)
    vote -= np.bincount(chain[si[low]], np.sign(b[low]), chain.max() + 1)
    return np.where(vote[chain] < 0, -1.0, 1.0)


def near_points(grid: PointGrid, uv: FloatArray, reach_mm: float) -> Idx:
    """Indices of points whose (u, v) may lie within ``reach_mm`` of a station: a
    superset, the points in raster cells marked around the stations with a disc (cells
    that hold a point within ``reach_mm`` of a station in the centre cell)."""
    cell, (ni, nj) = grid.cell_mm, grid.shape
    mark = np.zeros(ni * nj + 1, dtype=bool)  # the last entry: points off the band
    ij = np.floor((uv - grid.base) / cell).astype(np.int64)
    r = int(np.ceil(reach_mm / cell))
    for di in range(-r, r + 1):
        for dj in range(-r, r + 1):
            gap = cell * np.maximum(np.abs([di, dj]) - 1, 0)
            if gap @ gap <= reach_mm**2:
                i, j = ij[:, 0] + di, ij[:, 1] + dj
                on = (i >= 0) & (i < ni) & (j >= 0) & (j < nj)
                mark[i[on] * nj + j[on]] = True
    return np.flatnonzero(mark[grid.flat])


def to_station(points: FloatArray, origin: FloatArray, frame: FloatArray, si: Idx) -> FloatArray:
    """(M, 3) station coordinates (a, b, c) of ``points`` (M, 3) at stations ``si`` (M,);
    origin (K, 3), frame (K, 3, 3) rows t, w, n. Same values as one (M, 3, 3) einsum,
    ~3x faster: one frame row is gathered at a time, in blocks that stay in cache."""
    out = np.empty_like(points)
    rows = [np.ascontiguousarray(frame[:, k, :]) for k in range(3)]
    for lo in range(0, len(points), BLOCK):
        s = si[lo : lo + BLOCK]
        d = points[lo : lo + BLOCK] - origin[s]
        for k in range(3):
            np.einsum("ij,ij->i", d, rows[k][s], out=out[lo : lo + len(s), k])
    return out


def _station_frames(skin: SkinModel, stations: Stations) -> StationFrames:
    """Frames on the skin below the stations; ``across`` turned to agree with
    ``stations.toward`` where that is known."""
    fr = frames(skin.surface_point(stations.uv), skin.normal_at(stations.uv), stations.chain)
    if stations.toward is None:
        return fr
    flip = np.where(np.sum(fr.across * stations.toward, 1) < 0.0, -1.0, 1.0)
    return dataclasses.replace(fr, across=fr.across * flip[:, None])


def slabs(
    points: FloatArray,
    grid: PointGrid,
    q: FloatArray,
    skin: SkinModel,
    stations: Stations,
    cfg: SectionConfig,
    step_mm: float,
) -> Slabs:
    """Station frames; station coordinates of every nearby point at its nearest station
    and of the points the face fits may use, repeated over the stations whose slab they
    fall in. With ``stations.toward`` the wall side is known and only the skin side is
    kept wide; without, both sides are (``wall_side`` decides later)."""
    fr = _station_frames(skin, stations)
    uv, chain, wall_win = stations.uv, stations.chain, stations.wall_window_mm
    near = near_points(grid, uv, cfg.reach_mm)
    pi, si0 = nearest_station(uv, q[near, :2], cfg.reach_mm)
    pi = near[pi]
    frame = fr.matrix()
    abc0 = to_station(points[pi], fr.origin, frame, si0)
    b, c = abc0[:, 1], abc0[:, 2]
    wide = cfg.skin_width_mm + SLAB_SKIN_EXTRA_MM
    fit_zone = (b > -wide) & (c < cfg.wall_fit_height_mm + SLAB_TOP_EXTRA_MM)
    fit_zone &= b < (WALL_ACROSS_MM if stations.toward is not None else wide)
    # wall points get the wall slab, the others the (shorter) skin slab
    wall_like = (np.abs(b) < WALL_ACROSS_MM) & (c > FOOT_LO_MM)
    m = np.where(wall_like, wall_win[si0], cfg.window_mm) / step_mm - 0.5
    pj, sj = replicate(pi[fit_zone], si0[fit_zone], chain, np.ceil(m[fit_zone]).astype(np.int64))
    # the first len(base) pairs are the points at their nearest station: abc0 has them
    base = abc0[fit_zone]
    rest = to_station(points[pj[len(base) :]], fr.origin, frame, sj[len(base) :])
    abc = np.concatenate([base, rest])
    keep = np.abs(abc[:, 0]) <= wall_win[sj]
    return Slabs(fr, abc[keep], sj[keep], abc0, si0)


def _voted_side(sl: Slabs, chain: Idx, foot_hi_mm: float) -> Slabs:
    """The slabs with ``across`` (and b) turned towards the wall side voted per chain."""
    side = wall_side(sl.fit_abc, sl.fit_si, chain, foot_hi_mm)
    sl.fit_abc[:, 1] *= side[sl.fit_si]
    sl.near_abc[:, 1] *= side[sl.near_si]
    fr = dataclasses.replace(sl.frames, across=sl.frames.across * side[:, None])
    return sl._replace(frames=fr)


def _column_height(sl: Slabs, k: int) -> FloatArray:
    """(K,) mm: the top of each station's wall, from the points just across it."""
    b, c = sl.near_abc[:, 1], sl.near_abc[:, 2]
    column = (b > COLUMN_MM[0]) & (b < COLUMN_MM[1]) & (c > FOOT_LO_MM)
    return grouped_rise(sl.near_si[column], c[column], RISE_GAP_MM, k)


def _wall_rise(sl: Slabs, beta: FloatArray, k: int) -> FloatArray:
    """(K,) mm: the wall's height measured along the fitted wall (``beta``)."""
    a, b, c = sl.near_abc.T
    on_wall = (np.abs(b - plane(beta, sl.near_si, a, c)) < ON_WALL_MM) & (c > FOOT_LO_MM)
    return grouped_rise(sl.near_si[on_wall], c[on_wall], RISE_GAP_MM, k)


class EdgeFits(NamedTuple):
    """The section fits with the faces of stations without wall points put in."""

    fits: SectionFits
    """The fits, those stations' faces perpendicular to the skin at the bracketed foot."""
    from_edge: NDArray[np.bool_]
    """(K,) which stations' faces come from the step's edge."""
    height_mm: FloatArray
    """(K,) mm, the step heights the edge brackets measured (NaN where none)."""


def _with_edges(sl: Slabs, fits: SectionFits, cfg: SectionConfig, need: dict[str, int]) -> EdgeFits:
    """Stations without wall points: the face's foot bracketed from the skin and the
    top (``edge_bracket``), the face put in perpendicular to the skin."""
    k = len(fits.rms_mm)
    bare = fits.counts[:, 1] < need["wall"]
    mine = bare[sl.fit_si]  # only those stations' points
    edge = edge_bracket(
        sl.fit_abc[mine], sl.fit_si[mine], fits.alpha, k, cfg, need["skin"], need["top"]
    )
    from_edge = edge.ok & bare
    beta, corner_abc = fits.beta.copy(), fits.corner_abc.copy()
    beta[from_edge] = np.c_[edge.b_mm, np.zeros((k, 2))][from_edge]
    face_c = fits.alpha[:, 0] + fits.alpha[:, 2] * edge.b_mm
    corner_abc[from_edge] = np.c_[np.zeros(k), edge.b_mm, face_c][from_edge]
    fits = dataclasses.replace(fits, beta=beta, corner_abc=corner_abc)
    return EdgeFits(fits, from_edge, edge.height_mm)


def _corner_at(fr: StationFrames, fits: SectionFits, a: FloatArray) -> FloatArray:
    """(K, 3) scan frame: the intersection of each station's faces at along-offset a (K,)."""
    alpha, beta = fits.alpha, fits.beta
    b = (beta[:, 0] + beta[:, 1] * a + beta[:, 2] * (alpha[:, 0] + alpha[:, 1] * a)) / (
        1.0 - beta[:, 2] * alpha[:, 2]
    )
    c = alpha[:, 0] + alpha[:, 1] * a + alpha[:, 2] * b
    return fr.origin + a[:, None] * fr.tangent + b[:, None] * fr.across + c[:, None] * fr.normal


def _normals(fr: StationFrames, fits: SectionFits) -> tuple[FloatArray, FloatArray]:
    """(K, 3) unit skin and wall normals into the air, scan frame."""
    alpha, beta = fits.alpha, fits.beta
    sn = fr.normal - alpha[:, 1:2] * fr.tangent - alpha[:, 2:3] * fr.across
    wn = beta[:, 1:2] * fr.tangent - fr.across + beta[:, 2:3] * fr.normal
    sn /= np.linalg.norm(sn, axis=1, keepdims=True)
    wn /= np.linalg.norm(wn, axis=1, keepdims=True)
    return sn, wn


def _trusted(
    fits: SectionFits,
    cos: FloatArray,
    height: FloatArray,
    from_edge: NDArray[np.bool_],
    chain: Idx,
    need: dict[str, int],
) -> NDArray[np.bool_]:
    """(K,) the stations whose corner passes every test."""
    counts, bc, lean = fits.counts, fits.corner_abc, fits.beta[:, 2]
    valid = (counts[:, 0] >= need["skin"]) & ((counts[:, 1] >= need["wall"]) | from_edge)
    valid &= fits.rms_mm < MAX_RMS_MM
    valid &= (np.abs(bc[:, 1]) < CORNER_OFF_STATION_MM) & (np.abs(bc[:, 2]) < CORNER_OFF_SKIN_MM)
    valid &= (cos > FACE_COS[0]) & (cos < FACE_COS[1])
    valid &= np.isfinite(height) & (height > MIN_WALL_RISE_MM)
    valid &= np.abs(lean - chain_median(lean, valid, chain)) < MAX_LEAN_OFF
    return valid


def section_config(params: Any, foot_hi_mm: float) -> SectionConfig:
    """The fits' geometry from the corner plugin's parameters."""
    return SectionConfig(
        window_mm=params.window_mm,
        skin_width_mm=params.skin_width_mm,
        fillet_clear_mm=params.fillet_clear_mm,
        wall_fit_height_mm=params.wall_fit_height_mm,
        foot_hi_mm=foot_hi_mm,
    )


def locate(
    points: FloatArray,
    q: FloatArray,
    skin: SkinModel,
    stations: Stations,
    params: Any,
    foot_hi_mm: float,
    fraction: float = 1.0,
    grid: PointGrid | None = None,
) -> Located:
    """Fit every station's cross-section; see ``_sections``. points : (N, 3) scan frame,
    q : (N, 3) the same in panel coordinates (``SkinModel.local``); ``fraction``: the
    share of the cloud's points given (pass 1 thins dense scans), which scales the
    points a valid station needs (``MIN_COUNTS``); ``grid``: the points' ``PointGrid``
    (default: made from q)."""
    cfg = section_config(params, foot_hi_mm)
    k, chain = len(stations), stations.chain
    if grid is None:
        grid = PointGrid.of(q, SEARCH_CELL_MM)
    sl = slabs(points, grid, q, skin, stations, cfg, params.step_mm)
    if stations.toward is None:
        sl = _voted_side(sl, chain, foot_hi_mm)
    height = _column_height(sl, k)
    kappa = skin.curvature_along(stations.uv, sl.frames.across)
    fits = fit_sections(sl.fit_abc, sl.fit_si, height, chain, cfg, stations.wall_window_mm, kappa)
    need = {key: max(lo, int(np.ceil(n * fraction))) for key, (n, lo) in MIN_COUNTS.items()}
    edged = _with_edges(sl, fits, cfg, need)
    fits, from_edge = edged.fits, edged.from_edge
    height = np.fmax(height, _wall_rise(sl, fits.beta, k))
    height[from_edge] = np.fmax(height, edged.height_mm)[from_edge]
    fr = sl.frames
    # the corner line out to the slab's first and last wall point, at most END_REACH_MM
    a0 = fits.corner_abc[:, :1]
    span = np.where(np.isfinite(fits.span_mm), fits.span_mm, a0)
    reach = np.clip(span, a0 - END_REACH_MM, a0 + END_REACH_MM)
    ends = np.stack([_corner_at(fr, fits, reach[:, j]) for j in (0, 1)], 1)
    sn, wn = _normals(fr, fits)
    valid = _trusted(fits, np.sum(sn * wn, 1), height, from_edge, chain, need)
    corner = _corner_at(fr, fits, fits.corner_abc[:, 0])
    return Located(
        stations, corner, sn, wn, fr.across, fits.corner_abc[:, 0], height, valid,
        fits.counts, fits.rms_mm, ends, from_edge, fits.suspect,
    )  # fmt: skip
