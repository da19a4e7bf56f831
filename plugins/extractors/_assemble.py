"""Turn the trusted stations into SeamPoints: per chain, parts with short gaps bridged
and long ones split, labelled (``_labels``), selected by wall height, with stable ids.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from gluekit_plugins.extractors import _labels
from gluekit_plugins.extractors._grouped import running_median
from numpy.typing import NDArray

from gluekit.api import FloatArray, RunContext, SeamPoints, arc_length_mm

if TYPE_CHECKING:
    from gluekit_plugins.extractors._locate import Located


# a chain makes seams only with at least this many trusted stations
MIN_SEAM_STATIONS = 3
# a part's corner line is carried out to its end stations' last wall points
# (``Located.ends``) when they lie beyond its end corners by this share of the spacing
# there (no extrapolation beyond the data, but the slab's mean position would fall
# short by ~1-2 mm)
END_POINT_SHARE = 0.3
# a seam's support looks contaminated where, over ± SUSPECT_HALF stations (running
# median), this share of its stations' fit-zone points lie behind a face or hover over
# seen skin (``_shiny.suspect_share``: clean scans stay under ~0.04 at 99 %), over
# stretches at least this long
SUSPECT_SHARE = 0.1
SUSPECT_HALF = 3
SUSPECT_MIN_MM = 5.0
# the warning about a contaminated seam lists this many stretches, then counts the rest
SUSPECT_LISTED = 5


@dataclass(frozen=True)
class Part:
    """Consecutive stations of one chain. index : (M,) station indices; gaps_mm : (G, 2)
    bridged arc-length intervals (mm from the part's first point); gap_before_mm : the
    gap that split it from the chain's previous part (0 for the first)."""

    index: NDArray[np.int64]
    gaps_mm: FloatArray
    gap_before_mm: float


@dataclass(frozen=True)
class SeamPart:
    """One part kept as a seam: its stations, the chain's wall height (mm, the median
    over the chain's trusted stations), what labelling needs of it and its label."""

    part: Part
    wall_height_mm: float
    geom: _labels.SeamGeom
    name: _labels.SeamName


class PartPoints(NamedTuple):
    """A part's support points, ordered along the panel, scan frame."""

    points: FloatArray
    """(N, 3) mm."""
    skin_normals: FloatArray
    """(N, 3) unit, into the air."""
    wall_normals: FloatArray
    """(N, 3) unit, into the air."""
    gaps_mm: FloatArray
    """(G, 2) bridged arc-length intervals from the first point."""
    suspect_mm: FloatArray
    """(S, 2) arc-length intervals whose support looks contaminated (``suspect_runs``)."""


def split_parts(
    points: FloatArray, index: NDArray[np.int64], min_gap_mm: float, max_gap_mm: float
) -> list[Part]:
    """Split ordered station points (M, 3) where consecutive spacing exceeds
    ``max_gap_mm``. Spacings above ``min_gap_mm`` but within ``max_gap_mm`` are bridged
    and recorded.
    """
    if len(index) == 0:
        return []
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cuts = np.flatnonzero(step > max_gap_mm)
    bounds = np.r_[0, cuts + 1, len(index)]
    parts = []
    for k in range(len(bounds) - 1):
        lo, hi = bounds[k], bounds[k + 1]
        seg = step[lo : hi - 1]
        s = np.r_[0.0, np.cumsum(seg)]
        g = np.flatnonzero(seg > min_gap_mm)
        gaps = np.c_[s[g], s[g + 1]] if len(g) else np.zeros((0, 2))
        before = float(step[lo - 1]) if lo > 0 else 0.0
        parts.append(Part(index[lo:hi], gaps, before))
    return parts


def seam_parts(
    loc: Located, valid: NDArray[np.bool_], normal: FloatArray, params: Any
) -> list[SeamPart]:
    """Per chain of trusted (``valid``) stations: wall height, parts split at long
    gaps, those backed by ``min_length_mm`` of data, labelled (skin normal (3,))."""
    chain, corner = loc.stations.chain, loc.corner
    kept: list[tuple[Part, float, _labels.SeamGeom]] = []
    for c in np.unique(chain):
        idx = np.flatnonzero((chain == c) & valid)
        if len(idx) < MIN_SEAM_STATIONS:
            continue
        h = float(np.median(loc.wall_height_mm[idx]))
        for part in split_parts(corner[idx], idx, params.min_gap_mm, params.max_gap_mm):
            p = corner[part.index]
            length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
            gaps = part.gaps_mm
            bridged = float(np.sum(gaps[:, 1] - gaps[:, 0])) if len(gaps) else 0.0
            # a part must be backed by data over min_length_mm, not only span it
            if length - bridged < params.min_length_mm:
                continue
            d = p[-1] - p[0]
            wall = loc.across[part.index].mean(0)
            geom = _labels.SeamGeom(p.mean(0), d / np.linalg.norm(d), wall, int(c))
            kept.append((part, h, geom))
    names = _labels.label([g for _, _, g in kept], normal, params.max_stringer_width_mm)
    return [SeamPart(p, h, g, n) for (p, h, g), n in zip(kept, names, strict=True)]


def suspect_runs(share: FloatArray, pts: FloatArray) -> FloatArray:
    """(S, 2) arc-length intervals along ordered points (M, 3) where the running median
    of their stations' suspect ``share`` (M,) reaches ``SUSPECT_SHARE``, those at least
    ``SUSPECT_MIN_MM`` long."""
    if len(pts) < 2:
        return np.zeros((0, 2))
    s = arc_length_mm(pts)
    bad = np.r_[False, running_median(share, SUSPECT_HALF) >= SUSPECT_SHARE, False]
    edges = np.flatnonzero(np.diff(bad.astype(np.int8)))
    runs = np.c_[s[edges[::2]], s[edges[1::2] - 1]]
    return runs[runs[:, 1] - runs[:, 0] >= SUSPECT_MIN_MM]


def part_points(loc: Located, part: Part, along: FloatArray) -> PartPoints:
    """Points, normals, gaps and suspect stretches of one part, ordered along ``along``
    (3,); the corner line is carried out to the first and last wall point of the end
    stations, at most ``_locate.END_REACH_MM`` (``END_POINT_SHARE``)."""
    ix = part.index
    pts, s_n, w_n = loc.corner[ix], loc.skin_normals[ix], loc.wall_normals[ix]
    gaps, suspect = part.gaps_mm, suspect_runs(loc.suspect[ix], loc.corner[ix])
    if len(ix) >= 2:
        d = pts[1] - pts[0]
        first, last = loc.ends[ix[0], 0], loc.ends[ix[-1], 1]
        if (first - pts[0]) @ d < -END_POINT_SHARE * np.linalg.norm(d):
            shift = float(np.linalg.norm(first - pts[0]))
            pts, s_n, w_n = np.r_[first[None], pts], np.r_[s_n[:1], s_n], np.r_[w_n[:1], w_n]
            gaps, suspect = gaps + shift, suspect + shift
        d = pts[-1] - pts[-2]
        if (last - pts[-1]) @ d > END_POINT_SHARE * np.linalg.norm(d):
            pts, s_n, w_n = np.r_[pts, last[None]], np.r_[s_n, s_n[-1:]], np.r_[w_n, w_n[-1:]]
    if (pts[-1] - pts[0]) @ along < 0:
        total = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        gaps = (total - gaps[::-1, ::-1]) if len(gaps) else gaps
        suspect = (total - suspect[::-1, ::-1]) if len(suspect) else suspect
        pts, s_n, w_n = pts[::-1], s_n[::-1], w_n[::-1]
    return PartPoints(pts, s_n, w_n, gaps, suspect)


def warn_suspect(ctx: RunContext, sid: str, pp: PartPoints) -> None:
    """Say where a seam's support looks contaminated (shiny-part artefacts)."""
    if len(pp.suspect_mm) == 0:
        return
    total = float(np.sum(np.linalg.norm(np.diff(pp.points, axis=0), axis=1)))
    bad = float(np.sum(pp.suspect_mm[:, 1] - pp.suspect_mm[:, 0]))
    where = ", ".join(f"{a:.0f}-{b:.0f}" for a, b in pp.suspect_mm[:SUSPECT_LISTED])
    extra = len(pp.suspect_mm) - SUSPECT_LISTED
    more = f" and {extra} more" if extra > 0 else ""
    ctx.warn(
        f"corner: seam {sid}: support looks contaminated over {bad:.0f} mm "
        f"({bad / max(total, 1e-9):.0%} of it; at s = {where}{more} mm): points behind a "
        "face or over seen skin (inter-reflections, mixed points); expect a larger error there"
    )


def _seam_id(sp: SeamPart, kind: str, n_parts: int, seen: int) -> str:
    """``s00-left-step``, with ``-p2`` for a chain's second kept part when it has more."""
    sid = f"{sp.name.stringer}-{sp.name.side}-{kind}"
    return sid + f"-p{seen}" if n_parts > 1 else sid


def seams(
    loc: Located,
    valid: NDArray[np.bool_],
    normal: FloatArray,
    params: Any,
    frame: str,
    ctx: RunContext,
) -> list[SeamPoints]:
    """The seams of the trusted stations, across the panel in label order, those whose
    wall height is in ``min_wall_mm``…``max_wall_mm`` (± ``wall_tolerance_mm``); a
    split seam and edge-located points are warned about."""
    parts = seam_parts(loc, valid, normal, params)
    n_parts: dict[int, int] = {}
    for sp in parts:
        n_parts[sp.geom.chain] = n_parts.get(sp.geom.chain, 0) + 1
    along = _labels.panel_axes([sp.geom for sp in parts], normal)[0]
    seen: dict[int, int] = {}
    out = []
    tol = params.wall_tolerance_mm
    for sp in sorted(parts, key=lambda sp: (sp.name.across_mm, sp.name.stringer, sp.name.side)):
        h, ch, part = sp.wall_height_mm, sp.geom.chain, sp.part
        if h < params.min_wall_mm - tol or h > params.max_wall_mm + tol:
            continue
        kind = "web" if h >= params.web_height_mm else "step"
        seen[ch] = seen.get(ch, 0) + 1
        sid = _seam_id(sp, kind, n_parts[ch], seen[ch])
        if n_parts[ch] > 1 and part.gap_before_mm > 0:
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
        pp = part_points(loc, part, along)
        warn_suspect(ctx, sid, pp)
        out.append(
            SeamPoints(
                id=sid, kind=kind, points=pp.points, skin_normals=pp.skin_normals,
                wall_normals=pp.wall_normals, frame=frame, stringer=sp.name.stringer,
                side=sp.name.side, ordered=True, wall_height_mm=h, gaps_mm=pp.gaps_mm,
            )
        )  # fmt: skip
    return out
