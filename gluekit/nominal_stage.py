"""The recipe's ``nominal:`` stage in the run: compare, look again, re-match, name.

Runs in ``pipeline.front`` after fitting and before naming and acceptance:

1. the nominal plugin (kind ``nominal``, ``run(curves, params, ctx) -> NominalReport``)
   compares the fitted seams (scan frame) with the design; it may read the filtered
   cloud from ``ctx.cloud`` (set once the filters have run, as for the checks):
   ``nominal.layout`` measures there what the seams do not carry (the skin's extent,
   each seam's cross-section) to settle an auto placement the seams leave in doubt;
2. where a design seam is missing or partly covered (``NominalReport.expected``) and
   the recipe's extractor has a second look (``extras["second_look"](cloud, params,
   ctx, expected) -> list[SeamPoints]``), the extractor searches there again; its
   seams (ids ``look-<expected id>``) are fitted with the recipe's fitter, added to
   the run's seams and curves, and the plugin runs once more on all of them (its
   first run's messages are dropped, the second's kept). A second-look piece the
   re-match puts on no design seam is dropped (found with relaxed thresholds where
   the design wants nothing: never sealed) and the plugin runs once more. A design
   seam any of whose found seams came from the second look is flagged ``second_look``;
3. naming (``nominal_names``): a found seam assigned to a design seam takes that
   seam's id (``<id>-p1``, ``-p2`` … along it for several pieces), datum
   ``nominal``; the others keep the datum rule's names (``gluekit.naming``),
   suffixed ``-2`` … where one would repeat a design id. The report is renamed with
   them (``renamed_report``), its reasons too, so every id in result.json is one of
   the seams' final ids.

The report's ``reasons`` hold the scan (``orchestrator._status``) next to the
acceptance's, and are listed as ``nominal`` warnings when the stage ends.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from gluekit.geometry.polyline import arc_length_mm
from gluekit.naming import Naming
from gluekit.plugin import Message
from gluekit.types import Curve, ExpectedSeam, NominalReport, SeamPoints

#: A second look's seam is cut to the uncovered stretches and this much beyond, mm.
LOOK_OVERLAP_MM = 1.0
#: ... and used when it adds at least this much (mm) and these many points.
LOOK_MIN_NEW_MM = 3.0
LOOK_MIN_POINTS = 5
#: Prefix of the ids the second look's seams get before naming.
LOOK_PREFIX = "look-"
#: Provisional found-seam ids while the plugin runs (``@f1``, ``@f2``, …).
TOKEN = "@f"
_TOKEN_RE = re.compile(rf"{re.escape(TOKEN)}\d+(?!\d)")


@dataclass(frozen=True)
class Compared:
    """The nominal stage's report before naming, in provisional ids.

    The plugin sees every curve as ``@f1``, ``@f2`` … (``token_of``: curve id →
    token), so that its report and sentences never mix a found seam's id with a
    design id spelt alike (the extractor and a simulated design both say
    ``s00-left-step``); naming turns the tokens into the final names.
    """

    report: NominalReport
    token_of: dict[str, str]
    messages: tuple[int, int]


def run_nominal(run: Any, curves: list[Curve]) -> tuple[list[Curve], Compared | None]:
    """Run the recipe's nominal stage (and the second look): (curves to name, report)."""
    spec, ctx = run.recipe.nominal, run.ctx
    if spec is None:
        return curves, None
    token_of = {c.seam_id: f"{TOKEN}{k}" for k, c in enumerate(curves, start=1)}
    first = len(ctx.messages)
    report = run.stage("nominal", spec, lambda f, p: f(_tokens(curves, token_of), p, ctx))
    said = (first, len(ctx.messages))
    looked = _second_look(run, report, said) if report.expected else []
    if looked:
        curves = [*curves, *looked]
        for c in looked:
            token_of[c.seam_id] = f"{TOKEN}{len(token_of) + 1}"
        report, said = _rematch(run, curves, token_of)
        stray = {c.seam_id for c in looked if token_of[c.seam_id] not in report.assignment}
        if stray:  # found with relaxed thresholds and on no design seam: never sealed
            ctx.messages.append(
                Message("info", "second_look", f"{len(stray)} piece(s) on no design seam: not used")
            )
            del ctx.messages[said[0] : said[1]]
            looked = [c for c in looked if c.seam_id not in stray]
            curves = [c for c in curves if c.seam_id not in stray]
            run.state.seams = [s for s in run.state.seams if s.id not in stray]
            report, said = _rematch(run, curves, token_of)
        ids = {token_of[c.seam_id] for c in looked}
        seams = tuple(replace(s, second_look=bool(ids & set(s.found))) for s in report.seams)
        report = replace(report, seams=seams)
    return curves, Compared(report, token_of, said)


def _rematch(
    run: Any, curves: list[Curve], token_of: dict[str, str]
) -> tuple[NominalReport, tuple[int, int]]:
    """The plugin once more, on every curve: (report, the range of its messages)."""
    spec, ctx = run.recipe.nominal, run.ctx
    first, mine = len(ctx.messages), _tokens(curves, token_of)
    report = run.stage("nominal[rematch]", spec, lambda f, p: f(mine, p, ctx))
    return report, (first, len(ctx.messages))


def _tokens(curves: list[Curve], token_of: dict[str, str]) -> list[Curve]:
    return [replace(c, seam_id=token_of[c.seam_id]) for c in curves]


def _second_look(run: Any, report: NominalReport, said: tuple[int, int]) -> list[Curve]:
    """The extractor's second look around ``report.expected``, fitted; [] when none.

    ``said``: the first nominal run's messages (``ctx.messages[a:b]``), dropped when
    the plugin will run again.
    """
    r, st, ctx = run.recipe, run.state, run.ctx
    if r.extract is None or r.fit is None or st.cloud is None:
        return []
    look = run.registry.get(r.extract.kind, r.extract.plugin).extras.get("second_look")
    if not callable(look):
        ctx.messages.append(
            Message(
                "info",
                "nominal",
                f"extractor {r.extract.plugin!r} has no second look: missing design seams "
                "were not searched again",
            )
        )
        return []
    expected = list(report.expected)
    found = run.stage("second_look", r.extract, lambda _f, p: look(st.cloud, p, ctx, expected))
    if not found:
        return []
    del ctx.messages[said[0] : said[1]]  # the re-match says them again
    taken = {s.id for s in st.seams}
    found = [t for s in found if (t := _trim(s, expected, ctx)) is not None]
    found = [replace(s, id=_unique(f"{LOOK_PREFIX}{s.id}", taken)) for s in found]
    if not found:
        return []
    fitted = run.stage("fit[second_look]", r.fit, lambda f, p: [f(s, p, ctx) for s in found])
    st.seams = [*st.seams, *found]
    return list(fitted or [])


def _trim(seam: SeamPoints, expected: list[ExpectedSeam], ctx: Any) -> SeamPoints | None:
    """``seam`` cut to the uncovered stretches of its expected seam (± ``LOOK_OVERLAP_MM``).

    The second look searches a margin beyond each uncovered stretch, so what it finds
    overlaps the seams already found there: kept whole, that stretch would be sealed
    twice. None (and an info message) when less than ``LOOK_MIN_NEW_MM`` is new.
    """
    exp = next((e for e in expected if seam.id == e.id or seam.id.startswith(f"{e.id}-p")), None)
    if exp is None or len(exp.points) < 2 or len(seam.points) < 2:
        return seam
    near = cKDTree(exp.points).query(seam.points)[1]
    s = exp.s_mm[near]
    gaps = np.asarray(exp.uncovered_s_mm).reshape(-1, 2)
    keep = np.zeros(len(s), dtype=bool)
    for a, b in gaps:
        keep |= (s >= a - LOOK_OVERLAP_MM) & (s <= b + LOOK_OVERLAP_MM)
    idx = np.flatnonzero(keep)
    new = float(
        sum(np.ptp(s[(s >= a) & (s <= b)]) if np.any((s >= a) & (s <= b)) else 0.0 for a, b in gaps)
    )
    if len(idx) < LOOK_MIN_POINTS or new < LOOK_MIN_NEW_MM:
        ctx.messages.append(
            Message("info", "second_look", f"second look on {exp.id}: nothing new, not used")
        )
        return None
    i, j = int(idx[0]), int(idx[-1]) + 1
    arc = arc_length_mm(seam.points)
    s0, s1 = arc[i], arc[j - 1]
    g = np.asarray(seam.gaps_mm).reshape(-1, 2)
    g = np.clip(g[(g[:, 1] > s0) & (g[:, 0] < s1)], s0, s1) - s0
    return replace(
        seam,
        points=seam.points[i:j],
        skin_normals=seam.skin_normals[i:j],
        wall_normals=seam.wall_normals[i:j],
        gaps_mm=g,
    )


def _unique(name: str, taken: set[str]) -> str:
    out, i = name, 2
    while out in taken:
        out, i = f"{name}-{i}", i + 1
    taken.add(out)
    return out


def name_compared(run: Any, datum: Naming, done: Compared, curves: list[Curve]) -> Naming:
    """The scan's naming with the design's ids; ``run.state.nominal`` in final names.

    The report, its reasons and the nominal stage's messages get the final names.
    """
    naming = nominal_names(datum, done, curves)
    final = {tok: naming.renamed.get(cid, cid) for cid, tok in done.token_of.items()}
    run.state.nominal = renamed_report(done.report, final)
    a, b = done.messages
    for k in range(a, min(b, len(run.ctx.messages))):
        m = run.ctx.messages[k]
        run.ctx.messages[k] = replace(m, text=_retext(m.text, final))
    return naming


def nominal_names(datum: Naming, done: Compared, curves: list[Curve]) -> Naming:
    """Names from the design for the assigned seams, the datum rule's for the rest.

    ``datum`` is ``gluekit.naming.datum_names`` of the same curves (extractor ids →
    names). Without a placement (refused) the datum names stand.
    """
    report = done.report
    if report.tracker_from_part is None:
        return datum
    curve_of = {done.token_of[c.seam_id]: c for c in curves}
    renamed: dict[str, str] = {}
    for seam in report.seams:
        pieces = [curve_of[f] for f in seam.found if f in curve_of]
        if len(pieces) == 1:
            renamed[pieces[0].seam_id] = seam.id
            continue
        order = sorted(pieces, key=lambda c: _station(c, seam.points, seam.s_mm))
        renamed.update({c.seam_id: f"{seam.id}-p{k}" for k, c in enumerate(order, start=1)})
    taken = set(renamed.values()) | {s.id for s in report.seams}
    for c in curves:
        if c.seam_id not in renamed:
            renamed[c.seam_id] = _unique(datum.renamed.get(c.seam_id, c.seam_id), taken)
    rule = (
        f"Seams matched to the design take their nominal seam's id "
        f"({Path(report.file).name}; several pieces of one seam end in -p1, -p2, … along "
        f"it). The others: {datum.rule}"
    )
    return Naming("nominal", rule, renamed)


def _station(c: Curve, points: np.ndarray, s_mm: np.ndarray) -> float:
    """Arc length along the design seam nearest the curve's ends (the lesser), mm."""
    if len(points) == 0:
        return 0.0
    ends = c.evaluate(np.array([0.0, 1.0]))
    return min(float(s_mm[np.argmin(np.linalg.norm(points - p, axis=1))]) for p in ends)


def _retext(text: str, final: dict[str, str]) -> str:
    """``text`` with every provisional token replaced by its final name."""
    return _TOKEN_RE.sub(lambda m: final.get(m.group(0), m.group(0)), text)


def renamed_report(report: NominalReport, final: dict[str, str]) -> NominalReport:
    """``report`` with the found seams' final ids (``final``: token → name)."""

    def one(i: str) -> str:
        return final.get(i, i)

    return replace(
        report,
        seams=tuple(replace(s, found=tuple(one(f) for f in s.found)) for s in report.seams),
        unexpected=tuple(one(i) for i in report.unexpected),
        assignment={one(k): v for k, v in report.assignment.items()},
        reasons=tuple(_retext(t, final) for t in report.reasons),
    )


def held_messages(report: NominalReport | None) -> list[Message]:
    """The report's hold reasons as ``nominal`` warnings (the log and result messages)."""
    return [] if report is None else [Message("warning", "nominal", why) for why in report.reasons]
