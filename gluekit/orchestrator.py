"""Run one scan through a recipe (and optionally a cell) into ``OUT/<scan-id>/``.

Stages run in the order of docs/architecture.md. Each plugin gets only its
input and the ``RunContext``; the orchestrator records per-stage wall time,
point counts and messages, and writes every output atomically. A stage the
recipe leaves out is skipped and said so in ``result.json``. A stage that
raises ends the scan as ``failed`` with the reason; other scans of a batch
go on. ``result.json`` is written last, so its presence means the scan's
outputs are complete; the folder is built in a staging folder and renamed
into place (``gluekit.staging``), so a crash or a full disk never leaves half
of one. The scan is hashed before and after loading: a file that changed
while it was read (still being copied) fails with that reason.

A scan is ``released`` only when every output it lists (programs, reports,
log, ``result.json``) is on disk: a report that could not be written because
the disk is full or failing discards the whole run and marks it for a retry
(``"retry": True``; the batch redoes it next time), and a report that failed
for another reason makes the scan ``failed`` (no QA report, no release).
Python warnings raised while a scan runs (numpy's RuntimeWarnings, say) are
recorded as that stage's ``warning`` messages instead of being printed; the
active warning filters still decide which are shown (tests turn them into errors).
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import shutil
import tempfile
import time
import traceback
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from gluekit import release, staging
from gluekit.atomic import write_text
from gluekit.errors import GluekitError, StageError
from gluekit.files import scan_fingerprint
from gluekit.pipeline import back, cpu_seconds, front
from gluekit.plugin import Message, RunContext, ScanState
from gluekit.reasons import check_reasons
from gluekit.recipe import Cell, Recipe, StageSpec
from gluekit.registry import Registry, get_registry
from gluekit.result import ScanResult, dump, write_result
from gluekit.run_result import build_result, run_fields
from gluekit.sanitize import safe_id, scan_stem, with_hash
from gluekit.types import Cloud


def scan_id_for(path: Path) -> str:
    """File-system and program-name safe id: the scan's stem (a bag folder's name).

    The one rule of ``gluekit.sanitize.safe_id``, as the batch uses it.
    """
    return safe_id(scan_stem(Path(path)))


def scan_id_in(out_root: Path, scan: Path) -> str:
    """The id ``gluekit run`` gives ``scan`` in ``out_root``: ``scan_id_for``, or, when
    ``OUT/<id>`` holds another scan's output, ``<id>-<hash of the scan's absolute path>``
    (the batch's rule for two scans with one stem), so no run replaces another's folder."""
    sid = scan_id_for(scan)
    old = Path(out_root) / sid / "result.json"
    try:
        data = json.loads(old.read_text(encoding="utf-8"))
        other = str((data.get("scan") or {}).get("path", ""))
    except (OSError, ValueError, AttributeError):
        return sid
    mine = Path(scan).resolve()
    if not other or Path(other).resolve() == mine:
        return sid
    return with_hash(sid, mine.as_posix())


@dataclass
class Front:
    """A scan's run up to its tool frames (``pipeline.front``): what its cells share.

    A scan planned for several cells is loaded, filtered, extracted, fitted, named,
    judged and framed once; each cell's run then starts from a copy of this
    (``run_scan(..., front=...)``). ``failed`` is the reason the front stopped
    (every cell's result then fails with it); the log and messages so far go into
    every cell's own.
    """

    sha: str
    state: ScanState
    stages: list[dict[str, Any]]
    messages: list[Message]
    log_text: str
    failed: str | None = None
    disk_error: OSError | None = None


def compute_front(
    scan: Path, recipe: Recipe, cell: Cell | None, registry: Registry | None = None
) -> Front:
    """Run ``pipeline.front`` for ``scan`` once; ``cell`` gives the naming datum only."""
    scratch = Path(tempfile.mkdtemp(prefix="gluekit-front-"))
    run = _Run(Path(scan), recipe, cell, scratch / "front", registry or get_registry())
    failed: str | None = None
    disk_error: OSError | None = None
    try:
        with _Warnings(run):
            try:
                run.sha = scan_fingerprint(run.scan)
                front(run)
            except GluekitError as err:
                failed = f"{run.ctx.stage or 'load'}: {err}"
            except Exception as err:  # a plugin bug: every cell of the scan fails with it
                failed = f"{run.ctx.stage or 'load'}: {_describe(err)}"
                run.logger.error("unexpected error:\n%s", traceback.format_exc())
                disk_error = _disk_cause(err)
        if failed:
            run.ctx.messages.append(Message("error", run.ctx.stage or "load", failed))
            run.logger.error("%s", failed)
        run.handler.flush()
        log_text = run.log_path.read_text(encoding="utf-8")
        return Front(run.sha, run.state, run.stages, run.ctx.messages, log_text, failed, disk_error)
    finally:
        run.close()
        shutil.rmtree(scratch, ignore_errors=True)


class _Run:
    """State of one scan's run: context, stage records and the log."""

    def __init__(
        self, scan: Path, recipe: Recipe, cell: Cell | None, out_dir: Path, registry: Registry
    ) -> None:
        self.scan, self.recipe, self.cell, self.out_dir = scan, recipe, cell, out_dir
        self.registry = registry
        self.stages: list[dict[str, Any]] = []
        self.outputs: list[str] = []
        self.scratch = Path(tempfile.mkdtemp(prefix="gluekit-"))
        self.logger = logging.getLogger(f"gluekit.scan.{scan_id_for(scan)}")
        self.logger.setLevel(logging.INFO)
        self.logger.propagate = False
        self.log_path = self.scratch / "log.txt"
        self.handler = logging.FileHandler(self.log_path, encoding="utf-8")
        self.handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        self.logger.addHandler(self.handler)
        calibration = dict(cell.calibration) if cell else {}
        self.ctx = RunContext(
            scan_path=scan,
            scratch_dir=self.scratch,
            out_dir=out_dir,
            cell=cell,
            calibration=calibration,
            logger=self.logger,
        )
        for note in recipe.deprecated:
            self.ctx.messages.append(Message("warning", "recipe", note))
        self.state = ScanState(scan_path=scan)
        self.sha = ""
        self.t0 = time.perf_counter()
        self.started = dt.datetime.now(dt.UTC)
        self.holds: list[str] = []
        self.written: list[release.Written] = []
        self.upload: dict[str, Any] | None = None
        self.shared: Front | None = None
        self.scan_id = ""

    def adopt(self, shared: Front) -> None:
        """Start from a scan's shared front: its state, stage records, messages and log."""
        st = shared.state
        self.sha = shared.sha
        self.state = replace(st, paths_robot=[], programs=[], checks=[], result={})
        self.ctx.cloud = st.cloud
        self.stages = [dict(rec) for rec in shared.stages]
        self.ctx.messages = list(shared.messages)
        with self.log_path.open("a", encoding="utf-8") as fh:
            fh.write(shared.log_text)

    @property
    def robots(self) -> dict[str, str]:
        """Robot model names → the maker's names (for the result's cell)."""
        return self.registry.robot_models()

    @property
    def program_entries(self) -> list[dict[str, Any]]:
        """result.json's ``programs`` entries of the files written."""
        return [w.entry for w in self.written]

    def stage(
        self,
        name: str,
        spec: StageSpec | None,
        call: Callable[[Any, Any], Any],
        points_in: int | None = None,
    ) -> Any:
        """Run one stage, recording time and counts; None when skipped."""
        if spec is None:
            self.stages.append({"stage": name, "plugin": None, "status": "skipped", "seconds": 0.0})
            self.ctx.messages.append(Message("info", name, "skipped: not in the recipe/cell"))
            return None
        plugin = self.registry.get(spec.kind, spec.plugin)
        self.ctx.stage = name
        self.logger.info("[%s] start %s", name, spec.plugin)
        t0, cpu0 = time.perf_counter(), cpu_seconds()
        record: dict[str, Any] = {"stage": name, "plugin": spec.plugin, "status": "failed"}
        self.stages.append(record)
        try:
            out = call(plugin.run, spec.params)
        finally:
            record["seconds"] = round(time.perf_counter() - t0, 4)
            cpu_s = cpu_seconds() - cpu0
        record["status"] = "ok"
        if points_in is not None:
            record["points_in"] = points_in
        if isinstance(out, Cloud):
            record["points_out"] = len(out)
        elif isinstance(out, list):
            record["count_out"] = len(out)
        # the CPU time (all threads, user + sys) is for benchmarks/speed.py's stage table
        self.logger.info("[%s] done in %.3f s (cpu %.3f s)", name, record["seconds"], cpu_s)
        return out

    def close(self) -> None:
        self.handler.close()
        self.logger.removeHandler(self.handler)
        shutil.rmtree(self.scratch, ignore_errors=True)


def _status(run: _Run, failed: str | None) -> tuple[str, list[str]]:
    if failed:
        return "failed", [failed]
    reasons = [*run.holds, *(why for v in run.state.acceptance for why in v.reasons())]
    if run.state.nominal is not None:
        reasons += run.state.nominal.reasons
    for check in run.state.checks:
        reasons += check_reasons(check)
    reasons += release.station_reasons(run.state.programs, run.state.checks, len(run.recipe.checks))
    if run.recipe.extract is None or run.recipe.process is None:
        reasons.append("the recipe stops before the process stage: no robot program")
    elif run.cell is None:
        reasons.append("no cell given: no robot program was written")
    elif not run.state.programs:
        reasons.append("no robot program was written")
    if run.cell is not None:
        for key in run.cell.missing_calibration():
            reasons.append(
                f"the cell {run.cell.name!r} gives no {key} calibration (and does not say "
                "`calibration: none`): the program would assume an identity the cell never "
                "measured"
            )
    return ("held" if reasons else "released"), reasons


def _disk_cause(err: BaseException | None) -> OSError | None:
    """The full/failing-disk OSError behind ``err`` (itself or a cause), if any."""
    seen = 0
    while err is not None and seen < 10:
        if isinstance(err, OSError) and staging.is_disk_error(err):
            return err
        err, seen = err.__cause__ or err.__context__, seen + 1
    return None


def _reports(run: _Run) -> tuple[OSError | None, list[str]]:
    """Run the report stages: (a disk error that stopped one, reasons others failed)."""
    failures: list[str] = []
    for i, spec in enumerate(run.recipe.reports):
        try:
            files = run.stage(
                f"report[{i}]:{spec.plugin}", spec, lambda f, p: f(run.state, p, run.ctx)
            )
            run.outputs.extend(files or [])
        except Exception as err:  # a broken report must not lose the result
            run.logger.error("report failed:\n%s", traceback.format_exc())
            disk = _disk_cause(err)
            if disk is not None:
                return disk, failures
            why = f"report[{i}]:{spec.plugin} failed: {_describe(err)}"
            run.ctx.messages.append(Message("error", f"report[{i}]", why))
            failures.append(f"{why}; without its report the scan is not released")
    return None, failures


class _Warnings:
    """Record Python warnings as messages of the running stage instead of printing them."""

    def __init__(self, run: _Run) -> None:
        self.run = run
        self._ctx = warnings.catch_warnings()

    def __enter__(self) -> _Warnings:
        self._ctx.__enter__()
        warnings.showwarning = self.show
        return self

    def __exit__(self, *exc: object) -> None:
        self._ctx.__exit__(*exc)

    def show(self, message: Any, category: type, filename: str, lineno: int, *_: Any) -> None:
        stage = self.run.ctx.stage or "load"
        text = f"{category.__name__}: {message} ({Path(filename).name}:{lineno})"
        self.run.ctx.messages.append(Message("warning", stage, text))
        self.run.logger.warning("[%s] %s", stage, text)


def _missing(out_dir: Path, outputs: list[str]) -> list[str]:
    return [n for n in outputs if not (out_dir / n).is_file()]


def _finish(run: _Run, result: ScanResult, failures: list[str]) -> ScanResult:
    """Fold report failures and missing outputs into the result: such a scan is not released.

    A scan that was released has its programs marked not for production again and its
    reports remade, so the files, the page and result.json agree.
    """
    absent = _missing(run.out_dir, result.outputs)
    if absent:
        failures = [*failures, f"outputs listed but not written: {', '.join(absent)}"]
    if not failures or result.status == "failed":
        return result
    return _downgrade(run, result, [*result.reasons, *failures], retry=False)


def _downgrade(run: _Run, result: ScanResult, reasons: list[str], retry: bool) -> ScanResult:
    """The scan failed after its programs were written as released: mark them, redo reports."""
    for w in run.written:
        (run.out_dir / "programs" / w.name).unlink(missing_ok=True)
    status, reasons = _write_programs(run, ("failed", reasons))
    result = result.model_copy(update={"status": status, "reasons": reasons, "retry": retry})
    run.outputs = [o for o in run.outputs if o not in ("log.txt", "result.json")]
    run.stages[:] = [st for st in run.stages if not st["stage"].startswith("report[")]
    result, _ = _finish_result(run, result)
    return result


def run_scan(
    scan: Path,
    recipe: Recipe,
    cell: Cell | None,
    out_root: Path,
    registry: Registry | None = None,
    *,
    scan_id: str | None = None,
    holds: tuple[str, ...] = (),
    shared: Front | None = None,
    folder: str | None = None,
) -> dict[str, Any]:
    """Process one scan into ``out_root/<scan-id>/``; returns the result dict of ``result.json``.

    Never raises for a bad scan or a failing plugin: those end as ``failed``
    with the reason in ``reasons`` and ``messages``. The folder is written in
    a staging folder and renamed into place when complete (``gluekit.staging``),
    so it is never half written; when the disk is full the previous folder
    stays and the returned result (not written) says so, with ``"retry": True``.
    ``scan_id`` overrides the folder name (the batch's unique, sanitised id).
    ``holds`` are reasons from outside the scan that hold it whatever its checks say
    (the batch's program-name collisions). ``shared`` is the scan's front, computed
    once for several cells (``compute_front``); ``folder`` then names this cell's
    subfolder: ``out_root/<scan-id>/<folder>/``.
    Interrupted (KeyboardInterrupt), the staging folder is removed and the
    interrupt goes on.
    """
    scan = Path(scan)
    root = Path(out_root) / (scan_id or scan_id_for(scan)) if folder else Path(out_root)
    final = root / (folder or scan_id or scan_id_for(scan))
    if folder:
        root.mkdir(parents=True, exist_ok=True)
    out_dir = staging.new_stage(root, final.name)
    published = False
    try:
        run = _Run(scan, recipe, cell, out_dir, registry or get_registry())
        run.holds = list(holds)
        run.shared = shared
        run.scan_id = run.ctx.scan_id = scan_id or scan_id_for(scan)
        try:
            with _Warnings(run):
                typed, disk_error, failures = _run_stages(run)
                try:
                    if disk_error is not None:  # keep nothing of a run that could not write all
                        raise disk_error
                    typed = _finish(run, typed, failures)
                    typed = _write_outputs(run, typed)
                    if typed.status == "released" and run.cell is not None and run.cell.upload:
                        typed = _deliver(run, typed)
                    staging.publish(out_dir, final)
                    published = True
                    result = dump(typed)
                except OSError as err:
                    result = _unwritten(dump(typed), final, err)
        finally:
            run.close()
    finally:
        if not published:
            staging.discard(out_dir)
    return result


def _run_stages(run: _Run) -> tuple[ScanResult, OSError | None, list[str]]:
    """The pipeline and the reports: (result, a disk error that spoils the run, failures)."""
    failed = None
    disk_error: OSError | None = None
    try:
        if run.shared is None:
            run.sha = scan_fingerprint(run.scan)
            front(run)
        else:
            run.adopt(run.shared)
            failed, disk_error = run.shared.failed, run.shared.disk_error
        if failed is None:
            back(run)
    except GluekitError as err:
        failed = f"{run.ctx.stage or 'load'}: {err}"
    except Exception as err:  # a plugin bug: fail this scan, keep the traceback in the log
        failed = f"{run.ctx.stage or 'load'}: {_describe(err)}"
        run.logger.error("unexpected error:\n%s", traceback.format_exc())
        disk_error = _disk_cause(err)
    if failed and (run.shared is None or failed != run.shared.failed):
        run.ctx.messages.append(Message("error", run.ctx.stage or "load", failed))
        run.logger.error("%s", failed)
    verdict = _status(run, failed)
    try:
        verdict = _write_programs(run, verdict)
    except OSError as err:
        disk_error = disk_error or _disk_cause(err) or err
    result = build_result(run, verdict, time.perf_counter() - run.t0)
    result, (report_disk, failures) = _finish_result(run, result)
    return result, disk_error or report_disk, failures


def _write_programs(run: _Run, verdict: tuple[str, list[str]]) -> tuple[str, list[str]]:
    """Write the programs (marked unless released); the verdict, failed if they cannot be.

    Also records result.json's ``upload`` for a cell with an upload target: a scan
    that is not released sends nothing, and says so here and in the log.
    """
    status, reasons = verdict
    note = release.not_for_production_note(status, reasons)
    try:
        run.written = release.write_programs(
            run.state.programs, run.out_dir, status == "released", note, run.registry, run.ctx
        )
    except StageError as err:
        run.ctx.messages.append(Message("error", "post", str(err)))
        status, reasons, run.written = "failed", [f"post: {err}"], []
    run.outputs = [o for o in run.outputs if not o.startswith("programs/")]
    run.outputs += [w.entry["path"] for w in run.written]
    if run.cell is not None and run.cell.upload is not None and status != "released":
        run.upload = release.held_upload(status)
        run.logger.info("upload: %s", run.upload["reason"])
    return status, reasons


def _finish_result(
    run: _Run, result: ScanResult
) -> tuple[ScanResult, tuple[OSError | None, list[str]]]:
    """Run the reports (they read ``state.result``) and add what they add."""
    run.state.result = dump(result)
    outcome = _reports(run)
    return result.model_copy(update=run_fields(run, time.perf_counter() - run.t0)), outcome


def _write_outputs(run: _Run, result: ScanResult) -> ScanResult:
    """log.txt, then result.json (last: its presence means the folder is complete)."""
    run.handler.flush()
    write_text(run.out_dir / "log.txt", run.log_path.read_text(encoding="utf-8"))
    result = result.model_copy(
        update={"outputs": sorted({*result.outputs, "log.txt", "result.json"})}
    )
    write_result(run.out_dir / "result.json", result)
    return result


def _deliver(run: _Run, result: ScanResult) -> ScanResult:
    """Upload a released scan's programs, now that all its outputs are on disk.

    The upload's outcome goes into result.json (written again). A failed upload fails
    the scan for a retry: its programs are marked not for production and the reports
    remade, so the page, the files and result.json agree.
    """
    spec = run.cell.upload if run.cell is not None else None
    if spec is None:
        return result
    refused = release.station_reasons(run.state.programs, run.state.checks, len(run.recipe.checks))
    if refused:  # the verdict holds such a scan already: never send an unchecked station
        result = _downgrade(run, result, refused, retry=False)
        run.upload = release.upload_record(True, False, f"refused: {refused[0]}")
        result = result.model_copy(update=run_fields(run, time.perf_counter() - run.t0))
        return _write_outputs(run, result)
    sent: list[dict[str, Any]] = []
    try:
        for program in run.state.programs:
            files = [
                run.out_dir / "programs" / w.name
                for w in run.written
                if w.entry["name"] == program.name
            ]
            got = run.stage("upload", spec, lambda f, p, g=program, h=files: f(g, h, p, run.ctx))
            sent.append(got or {})
        dry = any(g.get("dry_run") for g in sent)
        why = "dry run: the cell's upload is not enabled" if dry else "sent"
        run.upload = release.upload_record(not dry, not dry, why, {"targets": sent})
    except Exception as err:  # a failed upload must not lose the scan's record
        why = f"upload: {err if isinstance(err, GluekitError) else _describe(err)}"
        run.logger.error("%s", why)
        run.ctx.messages.append(Message("error", "upload", why))
        result = _downgrade(
            run, result, [f"{why}; the program was released but not delivered"], retry=True
        )
        run.upload = release.upload_record(True, False, f"failed: {why}", {"targets": sent})
    result = result.model_copy(update=run_fields(run, time.perf_counter() - run.t0))
    return _write_outputs(run, result)


def _describe(err: Exception) -> str:
    """A failed stage's reason for an unexpected exception."""
    if staging.is_disk_error(err):
        return f"cannot write output: {err}"
    if isinstance(err, OSError) and err.filename:
        return f"cannot read {err.filename}: {err.strerror or err}"
    return f"plugin raised {type(err).__name__}: {err}"


def _unwritten(result: dict[str, Any], final: Path, err: OSError) -> dict[str, Any]:
    """The result of a run whose outputs could not be written (full or failing disk)."""
    why = (
        f"could not write the outputs to {final}: {err.strerror or err}; "
        "nothing of this run was kept (an earlier output folder, if any, is unchanged)"
    )
    return {
        **result,
        "status": "failed",
        "reasons": [why],
        "messages": [
            *result.get("messages", []),
            {"level": "error", "stage": "write", "text": why},
        ],
        "programs": [],
        "outputs": [],
        "retry": True,
    }
