"""Automatic placement of the design (``tracker_from_part: auto``), with no initial guess.

Method:

1. Axes. The dominant seam direction d (principal axis of the seams' unit tangents)
   and the skin normal n (mean skin normal, made normal to d) of the found seams and
   of the nominal ones. Found skin normals point into the air, so the found n has a
   sign; the nominal n has one when the file gives normals, else it is the design
   points' least-variance direction across d, sign unknown.
2. Rotations. Every proper rotation taking the nominal (±d, ±n) onto the found
   (d, n): 2 with nominal normals, 4 without.
3. Offsets. Per rotation, 1-D votes: the cross-seam offset from the seams' mean
   cross positions (every pairing of a found with a nominal seam is a candidate,
   scored by the found length it brings within the gate), the along-seam offset
   from the seams' ends, the height from the paired seams' mean heights. The best
   ``PEAKS`` cross offsets become hypotheses.
4. Assignment. A placement assigns every found curve to the nominal seam holding
   at least ``MIN_MATCHED`` of its length within ``match_mm`` (with nominal normals,
   only vertices whose skin and wall normals agree within 60° count); curves
   overlapping on one seam are re-assigned one to one (``assign_curves``).
5. Refinement. The most promising hypotheses are refined by ICP on those
   assignments: each curve's samples to their nearest points on its seam, weighted
   Kabsch (skin normals fix the roll about a lone seam); ``EARLY_ITERATIONS`` for
   all, to convergence for the best ``MAX_REFINED`` distinct assignments.
6. Choice. Cost of a placement: the mean over all found length of min(distance,
   match_mm)² — matched length and RMS in one number (a found seam left over costs
   match_mm², and so does one whose kind or measured cross-section contradicts its
   seam's, ``_assign``). The lowest cost wins.
7. Ambiguity. The runner-up (lowest cost among placements assigning some found
   seam to another nominal seam) is nearly as good when its extra cost is within
   the budget of raising the best's matched RMS r to 1.3 r + 0.5 mm
   (``_assign.budget_mm2``), or when it is plausible on its own (``plausible``: as much
   found length matched at an RMS a deformed panel leaves): no placement then, and a
   reason saying what the rival is (a turn, a shift; whether the design maps onto
   itself) and what would settle it.
8. The panel's word (``_evidence``), when the design file gives a skin outline or
   seam cross-sections and the cloud was measured, before steps 6 and 7: the refined
   placements the cloud contradicts are dropped — scanned skin beyond the design's
   outline (a one-pitch shift), found seams whose cross-section is unlike their
   design seam's (a 180° turn puts a toe where the design has a heel). Steps 6 and 7
   then choose among the rest as before. None left: refused (the scan contradicts
   every placement the seams allow). A contradicted placement is dropped even when it
   fits the seams best by more than step 7's budget: with an extra stringer like the
   designed ones, a one-pitch shift can fit the found seams better than the truth
   (which a bowed stringer costs more), and only the skin's edge says it is wrong.
   In the nominal benchmark's 180 panels the true placement was never contradicted
   (its scanned edge at most 4.6 mm beyond the outline, threshold 15 mm).

Why the budget: the panel is deformed (bow, sag, twist up to ~5 mm) and stringers
may be built a few mm off, so the right placement leaves an RMS of 1–3 mm. A
rival within that budget could be the right one on another panel; refusing it
costs a fixture placement, accepting it could seal the wrong seam under the wrong
name. What cannot be told apart at all: a design that maps onto itself (evenly
spaced, identical, full-length stringers turned 180°), and a missing end stringer
(or an extra one) in an evenly spaced layout (a shift by one pitch).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from gluekit_plugins.nominal._assign import (
    Fit,
    budget_mm2,
    compatible,
    evaluate,
    fit_projection,
)
from gluekit_plugins.nominal._evidence import Design, Evidence, judge, unlike
from gluekit_plugins.nominal._geometry import (
    FloatArray,
    Polylines,
    Samples,
    kabsch,
    rotation_angle_axis,
    thin,
)
from gluekit_plugins.nominal._hypotheses import axes, initial

NORMAL_MM = 10.0
DIR_WEIGHT_MM2 = 100.0
MAX_HYPOTHESES = 12
MAX_REFINED = 6
EARLY_ITERATIONS = 4
CONVERGED_MM = 0.005
CONVERGED_RAD = 2e-6
ICP_ITERATIONS = 40
POLISH_ITERATIONS = 8
SYMMETRY_MM = 1.0
MIN_PLACED = 0.3  # of the found or the design length, whichever is less
SYMMETRY_FRACTION = 0.95
PLAUSIBLE_FRACTION = 0.98
PLAUSIBLE_RMS_MM = 4.0
SETTLE = (
    "give tracker_from_part (the fixture's placement, e.g. from tooling balls) in the "
    "recipe's nominal section or the cell"
)


@dataclass(frozen=True)
class Placement:
    """The outcome: a fit, or None and the reason in plain words."""

    fit: Fit | None
    reason: str = ""
    metrics: dict[str, float] = field(default_factory=dict)


def place(
    found: Samples,
    fine: Samples,
    nominal: Polylines,
    gate_mm: float,
    curve_ids: list[str],
    seam_ids: list[str],
    evidence: tuple[Evidence, Design] | None = None,
) -> Placement:
    """Place the design: hypotheses on ``found`` (coarse samples), polish on ``fine``.

    ``curve_ids`` name the found curves (``Samples.curve`` indexes them),
    ``seam_ids`` the nominal polylines; both only for the messages. ``evidence``:
    the cloud's (scan frame, per found curve) and the design's (step 8).
    """
    n_curves = len(curve_ids)
    if len(found.points) == 0:
        return Placement(None, "auto placement impossible: no seams were found")
    fd, fn, f_flat = axes(found.points, found.curve, found.weight, found.skin)
    nd, nn, n_flat = axes(nominal.points, nominal.seam, nominal.weights(), nominal.skin)
    if n_flat and nominal.skin is None:
        return Placement(
            None,
            "auto placement impossible: the design's seams lie on one line and "
            f"the file gives no normals, so the roll about it is unknown; {SETTLE}",
        )
    if f_flat and nominal.skin is None:
        return Placement(
            None,
            "auto placement impossible: the found seams lie on one line and the "
            "nominal file gives no normals to fix the roll about it; add skin_n*/wall_n* "
            f"columns or {SETTLE}",
        )
    axes_f = np.column_stack([fd, fn, np.cross(fd, fn)])
    axes_n = np.column_stack([nd, nn, np.cross(nd, nn)])
    signs = [(1, 1), (-1, 1)] + ([] if nominal.skin is not None else [(1, -1), (-1, -1)])
    starts = []
    for s1, s2 in signs:
        rot = axes_n @ np.diag([s1, s2, s1 * s2]) @ axes_f.T
        starts += initial(found, nominal, rot, axes_n, gate_mm, n_curves)
    first = [evaluate(found, nominal, m, gate_mm, n_curves) for m in starts]
    top = _promising(first)
    early = [
        _icp(found, nominal, f.part_from_scan, gate_mm, n_curves, EARLY_ITERATIONS) for f in top
    ]
    kept = _distinct(early)
    fits = [_icp(found, nominal, f.part_from_scan, gate_mm, n_curves, ICP_ITERATIONS) for f in kept]
    metrics = {"hypotheses": float(len(starts)), "refined": float(len(kept))}
    if evidence is not None and fits:
        lengths = np.bincount(found.curve, found.weight, minlength=n_curves)
        fits, refusal = _uncontradicted(fits, lengths, evidence, metrics)
        if refusal:
            return Placement(None, f"{refusal}; {SETTLE}", metrics)
    best, rival = _choose(fits)
    if best is not None:
        metrics["best_rms_mm"] = best.rms_mm
        metrics["best_cost_mm2"] = best.cost_mm2
    if rival is not None:
        metrics["runner_up_rms_mm"] = rival.rms_mm
        metrics["runner_up_cost_mm2"] = rival.cost_mm2
    total = float(found.weight.sum())
    need = MIN_PLACED * min(total, float(nominal.lengths.sum()))
    if best is None or best.matched_mm < need:
        got = 0.0 if best is None else best.matched_mm
        return Placement(
            None,
            f"auto placement failed: at best {got:.0f} of {total:.0f} mm of found seams lie "
            f"within match_mm of the design ({nominal.lengths.sum():.0f} mm); {SETTLE}",
            metrics,
        )
    if rival is not None and nearly_as_good(best, rival):
        text = _ambiguity(best, rival, axes_n, nominal, curve_ids, seam_ids)
        return Placement(None, text, metrics)
    final = _icp(fine, nominal, best.part_from_scan, gate_mm, n_curves, POLISH_ITERATIONS)
    if final.assignment != best.assignment:  # the polish must not change what was chosen
        final = evaluate(fine, nominal, best.part_from_scan, gate_mm, n_curves)
    metrics["rms_mm"] = final.rms_mm
    return Placement(final, "", metrics)


def _uncontradicted(
    fits: list[Fit],
    lengths: np.ndarray,
    evidence: tuple[Evidence, Design],
    metrics: dict[str, float],
) -> tuple[list[Fit], str]:
    """Step 8: the refined placements the cloud does not contradict, or a refusal."""
    found, design = evidence
    verdicts = [judge(f.part_from_scan, f.assignment, lengths, found, design) for f in fits]
    ok = [f for f, v in zip(fits, verdicts, strict=True) if not v.contradicted]
    metrics["evidence_rejected"] = float(len(fits) - len(ok))
    if ok:
        return ok, ""
    best = int(np.argmin([f.cost_mm2 for f in fits]))
    return (
        [],
        "auto placement refused: the scan contradicts every placement the found seams "
        f"allow (the best: {verdicts[best].text()})",
    )


def design_symmetry(
    nominal: Polylines, seam_ids: list[str], gate_mm: float, design: Design | None = None
) -> str:
    """The reason every auto placement of this design would be refused, or "".

    The design placed against itself: if another placement with other names fits
    as well, no scan can tell the seams apart (``place``'s "design is symmetric");
    with the design's outline and sections (``design``) as its own scan's evidence,
    a placement they contradict does not count.
    """
    n = len(nominal.points)
    skin = nominal.skin
    if skin is None:
        skin = np.tile(axes(nominal.points, nominal.seam, nominal.weights(), None)[1], (n, 1))
    wall = nominal.wall if nominal.wall is not None else np.zeros((n, 3))
    own = Samples(
        nominal.points, nominal.seam, nominal.s, nominal.weights(), skin, wall, _own_kinds(nominal)
    )
    evidence = None if design is None else (design.as_found(), design)
    if evidence is not None:
        own = replace(own, unlike=unlike(*evidence))
    coarse = thin(own, max(1, n // 1000))
    reason = place(coarse, own, nominal, gate_mm, seam_ids, seam_ids, evidence).reason
    return reason if "design is symmetric" in reason else ""


def _own_kinds(nominal: Polylines) -> np.ndarray:
    """(P,) the kind code of each design vertex's seam."""
    return nominal.kinds[nominal.seam]


def _promising(first: list[Fit]) -> list[Fit]:
    """Hypotheses worth refining: the ``MAX_HYPOTHESES`` lowest costs."""
    return sorted(first, key=lambda f: f.cost_mm2)[:MAX_HYPOTHESES]


def _icp(
    found: Samples,
    nominal: Polylines,
    m0: FloatArray,
    gate_mm: float,
    n_curves: int,
    iterations: int,
) -> Fit:
    """Trimmed ICP from ``m0`` (part_from_scan): samples to the nominal polylines.

    Returns the Fit of the last placement projected (converged: the last step moved
    less than ``CONVERGED_MM`` and turned less than ``CONVERGED_RAD``).
    """
    m = m0.copy()
    fit = None
    for _ in range(iterations):
        moved = found.moved(m)
        pr = nominal.project(moved.points, moved.skin, moved.wall)
        fit, foot = fit_projection(found, nominal, moved, pr, m, gate_mm, n_curves)
        ok = np.isfinite(foot[:, 0])
        if ok.sum() < 3:
            break
        dirs = (
            (moved.skin[ok], nominal.skin[pr.vertex[ok]])
            if nominal.skin is not None
            else (None, None)
        )
        step = kabsch(moved.points[ok], foot[ok], found.weight[ok], *dirs, DIR_WEIGHT_MM2)
        m = step @ m
        angle, _ = rotation_angle_axis(step[:3, :3])
        if np.linalg.norm(step[:3, 3]) < CONVERGED_MM and angle < CONVERGED_RAD:
            break
    return fit if fit is not None else evaluate(found, nominal, m, gate_mm, n_curves)


def _distinct(fits: list[Fit]) -> list[Fit]:
    """One fit per assignment (the lowest cost), those within a wide band of the best.

    The band (3 × best + 10 mm²) is wide: these fits have had only
    ``EARLY_ITERATIONS``.
    """
    by: dict[tuple[int, ...], Fit] = {}
    for f in fits:
        if f.assignment not in by or f.cost_mm2 < by[f.assignment].cost_mm2:
            by[f.assignment] = f
    low = min((f.cost_mm2 for f in fits), default=0.0)
    keep = [f for f in by.values() if f.cost_mm2 <= 3.0 * low + 10.0]
    return sorted(keep, key=lambda f: f.cost_mm2)[:MAX_REFINED]


def _choose(fits: list[Fit]) -> tuple[Fit | None, Fit | None]:
    """The lowest-cost fit and the runner-up: the lowest-cost one with another assignment."""
    if not fits:
        return None, None
    best = min(fits, key=lambda f: f.cost_mm2)
    others = [f for f in fits if _conflict(f.assignment, best.assignment)]
    return best, min(others, key=lambda f: f.cost_mm2) if others else None


def nearly_as_good(best: Fit, other: Fit | None) -> bool:
    """The runner-up's extra cost is within the deformation budget of the best's RMS,
    or it is a plausible layout on its own (``plausible``).

    The budget (``_assign.budget_mm2``) is what raising the best's matched RMS r to
    1.3 r + 0.5 mm would add: unmatched length (an extra stringer, a missing one) costs
    the same in every placement and does not widen it.
    """
    if other is None:
        return False
    return within_budget(best, other) or plausible(best, other)


def within_budget(best: Fit, other: Fit) -> bool:
    """``other``'s extra cost over ``best`` is within the deformation budget of the best's
    RMS (``_assign.budget_mm2``)."""
    return other.cost_mm2 - best.cost_mm2 <= budget_mm2(best.rms_mm)


def plausible(best: Fit, other: Fit) -> bool:
    """``other`` matches as much found length as ``best`` (within ``PLAUSIBLE_FRACTION``,
    kind and section mismatches not counted) at an RMS a deformed panel can leave
    (``PLAUSIBLE_RMS_MM``): then it could be the truth however much better ``best``
    fits. Why: a stringer bowed 5 mm costs the right placement an RMS of ~3 mm; with
    an extra stringer like the designed ones, a one-pitch shift that leaves the bowed
    one over fits better than the truth by more than the budget.
    """
    mine = best.matched_mm - best.kind_mismatch_mm
    theirs = other.matched_mm - other.kind_mismatch_mm
    return theirs >= PLAUSIBLE_FRACTION * mine and other.rms_mm <= PLAUSIBLE_RMS_MM


def _conflict(a: tuple[int, ...], b: tuple[int, ...]) -> bool:
    """The two assignments name the found seams differently: a curve on another design
    seam, or a design seam taken by other curves (none in common)."""
    if any(x >= 0 and y >= 0 and x != y for x, y in zip(a, b, strict=True)):
        return True
    for j in set(a) & set(b) - {-1}:
        if not {i for i, x in enumerate(a) if x == j} & {i for i, y in enumerate(b) if y == j}:
            return True
    return False


def symmetric(nominal: Polylines, rel: FloatArray) -> bool:
    """True when the rigid ``rel`` (part → part) maps the design onto itself: at least
    ``SYMMETRY_FRACTION`` of its length within ``SYMMETRY_MM``, normals and seam kinds
    (where the file gives them) agreeing."""
    n = len(nominal.points)
    z = np.zeros((n, 3))
    own = Samples(
        nominal.points,
        nominal.seam,
        nominal.s,
        nominal.weights(),
        z if nominal.skin is None else nominal.skin,
        z if nominal.wall is None else nominal.wall,
    )
    moved = own.moved(rel)
    pr = nominal.project(moved.points, moved.skin, moved.wall)
    ok = (pr.dist <= SYMMETRY_MM) & compatible(moved, nominal, pr.vertex)
    mine, theirs = _own_kinds(nominal), nominal.kinds[pr.seam]
    ok &= (mine < 0) | (theirs < 0) | (mine == theirs)
    return float(own.weight[ok].sum()) >= SYMMETRY_FRACTION * float(own.weight.sum())


def _ambiguity(
    best: Fit,
    rival: Fit,
    axes_n: FloatArray,
    nominal: Polylines,
    curve_ids: list[str],
    seam_ids: list[str],
) -> str:
    """Plain words: what the rival placement is and what would settle it."""
    has_normals = nominal.skin is not None
    rel = best.part_from_scan @ np.linalg.inv(rival.part_from_scan)
    angle, axis = rotation_angle_axis(rel[:3, :3])
    names = ("the seam direction", "the skin normal", "the cross-seam direction")
    if angle > np.pi / 2:
        what = (
            f"turned {np.degrees(angle):.0f}° about {names[int(np.argmax(np.abs(axis @ axes_n)))]}"
        )
    else:
        t = axes_n.T @ rel[:3, 3]
        what = (
            f"shifted {abs(t[2]):.1f} mm across the seams"
            if abs(t[2]) >= abs(t[0])
            else f"shifted {abs(t[0]):.1f} mm along the seams"
        )
    hint = SETTLE
    flips = float(rel[:3, :3] @ axes_n[:, 1] @ axes_n[:, 1]) < 0
    if flips and not has_normals:
        hint += ", or skin and wall normals in the nominal file"
    if np.all(nominal.kinds < 0):
        hint += "; seam kinds (a kind column, web or step) in the nominal file may also tell"
    example = _example(best.assignment, rival.assignment, curve_ids, seam_ids)
    how = (
        "nearly as well"
        if within_budget(best, rival)
        else f"within what deformation leaves (as much matched, RMS <= {PLAUSIBLE_RMS_MM:g} mm)"
    )
    if symmetric(nominal, rel):
        return (
            f"auto placement ambiguous: the design is symmetric: {what} it is the same layout "
            f"with other seam names ({example}), so no scan can tell them apart: {hint}"
        )
    return (
        f"auto placement ambiguous: the design {what} fits the found seams {how} "
        f"(RMS {rival.rms_mm:.2f} vs {best.rms_mm:.2f} mm, {rival.matched_mm:.0f} vs "
        f"{best.matched_mm:.0f} mm matched) but names them differently ({example}); the found "
        f"seams cannot tell these apart: {hint}"
    )


def _example(
    a: tuple[int, ...], b: tuple[int, ...], curve_ids: list[str], seam_ids: list[str]
) -> str:
    """One difference of two conflicting assignments (``_conflict``), in words."""
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        if x >= 0 and y >= 0 and x != y:
            return f"found {curve_ids[i]} is {seam_ids[x]} or {seam_ids[y]}"
    j = next(j for j in sorted(set(a) & set(b) - {-1}))
    mine = [curve_ids[i] for i, x in enumerate(a) if x == j and b[i] != j]
    theirs = [curve_ids[i] for i, y in enumerate(b) if y == j and a[i] != j]
    return f"{seam_ids[j]} is found {', '.join(mine)} or {', '.join(theirs)}"
