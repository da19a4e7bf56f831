"""Touch-up programs for an inspection's defect stretches, under the plan's release gate.

A stretch is a defect (gap, thin or offset: material is missing in the corner)
extended by the inspect stage's overlap at both ends, clipped to the seam, and
merged with its seam's other stretches where they meet. Excess material cannot be
fixed by laying more: it is listed for manual rework and gets no program.

Each stretch becomes a degree-1 ``Curve`` through the plan's curve sampled every
``STRETCH_STEP_MM`` over it, with the plan's face normals there, and runs through the
same stages as a plan (``orchestrator._Run``): the recipe's frames and process
plugins, the cell's post (one program per stretch, named ``<scan-id>_RW<k>`` by the
post's own naming), then the recipe's checks over all of them, which verify the
poses parsed back from the written text. The verdict and the writing are the plan's
own (``orchestrator._status``, ``orchestrator._write_programs``, ``gluekit.release``):
released only when every check passed and the cell is calibrated, else every rework
program is marked not for production. Uploading waits until the inspection's files
are on disk (``deliver``).
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from gluekit import orchestrator, release, staging
from gluekit.errors import GluekitError, StageError
from gluekit.geometry.polyline import arc_length_mm
from gluekit.plugin import Message
from gluekit.recipe import Cell, Recipe
from gluekit.registry import Registry
from gluekit.types import Cloud, Curve, FitStats, SeamInspection

#: Spacing of a rework stretch's support points along the plan's curve, mm.
STRETCH_STEP_MM = 0.5
#: Defect kinds a touch-up program fixes (material missing in the corner).
PROGRAM_KINDS = ("gap", "thin", "offset")


@dataclass(frozen=True)
class Stretch:
    """One touch-up stretch [s0, s1] (mm along the plan's curve) of one seam."""

    seam_id: str
    s0_mm: float
    s1_mm: float
    kinds: tuple[str, ...]


def stretches(seams: tuple[SeamInspection, ...], lengths: dict[str, float], overlap_mm: float):
    """The stretches to rework by program, per seam in order of s (see the module)."""
    out: list[Stretch] = []
    for seam in seams:
        spans = sorted(
            (
                max(d.s0_mm - overlap_mm, 0.0),
                min(d.s1_mm + overlap_mm, lengths[seam.seam_id]),
                d.kind,
            )
            for d in seam.defects
            if d.kind in PROGRAM_KINDS
        )
        merged: list[list[Any]] = []
        for s0, s1, kind in spans:
            if merged and s0 <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], s1)
                merged[-1][2].add(kind)
            else:
                merged.append([s0, s1, {kind}])
        out += [Stretch(seam.seam_id, a, b, tuple(sorted(k))) for a, b, k in merged]
    return out


def stretch_curve(curve: Curve, s0: float, s1: float, path_id: str) -> Curve:
    """A degree-1 curve through ``curve`` from arc length ``s0`` to ``s1`` (mm), with normals."""
    u_tab, s_tab = curve.arc_length_table()
    n = max(2, int(np.ceil((s1 - s0) / STRETCH_STEP_MM)) + 1)
    u = np.interp(np.linspace(s0, s1, n), s_tab, u_tab)
    pts = curve.evaluate(u)
    chord = arc_length_mm(pts)
    t = chord / chord[-1]
    skin, wall = curve.normals_at(u)
    return Curve(
        seam_id=path_id,
        kind=curve.kind,
        degree=1,
        knots=np.r_[0.0, t, 1.0],
        control_points=pts,
        normal_u=t,
        skin_normals=skin,
        wall_normals=wall,
        fit=FitStats(0.0, 0.0),
        frame=curve.frame,
        stringer=curve.stringer,
        side=curve.side,
    )


@dataclass
class Rework:
    """The rework run: its stretches, the orchestrator run that holds its state, verdict."""

    run: orchestrator._Run
    stretches: list[tuple[Stretch, str, str]]  # (stretch, path id, program name)
    status: str
    reasons: list[str]
    final_dir: Path


def build(
    todo: list[Stretch],
    curves: dict[str, Curve],
    after: Cloud,
    recipe: Recipe,
    cell: Cell,
    out_dir: Path,
    registry: Registry,
    scan_id: str,
) -> Rework:
    """Plan, post and check every stretch; write the programs (marked unless released)
    into ``out_dir/rework/programs/``. The folder appears complete or not at all."""
    stage = staging.new_stage(out_dir, "rework")
    run = orchestrator._Run(after_path(recipe), recipe, cell, stage, registry)
    run.ctx.cloud = run.state.cloud = after
    done: list[tuple[Stretch, str, str]] = []
    failed = None
    try:
        for k, st in enumerate(todo, 1):
            path_id = f"{st.seam_id}-rw{k}"
            name = _one(run, st, curves[st.seam_id], path_id, f"{scan_id}_rw{k}", k)
            done.append((st, path_id, name))
        for i, spec in enumerate(recipe.checks):
            report = run.stage(
                f"rework check[{i}]:{spec.plugin}",
                spec,
                lambda f, p: f(run.state.paths_robot, run.state.programs, p, run.ctx),
            )
            run.state.checks.append(report)
    except GluekitError as err:
        failed = f"rework {run.ctx.stage}: {err}"
    status, reasons = orchestrator._status(run, failed)
    status, reasons = orchestrator._write_programs(run, (status, reasons))
    final = out_dir / "rework"
    try:
        _replace(stage, final)
    except OSError:
        staging.discard(stage)
        raise
    return Rework(run, done, status, reasons, final)


def _replace(stage: Path, final: Path) -> None:
    """Put the new ``rework/`` folder in place of an earlier inspection's (a real folder,
    never a link): moved aside next to it, the new one published, the old one removed."""
    old = None
    if final.is_dir() and not final.is_symlink():
        old = Path(tempfile.mkdtemp(prefix=".rework-previous-", dir=final.parent)) / "rework"
        final.rename(old)
    try:
        staging.publish(stage, final)
    except OSError:
        if old is not None and not final.exists():
            old.rename(final)  # the earlier rework stays as it was
        raise
    if old is not None:
        shutil.rmtree(old.parent, ignore_errors=True)


def after_path(recipe: Recipe) -> Path:
    """The path the rework run is named after (its log's and messages' scan)."""
    return Path(f"{recipe.name}-rework")


def _one(run: orchestrator._Run, st: Stretch, curve: Curve, path_id: str, stem: str, k: int) -> str:
    """Frames, process and post of one stretch; its program's name."""
    r, ctx = run.recipe, run.ctx
    sub = stretch_curve(curve, st.s0_mm, st.s1_mm, path_id)
    paths = run.stage(f"rework[{k}] frames", r.frames, lambda f, p: f([sub], p, ctx)) or []
    robot = run.stage(f"rework[{k}] process", r.process, lambda f, p: f(paths, p, ctx)) or []
    if not robot:
        raise StageError("the recipe has no frames or process stage to plan a touch-up with")
    named = replace(ctx, out_dir=Path(run.scratch) / stem)  # the post names its program so
    cell = run.cell
    program = run.stage(
        f"rework[{k}] post", cell.post if cell else None, lambda f, p: f(robot, p, named)
    )
    if program is None:
        raise StageError("no cell post-processor to write a touch-up program")
    run.state.paths_scan += paths
    run.state.paths_robot += robot
    run.state.programs.append(program)
    return str(program.name)


def deliver(rw: Rework) -> dict[str, Any] | None:
    """Upload a released rework's programs (all files are on disk by now); the record.

    A failed upload fails the rework: its programs are rewritten marked not for
    production, as a plan's are.
    """
    run = rw.run
    spec = run.cell.upload if run.cell is not None else None
    if spec is None:
        return None
    if rw.status != "released":
        return release.held_upload(rw.status)
    sent: list[dict[str, Any]] = []
    try:
        for program in run.state.programs:
            files = [
                rw.final_dir / "programs" / w.name
                for w in run.written
                if w.entry["name"] == program.name
            ]
            got = run.stage("upload", spec, lambda f, p, g=program, h=files: f(g, h, p, run.ctx))
            sent.append(got or {})
    except Exception as err:  # a failed upload must not lose the inspection's record
        why = f"upload: {err if isinstance(err, GluekitError) else orchestrator._describe(err)}"
        run.ctx.messages.append(Message("error", "upload", why))
        for w in run.written:
            (rw.final_dir / "programs" / w.name).unlink(missing_ok=True)
        run.out_dir = rw.final_dir
        rw.status, rw.reasons = orchestrator._write_programs(
            run, ("failed", [f"{why}; the rework was released but not delivered"])
        )
        return release.upload_record(True, False, f"failed: {why}", {"targets": sent})
    dry = any(g.get("dry_run") for g in sent)
    why = "dry run: the cell's upload is not enabled" if dry else "sent"
    return release.upload_record(not dry, not dry, why, {"targets": sent})


def entries(rw: Rework) -> list[dict[str, Any]]:
    """result-style ``programs`` entries, paths relative to the scan's folder."""
    return [{**w.entry, "path": f"rework/{w.entry['path']}"} for w in rw.run.written]


def fields(rw: Rework | None) -> dict[str, Any]:
    """inspection.json's ``programs``, ``rework`` and ``upload``."""
    if rw is None:
        return {"programs": [], "rework": None, "upload": None}
    from gluekit.run_result import check_entry

    stretches = [
        {
            "seam_id": s.seam_id,
            "path_id": pid,
            "program": name,
            "s0_mm": round(s.s0_mm, 3),
            "s1_mm": round(s.s1_mm, 3),
            "kinds": list(s.kinds),
        }
        for s, pid, name in rw.stretches
    ]
    return {
        "programs": entries(rw),
        "rework": {
            "status": rw.status,
            "reasons": rw.reasons,
            "stretches": stretches,
            "checks": [check_entry(c) for c in rw.run.state.checks],
            "stages": rw.run.stages,
        },
        "upload": rw.run.upload,
    }
