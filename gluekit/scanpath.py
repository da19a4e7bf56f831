"""``gluekit scanpath RECIPE --cell CELL -o DIR``: the robot program that scans a panel.

From the recipe's design seams (``nominal:``, part frame), placed in the robot frame
with the given fixture placement (``robot_from_part = robot_from_tracker @
tracker_from_part``: the recipe's ``nominal.tracker_from_part`` file, or with ``cell``
or the key left out the cell's ``calibration.tracker_from_part``; ``auto`` needs a
scan and is refused), and the cell's ``scanner:`` block, it plans one pass per lane
and tilt (``scanpath_plan``), then treats the passes like a sealing program's tool
paths:

1. the recipe's checks that have a ``solve`` extra (the reach check) attach their
   joint solution, with ``flange_from_tcp = flange_from_scanner @
   scanner_from_stripe`` (the TCP is the stripe centre at stand-off);
2. the cell's post writes the program, its options overridden by ``scanner.post``
   (the scanner's tool number) and with no flow command: every post option
   ``flow_*`` whose default is None (the flow output) is set to None; no path has
   gun events, and the posts write no dispenser I/O for scanner passes (``kind``
   ``SCAN_PASS``: no gun off, ready request or wait for ready);
3. the same checks verify the program as written (its readback);
4. the scanner's clearance from the panel as designed (``scanpath_clear``: the
   housing ``scanner.body_mm`` at stand-off behind every pose, against the design's
   skin and a ``keep_out_mm`` layer over it); every pose closer than
   ``clearance_mm`` holds the program, named by pass;
5. the release gate (``gluekit.release``): the program is ``released`` only when
   every check passed, no pose is too close, the cell gives ``robot_from_tracker``
   (or says ``calibration: none``) and ``scanner.post`` names the scanner's tool;
   otherwise its files say NOT FOR PRODUCTION in their first line.

Writes ``DIR/programs/…`` and ``DIR/scanpath.json`` (``ScanPathFile``), atomically.
Exit 0 released, 1 held, 2 bad input (one line each, file:line where there is one).
Nothing is uploaded.
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gluekit import release
from gluekit.atomic import write_text
from gluekit.calibration import fixture_placement
from gluekit.errors import GluekitError, Problem, RecipeError
from gluekit.plugin import RunContext
from gluekit.reasons import check_reasons
from gluekit.recipe import Cell, Recipe, StageSpec, load_cell, load_recipe
from gluekit.registry import Registry, get_registry
from gluekit.sanitize import safe_id
from gluekit.scanpath_clear import clearance_reasons, pass_clearances
from gluekit.scanpath_model import (
    CellScanner,
    ClearanceVerdict,
    ProgramEntry,
    ReachVerdict,
    ScanPass,
    ScanPathFile,
)
from gluekit.scanpath_plan import Lane, pass_poses, plan_lanes
from gluekit.types import SCAN_PASS, CheckReport, Program, ToolPath
from gluekit.yamlpos import load_yaml_raw

EXIT_OK, EXIT_HELD, EXIT_USAGE = 0, 1, 2


def _usage(path: object, key: str, text: str) -> RecipeError:
    return RecipeError([Problem(str(path), 0, 0, key, text)])


def placement(recipe: Recipe, cell: Cell) -> tuple[np.ndarray, str]:
    """(tracker_from_part, ``recipe`` | ``cell``); RecipeError naming the key otherwise.

    ``gluekit.calibration.fixture_placement``'s precedence: the recipe's file; ``cell``
    or the key left out: the cell's ``calibration.tracker_from_part``; ``auto`` (and
    ``cell`` or left out without a cell placement) is refused: no scan exists yet.
    """
    params = recipe.nominal.params if recipe.nominal is not None else None
    word = getattr(params, "tracker_from_part", None)
    given = getattr(params, "given_tracker_from_part", None)
    from_cell = cell.calibration.get("tracker_from_part")
    mat, source, why = fixture_placement(word, given, from_cell)
    if mat is not None:
        return np.asarray(mat, dtype=float), source
    text = why or (
        "auto placement registers a scan, and the scan program is planned before one "
        "exists: give the fixture's placement (a kind: tracker_from_part file) here or "
        "in the cell (calibration.tracker_from_part)"
    )
    if from_cell is not None:
        text += "; the cell gives one: say `cell` (or leave the key out) to use it"
    _, marks, _ = load_yaml_raw(recipe.path)
    raise RecipeError([marks.problem(("nominal", "tracker_from_part"), text)])


def _robot_from_tracker(cell: Cell, holds: list[str]) -> np.ndarray:
    mat = cell.calibration.get("robot_from_tracker")
    if mat is not None:
        return np.asarray(mat, dtype=float)
    if not cell.calibration_none:
        holds.append(
            f"the cell {cell.name!r} gives no robot_from_tracker calibration (and does not say "
            "`calibration: none`): the passes would assume an identity the cell never measured"
        )
    return np.eye(4)


def _tool_path(pid: str, part_from_tcp: np.ndarray, roles: list[str], block: Any) -> ToolPath:
    """A pass as a tool path (part frame here; ``_to_robot`` maps it)."""
    back = part_from_tcp[[0, -1], :3, 2] * -block.approach_mm
    first, last = part_from_tcp[0].copy(), part_from_tcp[-1].copy()
    first[:3, 3] += back[0]
    last[:3, 3] += back[1]
    poses = np.concatenate([first[None], part_from_tcp, last[None]])
    steps = np.linalg.norm(np.diff(part_from_tcp[:, :3, 3], axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(steps)]
    s_mm = np.r_[0.0, s, s[-1]]
    speed = np.full(len(poses), block.speed_mm_s)
    return ToolPath(
        seam_id=pid,
        poses=poses,
        s_mm=s_mm,
        roles=("approach", *roles, "retract"),
        frame="part",
        speed_mm_s=speed,
        kind=SCAN_PASS,
    )


def plan_paths(
    lanes: list[Lane], block: Any, robot_from_part: np.ndarray
) -> tuple[list[ToolPath], list[dict[str, Any]]]:
    """Robot-frame tool paths of every pass (lane × tilt), alternating direction."""
    paths, info = [], []
    k = 0
    for li, lane in enumerate(lanes):
        for tilt in block.tilt_deg:
            direction = 1 if k % 2 == 0 else -1
            part = pass_poses(lane, tilt, direction, block)
            swap = {"lead_in": "lead_out", "lead_out": "lead_in"}
            roles = (
                list(lane.roles)
                if direction > 0
                else [swap.get(r, r) for r in reversed(lane.roles)]
            )
            k += 1
            path = _tool_path(f"scan{k:02d}", part, roles, block)
            robot = np.einsum("ij,mjk->mik", robot_from_part, path.poses)
            paths.append(
                ToolPath(
                    seam_id=path.seam_id,
                    poses=robot,
                    s_mm=path.s_mm,
                    roles=path.roles,
                    frame="robot",
                    speed_mm_s=path.speed_mm_s,
                    kind=SCAN_PASS,
                    meta={"seams": list(lane.seams)},
                )
            )
            info.append(
                {"lane": li, "tilt": float(tilt), "direction": direction, "part": path.poses}
            )
    return paths, info


def _flow_off(spec: StageSpec) -> StageSpec:
    """The post's spec with every ``flow_*`` option whose default is None set to None."""
    fields = type(spec.params).model_fields
    off = {n: None for n, f in fields.items() if n.startswith("flow_") and f.default is None}
    if not off:
        return spec
    params = type(spec.params).model_validate({**spec.params.model_dump(), **off})
    return StageSpec(spec.kind, spec.plugin, params, key=spec.key)


def _kin_checks(recipe: Recipe, registry: Registry) -> list[tuple[StageSpec, Any]]:
    out = []
    for spec in recipe.checks:
        solve = registry.get(spec.kind, spec.plugin).extras.get("solve")
        if callable(solve):
            out.append((spec, solve))
    if not out:
        raise _usage(
            recipe.path,
            "checks",
            "the recipe has no check with a solve step (the reach check): a scan program "
            "is never written unchecked",
        )
    return out


def run_checks(
    paths: list[ToolPath], recipe: Recipe, cell: Cell, ctx: RunContext, registry: Registry
) -> tuple[list[ToolPath], Program, list[CheckReport]]:
    """Solve → post → check, as ``pipeline.back`` does for a sealing program."""
    checks = _kin_checks(recipe, registry)
    for i, (spec, solve) in enumerate(checks):
        ctx.stage = f"solve[{i}]:{spec.plugin}"
        paths = solve(paths, spec.params, ctx)
    post = _flow_off(cell.scanner.post)  # type: ignore[union-attr]
    ctx.stage = "post"
    program = registry.get("post", post.plugin).run(paths, post.params, ctx)
    reports = []
    for i, (spec, _) in enumerate(checks):
        ctx.stage = f"check[{i}]:{spec.plugin}"
        reports.append(registry.get(spec.kind, spec.plugin).run(paths, [program], spec.params, ctx))
    return paths, program, reports


def _file_info(path: Path, name: str, sha: str) -> dict[str, str]:
    return {"path": str(path), "name": name, "sha256": sha}


@dataclass(frozen=True)
class _Plan:
    """What the scan program is planned from: placement, hold reasons and lanes."""

    tracker_from_part: np.ndarray
    source: str
    robot_from_tracker: np.ndarray
    holds: list[str]
    lanes: list[Lane]
    scanner: CellScanner

    @property
    def robot_from_part(self) -> np.ndarray:
        return self.robot_from_tracker @ self.tracker_from_part


def _plan(recipe: Recipe, cell: Cell) -> _Plan:
    """Check the inputs, place the design, plan the lanes; RecipeError for bad input."""
    if recipe.nominal is None:
        raise _usage(recipe.path, "nominal", "the recipe has no nominal: section (design seams)")
    if cell.scanner is None or cell.scanner.post is None:
        raise _usage(cell.path, "scanner", "the cell has no scanner: block (see docs/scanpath.md)")
    tracker_from_part, source = placement(recipe, cell)
    holds: list[str] = []
    robot_from_tracker = _robot_from_tracker(cell, holds)
    if not cell.scanner.block.post:
        holds.append(
            "the cell's scanner.post gives no options (the scanner's tool number): the program "
            "would run the scanner's poses with the gun's tool"
        )
    try:
        lanes = plan_lanes(recipe.nominal.params.layout, cell.scanner.block)
    except ValueError as err:
        raise _usage(cell.path, "scanner", str(err)) from err
    return _Plan(tracker_from_part, source, robot_from_tracker, holds, lanes, cell.scanner)


def scanpath(
    recipe: Recipe, cell: Cell, out: Path, registry: Registry | None = None
) -> ScanPathFile:
    """Plan, check, post and write the scan program; the ``scanpath.json`` content."""
    registry = registry or get_registry()
    plan = _plan(recipe, cell)
    scanner = plan.scanner
    paths, info = plan_paths(plan.lanes, scanner.block, plan.robot_from_part)
    with tempfile.TemporaryDirectory(prefix="gluekit-scanpath-") as scratch:
        ctx = RunContext(
            scan_id=safe_id(f"scan_{recipe.name}"),
            scratch_dir=Path(scratch),
            out_dir=out,
            cell=cell,
            calibration={**cell.calibration, "flange_from_tcp": scanner.flange_from_tcp()},
            logger=logging.getLogger("gluekit.scanpath"),
        )
        paths, program, reports = run_checks(paths, recipe, cell, ctx, registry)
    clearance = _clearance(paths, info, recipe, scanner.block)
    reasons = [
        *plan.holds,
        *(r for rep in reports for r in check_reasons(rep)),
        *clearance.reasons,
    ]
    status = "held" if reasons else "released"
    note = release.not_for_production_note(status, reasons)
    written = release.write_programs([program], out, status == "released", note, registry, ctx)
    layout = recipe.nominal.params.layout  # type: ignore[union-attr]
    result = ScanPathFile(
        status=status,
        reasons=reasons,
        recipe=_file_info(recipe.path, recipe.name, recipe.sha256),
        cell=_file_info(cell.path, cell.name, cell.sha256),
        nominal_file=layout.file,
        seams=[s.id for s in layout.seams],
        placement=plan.source,  # type: ignore[arg-type]
        tracker_from_part=plan.tracker_from_part.tolist(),
        robot_from_tracker=plan.robot_from_tracker.tolist(),
        robot_from_part=plan.robot_from_part.tolist(),
        flange_from_tcp=scanner.flange_from_tcp().tolist(),
        scanner=scanner.block.model_dump(mode="json"),
        passes=_passes(paths, info, plan.lanes),
        reach=_verdict(reports),
        clearance=clearance,
        programs=[ProgramEntry(**w.entry) for w in written],
        messages=[f"{m.level}: {m.stage}: {m.text}" for m in ctx.messages],
    )
    write_text(out / "scanpath.json", result.dump_json())
    return result


def _clearance(
    paths: list[ToolPath], info: list[dict[str, Any]], recipe: Recipe, block: Any
) -> ClearanceVerdict:
    """The scanner body's clearance from the design along every pass (``scanpath_clear``)."""
    layout = recipe.nominal.params.layout  # type: ignore[union-attr]
    passes = [(p.seam_id, m["tilt"], m["part"]) for p, m in zip(paths, info, strict=True)]
    found = pass_clearances(passes, layout, block)
    roles = {p.seam_id: p.roles for p in paths}
    reasons = clearance_reasons(found, roles, block)
    return ClearanceVerdict(
        passed=not reasons,
        clearance_mm=block.clearance_mm,
        keep_out_mm=block.keep_out_mm,
        body_mm=[list(axis) for axis in block.body_mm],
        min_mm=round(min(float(c.per_pose_mm.min()) for c in found), 3),
        per_pass_min_mm={c.pass_id: round(float(c.per_pose_mm.min()), 3) for c in found},
        too_close={c.pass_id: list(c.too_close) for c in found if c.too_close},
        reasons=reasons,
    )


def _verdict(reports: list[CheckReport]) -> ReachVerdict:
    metrics: dict[str, float] = {}
    for rep in reports:
        metrics.update({f"{rep.name}.{k}": float(v) for k, v in rep.metrics.items()})
    return ReachVerdict(
        passed=all(r.passed for r in reports),
        checks=[r.name for r in reports],
        reasons=[r for rep in reports for r in check_reasons(rep)],
        metrics=metrics,
    )


def _passes(paths: list[ToolPath], info: list[dict[str, Any]], lanes: list[Lane]) -> list[ScanPass]:
    out = []
    for path, meta in zip(paths, info, strict=True):
        lane = lanes[meta["lane"]]
        scan = [i for i, r in enumerate(path.roles) if r not in ("approach", "retract")]
        out.append(
            ScanPass(
                id=path.seam_id,
                lane=meta["lane"],
                seams=list(lane.seams),
                tilt_deg=meta["tilt"],
                direction=meta["direction"],
                speed_mm_s=float(path.speed_mm_s[scan[0]]),  # type: ignore[index]
                length_mm=float(path.s_mm[scan[-1]] - path.s_mm[scan[0]]),
                roles=list(path.roles),
                s_mm=[round(float(v), 4) for v in path.s_mm],
                robot_from_tcp=np.round(path.poses, 6).tolist(),
                part_from_tcp=np.round(meta["part"], 6).tolist(),
                cross_mm=[list(c) for c in lane.cross_mm],
            )
        )
    return out


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="gluekit scanpath",
        description="The robot program that scans a panel: passes over every design seam "
        "from both sides, reach-checked and post-processed by the cell's post.",
        epilog="Exit codes: 0 released, 1 held (NOT FOR PRODUCTION), 2 bad input.",
    )
    p.add_argument("recipe", type=Path, help="recipe YAML with a nominal: section")
    p.add_argument("--cell", type=Path, required=True, help="cell YAML with a scanner: block")
    p.add_argument("-o", "--out", type=Path, required=True, help="output folder")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def main(argv: list[str] | None = None) -> int:
    """The ``gluekit scanpath`` command; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        recipe = load_recipe(args.recipe)
        cell = load_cell(args.cell)
        result = scanpath(recipe, cell, args.out)
    except RecipeError as err:
        if args.debug:
            raise
        for problem in err.problems:
            sys.stderr.write(f"{problem}\n")
        return EXIT_USAGE
    except (GluekitError, OSError) as err:
        if args.debug:
            raise
        sys.stderr.write(f"gluekit scanpath: {err}\n")
        return EXIT_HELD
    seams = len(result.seams)
    sys.stdout.write(
        f"{result.status}: {len(result.passes)} passes over {seams} design seams -> "
        f"{args.out / 'scanpath.json'}, "
        + ", ".join(str(args.out / p.path) for p in result.programs)
        + "\n"
    )
    for why in result.reasons:
        sys.stdout.write(f"  {why}\n")
    return EXIT_OK if result.status == "released" else EXIT_HELD
