"""Build a scan's ``ScanResult`` (``gluekit.result``) from its run: one function, one place.

The orchestrator calls ``build_result`` once the verdict is known, and
``run_fields`` to bring in what later steps add (report stages, messages,
files, the upload record).
"""

from __future__ import annotations

import datetime as dt
import functools
import os
import socket
import subprocess
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from gluekit.acceptance import SeamVerdict
from gluekit.calibration import calibration_age_days
from gluekit.files import sha256_file
from gluekit.plugin import RunContext, ScanState
from gluekit.reasons import sentence
from gluekit.recipe import Cell, Recipe, StageSpec
from gluekit.result import (
    AcceptanceEntry,
    CalibrationFileInfo,
    CellInfo,
    CheckEntry,
    CheckFailureEntry,
    CriterionEntry,
    CurveInfo,
    FitInfo,
    MessageEntry,
    NamingInfo,
    NominalInfo,
    NominalSeamEntry,
    ProcessInfo,
    ProgramEntry,
    RecipeInfo,
    RunInfo,
    ScanInfo,
    ScanResult,
    SeamResult,
    StageRecord,
    UploadRecord,
    clean,
    versions,
)
from gluekit.stages import LIST_STAGES, SINGLE_STAGES
from gluekit.types import (
    CheckReport,
    Curve,
    NominalReport,
    NominalSeamReport,
    SeamPoints,
    ToolPath,
)

#: Most check failures listed per check in result.json (all are counted).
MAX_FAILURES_LISTED = 200
#: Seam samples are this far apart at most before rounding to 0.1 µm, so ≤ 1 mm after.
SAMPLE_STEP_MM = 0.995


class RunRecord(Protocol):
    """What of a run the result is built from (``orchestrator._Run``)."""

    scan: Path
    recipe: Recipe
    cell: Cell | None
    out_dir: Path
    ctx: RunContext
    state: ScanState
    sha: str
    stages: list[dict[str, Any]]
    outputs: list[str]
    upload: dict[str, Any] | None
    started: dt.datetime
    scan_id: str

    @property
    def robots(self) -> dict[str, str]: ...

    @property
    def program_entries(self) -> list[dict[str, Any]]: ...


def _process(path: ToolPath | None) -> ProcessInfo | None:
    if path is None:
        return None
    bead = np.array([r == "bead" for r in path.roles])
    speed = None
    if path.speed_mm_s is not None and bead.any():
        speed = float(np.median(path.speed_mm_s[bead]))  # the bead's, not the air moves'
    totals = path.process
    return ProcessInfo(
        speed_mm_s=speed,
        volume_ml=totals.volume_ml if totals else None,
        time_s=totals.time_s if totals else None,
    )


def _curve_entry(c: Curve, path: ToolPath | None) -> SeamResult:
    _, _, pts = c.sample(SAMPLE_STEP_MM)
    fit = FitInfo(
        rms_mm=clean(c.fit.rms_mm),
        max_mm=clean(c.fit.max_mm),
        coverage=clean(c.fit.coverage),
        gaps_bridged=c.fit.gaps_bridged,
    )
    curve = CurveInfo(
        degree=c.degree,
        knots=c.knots.tolist(),
        control_points=c.control_points.tolist(),
        normal_u=c.normal_u.tolist(),
        skin_normals=c.skin_normals.tolist(),
        wall_normals=c.wall_normals.tolist(),
    )
    return SeamResult(
        id=c.seam_id,
        kind=c.kind,
        stringer=c.stringer,
        side=c.side,
        frame=c.frame,
        points=np.round(pts, 4).tolist(),
        length_mm=c.length_mm,
        fit=fit,
        gaps_mm=c.gaps_mm.tolist(),
        process=_process(path),
        curve=curve,
    )


def _support_entry(s: SeamPoints) -> SeamResult:
    steps = np.linalg.norm(np.diff(s.points, axis=0), axis=1)
    return SeamResult(
        id=s.id,
        kind=s.kind,
        stringer=s.stringer,
        side=s.side,
        frame=s.frame,
        points=[],
        length_mm=float(steps.sum()) if s.ordered else 0.0,
        fit=None,
        gaps_mm=s.gaps_mm.tolist(),
        process=None,
    )


def _acceptance_entry(verdict: SeamVerdict | None) -> AcceptanceEntry | None:
    if verdict is None:
        return None
    criteria = [
        CriterionEntry(
            name=c.name,
            value=clean(c.value),
            limit=list(c.limit) if isinstance(c.limit, tuple) else c.limit,
            unit=c.unit,
            passed=c.passed,
            text=c.text,
        )
        for c in verdict.criteria
    ]
    return AcceptanceEntry(passed=verdict.passed, criteria=criteria)


def seam_entries(st: ScanState) -> list[SeamResult]:
    """Fitted curves sampled ≤ 1 mm apart, else the extractor's seams without points."""
    if st.curves:
        by_id = {p.seam_id: p for p in st.paths_robot}
        verdicts = {v.seam_id: v for v in st.acceptance}
        return [
            _curve_entry(c, by_id.get(c.seam_id)).model_copy(
                update={"acceptance": _acceptance_entry(verdicts.get(c.seam_id))}
            )
            for c in st.curves
        ]
    return [_support_entry(s) for s in st.seams]


def check_entry(c: CheckReport) -> CheckEntry:
    """One check's outcome, its first failures listed."""
    failures = [
        CheckFailureEntry(
            what=f.what,
            seam_id=f.seam_id,
            pose_index=f.pose_index,
            s_mm=clean(f.s_mm),
            value=clean(f.value),
            limit=clean(f.limit),
            quantity=f.quantity,
            unit=f.unit,
            s_start_mm=clean(f.s_start_mm),
            s_end_mm=clean(f.s_end_mm),
            poses=f.poses,
            seam_poses=f.seam_poses,
            role=f.role,
            bound=f.bound,
            text=sentence(f),
        )
        for f in c.failures[:MAX_FAILURES_LISTED]
    ]
    return CheckEntry(
        name=c.name,
        passed=c.passed,
        metrics=clean(dict(c.metrics)),
        failures=failures,
        failure_count=len(c.failures),
    )


def run_fields(run: RunRecord, t_total: float) -> dict[str, Any]:
    """The result's fields that grow while the run finishes (reports, upload)."""
    timings = {rec["stage"]: rec["seconds"] for rec in run.stages if rec["status"] != "skipped"}
    timings["total"] = round(t_total, 4)
    upload = None if run.upload is None else UploadRecord.model_validate(clean(run.upload))
    return {
        "messages": [MessageEntry.model_validate(vars(m)) for m in run.ctx.messages],
        "stages": [StageRecord.model_validate(rec) for rec in run.stages],
        "timings_s": timings,
        "outputs": sorted(run.outputs),
        "programs": [ProgramEntry.model_validate(e) for e in run.program_entries],
        "upload": upload,
    }


def _cell_info(cell: Cell | None, robots: dict[str, str]) -> CellInfo | None:
    if cell is None:
        return None
    try:
        changed = dt.datetime.fromtimestamp(Path(cell.path).stat().st_mtime, dt.UTC)
    except OSError:  # the file went away after it was read: its hash still says what it was
        changed = None
    return CellInfo(
        name=cell.name,
        path=str(cell.path),
        sha256=cell.sha256,
        post=cell.post.plugin,
        robot=cell.robot.model,
        robot_description=robots.get(cell.robot.model, ""),
        modified_utc=changed.isoformat(timespec="seconds") if changed else None,
        age_days=round((dt.datetime.now(dt.UTC) - changed).total_seconds() / 86400, 2)
        if changed
        else None,
    )


def recipe_params(recipe: Recipe) -> dict[str, Any]:
    """Every stage of ``recipe`` with its plugin and parameters (JSON-ready)."""

    def one(spec: StageSpec) -> dict[str, Any]:
        return {"plugin": spec.plugin, **spec.params.model_dump(mode="json")}

    out: dict[str, Any] = {}
    for key in SINGLE_STAGES:
        spec = getattr(recipe, key)
        if spec is not None:
            out[key] = one(spec)
    for key in LIST_STAGES:
        specs = getattr(recipe, key)
        if specs:
            out[key] = [one(s) for s in specs]
    out["acceptance"] = recipe.acceptance.model_dump(mode="json")
    return out


def _seam_verdict(s: NominalSeamReport, placed: bool, params: Any) -> str:
    """``found``, ``partial``, ``missing``, ``deviates`` or ``unplaced`` (``NominalSeamEntry``)."""
    min_cov = float(getattr(params, "min_coverage", 1.0))
    max_dev = getattr(params, "max_deviation_mm", None)
    if not placed or not np.isfinite(s.coverage):
        return "unplaced"
    if s.coverage < min_cov:
        return "partial" if s.found and s.coverage > 0.0 else "missing"
    if max_dev is not None and s.deviation_max_mm > float(max_dev):
        return "deviates"
    return "found"


def _file_sha(path: str) -> str:
    try:
        return sha256_file(Path(path))
    except (OSError, ValueError):
        return ""


def nominal_entry(report: NominalReport | None, spec: StageSpec | None) -> NominalInfo | None:
    """result.json's ``nominal`` section from the stage's report (names final)."""
    if report is None or spec is None:
        return None
    p, placed = spec.params, report.tracker_from_part is not None
    seams = [
        NominalSeamEntry(
            id=s.id,
            found_ids=list(s.found),
            length_mm=round(float(s.length_mm), 4),
            coverage=clean(float(s.coverage)),
            deviation_mean_mm=clean(float(s.deviation_mean_mm)),
            deviation_max_mm=clean(float(s.deviation_max_mm)),
            second_look=s.second_look,
            verdict=_seam_verdict(s, placed, p),
            s_mm=np.round(s.s_mm, 4).tolist(),
            points=np.round(s.points, 4).tolist(),
            deviation_along_mm=clean(np.round(s.deviation_along_mm, 5).tolist()),
        )
        for s in report.seams
    ]
    max_dev = getattr(p, "max_deviation_mm", None)
    return NominalInfo(
        file=report.file,
        sha256=_file_sha(report.file),
        tracker_from_part=None if not placed else np.asarray(report.tracker_from_part).tolist(),
        registration=report.registration,
        placement=report.placement,
        registration_rms_mm=clean(float(report.registration_rms_mm)),
        match_mm=float(getattr(p, "match_mm", float("nan"))),
        min_coverage=float(getattr(p, "min_coverage", 1.0)),
        max_deviation_mm=None if max_dev is None else float(max_dev),
        unexpected_policy=getattr(p, "unexpected", "warn"),
        seams=seams,
        missing=list(report.missing),
        unexpected=list(report.unexpected),
        reasons=list(report.reasons),
    )


def run_info(started: dt.datetime) -> RunInfo:
    """Traceability of this run: UTC times, host, gluekit's version and commit."""
    now = dt.datetime.now(dt.UTC)
    return RunInfo(
        started_utc=started.strftime("%Y-%m-%dT%H:%M:%SZ"),
        finished_utc=now.strftime("%Y-%m-%dT%H:%M:%SZ"),
        host=socket.gethostname(),
        gluekit_version=versions().get("gluekit", ""),
        git_commit=gluekit_commit(),
    )


@functools.cache
def gluekit_commit() -> str | None:
    """gluekit's git commit: ``GLUEKIT_COMMIT``, else the checkout it runs from, else None."""
    if os.environ.get("GLUEKIT_COMMIT"):
        return os.environ["GLUEKIT_COMMIT"]
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    text = out.stdout.strip()
    return text if out.returncode == 0 and len(text) == 40 else None


def _calibration_info(meta: dict[str, Any]) -> CalibrationFileInfo:
    info = CalibrationFileInfo.model_validate(clean(meta))
    return info.model_copy(update={"age_days": calibration_age_days(info.date)})


def build_result(run: RunRecord, verdict: tuple[str, list[str]], t_total: float) -> ScanResult:
    """The scan's result from its run and verdict (status, reasons)."""
    st, r, cell = run.state, run.recipe, run.cell
    meta = (run.ctx.calibration.get("meta") or {}) if cell else {}
    return ScanResult(
        scan_id=run.scan_id or run.out_dir.name,
        status=verdict[0],
        reasons=list(verdict[1]),
        scan=ScanInfo(
            path=str(run.scan),
            sha256=run.sha,
            points=st.raw_points,
            points_filtered=len(st.cloud) if st.cloud is not None else 0,
            units=r.units,
        ),
        recipe=RecipeInfo(
            name=r.name,
            path=str(r.path),
            sha256=r.sha256,
            overrides=list(r.overrides),
            params=recipe_params(r),
        ),
        cell=_cell_info(cell, run.robots),
        calibration={k: _calibration_info(v) for k, v in meta.items()},
        run=run_info(run.started),
        versions=versions(),
        naming=None
        if st.naming is None
        else NamingInfo(datum=st.naming.datum, rule=st.naming.rule, renamed=st.naming.renamed),
        seams=seam_entries(st),
        nominal=nominal_entry(st.nominal, r.nominal),
        checks=[check_entry(c) for c in st.checks],
        **run_fields(run, t_total),
    )
