"""Second look: search again where a seam the design expects was not found (issue 15).

Contract (the corner plugin's ``extras["second_look"]``)::

    second_look(cloud: Cloud, params: CornerParams, ctx: RunContext,
                expected: list[ExpectedSeam]) -> list[SeamPoints]

``expected``: ``gluekit.types.ExpectedSeam`` or anything with its attributes (``Expected``):
``id``; ``points`` (M, 3) the design seam placed in the scan frame, mm, ≤ 1 mm apart;
``s_mm`` (M,) their arc length; ``uncovered_s_mm`` (G, 2) the [start, end] stretches no
found seam covers; optional ``wall_normals`` (M, 3) (the wall's side; into the air) and
``skin_normals`` (not needed: the skin model gives them). Returns one ``SeamPoints``
per stretch of data found, ``id`` the expected seam's (``<id>-p1``, ``-p2`` … when its
finds are split by gaps over ``max_gap_mm``, as the first look names split seams),
ordered along the design seam; none for an expectation with nothing there.

Relaxed against the first look, because the design says a seam is there:

* no coarse detection: stations are laid along the expected seam's uncovered
  stretches (``MARGIN_MM`` beyond each end), moved across onto the wall-foot line
  nearest to it within ``SEARCH_MM`` (the placed design is off by the panel's
  deformation, a few mm), not found from ≥ 10 mm thin fragments linked into chains;
* point counts per station at their floors (``_locate.MIN_COUNTS``: 4 skin, 2 wall, 2
  top points instead of 15, 3, 5 at full density);
* a stretch is kept from ``MIN_LENGTH_MM`` of data instead of ``min_length_mm``.

The tests that make a corner precise stay as they are (face fit RMS, the faces'
angle, the wall's lean and height, the jump screening), and a seam found so keeps
its own fit quality; the caller flags it (``second_look: true``).
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np
from gluekit_plugins.extractors import _assemble, _screen
from gluekit_plugins.extractors._locate import (
    FOOT_LO_MM,
    Scene,
    locate,
    near_points,
    sorted_along,
)
from gluekit_plugins.extractors._stations import Stations
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gluekit.api import FloatArray, RunContext, SeamPoints

if TYPE_CHECKING:
    from gluekit_plugins.extractors._locate import Located


# stations reach this far beyond each uncovered stretch (the found seam's end is
# inside the stretch's neighbours: the fits there need their slab)
MARGIN_MM = 10.0
# the wall-foot line is looked for this far across the expected seam, the nearest
# peak of a histogram of foot points in bins this wide, with at least this many points
SEARCH_MM = 10.0
FOOT_BIN_MM = 1.0
FOOT_MIN_POINTS = 5
# a foot point counts when its nearest guide station is at most this much farther than
# SEARCH_MM (the nearest station may be off along the seam, half a step at most)
FOOT_ALONG_SLACK_MM = 1.0
# the line's offset follows the foot points within this of it, in bins this long
# along the seam (a bowed seam leaves its straight design by mm over a metre), in this
# many passes (the second about the first's estimate, not the peak's offset)
FOLLOW_MM = 2.0
FOLLOW_BIN_MM = 20.0
FOLLOW_PASSES = 2
# a stretch of data shorter than this is no find
MIN_LENGTH_MM = 5.0
# the relaxed share of full-density point counts (0: the floors of MIN_COUNTS)
COUNT_SHARE = 0.0


class Expected(Protocol):
    """What the second look needs of an expected seam (``gluekit.types.ExpectedSeam``)."""

    id: str
    points: FloatArray
    s_mm: FloatArray
    uncovered_s_mm: FloatArray
    wall_normals: FloatArray | None


class Guide(NamedTuple):
    """The expected seam sampled every ``step_mm`` over a stretch, scan frame."""

    s_mm: FloatArray
    """(K,) mm, positions along the expected seam."""
    points: FloatArray
    """(K, 3) mm, the seam's points there."""
    wall_normals: FloatArray | None
    """(K, 3) unit, its wall normals there, or None when the design gives none."""


def _guide(exp: Expected, lo: float, hi: float, step_mm: float) -> Guide:
    """The expected seam every ``step_mm`` over [lo, hi] mm (within the seam)."""
    s_all = np.asarray(exp.s_mm, float)
    s = np.arange(max(lo, s_all[0]), min(hi, s_all[-1]) + 0.5 * step_mm, step_mm)
    pts = np.stack([np.interp(s, s_all, exp.points[:, j]) for j in range(3)], 1)
    wn = None
    if exp.wall_normals is not None:
        wn = np.stack([np.interp(s, s_all, exp.wall_normals[:, j]) for j in range(3)], 1)
    return Guide(s, pts, wn)


def _foot_offsets(
    sc: Scene, uv: FloatArray, normal_uv: FloatArray, step_mm: float
) -> FloatArray | None:
    """(K,) mm across (along ``normal_uv``) from the guide stations ``uv`` (K, 2) to the
    wall-foot line nearest to them, or None when no foot line is within ``SEARCH_MM``."""
    idx = near_points(sc.grid, uv, SEARCH_MM)
    q = sc.q[idx]
    foot = (q[:, 2] >= FOOT_LO_MM) & (q[:, 2] <= sc.foot_hi_mm)
    q = q[foot]
    if len(q) < FOOT_MIN_POINTS:
        return None
    dist, k = cKDTree(uv).query(q[:, :2])
    d = np.sum((q[:, :2] - uv[k]) * normal_uv[k], 1)
    near = (np.abs(d) <= SEARCH_MM) & (dist <= SEARCH_MM + FOOT_ALONG_SLACK_MM)
    d, k = d[near], k[near]
    bins = np.arange(-SEARCH_MM, SEARCH_MM + FOOT_BIN_MM, FOOT_BIN_MM)
    hist = np.histogram(d, bins)[0].astype(float)
    smooth = np.convolve(hist, [1.0, 2.0, 1.0], "same")
    peaks = [
        i for i in range(len(hist))
        if smooth[i] >= max(smooth[max(i - 1, 0)], smooth[min(i + 1, len(hist) - 1)])
        and hist[max(i - 1, 0): i + 2].sum() >= FOOT_MIN_POINTS
    ]  # fmt: skip
    if not peaks:
        return None
    centres = 0.5 * (bins[:-1] + bins[1:])
    d0 = float(centres[min(peaks, key=lambda i: abs(centres[i]))])
    return _follow(d, k, len(uv), d0, max(1, round(FOLLOW_BIN_MM / step_mm)))


def _follow(d: FloatArray, k: NDArray[np.int64], n: int, d0: float, per_bin: int) -> FloatArray:
    """(n,) the foot line's offset along the guide: per bin of ``per_bin`` guide stations
    (``FOLLOW_BIN_MM``), the median offset of the foot points within ``FOLLOW_MM`` of ``d0``
    (then of that first estimate), interpolated over bins without any."""
    line = np.full(n, d0)
    for _ in range(FOLLOW_PASSES):
        keep = np.abs(d - line[k]) <= FOLLOW_MM
        b = k[keep] // per_bin
        centres, meds = [], []
        for g in np.unique(b):
            centres.append((g + 0.5) * per_bin)
            meds.append(float(np.median(d[keep][b == g])))
        if not centres:
            return line
        line = np.interp(np.arange(n), centres, meds)
    return line


def _stations(sc: Scene, exp: Expected, lo: float, hi: float, chain: int, params) -> Stations:
    """Stations along the expected seam over [lo, hi] mm of its arc length, moved onto
    the wall-foot line near it; with the design's wall side when it gives one."""
    guide = _guide(exp, lo, hi, params.step_mm)
    s, wn = guide.s_mm, guide.wall_normals
    if len(s) < 2:
        return Stations.empty()
    uv = sc.skin.local(guide.points)[:, :2]
    tan = np.gradient(uv, axis=0)
    tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-12)
    normal = np.c_[-tan[:, 1], tan[:, 0]]
    off = _foot_offsets(sc, uv, normal, params.step_mm)
    if off is not None:
        uv = uv + off[:, None] * normal
    toward = None
    if wn is not None:
        sn = sc.skin.normal_at(uv)
        toward = -(wn - np.sum(wn * sn, 1, keepdims=True) * sn)
        toward /= np.maximum(np.linalg.norm(toward, axis=1, keepdims=True), 1e-12)
    win = np.full(len(s), max(params.wall_window_mm, params.window_mm))
    return Stations(uv, np.full(len(s), chain), s - s[0], win, toward)


def look(
    sc: Scene, params, ctx: RunContext, expected: list[Expected], frame: str
) -> list[SeamPoints]:
    """The second look over every uncovered stretch of ``expected`` (module docstring)."""
    parts: list[Stations] = []
    owner: list[int] = []
    for e, exp in enumerate(expected):
        for lo, hi in np.reshape(np.asarray(exp.uncovered_s_mm, float), (-1, 2)):
            st = _stations(sc, exp, lo - MARGIN_MM, hi + MARGIN_MM, len(parts), params)
            if len(st):
                parts.append(st)
                owner.append(e)
    found: dict[int, list[SeamPoints]] = {e: [] for e in range(len(expected))}
    # stations with the design's wall side and those without are fitted apart (the
    # latter vote theirs from the points)
    for sided in (True, False):
        group = [i for i, p in enumerate(parts) if (p.toward is not None) == sided]
        if not group:
            continue
        st = Stations.concat([parts[i] for i in group])
        loc = sorted_along(
            locate(sc.points, sc.q, sc.skin, st, params, sc.foot_hi_mm, COUNT_SHARE, sc.grid)
        )
        valid = _screen.trusted(loc, params.step_mm)
        for i in group:
            exp = expected[owner[i]]
            found[owner[i]] += _finds(loc, valid, i, params, exp.points[-1] - exp.points[0])
    out = []
    for e, exp in enumerate(expected):
        out += _seam_points(found[e], exp, params, frame, ctx)
    return out


class Find(NamedTuple):
    """One stretch of data found for an expected seam."""

    points: _assemble.PartPoints
    """Its support points, ordered along the design seam."""
    wall_height_mm: float
    """The wall's height (median over its stations)."""
    from_edge: int
    """Stations located from the step's edge."""
    stations: int
    """Stations in it."""


def _finds(
    loc: Located, valid: NDArray[np.bool_], chain: int, params, along: FloatArray
) -> list[Find]:
    """The stretches of trusted stations of one chain (``MIN_LENGTH_MM`` of data,
    split at gaps over ``max_gap_mm``), whose wall height is within the plugin's."""
    idx = np.flatnonzero((loc.stations.chain == chain) & valid)
    if len(idx) < _assemble.MIN_SEAM_STATIONS:
        return []
    out = []
    tol = params.wall_tolerance_mm
    for part in _assemble.split_parts(loc.corner[idx], idx, params.min_gap_mm, params.max_gap_mm):
        p = loc.corner[part.index]
        length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
        bridged = float(np.sum(part.gaps_mm[:, 1] - part.gaps_mm[:, 0]))
        h = float(np.median(loc.wall_height_mm[part.index]))
        if length - bridged < MIN_LENGTH_MM:
            continue
        if h < params.min_wall_mm - tol or h > params.max_wall_mm + tol:
            continue
        edge = int(np.count_nonzero(loc.from_edge[part.index]))
        out.append(Find(_assemble.part_points(loc, part, along), h, edge, len(part.index)))
    return out


def _labels(seam_id: str) -> tuple[str, str]:
    """(stringer, side) from an id ``s<NN>-<side>-…`` (the first look's and the
    simulator's), else empty."""
    m = re.match(r"^(s\d+)-(left|right)-", seam_id)
    return (m.group(1), m.group(2)) if m else ("", "")


def _seam_points(
    finds: list[Find], exp: Expected, params, frame: str, ctx: RunContext
) -> list[SeamPoints]:
    """The finds of one expected seam as SeamPoints, ordered along it and named from it."""
    start, along = exp.points[0], exp.points[-1] - exp.points[0]
    finds = sorted(finds, key=lambda f: float((f.points.points[0] - start) @ along))
    stringer, side = _labels(exp.id)
    out = []
    for k, f in enumerate(finds, start=1):
        sid = exp.id if len(finds) == 1 else f"{exp.id}-p{k}"
        pp = f.points
        length = float(np.sum(np.linalg.norm(np.diff(pp.points, axis=0), axis=1)))
        ctx.info(f"corner second look: {sid}: {length:.0f} mm found near the expected seam")
        if f.from_edge:
            ctx.warn(
                f"corner second look: seam {sid}: {f.from_edge} of {f.stations} points "
                "located from the step's edge (its face was not seen); expect ~0.1 mm there"
            )
        _assemble.warn_suspect(ctx, sid, pp)
        kind = "web" if f.wall_height_mm >= params.web_height_mm else "step"
        out.append(
            SeamPoints(
                id=sid, kind=kind, points=pp.points, skin_normals=pp.skin_normals,
                wall_normals=pp.wall_normals, frame=frame, stringer=stringer, side=side,
                ordered=True, wall_height_mm=f.wall_height_mm, gaps_mm=pp.gaps_mm,
            )
        )  # fmt: skip
    return out
