"""Inspect one after-scan against its plan into ``OUT/<scan-id>/inspection.json``.

The plan is a scan's ``result.json``: its seams' fitted curves (rebuilt exactly from
``seams[].curve``), the process stage's planned volumes, the recipe and cell it ran
with, and its own scan (path, sha256). The before-scan is ``--before`` or the plan's
scan: when that file is missing the beads are measured against the plan's fitted
faces; when it has changed since the plan (sha256) the inspection stops unless
``--before`` names the scan to use. The recipe's ``inspect:`` stage (or the only
installed inspect plugin, with its defaults) registers and measures
(``gluekit.types.InspectionJob`` → ``Inspection``); the touch-up programs follow
(``gluekit.inspection.rework``), then the reports that read inspections (report
plugins whose ``extras["reads"]`` is ``gluekit.inspection/1``), and inspection.json
last. A released rework is uploaded after that, as a plan is.

Never raises for a bad after-scan or a failing plugin: those end as ``failed`` with
the reason. Bad usage (a missing or unreadable plan, recipe or cell, a missing
after-scan) raises ``InputError`` / ``RecipeError``.
"""

from __future__ import annotations

import time
import traceback
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from gluekit.errors import GluekitError, InputError, StageError
from gluekit.files import scan_fingerprint
from gluekit.inspection import entries, rework
from gluekit.inspection.inputs import (
    Inputs,
    check_units,
    load_scan,
    plan_curves,
    planned,
    resolve,
)
from gluekit.inspection.result import SCHEMA, InspectionResult, dump, write_inspection
from gluekit.plugin import Message, RunContext, ScanState
from gluekit.recipe import StageSpec
from gluekit.registry import Registry, get_registry
from gluekit.result import clean, versions
from gluekit.types import Cloud, Curve, Inspection, InspectionJob

INSPECTION_FILE = "inspection.json"
#: The rework's checks see the after-scan where a gun can come near a touch-up (mm): up
#: to this far out along the tool axis (nozzle, body, approach) ...
GUN_REACH_MM = 400.0
#: ... and this far to the sides (the gun's radius, its tilt, the clearance).
GUN_SIDE_MM = 100.0


@dataclass
class _Outcome:
    """What the inspection produced so far (filled step by step; ``failed`` stops it)."""

    ctx: RunContext
    curves: list[Curve] = field(default_factory=list)
    spec: StageSpec | None = None
    after: Cloud | None = None
    after_info: dict[str, Any] | None = None
    before_info: dict[str, Any] | None = None
    found: Inspection | None = None
    failed: str | None = None
    rework: rework.Rework | None = None
    timings: dict[str, float] = field(default_factory=dict)
    fields: dict[str, Any] | None = None  # inspection.json's measured sections, once built


def inspect_scan(
    after: Path,
    plan: Path,
    out_root: Path | None = None,
    recipe: Path | None = None,
    cell: Path | None = None,
    before: Path | None = None,
    overrides: list[str] | None = None,
    registry: Registry | None = None,
) -> dict[str, Any]:
    """Inspect ``after`` against ``plan``; write ``OUT/<scan-id>/inspection.json`` and the
    rest; return inspection.json's content. ``out_root`` defaults to the plan's OUT."""
    registry = registry or get_registry()
    ins = resolve(after, plan, out_root, recipe, cell, before, list(overrides or []), registry)
    t0 = time.perf_counter()
    calib = dict(ins.cell.calibration) if ins.cell else {}
    ctx = RunContext(
        scan_path=ins.after, out_dir=ins.out_dir, cell=ins.cell, calibration=calib, stage="inspect"
    )
    ctx.messages += ins.messages
    out = _Outcome(ctx)
    try:
        _measure(ins, out, registry)
        _rework(ins, out, registry)
    except GluekitError as err:
        out.failed = str(err)
    except Exception as err:  # a plugin bug: fail this inspection, keep the traceback
        out.failed = f"{ctx.stage}: plugin raised {type(err).__name__}: {err}"
        ctx.messages.append(Message("error", ctx.stage, traceback.format_exc()[-2000:]))
    if out.failed:
        ctx.messages.append(Message("error", ctx.stage or "inspect", out.failed))
    return _write(ins, out, registry, t0)


def _measure(ins: Inputs, out: _Outcome, registry: Registry) -> None:
    """Curves, scans, the inspect plugin: ``out.found`` (raises to fail the inspection)."""
    out.curves = plan_curves(ins.plan)
    if not out.curves:
        raise StageError(
            f"{ins.plan_path}: the plan has no fitted seams to inspect "
            f"(its status: {ins.plan.status}{_first(ins.plan.reasons)})"
        )
    out.spec = ins.spec
    t = time.perf_counter()
    after, before = _load(ins, out, registry)
    check_units(after, out.curves, ins.after, ins.recipe.units)
    out.timings["load"] = time.perf_counter() - t
    area, volume = planned(ins.plan)
    job = InspectionJob(after, tuple(out.curves), before, area, volume)
    out.ctx.stage = f"inspect:{out.spec.plugin}"
    out.found = registry.get("inspect", out.spec.plugin).run(job, out.spec.params, out.ctx)
    out.timings |= {f"inspect.{k}": v for k, v in out.found.timings_s.items()}
    moved = out.found.registration.plan_from_after
    out.after = (
        after
        if not out.found.registration.moved
        else Cloud(after.points @ moved[:3, :3].T + moved[:3, 3], frame="scan")
    )


def _load(ins: Inputs, out: _Outcome, registry: Registry) -> tuple[Cloud, Cloud | None]:
    """Both scans, hashed and read at the same time (threads: reading, parsing and
    hashing release the GIL); their messages in a fixed order, the before-scan's first."""
    ctx_b, ctx_a = replace(out.ctx, messages=[]), replace(out.ctx, messages=[])
    with ThreadPoolExecutor(3) as pool:
        before = pool.submit(_before, ins, out, registry, ctx_b)
        sha = pool.submit(scan_fingerprint, ins.after)
        after = pool.submit(load_scan, ins.after, ins.recipe.units, ins.recipe, registry, ctx_a)
        try:
            cloud_b = before.result()
        finally:
            out.ctx.messages += ctx_b.messages
        cloud_a = after.result()
        out.ctx.messages += ctx_a.messages
        out.after_info = {
            "path": str(ins.after),
            "sha256": sha.result(),
            "points": len(cloud_a),
            "units": ins.recipe.units,
        }
    return cloud_a, cloud_b


def _before(ins: Inputs, out: _Outcome, registry: Registry, ctx: RunContext) -> Cloud | None:
    """The before-scan, after checking it is the plan's (sha256) unless ``--before`` named it."""
    if ins.before is None:
        return None
    sha = scan_fingerprint(ins.before)
    if sha != ins.plan.scan.sha256:
        if not ins.before_given:
            raise InputError(
                f"{ins.before}: the plan's scan changed since the plan (sha256 "
                f"{ins.plan.scan.sha256[:12]}… in {ins.plan_path}, {sha[:12]}… now); give "
                f"--before SCAN to inspect against it anyway"
            )
        ctx.warn(
            f"--before {ins.before} is not the plan's scan (sha256 {sha[:12]}…, the plan's "
            f"{ins.plan.scan.sha256[:12]}…); the registration tells whether it is the same panel"
        )
    units = ins.plan.scan.units or ins.recipe.units
    cloud = load_scan(ins.before, units, ins.recipe, registry, ctx)
    out.before_info = {"path": str(ins.before), "sha256": sha, "points": len(cloud), "units": units}
    return cloud


def _rework(ins: Inputs, out: _Outcome, registry: Registry) -> None:
    """Touch-up programs for the defects, when there is a cell to write them for."""
    found = out.found
    if found is None or found.reasons:
        return
    lengths = {c.seam_id: c.length_mm for c in out.curves}
    todo = rework.stretches(found.seams, lengths, found.rework_overlap_mm)
    if not todo:
        return
    if ins.cell is None:
        out.ctx.warn("no cell given: no rework program was written")
        return
    t = time.perf_counter()
    cloud = _around(out.after, todo, {c.seam_id: c for c in out.curves})
    for i, spec in enumerate(ins.recipe.filters):  # the checks see the cloud as plans do
        plugin = registry.get("filter", spec.plugin)
        out.ctx.stage = f"rework filter[{i}]:{spec.plugin}"
        cloud = plugin.run(cloud, spec.params, out.ctx)
    curves = {c.seam_id: c for c in out.curves}
    out.rework = rework.build(
        todo, curves, cloud, ins.recipe, ins.cell, ins.out_dir, registry, ins.plan.scan_id
    )
    out.ctx.messages += out.rework.run.ctx.messages
    out.timings["rework"] = time.perf_counter() - t


def _around(cloud: Cloud, todo: list[rework.Stretch], curves: dict[str, Curve]) -> Cloud:
    """The after-scan's points a gun laying the touch-ups can come near: in the box around
    each stretch and the stretch moved ``GUN_REACH_MM`` out along its corner's bisector
    (the tool axis), widened by ``GUN_SIDE_MM``. What the rework's checks (the gun's
    clearance) need, without filtering the whole scan. (The boxes' union box is cut out
    first, one column at a time: most of a panel's points are outside it.)"""
    boxes = []
    for st in todo:
        curve = curves[st.seam_id]
        u_tab, s_tab = curve.arc_length_table()
        u = np.interp(np.linspace(st.s0_mm, st.s1_mm, 20), s_tab, u_tab)
        pts = curve.evaluate(u)
        skin, wall = curve.normals_at(u)
        axis = (skin + wall) / np.linalg.norm(skin + wall, axis=1, keepdims=True)
        reach = np.concatenate([pts, pts + GUN_REACH_MM * axis])
        boxes.append((reach.min(axis=0) - GUN_SIDE_MM, reach.max(axis=0) + GUN_SIDE_MM))
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    x = cloud.points[:, 0]
    idx = np.flatnonzero((x >= lo[0]) & (x <= hi[0]))
    for k in (1, 2):
        col = cloud.points[idx, k]
        idx = idx[(col >= lo[k]) & (col <= hi[k])]
    pts = cloud.points[idx]
    keep = np.zeros(len(idx), bool)
    for b_lo, b_hi in boxes:
        keep |= np.all((pts >= b_lo) & (pts <= b_hi), axis=1)
    return Cloud(pts[keep], frame=cloud.frame)


def _status(out: _Outcome) -> tuple[str, list[str]]:
    """pass, rework or failed, and why."""
    if out.failed:
        return "failed", [out.failed]
    found = out.found
    if found is None:
        return "failed", ["the inspection did not run"]
    reasons = list(found.reasons) + entries.defect_summary(found.seams)
    if out.rework is not None and out.rework.status != "released":
        why = out.rework.reasons[0] if out.rework.reasons else "not checked"
        reasons.append(f"the rework programs are {out.rework.status}: {why}")
    if found.reasons:
        return "failed", reasons
    return ("rework" if any(s.verdict == "rework" for s in found.seams) else "pass"), reasons


def _model(
    ins: Inputs, out: _Outcome, t0: float, outputs: list[str], registry: Registry
) -> InspectionResult:
    """inspection.json as the model (validated here)."""
    from gluekit.run_result import _cell_info

    status, reasons = _status(out)
    report = ins.plan_path.parent / "report.html"
    limit = getattr(out.spec.params, "registration_limit_mm", None) if out.spec else None
    r = ins.recipe
    data: dict[str, Any] = {
        "schema": SCHEMA,
        "scan_id": ins.plan.scan_id,
        "status": status,
        "reasons": reasons,
        "plan": {
            "path": str(ins.plan_path),
            "sha256": ins.plan_sha,
            "scan_sha256": ins.plan.scan.sha256,
            "report": _relative(report, ins.out_dir) if report.is_file() else None,
        },
        "after_scan": out.after_info
        or {"path": str(ins.after), "sha256": "", "points": 0, "units": r.units},
        "before_scan": out.before_info,
        "recipe": {
            "name": r.name,
            "path": str(r.path),
            "sha256": r.sha256,
            "overrides": list(r.overrides),
        },
        "cell": _cell_info(ins.cell, registry.robot_models()),
        "inspect": None
        if out.spec is None
        else {"plugin": out.spec.plugin, "params": out.spec.params.model_dump(mode="json")},
        **_found_fields(ins, out, limit),
        **rework.fields(out.rework),
        "messages": [vars(m) for m in out.ctx.messages],
        "versions": versions(),
        "timings_s": {
            **{k: round(v, 4) for k, v in out.timings.items()},
            "total": round(time.perf_counter() - t0, 4),
        },
        "outputs": sorted(outputs),
    }
    return InspectionResult.model_validate(clean(data))


def _found_fields(ins: Inputs, out: _Outcome, limit: float | None) -> dict[str, Any]:
    """inspection.json's measured sections, built once (``_write`` makes the model up to
    three times: before and after the reports, after an upload)."""
    if out.fields is None:
        out.fields = entries.found_fields(
            out.found,
            {c.seam_id: c.kind for c in out.curves},
            entries.robot_from_scan(out.ctx.calibration),
            ins.cell.name if ins.cell else None,
            limit,
        )
    return out.fields


def _relative(path: Path, base: Path) -> str:
    try:
        return path.resolve().relative_to(base.resolve()).as_posix()
    except ValueError:
        import os

        return Path(os.path.relpath(path.resolve(), base.resolve())).as_posix()


def _reports(ins: Inputs, out: _Outcome, model: InspectionResult, registry: Registry) -> list[str]:
    """Run every report plugin that reads inspections (the recipe's parameters if it lists it)."""
    given = {s.plugin: s for s in ins.recipe.reports}
    written: list[str] = []
    for kind, name in registry.names("report"):
        try:
            plugin = registry.get(kind, name)
        except GluekitError as err:  # say so: a page that cannot load must not vanish quietly
            out.ctx.messages.append(Message("warning", f"report:{name}", str(err)))
            continue
        if plugin.extras.get("reads") != SCHEMA:
            continue
        params = given[name].params if name in given else plugin.params()
        state = ScanState(
            scan_path=ins.after, cloud=out.after, curves=out.curves, result=dump(model)
        )
        out.ctx.stage = f"report:{name}"
        try:
            written += plugin.run(state, params, out.ctx) or []
        except Exception as err:  # a broken page must not lose inspection.json
            out.ctx.messages.append(Message("error", out.ctx.stage, f"report failed: {err}"))
    return written


def _write(ins: Inputs, out: _Outcome, registry: Registry, t0: float) -> dict[str, Any]:
    """Reports, then inspection.json (last), then the rework's upload; the content."""
    ins.out_dir.mkdir(parents=True, exist_ok=True)
    programs = [] if out.rework is None else [e["path"] for e in rework.entries(out.rework)]
    model = _model(ins, out, t0, [*programs, INSPECTION_FILE], registry)
    pages = _reports(ins, out, model, registry)
    model = _model(ins, out, t0, [*programs, *pages, INSPECTION_FILE], registry)
    write_inspection(ins.out_dir / INSPECTION_FILE, model)
    if out.rework is not None:
        record = rework.deliver(out.rework)
        if record is not None:
            out.rework.run.upload = record
            model = _model(ins, out, t0, [*programs, *pages, INSPECTION_FILE], registry)
            write_inspection(ins.out_dir / INSPECTION_FILE, model)
        out.rework.run.close()
    return dump(model)


def _first(reasons: list[str]) -> str:
    return f"; {reasons[0]}" if reasons else ""
