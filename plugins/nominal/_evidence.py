"""What the found seams do not carry, measured from the filtered cloud: the skin's
extent and each found seam's cross-section.

Auto placement (``_register``) uses it against placements that fit the found seams
about as well as the right one but that the panel itself contradicts (a 180° turn
that puts each stringer's heel where the design has its toe, a one-pitch shift that
puts scanned skin beyond the design's edge): ``unlike`` (found curve × design seam:
the sections differ) weighs in the placement cost (``_assign``), ``judge`` decides
among the placements the seams leave nearly alike (``_register`` step 8).

``summarize(cloud, curves) -> Evidence`` (scan frame; ~0.3-1 s CPU a panel):

* ``edge_points`` (K, 3): scanned points at the skin's extent. The cloud is thinned
  to ``EDGE_VOXEL_MM`` cubes; along ``EDGE_DIRECTIONS`` directions in the plane of
  the found seams' mean skin normal, the ``EDGE_KEEP`` points farthest out are kept
  (real points, so a placement that puts many of them beyond the design's outline is
  contradicted by the scan; a few strays are outvoted, ``EDGE_MIN_POINTS``).
* ``envelopes`` (C, B) per found curve: the upper envelope of the cross-section,
  i.e. at inward distances ``SECTION_BINS_MM`` from the seam (across it, away from
  its wall normal, on the skin's tangent plane), the ``ENVELOPE_Q`` quantile of the
  heights above the skin of the cloud points within ``SLAB_MM`` of up to
  ``MAX_STATIONS`` stations along the curve, pooled (NaN: fewer than ``MIN_BIN``
  points). Placement does not change it: deformation (bow, sag, twist) bends the
  panel, not its sections.

``section_numbers(envelope)`` turns an envelope (found or design) into the design
file's three numbers (``_files``): ``wall_mm`` (the height at the seam),
``flange_mm`` (how far inward it stays there before rising) and ``height_mm`` (the
highest point within the bins); ``section_mismatch`` compares two such triples
with tolerances that the cloud's noise and the extractor's seam position leave.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gluekit.api import Cloud, Curve, FloatArray, NominalLayout, column_min, voxel_firsts

EDGE_VOXEL_MM = 3.0
EDGE_DIRECTIONS = 72
EDGE_KEEP = 40
SECTION_VOXEL_MM = 1.0
SECTION_BINS_MM = np.arange(0.5, 70.0, 1.0)  # bin centres, 1 mm wide
SLAB_MM = 1.0
STATION_MM = 10.0
MAX_STATIONS = 24
END_MM = 10.0
MIN_BIN = 4
ENVELOPE_Q = 0.9
#: ``section_numbers``: the wall height is the envelope's highest over the first bins
#: (a thin web's top is narrower than a bin full of its face's points), the flange
#: ends where it rises RISE_MM + RISE_FRACTION × wall above it.
WALL_BINS = 2
RISE_MM = 2.0
RISE_FRACTION = 0.25
#: ``section_mismatch`` tolerances (mm): wall, flange, height.
WALL_TOL_MM = 0.8
FLANGE_TOL_MM = 2.5
HEIGHT_TOL_MM = 2.0
TOL_FRACTION = 0.12
SHORT_FLANGE_MM = WALL_BINS + FLANGE_TOL_MM


@dataclass(frozen=True)
class Evidence:
    """The cloud's evidence for placement, scan frame (see the module docstring).

    edge_points : (K, 3) mm. envelopes : (C, B) per found curve its cross-section's
    upper envelope at ``SECTION_BINS_MM`` (mm, NaN where not measured); or
    ``numbers`` (C, 3) the sections' numbers themselves.
    """

    edge_points: FloatArray
    envelopes: FloatArray
    numbers: FloatArray | None = None  # (C, 3) given directly (the design as its own scan)

    @property
    def sections(self) -> FloatArray:
        """(C, 3) per found curve (wall_mm, flange_mm, height_mm), NaN where unknown."""
        if self.numbers is not None:
            return self.numbers
        return np.array([section_numbers(e) for e in self.envelopes]).reshape(-1, 3)

    def moved(self, part_from_scan: FloatArray) -> FloatArray:
        """The edge points in the part frame."""
        return self.edge_points @ part_from_scan[:3, :3].T + part_from_scan[:3, 3]


def _thin(points: FloatArray, edge_mm: float) -> FloatArray:
    origin = np.floor(column_min(points) / edge_mm) * edge_mm
    return points[voxel_firsts(points, edge_mm, origin)]


def summarize(cloud: Cloud | None, curves: list[Curve]) -> Evidence | None:
    """The evidence of ``cloud`` (scan frame) for ``curves``; None without a cloud."""
    if cloud is None or len(cloud.points) < 100 or not curves:
        return None
    pts = np.asarray(cloud.points, dtype=float)
    normal = _mean_skin_normal(curves)
    edge = _edge_points(_thin(pts, EDGE_VOXEL_MM), normal)
    fine = _thin(pts, SECTION_VOXEL_MM)
    tree = cKDTree(fine)
    envelopes = np.array([_envelope(fine, tree, c) for c in curves])
    return Evidence(edge, envelopes.reshape(len(curves), len(SECTION_BINS_MM)))


def _mean_skin_normal(curves: list[Curve]) -> FloatArray:
    n = np.zeros(3)
    for c in curves:
        n += c.skin_normals.sum(axis=0)
    return n / max(float(np.linalg.norm(n)), 1e-12)


def _edge_points(pts: FloatArray, normal: FloatArray) -> FloatArray:
    e1 = np.cross(normal, [1.0, 0.0, 0.0])
    if np.linalg.norm(e1) < 0.1:
        e1 = np.cross(normal, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    keep = min(EDGE_KEEP, len(pts) - 1)
    idx = []
    for a in np.linspace(0.0, 2 * np.pi, EDGE_DIRECTIONS, endpoint=False):
        proj = pts @ (np.cos(a) * e1 + np.sin(a) * e2)
        idx.append(np.argpartition(-proj, keep)[:keep])
    return pts[np.unique(np.concatenate(idx))]


def _envelope(pts: FloatArray, tree: cKDTree, curve: Curve) -> FloatArray:
    """(B,) the cross-section's upper envelope at ``SECTION_BINS_MM`` (NaN: no data)."""
    s_tab_u, s_tab_s = curve.arc_length_table()
    length = float(s_tab_s[-1])  # curve.length_mm, from the table needed below anyway
    bins = SECTION_BINS_MM
    out = np.full(len(bins), np.nan)
    if length <= 2 * END_MM:
        return out
    n = int(min(MAX_STATIONS, max(2, length // STATION_MM)))
    s = np.linspace(END_MM, length - END_MM, n)
    u = np.interp(s, s_tab_s, s_tab_u)
    p = curve.evaluate(u)
    t = curve.evaluate(u, 1)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    skin, wall = curve.normals_at(u)
    inward = -(wall - np.sum(wall * skin, 1)[:, None] * skin - np.sum(wall * t, 1)[:, None] * t)
    inward /= np.maximum(np.linalg.norm(inward, axis=1, keepdims=True), 1e-12)
    reach = float(bins[-1] + 0.5)
    centres = p + inward * reach / 2
    a_all, h_all = [], []
    radius = float(np.hypot(reach / 2 + 2, 60.0))
    for k in range(n):  # one station at a time: the index lists of all would be large
        q = pts[tree.query_ball_point(centres[k], radius)] - p[k]
        along = q @ t[k]
        sel = np.abs(along) <= SLAB_MM
        a_all.append(q[sel] @ inward[k])
        h_all.append(q[sel] @ skin[k])
    a, h = np.concatenate(a_all), np.concatenate(h_all)
    b = np.floor(a - (bins[0] - 0.5)).astype(np.int64)
    ok = (b >= 0) & (b < len(bins))
    b, h = b[ok], h[ok]
    order = np.lexsort((h, b))
    b, h = b[order], h[order]
    starts = np.searchsorted(b, np.arange(len(bins)))
    ends = np.searchsorted(b, np.arange(len(bins)), side="right")
    for k in range(len(bins)):
        m = ends[k] - starts[k]
        if m >= MIN_BIN:
            out[k] = h[starts[k] + min(m - 1, int(ENVELOPE_Q * m))]
    return out


def section_numbers(envelope: FloatArray) -> tuple[float, float, float]:
    """(wall_mm, flange_mm, height_mm) of an envelope at ``SECTION_BINS_MM`` (NaN: unknown).

    The flange ends at the first bin rising ``RISE_MM`` + ``RISE_FRACTION`` × wall
    above the wall; with no rise within the bins it is NaN (unknown: the section
    may rise beyond them).
    """
    e = np.asarray(envelope, dtype=float)
    head = e[:WALL_BINS]
    if not np.all(np.isfinite(head)):
        return (np.nan, np.nan, np.nan)
    wall = float(np.max(head))
    rise = np.flatnonzero(np.nan_to_num(e, nan=-np.inf) > wall + RISE_MM + RISE_FRACTION * wall)
    flange = float(SECTION_BINS_MM[rise[0]] - 0.5) if rise.size else np.nan
    height = float(np.nanmax(e))
    return (wall, flange, height)


def section_mismatch(found: FloatArray, design: FloatArray) -> bool:
    """True when a found section (wall, flange, height) clearly differs from a design one.

    Each number is compared where both are known, within its tolerance plus
    ``TOL_FRACTION`` of the larger value. The wall is not compared when either flange
    is shorter than ``SHORT_FLANGE_MM``: a rise that close to the seam falls into the
    wall's bins or not by a fraction of a mm of seam position (a 2 mm heel measured as
    the web's height); the flanges still tell a heel from a foot.
    """
    short = any(np.isfinite(v[1]) and v[1] < SHORT_FLANGE_MM for v in (found, design))
    for k, tol in enumerate((WALL_TOL_MM, FLANGE_TOL_MM, HEIGHT_TOL_MM)):
        if k == 0 and short:
            continue
        f, d = float(found[k]), float(design[k])
        if np.isfinite(f) and np.isfinite(d) and abs(f - d) > tol + TOL_FRACTION * max(f, d):
            return True
    return False


def envelope_of_outline(vw: FloatArray, end: int) -> FloatArray:
    """The upper envelope at ``SECTION_BINS_MM`` of a cross-section outline (K, 2) of
    (lateral, height) vertices, seen from its ``end`` (0: first vertex, -1: last),
    inward across the stringer; 0 (the skin) where the outline does not reach."""
    v0 = float(vw[end, 0])
    inward = 1.0 if float(vw[-1 - end, 0]) > v0 else -1.0
    a = (vw[:, 0] - v0) * inward
    w = vw[:, 1]
    out = np.zeros(len(SECTION_BINS_MM))
    for k, c in enumerate(SECTION_BINS_MM):
        lo, hi = c - 0.5, c + 0.5
        best = 0.0
        for i in range(len(a) - 1):
            a0, a1 = sorted((a[i], a[i + 1]))
            if a1 < lo or a0 >= hi:  # bins are [lo, hi), as the cloud's
                continue
            if a1 - a0 < 1e-9:
                best = max(best, w[i], w[i + 1])
                continue
            ts = np.clip((np.array([lo, hi]) - a[i]) / (a[i + 1] - a[i]), 0.0, 1.0)
            best = max(best, float(np.max(w[i] + ts * (w[i + 1] - w[i]))))
        out[k] = best
    return out


# ---------------------------------------------------------------- judging a placement

#: A placement is contradicted by the skin's extent when at least ``EDGE_MIN_POINTS``
#: scanned edge points lie more than ``EDGE_MM`` beyond the design's outline (the
#: deformation, ≤ 5 mm, and the edge's noise stay well inside it; a one-pitch shift
#: puts a pitch of scanned skin outside).
EDGE_MM = 15.0
EDGE_MIN_POINTS = 20
#: ... and by the sections when found seams with a section unlike their design seam's
#: make up at least ``SECTION_FRACTION`` of the compared length and ``SECTION_MIN_MM``.
SECTION_FRACTION = 0.25
SECTION_MIN_MM = 50.0


@dataclass(frozen=True)
class Design:
    """The design's evidence: outline (K, 3) part frame or None; sections (S, 3) per
    design seam (wall_mm, flange_mm, height_mm), NaN where unknown."""

    outline: FloatArray | None
    sections: FloatArray

    @property
    def usable(self) -> bool:
        return self.outline is not None or bool(np.isfinite(self.sections).any())

    def as_found(self) -> Evidence:
        """The design as if scanned: its outline's vertices, its seams' sections."""
        edge = self.outline if self.outline is not None else np.zeros((0, 3))
        return Evidence(edge, np.zeros((len(self.sections), 0)), self.sections)


def design_of(layout: NominalLayout) -> Design | None:
    """The layout's evidence (``NominalLayout.outline``, the seams' sections), or None."""
    sec = np.array([[s.wall_mm, s.flange_mm, s.height_mm] for s in layout.seams], dtype=float)
    design = Design(layout.outline, sec.reshape(-1, 3))
    return design if design.usable else None


@dataclass(frozen=True)
class Verdict:
    """What the cloud says of one placement (see ``judge``)."""

    edge_beyond: int
    edge_max_mm: float
    section_mm: float
    compared_mm: float

    @property
    def by_edge(self) -> bool:
        """Enough scanned edge points lie beyond the outline."""
        return self.edge_beyond >= EDGE_MIN_POINTS

    @property
    def by_section(self) -> bool:
        """Enough found length has a section unlike its design seam's."""
        return self.section_mm >= max(SECTION_MIN_MM, SECTION_FRACTION * self.compared_mm)

    @property
    def contradicted(self) -> bool:
        return self.by_edge or self.by_section

    def text(self) -> str:
        parts = []
        if self.by_edge:
            parts.append(
                f"{self.edge_beyond} scanned edge points beyond the design's skin outline "
                f"(up to {self.edge_max_mm:.0f} mm)"
            )
        if self.by_section:
            parts.append(
                f"{self.section_mm:.0f} of {self.compared_mm:.0f} mm of found seams with a "
                "cross-section unlike their design seam's"
            )
        return " and ".join(parts) if parts else "nothing against it"


def unlike(found: Evidence, design: Design) -> NDArray[np.bool_]:
    """(C, S) bool: found curve i's section clearly differs from design seam j's."""
    fs, ds = found.sections, design.sections
    return np.array([[section_mismatch(f, d) for d in ds] for f in fs], dtype=bool).reshape(
        len(fs), len(ds)
    )


def judge(
    part_from_scan: FloatArray,
    assignment: tuple[int, ...],
    lengths: FloatArray,
    found: Evidence,
    design: Design,
) -> Verdict:
    """The cloud's verdict on a placement: edge points beyond the outline, found length
    whose section differs from its assigned design seam's (``section_mismatch``).

    ``lengths`` (C,): each found curve's length, mm.
    """
    beyond, worst = 0, 0.0
    if design.outline is not None and len(found.edge_points):
        excess = outside_mm(found.moved(part_from_scan), design.outline)
        beyond = int(np.sum(excess > EDGE_MM))
        worst = float(max(0.0, excess.max()))
    bad = compared = 0.0
    fs = found.sections
    for i, j in enumerate(assignment):
        if j < 0 or i >= len(fs):
            continue
        both = np.isfinite(fs[i]) & np.isfinite(design.sections[j])
        if not both.any():
            continue
        compared += float(lengths[i])
        if section_mismatch(fs[i], design.sections[j]):
            bad += float(lengths[i])
    return Verdict(beyond, worst, bad, compared)


def outside_mm(points: FloatArray, outline: FloatArray) -> FloatArray:
    """(N,) signed distance (mm) of ``points`` outside the closed ``outline`` polygon,
    both projected on the outline's plane (its least-variance direction is the normal);
    negative inside."""
    centre = outline.mean(axis=0)
    _, _, vt = np.linalg.svd(outline - centre, full_matrices=False)
    basis = vt[:2].T
    poly = (outline - centre) @ basis
    q = (points - centre) @ basis
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(
        np.einsum("nkd,kd->nk", q[:, None, :] - a[None], ab)
        / np.maximum(np.sum(ab * ab, 1), 1e-12),
        0.0,
        1.0,
    )
    foot = a[None] + t[..., None] * ab[None]
    dist = np.linalg.norm(q[:, None, :] - foot, axis=2).min(axis=1)
    ya, yb = a[None, :, 1], b[None, :, 1]
    cross = (ya > q[:, None, 1]) != (yb > q[:, None, 1])
    xint = a[None, :, 0] + (q[:, None, 1] - ya) * ab[None, :, 0] / np.where(
        yb - ya == 0, 1e-12, yb - ya
    )
    inside = (np.sum(cross & (q[:, None, 0] < xint), axis=1) % 2) == 1
    return np.where(inside, -dist, dist)
