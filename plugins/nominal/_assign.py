"""Assigning found curves to nominal seams under one placement, and its cost.

A placement (``part_from_scan``) assigns every found curve to the nominal seam holding
at least ``MIN_MATCHED`` of its length within the gate (``match_mm``); with nominal
normals only vertices whose skin and wall normals agree within 60° (``COMPAT_COS``)
count. Curves overlapping on one seam by more than ``OVERLAP_MM`` are re-assigned one
to one with the free seams near them (positions alone can put a deformed seam nearer
its neighbour's design place). Each assigned curve's samples are then measured on its
own seam only.

Seam kinds (``web``/``step``), when the design file gives them, weigh in the cost
only: a curve the extractor calls ``web`` assigned to a design ``step`` costs as if
it were unmatched. They do not change the assignment (positions decide where a
curve belongs), but they set apart placements that positions and normals alone
leave symmetric (a Z stringer's web side turned onto its foot side). Only that
direction counts: ``web`` means the extractor measured a wall of at least its
``web_height_mm`` (10 mm) standing on the skin, which a foot flange's edge (a
thickness high) never shows, while a web seen only near its foot is measured
lower and called ``step`` (3 of the ~30 web seams of the nominal benchmark's first
30 panels; no step was ever called a web).

Cross-sections (the design file's ``wall_mm``/``flange_mm``/``height_mm``, measured
from the cloud, ``Samples.unlike``) weigh the same way: a curve whose section clearly
differs from its assigned seam's costs as if unmatched. Both ways count here: in the
nominal benchmark not one of 885 found seams had a section unlike its true design
seam's (``_evidence.section_mismatch`` tolerances), while a 180° turn puts a toe's
section on a heel's seam.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gluekit_plugins.nominal._geometry import (
    KIND_CODES,
    FloatArray,
    Polylines,
    Projection,
    Samples,
)
from scipy.optimize import linear_sum_assignment

COMPAT_COS = 0.5
MIN_MATCHED = 0.5
OVERLAP_MM = 10.0
RMS_FACTOR = 1.3
RMS_MARGIN_MM = 0.5
CLOSE_MM = 10.0  # design seams this close need wall normals to be named


def budget_mm2(rms_mm: float) -> float:
    """What raising a placement's matched RMS r to ``RMS_FACTOR`` r + ``RMS_MARGIN_MM``
    adds to its mean squared distance (mm²): the room deformation leaves for doubt.

    Why: the panel is deformed (bow, sag, twist up to ~5 mm) and stringers may be
    built a few mm off, so the right answer leaves an RMS of 1–3 mm; an alternative
    within this budget could be the right one on another panel.
    """
    r = rms_mm if np.isfinite(rms_mm) else 0.0
    return (RMS_FACTOR * r + RMS_MARGIN_MM) ** 2 - r**2


@dataclass(frozen=True)
class Fit:
    """One placement and what it makes of the found seams.

    part_from_scan : 4×4. assignment : per found curve, the nominal seam index or -1.
    matched_mm : found length assigned and within the gate. rms_mm : RMS of its distances.
    cost_mm2 : mean over all found length of min(distance, gate)², unmatched = gate²,
    and so is a found web assigned to a design step or a curve whose cross-section is
    unlike its seam's. kind_mismatch_mm : that length.
    """

    part_from_scan: FloatArray
    assignment: tuple[int, ...]
    matched_mm: float
    rms_mm: float
    cost_mm2: float
    kind_mismatch_mm: float = 0.0


def compatible(moved: Samples, nominal: Polylines, vertex: np.ndarray) -> np.ndarray:
    """(N,) bool: the samples' normals agree with their nearest vertices' (no normals: all)."""
    ok = np.ones(len(vertex), dtype=bool)
    if nominal.skin is not None:
        ok &= np.sum(moved.skin * nominal.skin[vertex], axis=1) > COMPAT_COS
    if nominal.wall is not None:
        ok &= np.sum(moved.wall * nominal.wall[vertex], axis=1) > COMPAT_COS
    return ok


def evaluate(
    found: Samples, nominal: Polylines, part_from_scan: FloatArray, gate_mm: float, n_curves: int
) -> Fit:
    """Assignment, matched length and RMS of one placement (see the module docstring)."""
    moved = found.moved(part_from_scan)
    pr = nominal.project(moved.points, moved.skin, moved.wall)
    return fit_projection(found, nominal, moved, pr, part_from_scan, gate_mm, n_curves)[0]


def fit_projection(
    found: Samples,
    nominal: Polylines,
    moved: Samples,
    pr: Projection,
    part_from_scan: FloatArray,
    gate_mm: float,
    n_curves: int,
) -> tuple[Fit, np.ndarray]:
    """The Fit of a projection, and each sample's foot on its curve's seam ((N, 3), NaN
    where not counted)."""
    ok = (pr.dist <= gate_mm) & compatible(moved, nominal, pr.vertex)
    assign, dist, foot = assign_curves(found, nominal, moved, pr, ok, gate_mm, n_curves)
    sel = np.isfinite(dist)
    w = found.weight[sel]
    matched = float(w.sum())
    sq = float(np.sum(w * dist[sel] ** 2))
    rms = float(np.sqrt(sq / matched)) if matched > 0 else np.inf
    total = float(found.weight.sum())
    other = kind_mismatch(found, nominal, assign, n_curves)[found.curve] & sel
    w_other = found.weight[other]
    mismatch = float(w_other.sum())
    sq_kind = sq - float(np.sum(w_other * dist[other] ** 2))
    cost = (sq_kind + (total - matched + mismatch) * gate_mm**2) / total if total > 0 else 0.0
    fit = Fit(part_from_scan, tuple(int(a) for a in assign), matched, rms, cost, mismatch)
    return fit, foot


def kind_mismatch(
    found: Samples, nominal: Polylines, assign: np.ndarray, n_curves: int
) -> np.ndarray:
    """(n_curves,) bool: a found ``web`` assigned to a design ``step``, or a curve whose
    cross-section is unlike its assigned seam's (module docstring)."""
    fk = found.curve_kinds(n_curves)
    nk = np.where(assign >= 0, nominal.kinds[np.maximum(assign, 0)], -1)
    out = (fk == KIND_CODES["web"]) & (nk == KIND_CODES["step"])
    if found.unlike is not None:
        rows = np.arange(n_curves)
        out |= (assign >= 0) & found.unlike[rows, np.maximum(assign, 0)]
    return out


def assign_curves(
    found: Samples,
    nominal: Polylines,
    moved: Samples,
    pr: Projection,
    ok: np.ndarray,
    gate_mm: float,
    n_curves: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each found curve's nominal seam (-1: none), each sample's distance from it and foot.

    A curve goes to the seam holding most of its matched samples, if that is at least
    ``MIN_MATCHED`` of its length. Curves on one seam must not overlap along it by more
    than ``OVERLAP_MM`` (positions alone can put a deformed seam nearer its neighbour's
    design place): overlapping curves and the free seams near them are then assigned
    one to one, minimising the summed truncated squared distance (unmatched length
    costs gate² per mm); a curve no other seam takes stays where it was (pieces of
    one seam may overlap).
    Distances are inf and feet NaN for samples not counted (outside the gate or
    nearest another seam).
    """
    held = np.zeros((n_curves, len(nominal.lengths)))
    np.add.at(held, (found.curve[ok], pr.seam[ok]), found.weight[ok])
    total = np.maximum(np.bincount(found.curve, found.weight, minlength=n_curves), 1e-9)
    assign = np.where(held.max(axis=1) >= MIN_MATCHED * total, held.argmax(axis=1), -1)
    own = ok & (pr.seam == assign[found.curve])
    dist, foot, s = np.where(own, pr.dist, np.inf), pr.foot.copy(), pr.s.copy()
    for i in np.unique(found.curve[ok & ~own & (assign[found.curve] >= 0)]):
        mine = found.curve == i  # partly nearer another seam: all of it on its own
        dist[mine], foot[mine], s[mine] = _on_seam(nominal, int(assign[i]), moved, mine, gate_mm)
    for group in _overlapping(assign, s, dist, found.curve):
        _reassign(group, assign, dist, foot, found, nominal, moved, gate_mm, total)
    foot[~np.isfinite(dist)] = np.nan
    return assign, dist, foot


def _reassign(
    group: list[int],
    assign: np.ndarray,
    dist: np.ndarray,
    foot: np.ndarray,
    found: Samples,
    nominal: Polylines,
    moved: Samples,
    gate_mm: float,
    total: np.ndarray,
) -> None:
    """One-to-one assignment of ``group`` to its seam and the free seams near it (in place)."""
    sel = np.isin(found.curve, group)
    here = int(assign[group[0]])
    seams = sorted(nominal.seams_near(moved.points[sel][::10], gate_mm) | {here})
    seams = [j for j in seams if j == here or not np.any(assign == j)]
    # each curve's summed truncated squared distance: a long curve weighs its length
    cost = np.repeat(total[group][:, None] * gate_mm**2, len(seams) + len(group), axis=1)
    options = {}
    for a, i in enumerate(group):
        mine = found.curve == i
        w = found.weight[mine]
        for b, j in enumerate(seams):
            d, f, _ = _on_seam(nominal, j, moved, mine, gate_mm)
            if float(w[np.isfinite(d)].sum()) >= MIN_MATCHED * total[i]:
                cost[a, b] = float(w @ np.minimum(d, gate_mm) ** 2)
                options[(a, b)] = (d, f)
    rows, cols = linear_sum_assignment(cost)
    home = seams.index(here)
    for a, b in zip(rows, cols, strict=True):
        i, mine = group[a], found.curve == group[a]
        if (a, b) not in options:  # no other seam takes it: overlapping pieces of one seam
            b = home
        if (a, b) in options:
            assign[i], (dist[mine], foot[mine]) = seams[b], options[(a, b)]
        else:
            assign[i], dist[mine] = -1, np.inf


def _span(s: np.ndarray, sel: np.ndarray) -> tuple[float, float]:
    """[min, max] arc length along its seam of the samples in ``sel``."""
    v = s[sel]
    return (float(v.min()), float(v.max())) if v.size else (0.0, 0.0)


def _overlap(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return min(a[1], b[1]) - max(a[0], b[0]) > OVERLAP_MM


def _overlapping(
    assign: np.ndarray, s: np.ndarray, dist: np.ndarray, curve: np.ndarray
) -> list[list[int]]:
    """Groups of curves on one seam of which some overlap along it."""
    out = []
    counts = np.bincount(assign[assign >= 0])
    for j in np.flatnonzero(counts >= 2):
        members = [int(i) for i in np.flatnonzero(assign == j)]
        spans = {i: _span(s, (curve == i) & np.isfinite(dist)) for i in members}
        if any(_overlap(spans[a], spans[b]) for a in members for b in members if a < b):
            out.append(members)
    return out


def _on_seam(
    nominal: Polylines, j: int, moved: Samples, mine: np.ndarray, gate_mm: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distances (inf outside the gate or facing away), feet and their s on seam j."""
    single = nominal.single(j)
    pts = moved.points[mine]
    pr = single.project(pts)
    sub = Samples(
        pts,
        moved.curve[mine],
        moved.s[mine],
        moved.weight[mine],
        moved.skin[mine],
        moved.wall[mine],
    )
    ok = (pr.dist <= gate_mm) & compatible(sub, nominal, pr.vertex + nominal.starts[j])
    return np.where(ok, pr.dist, np.inf), pr.foot, pr.s


@dataclass(frozen=True)
class Doubt:
    """A found curve nearly as close to another nominal seam as to its own (mm, RMS)."""

    curve: int
    seam: int
    other: int
    rms_mm: float
    other_rms_mm: float
    close: bool = False  # the two design seams are within CLOSE_MM


def doubtful(
    found: Samples, nominal: Polylines, part_from_scan: FloatArray, fit: Fit, gate_mm: float
) -> list[Doubt]:
    """Assigned curves whose next-best seam (within the gate, facing the same way) fits
    within ``budget_mm2`` of their own RMS (or the placement's, if larger), and, when
    the design gives no wall normals, curves on a seam with another within
    ``CLOSE_MM`` of it: positions alone cannot name them (a web standing on the skin
    has its two seams a thickness apart; a bow or a shift of a few mm carries one onto
    the other's design place)."""
    moved = found.moved(part_from_scan)
    close = nominal.close_pairs(CLOSE_MM) if nominal.wall is None else {}
    out = []
    for i, j in enumerate(fit.assignment):
        if j < 0:
            continue
        mine = found.curve == i
        w = found.weight[mine]
        near = nominal.seams_near(moved.points[mine][::10], gate_mm) - {j}
        own = _capped_mean_sq(nominal, j, moved, mine, gate_mm, w)
        room = budget_mm2(max(fit.rms_mm, float(np.sqrt(own))))
        for k in sorted(near | close.get(j, set())):
            other = _capped_mean_sq(nominal, k, moved, mine, gate_mm, w)
            near_seam = k in close.get(j, set())
            if other - own <= room or near_seam:
                out.append(Doubt(i, j, k, float(np.sqrt(own)), float(np.sqrt(other)), near_seam))
                break
    return out


def _capped_mean_sq(
    nominal: Polylines, j: int, moved: Samples, mine: np.ndarray, gate_mm: float, w: np.ndarray
) -> float:
    d, _, _ = _on_seam(nominal, j, moved, mine, gate_mm)
    return float(w @ np.minimum(d, gate_mm) ** 2 / w.sum())
