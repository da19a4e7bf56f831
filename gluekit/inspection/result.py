"""``inspection.json`` (schema ``gluekit.inspection/1``): one after-scan measured against its plan.

``InspectionResult`` is the model; ``gluekit.inspection`` builds one per inspection
and ``write_inspection`` validates it before writing, so an inspection.json on disk
always parses back into the model. ``docs/inspection-schema.md`` is generated from
these models (``make reference``; a test keeps it fresh).

Frames and units: ``frame`` "scan" is the plan's scan frame (the tracker frame both
scans were taken in; a moved after-scan is brought into it first, see
``registration.plan_from_after``); ``*_robot`` coordinates are in the robot frame
(the cell's ``robot_from_tracker``). Lengths mm, areas mm², volumes ml. Stations are
at most 1 mm apart along the plan's curve; ``s_mm`` is the arc length from the
curve's start (u = 0), as in the plan's ``seams[].points``. Values a station could
not measure (not ``observed``) are null.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from gluekit.atomic import write_text
from gluekit.result import (
    MAX_SAMPLE_SPACING_MM,
    CellInfo,
    CheckEntry,
    MessageEntry,
    ProgramEntry,
    RecipeInfo,
    StageRecord,
    UploadRecord,
    _Model,
    _type_text,
    clean,
)

SCHEMA = "gluekit.inspection/1"
Verdict = Literal["pass", "rework"]
Status = Literal["pass", "rework", "failed"]
Vec3 = list[float]


class ScanFileInfo(_Model):
    """A scan file as read."""

    path: str
    sha256: str
    points: int = Field(ge=0, description="Points as loaded.")
    units: Literal["mm", "m"] = Field(description="The file's unit (converted to mm).")


class PlanRef(_Model):
    """The plan the after-scan is inspected against (its result.json)."""

    path: str
    sha256: str = Field(description="Of the plan's result.json bytes.")
    scan_sha256: str = Field(description="The plan's own scan, as the plan recorded it.")
    report: str | None = Field(None, description="The plan's report page, relative to here.")


class StageInfo(_Model):
    """The inspect stage: its plugin and parameters (every one, defaults included)."""

    plugin: str
    params: dict[str, Any]


class RegistrationInfo(_Model):
    """How the after-scan sits on the plan's panel (``gluekit.types.Registration``)."""

    moved: bool = Field(description="Moved onto the plan by ICP before measuring.")
    rms_mm: float = Field(description="Residual of the points away from the beads (robust RMS).")
    overlap: float = Field(ge=0, le=1, description="Fraction of them on the reference.")
    reference: Literal["before", "faces"] = Field(
        description="`before`: the plan's scan; `faces`: the plan's fitted faces."
    )
    points: int = Field(ge=0, description="Points the residual was computed on.")
    limit_mm: float | None = Field(None, description="The recipe's registration limit.")
    plan_from_after: list[list[float]] = Field(description="4×4 applied to the after-scan, mm.")


class Stations(_Model):
    """Measurements every ≤ 1 mm along a planned seam (plan's scan frame, mm, mm²)."""

    s_mm: list[float]
    xyz: list[Vec3] = Field(description="The corner (the plan's curve) at each station.")
    observed: list[bool] = Field(description="The after-scan covers the cross-section.")
    present: list[bool] = Field(description="A bead was found (false where not observed).")
    skin_leg_mm: list[float | None] = Field(description="Corner to the far toe on the skin.")
    wall_leg_mm: list[float | None] = Field(description="Corner to the toe on the wall (0: off).")
    area_mm2: list[float | None] = Field(description="Section added over the bare surfaces.")
    offset_mm: list[float | None] = Field(description="Corner to the near toe (0: wets it).")
    throat_mm: list[float | None] = Field(description="Bead along the bisector (null: undefined).")

    @model_validator(mode="after")
    def _shapes(self) -> Stations:
        n = len(self.s_mm)
        for name in type(self).model_fields:
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name}: {len(getattr(self, name))} values for {n} stations")
        s = np.asarray(self.s_mm, dtype=float)
        if n > 1 and (np.diff(s) <= 0).any():
            raise ValueError("s_mm must increase")
        if n > 1 and float(np.diff(s).max()) > MAX_SAMPLE_SPACING_MM:
            raise ValueError(f"stations {float(np.diff(s).max()):.3f} mm apart, more than 1 mm")
        return self


class DefectEntry(_Model):
    """A stretch of a bead outside the tolerances."""

    kind: Literal["gap", "thin", "excess", "offset"]
    s0_mm: float
    s1_mm: float
    length_mm: float
    start_xyz: Vec3 = Field(description="The corner at s0, scan frame.")
    end_xyz: Vec3 = Field(description="The corner at s1, scan frame.")
    start_xyz_robot: Vec3 | None = Field(None, description="At s0, robot frame (calibrated).")
    end_xyz_robot: Vec3 | None = Field(None, description="At s1, robot frame (calibrated).")
    worst: float | None = Field(
        description="gap: length mm; thin: least, excess: largest area mm²; offset: mm."
    )
    worst_of: str
    limit: float | None = Field(description="The tolerance it breaks, in `worst`'s unit.")
    rework: Literal["program", "manual"] = Field(
        description="`program`: a touch-up program covers it; `manual`: remove by hand (excess)."
    )

    @field_validator("s1_mm")
    @classmethod
    def _order(cls, s1: float, info: Any) -> float:
        s0 = info.data.get("s0_mm")
        if s0 is not None and s1 < s0:
            raise ValueError(f"s1_mm {s1} before s0_mm {s0}")
        return s1


class SeamInspectionEntry(_Model):
    """One planned seam's bead as inspected."""

    id: str = Field(description="The plan's seam id.")
    kind: str
    frame: Literal["scan"] = "scan"
    verdict: Verdict
    stations: Stations
    volume_ml: float | None = Field(description="∫ area ds over the seam.")
    planned_volume_ml: float | None = Field(description="The process stage's πr²·length.")
    planned_area_mm2: float | None = Field(description="The process stage's πr².")
    measured_area_mm2: float | None = Field(description="Median area of the present stations.")
    flow_correction: float | None = Field(description="planned / measured area (1: as planned).")
    limits: dict[str, float] = Field(description="The tolerances judged against.")
    unseen_mm: list[list[float]] = Field(description="Stretches [s0, s1] the scan misses.")
    defects: list[DefectEntry]


class FlowCorrection(_Model):
    """Dispenser feedback: measured bead section against the planned πr², per scan.

    ``factor`` multiplies the flow (or r²) to lay the planned section; it is only a
    suggestion, never applied by gluekit. ``measured_area_mm2``: the seams' median
    sections weighted by their stations; gaps and beads laid off the corner are left
    out, thin and excess stretches stay in (they may be flow).
    """

    cell: str | None
    planned_area_mm2: float | None
    measured_area_mm2: float | None
    stations: int = Field(ge=0, description="Stations the median is over.")
    factor: float | None
    suggest: bool = Field(description="The factor is further from 1 than `tolerance`.")
    tolerance: float
    note: str


class ReworkStretch(_Model):
    """One touch-up: a defect stretch extended by the overlap, and its program."""

    seam_id: str
    path_id: str = Field(description="The tool path's id in the program.")
    program: str = Field(description="The program's name on the controller.")
    s0_mm: float
    s1_mm: float
    kinds: list[str] = Field(description="The defect kinds it covers.")


class ReworkInfo(_Model):
    """The rework programs' own gate: released only when every check passed."""

    status: Literal["released", "held", "failed"]
    reasons: list[str]
    stretches: list[ReworkStretch]
    checks: list[CheckEntry]
    stages: list[StageRecord]


class InspectionResult(_Model):
    """The whole of one ``inspection.json``."""

    schema_: Literal["gluekit.inspection/1"] = Field(SCHEMA, alias="schema")
    scan_id: str = Field(description="The plan's scan id (the output folder's name).")
    status: Status
    reasons: list[str] = Field(description="Why it is not `pass` (empty: pass).")
    plan: PlanRef
    after_scan: ScanFileInfo
    before_scan: ScanFileInfo | None = Field(description="None: inspected against the faces.")
    recipe: RecipeInfo
    cell: CellInfo | None
    inspect: StageInfo | None
    registration: RegistrationInfo | None = Field(description="None: it did not get that far.")
    seams: list[SeamInspectionEntry]
    flow_correction: FlowCorrection | None
    programs: list[ProgramEntry] = Field(description="The rework programs written.")
    rework: ReworkInfo | None = Field(None, description="None: nothing to rework by program.")
    upload: UploadRecord | None = Field(None, description="None: the cell has no upload target.")
    messages: list[MessageEntry]
    versions: dict[str, str]
    timings_s: dict[str, float]
    outputs: list[str] = Field(description="Files written in the scan's folder.")


def dump(result: InspectionResult) -> dict[str, Any]:
    """The JSON-ready dict of ``result`` (the keys as on disk)."""
    return result.model_dump(mode="json", by_alias=True)


def validate_inspection(data: dict[str, Any]) -> list[str]:
    """Problems with an inspection dict against ``InspectionResult`` (empty: valid)."""
    from pydantic import ValidationError

    try:
        InspectionResult.model_validate(clean(data))
    except ValidationError as err:
        return [
            f"{'.'.join(str(p) for p in e['loc']) or '(top)'}: {e['msg']}" for e in err.errors()
        ]
    return []


def write_inspection(path: Any, data: InspectionResult | dict[str, Any]) -> Any:
    """Validate and write inspection.json atomically (NaN as null); ``ValueError`` if invalid."""
    model = (
        data if isinstance(data, InspectionResult) else InspectionResult.model_validate(clean(data))
    )
    # pydantic's own serialiser (NaN as null), ~6× faster than json.dumps with an indent
    return write_text(path, model.model_dump_json(by_alias=True, indent=1) + "\n")


MODELS = (
    InspectionResult,
    PlanRef,
    ScanFileInfo,
    StageInfo,
    RegistrationInfo,
    SeamInspectionEntry,
    Stations,
    DefectEntry,
    FlowCorrection,
    ReworkInfo,
    ReworkStretch,
)


def schema_markdown() -> str:
    """docs/inspection-schema.md: every model's fields, types and docs."""
    out = [
        "# inspection.json reference",
        "",
        f"Schema `{SCHEMA}`. Generated from `gluekit/inspection/result.py` by `make reference`.",
        "Shared sections (`recipe`, `cell`, `programs`, `upload`, `messages`, `checks`,",
        "`stages`) are as in [result-schema.md](result-schema.md).",
        "",
    ]
    for model in MODELS:
        out += [f"## `{model.__name__}`", "", (model.__doc__ or "").strip(), ""]
        out += ["| field | type | description |", "|---|---|---|"]
        for name, info in model.model_fields.items():
            key = info.alias or name
            typ = _type_text(info.annotation).replace("gluekit.inspection.result.", "")
            out.append(f"| `{key}` | {typ} | {(info.description or '').replace('|', '/')} |")
        out.append("")
    return "\n".join(out)
