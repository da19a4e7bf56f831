"""``nominal.layout``: every design seam accounted for — placement, coverage, deviation.

``run(curves, params, ctx) -> NominalReport``: the found (fitted) seams, scan frame,
against the design seams of ``params.seams`` (part frame, see ``_files``):

1. Placement ``tracker_from_part`` (maps part → scan), ``gluekit.api.fixture_placement``:
   the recipe's file; ``cell``: the cell's (``ctx.calibration["tracker_from_part"]``,
   the fixture's placement; the scan is held when the cell gives none); left out: the
   cell's when it gives one, else auto — the first two ``registration: given``;
   ``auto`` (also when the cell gives one): registered from the found seams
   (``registration: auto``, ``_register``), which refuses an ambiguous layout.
2. Matching (``_match``): each found seam assigned to one nominal seam or
   unexpected; per nominal seam coverage, deviation mean/max, deviation along it.
3. Verdict: ``reasons`` (hold the scan) for a nominal seam under ``min_coverage``
   (``nominal seam ID missing: coverage 0.00 < 0.98``), one beyond
   ``max_deviation_mm``, unexpected seams when ``unexpected: hold`` (a warning
   otherwise), and a refused or failed placement.

Parameters are validated with the files: ``seams`` and a ``tracker_from_part`` file
are read when the recipe is checked, relative paths against the recipe's folder
(``model_validate(values, context={"base_dir": folder})``; the CWD without one),
and the parsed design is kept on the model (``params.layout``). Build new
parameters with ``model_validate``, not ``model_copy(update=...)``, which would
keep the old file's contents.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from gluekit_plugins.nominal._evidence import Evidence, design_of, summarize, unlike
from gluekit_plugins.nominal._files import load_layout, load_tracker_from_part, resolve
from gluekit_plugins.nominal._geometry import Polylines, sample_curves, thin
from gluekit_plugins.nominal._match import (
    FINE_MM,
    NOMINAL_MM,
    SeamMatch,
    expected,
    match,
    unplaced,
)
from gluekit_plugins.nominal._register import NORMAL_MM, design_symmetry, place
from pydantic import Field, PrivateAttr, ValidationInfo, field_validator, model_validator

from gluekit.api import (
    Curve,
    NominalLayout,
    NominalReport,
    Params,
    Plugin,
    RunContext,
    fixture_placement,
    invert_transform,
)

REGISTER_NOMINAL_MM = 4.0
COARSE_SAMPLES = 1000
POLISH_SAMPLES = 3000
EXAMPLE = Path(__file__).with_name("example.nominal.json")


class NominalParams(Params):
    """Options of the design comparison."""

    seams: str = Field(
        description="Design seams file, part frame, mm: CSV seam,x,y,z[,skin_n*,wall_n*][,kind]"
        "[,wall_mm,flange_mm,height_mm] (kind edge rows: the skin outline) or JSON; relative "
        "to the recipe's folder."
    )
    tracker_from_part: str | None = Field(
        None,
        description="The design's placement: a YAML file (kind: tracker_from_part, rigid "
        "4x4, mm: the fixture's, measured); cell (the cell's calibration.tracker_from_part, "
        "held when it gives none); auto (register the found seams to the design, even when "
        "the cell gives a placement); left out: the cell's when it gives one, else auto.",
    )
    match_mm: float = Field(
        15.0, gt=0.0, le=200.0, description="A found seam belongs to a nominal one within this."
    )
    min_coverage: float = Field(
        0.98, ge=0.0, le=1.0, description="Fraction of each nominal seam's length to be found."
    )
    max_deviation_mm: float | None = Field(
        None, gt=0.0, le=1000.0, description="Hold when a seam lies farther from its design place."
    )
    unexpected: Literal["warn", "hold"] = Field(
        "warn", description="A found seam with no nominal one: warn, or hold the scan."
    )

    _layout: NominalLayout | None = PrivateAttr(None)
    _tracker_from_part: np.ndarray | None = PrivateAttr(None)

    @field_validator("seams")
    @classmethod
    def _read_seams(cls, value: str, info: ValidationInfo) -> str:
        load_layout(resolve(value, _base(info)))
        return value

    @field_validator("tracker_from_part")
    @classmethod
    def _read_placement(cls, value: str | None, info: ValidationInfo) -> str | None:
        if _names_file(value):
            load_tracker_from_part(resolve(str(value), _base(info)))
        return value

    @model_validator(mode="after")
    def _keep(self, info: ValidationInfo) -> NominalParams:
        base = _base(info)
        self._layout = load_layout(resolve(self.seams, base))
        if _names_file(self.tracker_from_part):
            path = resolve(str(self.tracker_from_part), base)
            self._tracker_from_part = load_tracker_from_part(path)
        return self

    def __eq__(self, other: object) -> bool:
        """Equal fields, design file and placement (pydantic's would compare arrays)."""
        if not isinstance(other, NominalParams):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(tuple(sorted(self.model_dump().items())))

    def _key(self) -> tuple[Any, ...]:
        mat = self._tracker_from_part
        file = self._layout.file if self._layout is not None else None
        return (self.model_dump(), file, None if mat is None else mat.tobytes())

    @property
    def layout(self) -> NominalLayout:
        """The validated design seams (part frame, mm)."""
        if self._layout is None:  # only a model built without validation
            raise ValueError("NominalParams built without validation: use model_validate")
        return self._layout

    @property
    def given_tracker_from_part(self) -> np.ndarray | None:
        """The recipe's fixture placement (4×4, part → scan), or None for auto."""
        return None if self._tracker_from_part is None else self._tracker_from_part.copy()


def _base(info: ValidationInfo) -> Any:
    return (info.context or {}).get("base_dir")


def _names_file(value: str | None) -> bool:
    """True when ``tracker_from_part`` names a file (not left out, ``auto`` or ``cell``)."""
    return value is not None and value.strip() not in ("auto", "cell")


def run(curves: list[Curve], params: NominalParams, ctx: RunContext) -> NominalReport:
    """Compare the found seams (scan frame) with the design; see the module docstring.

    Reads ``ctx.cloud`` (the filtered cloud, when the pipeline has one) for auto
    placement's evidence (``_evidence.summarize``), only when the design file gives
    an outline or sections and the placement is auto.
    """
    t0 = time.perf_counter()
    evidence = None
    if (
        design_of(params.layout) is not None
        and fixture_placement(
            params.tracker_from_part,
            params.given_tracker_from_part,
            ctx.calibration.get("tracker_from_part"),
        )[1]
        == "auto"
    ):
        evidence = summarize(ctx.cloud, curves)
    report = compare(curves, params, ctx, evidence)
    metrics = {**report.metrics, "time_s": time.perf_counter() - t0}
    return replace(report, metrics=metrics)


def compare(
    curves: list[Curve], params: NominalParams, ctx: RunContext, evidence: Evidence | None
) -> NominalReport:
    """``run`` with the cloud's evidence already measured (``_evidence.summarize`` of
    ``ctx.cloud`` and ``curves``; None: none): the benchmark caches it."""
    t0 = time.perf_counter()
    layout = params.layout
    lines = [(s.points, s.skin_normals, s.wall_normals) for s in layout.seams]
    kinds = [s.kind for s in layout.seams]
    ids = [c.seam_id for c in curves]
    fine_nominal = Polylines(lines, NOMINAL_MM, kinds=kinds)
    search = Polylines(lines, REGISTER_NOMINAL_MM, NORMAL_MM, uniform=True, kinds=kinds)
    fine = sample_curves(curves, FINE_MM)
    design = design_of(layout)
    if evidence is not None and design is not None:
        fine = replace(fine, unlike=unlike(evidence, design))
    given, source, why = fixture_placement(
        params.tracker_from_part,
        params.given_tracker_from_part,
        ctx.calibration.get("tracker_from_part"),
    )
    registration: Literal["given", "auto"] = "auto" if source == "auto" else "given"
    reasons: list[str] = [why] if why else []
    metrics: dict[str, float] = {}
    if given is not None:
        part_from_scan = invert_transform(given)
    elif why:
        part_from_scan = None
    elif not curves:
        part_from_scan = None
        reasons.append("auto placement impossible: no seams were found")
    else:
        total = float(fine.weight.sum())
        coarse = thin(fine, round(total / COARSE_SAMPLES / FINE_MM))
        polish = thin(fine, round(total / POLISH_SAMPLES / FINE_MM))
        both = None if evidence is None or design is None else (evidence, design)
        seam_ids = [s.id for s in layout.seams]
        placed = place(coarse, polish, search, params.match_mm, ids, seam_ids, both)
        if design is not None:
            metrics["evidence_measured"] = float(evidence is not None)
        metrics.update(placed.metrics)
        part_from_scan = None if placed.fit is None else placed.fit.part_from_scan
        if placed.reason:
            reasons.append(placed.reason)
    nominals = (search, fine_nominal)
    report = _report(params, ctx, curves, fine, nominals, part_from_scan, registration, reasons)
    metrics["time_s"] = time.perf_counter() - t0
    return NominalReport(**{**report, "metrics": metrics, "placement": source})


def _report(
    params: NominalParams,
    ctx: RunContext,
    curves: list[Curve],
    fine: Any,
    nominals: tuple[Polylines, Polylines],
    part_from_scan: np.ndarray | None,
    registration: Literal["given", "auto"],
    reasons: list[str],
) -> dict[str, Any]:
    layout = params.layout
    ids = [c.seam_id for c in curves]
    if part_from_scan is None:
        matches = unplaced(layout, covered=bool(curves))
        assignment: dict[str, str] = {}
        rms, exp = math.nan, []
    else:
        search, nominal = nominals
        matches, assignment, rms, doubts = match(
            layout, search, nominal, fine, ids, part_from_scan, params.match_mm
        )
        reasons += doubts
        exp = expected(matches, nominal, part_from_scan, layout)
    missing = [m.report.id for m in matches if not m.report.coverage >= params.min_coverage]
    if part_from_scan is None and curves:
        missing = []  # unknown without a placement: the placement's reason holds the scan
    reasons += [_missing_text(m, params.min_coverage) for m in matches if m.report.id in missing]
    if params.max_deviation_mm is not None:
        lim = params.max_deviation_mm
        reasons += [
            f"nominal seam {m.report.id} deviates {m.report.deviation_max_mm:.2f} mm from its "
            f"design place > max_deviation_mm {lim:.2f}"
            for m in matches
            if m.report.deviation_max_mm > lim
        ]
    unexpected = [i for i in ids if i not in assignment] if part_from_scan is not None else []
    for fid in unexpected:
        if params.unexpected == "hold":
            reasons.append(f"found seam {fid} matches no nominal seam (unexpected: hold)")
        else:
            ctx.warn(f"found seam {fid} matches no nominal seam")
    return {
        "file": layout.file,
        "registration": registration,
        "tracker_from_part": None if part_from_scan is None else invert_transform(part_from_scan),
        "registration_rms_mm": rms,
        "seams": tuple(m.report for m in matches),
        "missing": tuple(missing),
        "unexpected": tuple(unexpected),
        "assignment": assignment,
        "reasons": tuple(reasons),
        "expected": tuple(exp),
    }


def _missing_text(m: SeamMatch, min_coverage: float) -> str:
    r = m.report
    cov = f"{r.coverage:.2f}"
    if float(cov) >= min_coverage:  # never "0.98 < 0.98"
        cov = f"{math.floor(r.coverage * 1e4) / 1e4:.4f}"
    text = f"nominal seam {r.id} missing: coverage {cov} < {min_coverage:.2f}"
    if r.found:
        text += f" (found {', '.join(r.found)} cover {m.covered_mm:.0f} of {r.length_mm:.0f} mm)"
    return text


def symmetry(params: NominalParams) -> str:
    """Why ``tracker_from_part: auto`` would refuse every scan of this design, or "".

    For ``gluekit check``: a design that maps onto itself under a rigid motion with
    other seam names (evenly spaced, identical, full-length stringers turned 180°)
    needs a fixture placement.
    """
    lines = [(s.points, s.skin_normals, s.wall_normals) for s in params.layout.seams]
    kinds = [s.kind for s in params.layout.seams]
    search = Polylines(lines, REGISTER_NOMINAL_MM, NORMAL_MM, uniform=True, kinds=kinds)
    ids = [s.id for s in params.layout.seams]
    return design_symmetry(search, ids, params.match_mm, design_of(params.layout))


plugin = Plugin(
    kind="nominal",
    name="layout",
    summary="Design seams accounted for: placement (given or auto), coverage, deviation, verdict.",
    params=NominalParams,
    run=run,
    example={"seams": str(EXAMPLE)},
    extras={"symmetry": symmetry},
)
