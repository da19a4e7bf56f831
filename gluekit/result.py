"""``result.json`` (schema ``gluekit.result/1``): the typed contract that reports, the
batch index and downstream tools read.

``ScanResult`` is the model; the orchestrator builds one per scan
(``orchestrator.build_result``) and ``write_result`` validates it before writing,
so a result.json on disk always parses back into the model. New sections extend
the model (a field here, with its docstring), never a hand-made dict.
``docs/result-schema.md`` is generated from these models (``make reference``; a
test keeps it fresh).

Frames and units: coordinates are in the frame their ``frame`` field names
(``"scan"``: the input scan's own coordinates); lengths mm, times s, speeds mm/s,
volumes ml. ``seams[].points`` are samples at most 1 mm apart along the fitted
curve. Key order on disk is the models' field order.

Additions within ``gluekit.result/1`` (a reader of older results needs nothing
new; a strict reader of the models before them rejects the new keys): ``nominal``
(issue 15, the design comparison, None when the recipe has no ``nominal:``);
``nominal.placement`` (where its ``tracker_from_part`` came from: recipe, cell or
auto; a cell's ``calibration.tracker_from_part`` is listed under ``calibration``).

Why pydantic here too: the same library validates recipes, so one vocabulary of
typed fields, bounds and one-line docs serves both, and the JSON Schema for the
docs comes from the code.
"""

from __future__ import annotations

import json
import math
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from gluekit.atomic import write_text

SCHEMA = "gluekit.result/1"
STATUSES = ("released", "held", "failed")
Status = Literal["released", "held", "failed"]
_PACKAGES = (
    "gluekit",
    "numpy",
    "scipy",
    "open3d-cpu",
    "open3d",
    "pin",
    "casadi",
    "rosbags",
    "meshcat",
    "pydantic",
)
#: Largest spacing of a seam's result samples, mm (with rounding slack).
MAX_SAMPLE_SPACING_MM = 1.0 + 1e-6


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class MessageEntry(_Model):
    """A note from a stage, as in the log."""

    level: Literal["info", "warning", "error"]
    stage: str = Field(description="The stage that said it, e.g. `extract`.")
    text: str


class ScanInfo(_Model):
    """The input scan."""

    path: str
    sha256: str = Field(description="Of the file's bytes (a bag folder: of its files).")
    points: int = Field(ge=0, description="Points as loaded.")
    points_filtered: int = Field(ge=0, description="Points after the filters.")
    units: Literal["mm", "m"] | None = Field(
        None, description="The recipe's unit of the scan file (None: no recipe was read)."
    )


class RunInfo(_Model):
    """When, where and by which gluekit the scan was run (traceability)."""

    started_utc: str = Field(description="ISO 8601, UTC.")
    finished_utc: str = Field(description="ISO 8601, UTC (when the result was made).")
    host: str
    gluekit_version: str
    git_commit: str | None = Field(None, description="gluekit's commit, when known.")


class RecipeInfo(_Model):
    """The recipe the scan ran with."""

    name: str
    path: str
    sha256: str | None = Field(
        description="Of the recipe's bytes and the overrides (None: it could not be read)."
    )
    overrides: list[str] = Field(default_factory=list, description="`--set` values, as given.")
    params: dict[str, Any] = Field(
        default_factory=dict,
        description="Every stage's plugin and parameters as run (overrides applied).",
    )


class CellInfo(_Model):
    """The robot cell the programs are for."""

    name: str
    path: str
    sha256: str
    post: str = Field(description="The post-processor plugin.")
    robot: str = Field(description="The robot model.")
    robot_description: str = Field("", description="The maker's name of the robot.")
    modified_utc: str | None = Field(
        None, description="When the cell file was last changed (its mtime), ISO 8601 UTC."
    )
    age_days: float | None = Field(None, description="Days from that change to this run.")


class CalibrationFileInfo(_Model):
    """One calibration file the cell named, as the cell loader judged it."""

    path: str
    sha256: str
    rms_mm: float | None = None
    max_residual_mm: float | None = None
    residuals_mm: list[float] | None = None
    date: str | None = Field(None, description="When it was made, UTC, ISO 8601.")
    age_days: float | None = Field(None, description="Its age when the scan was run.")


class FitInfo(_Model):
    """How well the fitted curve follows its support points, mm."""

    rms_mm: float | None
    max_mm: float | None
    coverage: float | None = Field(description="Fraction of the length backed by data.")
    gaps_bridged: int


class ProcessInfo(_Model):
    """The process stage's totals for one seam."""

    speed_mm_s: float | None = Field(description="Median programmed bead speed.")
    volume_ml: float | None = Field(description="Sealant laid along the seam.")
    time_s: float | None = Field(description="Time from the first to the last bead pose.")


class CurveInfo(_Model):
    """The fitted curve itself (``gluekit.types.Curve``), enough to rebuild it exactly.

    A clamped B-spline of parameter u in [0, 1]: ``knots`` (K,), ``control_points``
    (C, 3) mm in the seam's frame, K = C + degree + 1; the face normals (into the air)
    known at ``normal_u``. Inspection and rework rebuild the curve from it.
    """

    degree: int
    knots: list[float]
    control_points: list[list[float]]
    normal_u: list[float]
    skin_normals: list[list[float]]
    wall_normals: list[list[float]]


class CriterionEntry(_Model):
    """One acceptance criterion of one seam (``gluekit.acceptance``)."""

    name: str = Field(description="coverage, unsupported, end_shortfall, fit_residual, ...")
    value: float | None
    limit: float | list[float] = Field(description="A bound, or [low, high].")
    unit: str = Field(description="`mm`, or empty for a fraction.")
    passed: bool
    text: str = Field(description="The plain sentence shown when it fails.")


class AcceptanceEntry(_Model):
    """A seam's verdict against the recipe's ``acceptance:`` tolerances."""

    passed: bool
    criteria: list[CriterionEntry]


class SeamResult(_Model):
    """One seam: the fitted curve sampled ≤ 1 mm, in ``frame``."""

    id: str
    kind: str = Field(description="`web` or `step`.")
    stringer: str
    side: str
    frame: str = Field(description="Frame of `points`: `scan`, the input scan's.")
    points: list[list[float]] = Field(description="(M, 3) samples ≤ 1 mm apart, mm.")
    length_mm: float
    fit: FitInfo | None
    gaps_mm: list[list[float]] = Field(description="Bridged arc-length intervals [s0, s1].")
    process: ProcessInfo | None
    curve: CurveInfo | None = Field(None, description="The fitted curve (None: not fitted).")
    acceptance: AcceptanceEntry | None = Field(
        None, description="PASS/FAIL per criterion (None: not judged)."
    )

    @field_validator("points")
    @classmethod
    def _spacing(cls, pts: list[list[float]]) -> list[list[float]]:
        arr = np.asarray(pts, dtype=float).reshape(-1, 3) if pts else np.zeros((0, 3))
        if len(arr) > 1:
            worst = float(np.linalg.norm(np.diff(arr, axis=0), axis=1).max())
            if worst > MAX_SAMPLE_SPACING_MM:
                raise ValueError(f"samples {worst:.3f} mm apart, more than 1 mm")
        return pts


class ProgramEntry(_Model):
    """One program file written under ``programs/``."""

    path: str = Field(description="Relative to the scan's folder.")
    name: str = Field(description="The program's name on the controller.")
    post: str
    lines: int
    sha256: str = Field(description="Of the file's text as written (UTF-8).")
    released: bool = Field(
        description="False: marked NOT FOR PRODUCTION in its first line, never uploaded."
    )


class UploadRecord(_Model):
    """What was sent to the controller, or why nothing was."""

    enabled: bool = Field(description="The cell's upload is enabled (not a dry run).")
    sent: bool
    reason: str
    targets: list[dict[str, Any]] = Field(
        default_factory=list, description="The uploader's own record per program."
    )


class CheckFailureEntry(_Model):
    """One failed check over one stretch of a seam (``gluekit.types.CheckFailure``)."""

    what: str
    seam_id: str
    pose_index: int = Field(description="The stretch's worst pose.")
    s_mm: float | None = Field(description="Arc length of the worst pose.")
    value: float | None = Field(description="The worst value, in `unit`.")
    limit: float | None = Field(description="The limit it broke, in `unit`.")
    quantity: str = Field("", description="What was measured: `J2`, `clearance`, ...")
    unit: str = Field("", description="`deg`, `mm`, `x` (a ratio) or empty.")
    s_start_mm: float | None = None
    s_end_mm: float | None = None
    poses: int = Field(1, description="Poses in the stretch.")
    seam_poses: int = Field(0, description="Poses of the whole seam.")
    role: str = Field("", description="The worst pose's role: `approach`, `bead`, ...")
    bound: str = Field("", description="`upper` or `lower` for a joint limit.")
    text: str = Field("", description="The plain sentence (gluekit.reasons).")


class CheckEntry(_Model):
    """One check plugin's outcome (at most 200 failures listed)."""

    name: str
    passed: bool
    metrics: dict[str, float | int | str | bool | None]
    failures: list[CheckFailureEntry]
    failure_count: int


class StageRecord(_Model):
    """One stage's run: plugin, status, wall time, counts."""

    stage: str
    plugin: str | None
    status: Literal["ok", "failed", "skipped"]
    seconds: float
    points_in: int | None = None
    points_out: int | None = None
    count_out: int | None = None


class NamingInfo(_Model):
    """How the seams were named (``gluekit.naming``): the datum and the rule in words."""

    datum: str = Field(description="`robot base`, `scan` or `nominal`.")
    rule: str
    renamed: dict[str, str] = Field(description="The extractor's seam ids → the names used.")


class NominalSeamEntry(_Model):
    """One design seam: how much of it was found, and how far from its design place."""

    id: str = Field(description="The nominal seam's id (its file's).")
    found_ids: list[str] = Field(description="Ids of the found seams (`seams[].id`) on it.")
    length_mm: float = Field(description="Length of the design seam.")
    coverage: float | None = Field(
        description="Fraction of its length found within `match_mm` (None: not placed)."
    )
    deviation_mean_mm: float | None = Field(
        description="Length-weighted mean distance of the found seams from it (None: none)."
    )
    deviation_max_mm: float | None = Field(description="Largest such distance (None: none).")
    second_look: bool = Field(description="Part of it was found by the extractor's second look.")
    verdict: Literal["found", "partial", "missing", "deviates", "unplaced"] = Field(
        description="`found` (coverage and deviation within the limits), `partial` (found "
        "below `min_coverage`), `missing` (nothing found), `deviates` (beyond "
        "`max_deviation_mm`), `unplaced` (no placement: nothing measured)."
    )
    s_mm: list[float] = Field(description="Stations along it, at most 5 mm apart.")
    points: list[list[float]] = Field(
        description="(M, 3) the design seam at `s_mm`, placed in the `scan` frame, mm "
        "(empty: not placed)."
    )
    deviation_along_mm: list[float | None] = Field(
        description="The found seam's distance from it at `s_mm` (None: uncovered)."
    )


class NominalInfo(_Model):
    """The design comparison (recipe `nominal:`): every design seam accounted for.

    Frames: the file's seams are in the `part` frame; `tracker_from_part` maps them into
    the `scan` frame (the input scan's, where `seams[].points` are). A scan is held for
    a design seam below `min_coverage`, one beyond `max_deviation_mm`, an unexpected
    seam with `unexpected: hold`, and a placement that was refused (`reasons`).
    """

    file: str = Field(description="The nominal seams file (absolute path).")
    sha256: str = Field(description="Of the file's bytes.")
    frame: Literal["part"] = Field("part", description="Frame of the file's coordinates.")
    placed_frame: Literal["scan"] = Field(
        "scan", description="Frame `tracker_from_part` maps into (of `seams[].points`)."
    )
    tracker_from_part: list[list[float]] | None = Field(
        description="4x4 rigid, mm: part-frame coordinates into the scan frame (None: refused)."
    )
    registration: Literal["given", "auto"] = Field(
        description="`given` (a fixture placement file or the cell's) or `auto` (registered "
        "from the found seams)."
    )
    placement: Literal["recipe", "cell", "auto"] | None = Field(
        None,
        description="Where `tracker_from_part` came from: the recipe's file, the cell's "
        "`calibration.tracker_from_part`, or `auto` (None: not said).",
    )
    registration_rms_mm: float | None = Field(
        description="RMS distance of the matched found seams from the placed design."
    )
    match_mm: float = Field(description="A found seam belongs to a design seam within this.")
    min_coverage: float = Field(description="Fraction of each design seam to be found.")
    max_deviation_mm: float | None = Field(description="Hold beyond this (None: no limit).")
    unexpected_policy: Literal["warn", "hold"] = Field(
        description="What a found seam with no design seam does: `warn` or `hold`."
    )
    seams: list[NominalSeamEntry] = Field(description="Per design seam, in file order.")
    missing: list[str] = Field(description="Design seams under `min_coverage`.")
    unexpected: list[str] = Field(description="Found seams (`seams[].id`) on no design seam.")
    reasons: list[str] = Field(description="Why the design holds the scan (empty: it does not).")


class ScanResult(_Model):
    """The whole of one scan's ``result.json``."""

    schema_: Literal["gluekit.result/1"] = Field(SCHEMA, alias="schema")
    scan_id: str = Field(description="The output folder's name.")
    status: Status
    reasons: list[str] = Field(description="Why the scan is not released (empty: released).")
    run: RunInfo | None = Field(None, description="When, where, which gluekit.")
    messages: list[MessageEntry]
    scan: ScanInfo
    recipe: RecipeInfo
    cell: CellInfo | None
    calibration: dict[str, CalibrationFileInfo] = Field(
        description="Per calibration kind (`robot_from_tracker`, `flange_from_tcp`)."
    )
    versions: dict[str, str] = Field(description="gluekit and the libraries it ran on.")
    naming: NamingInfo | None = Field(None, description="None: no seam was fitted.")
    seams: list[SeamResult]
    nominal: NominalInfo | None = Field(
        None, description="The design comparison (None: the recipe has no `nominal:`)."
    )
    programs: list[ProgramEntry]
    upload: UploadRecord | None = Field(None, description="None: the cell has no upload target.")
    checks: list[CheckEntry]
    stages: list[StageRecord]
    timings_s: dict[str, float] = Field(description="Per stage, and `total`.")
    outputs: list[str] = Field(description="Files written in the scan's folder.")
    retry: bool = Field(False, description="A transient failure: the next batch redoes it.")


def versions() -> dict[str, str]:
    """Installed versions of gluekit and the libraries it runs on."""
    out = {}
    for name in _PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            continue
    return out


def clean(value: Any) -> Any:
    """JSON-safe copy: numpy to lists, NaN/inf to None, paths to text."""
    if isinstance(value, dict):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return clean(value.tolist())
    if isinstance(value, np.generic):
        return clean(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def validate_result(data: dict[str, Any]) -> list[str]:
    """Problems with a result dict against ``ScanResult`` (empty list: valid)."""
    try:
        ScanResult.model_validate(clean(data))
    except ValidationError as err:
        return [
            f"{'.'.join(str(p) for p in e['loc']) or '(top)'}: {e['msg']}" for e in err.errors()
        ]
    return []


def dump(result: ScanResult) -> dict[str, Any]:
    """The JSON-ready dict of ``result`` (the keys as on disk)."""
    return result.model_dump(mode="json", by_alias=True)


def write_result(path: Path, data: ScanResult | dict[str, Any]) -> Path:
    """Validate and write result.json atomically (NaN as null); ``ValueError`` if invalid."""
    model = data if isinstance(data, ScanResult) else ScanResult.model_validate(clean(data))
    return write_text(path, json.dumps(dump(model), indent=1, allow_nan=False) + "\n")


def schema_markdown() -> str:
    """docs/result-schema.md: every model's fields, types and docs."""
    models = [
        ScanResult,
        RunInfo,
        ScanInfo,
        RecipeInfo,
        CellInfo,
        CalibrationFileInfo,
        NamingInfo,
        SeamResult,
        NominalInfo,
        NominalSeamEntry,
        AcceptanceEntry,
        CriterionEntry,
        CurveInfo,
        FitInfo,
        ProcessInfo,
        ProgramEntry,
        UploadRecord,
        CheckEntry,
        CheckFailureEntry,
        StageRecord,
        MessageEntry,
    ]
    out = [
        "# result.json reference",
        "",
        f"Schema `{SCHEMA}`. Generated from `gluekit/result.py` by `make reference`.",
        "",
    ]
    for model in models:
        out += [f"## `{model.__name__}`", "", (model.__doc__ or "").strip(), ""]
        out += ["| field | type | description |", "|---|---|---|"]
        for name, info in model.model_fields.items():
            key = info.alias or name
            typ = _type_text(info.annotation)
            out.append(f"| `{key}` | {typ} | {(info.description or '').replace('|', '/')} |")
        out.append("")
    return "\n".join(out)


def _type_text(annotation: Any) -> str:
    text = str(annotation).replace("typing.", "").replace("gluekit.result.", "")
    text = text.replace("<class '", "").replace("'>", "")
    return f"`{text}`".replace("|", "/")
