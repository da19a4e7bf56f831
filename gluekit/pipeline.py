"""The stages of one scan, in the order of docs/architecture.md: ``front`` then ``back``.

``front`` runs what does not depend on a robot cell — load, filters, extract, fit,
the design comparison (``nominal:``, ``gluekit.nominal_stage``), seam naming,
acceptance and the tool frames (scan frame) — and ``back`` what does:
process (robot frame), the checks' solve step, the post and the checks. A scan
planned for several cells runs ``front`` once and ``back`` once per cell
(``gluekit.orchestrator.Front``). ``run`` is an ``orchestrator._Run``: the recipe,
cell, state, context, and ``stage()`` that times and records each plugin call.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from gluekit.acceptance import judge_seams
from gluekit.errors import InputError, StageError
from gluekit.files import scan_fingerprint
from gluekit.geometry.grid import column_max, column_min
from gluekit.naming import datum_names, rename_curves, rename_seams
from gluekit.nominal_stage import Compared, held_messages, name_compared, run_nominal
from gluekit.parts import (
    UNFIT_SCORE,
    air_paths,
    bead_indices,
    cut_part,
    fold_ends,
    lead_mm,
    plan_stops,
    split_among,
)
from gluekit.plugin import Message
from gluekit.recipe import Recipe, StageSpec
from gluekit.registry import Registry
from gluekit.trackplan import plan_continuous
from gluekit.types import Cloud, Curve, ToolPath

#: Joint margin (deg) the track plan asks for when every pose of a seam allows it: the
#: fewest stretches push each one to the edge of the reach; this keeps room to move.
ROOMY_MARGIN_DEG = 10.0

#: Extent (bounding-box diagonal) below which a scan said to be in mm looks like metres.
METRE_SUSPECT_EXTENT_MM = 20.0


def _loader_for(path: Path, registry: Registry) -> str:
    """Pick a loader by the scan's suffix (or a folder for ROS 2 bags)."""
    suffix = path.suffix.lower()
    for name, suffixes, reads_dirs in registry.loader_formats():
        if (path.is_dir() and reads_dirs) or suffix in suffixes:
            return name
    raise InputError(
        f"{path}: no loader reads {suffix or 'folders'!r} files; the recipe can "
        f"name one with `load: {{plugin: NAME}}`"
    )


def _check_extent(cloud: Cloud, recipe: Recipe) -> None:
    pts = cloud.points
    extent = float(np.linalg.norm(column_max(pts) - column_min(pts))) if len(cloud) else 0.0
    if recipe.units == "mm" and extent < METRE_SUSPECT_EXTENT_MM:
        raise InputError(
            f"the scan spans only {extent:.3g} mm but the recipe says units: mm; "
            f"it looks like metres: set `units: m` in the recipe or convert it"
        )


def _check_unchanged(run: Any, err: Exception | None) -> None:
    """InputError when the scan's bytes differ from those hashed before loading."""
    try:
        after = scan_fingerprint(run.scan)
    except OSError:
        after = "(unreadable)"
    if after != run.sha:
        raise InputError(
            f"{run.scan}: the scan changed while it was being read (sha256 {run.sha[:12]}… "
            f"before, {after[:12]}… after); is it still being copied? Rerun the batch when "
            f"the file is complete"
        ) from err


def front(run: Any) -> None:
    """Load → filters → extract → fit → nominal → naming → acceptance → frames (scan frame)."""
    r, ctx, st = run.recipe, run.ctx, run.state
    load = r.load
    if load is None:
        name = _loader_for(run.scan, run.registry)
        load = StageSpec("loader", name, run.registry.get("loader", name).params(), key="load")
    try:
        cloud = run.stage("load", load, lambda f, p: f(run.scan, p, ctx))
    except Exception as err:  # a half-copied file reads as corrupt: say what really happened
        _check_unchanged(run, err)
        raise
    _check_unchanged(run, None)
    if r.units == "m":
        cloud = Cloud(
            cloud.points * 1000.0,
            frame=cloud.frame,
            normals=cloud.normals,
            colors=cloud.colors,
            intensity=cloud.intensity,
            extra=cloud.extra,
        )
    _check_extent(cloud, r)
    st.raw_points = len(cloud)
    for i, spec in enumerate(r.filters):
        cloud = run.stage(
            f"filter[{i}]:{spec.plugin}",
            spec,
            lambda f, p, c=cloud: f(c, p, ctx),
            points_in=len(cloud),
        )
    st.cloud = ctx.cloud = cloud
    seams = run.stage("extract", r.extract, lambda f, p: f(cloud, p, ctx), points_in=len(cloud))
    if seams is None:
        return
    if not seams:
        raise StageError("no seam found: the extractor found no skin–stringer corner in the scan")
    st.seams = list(seams)
    curves = run.stage("fit", r.fit, lambda f, p: [f(s, p, ctx) for s in st.seams])
    if curves is None:
        return
    curves, compared = run_nominal(run, curves)
    curves = st.curves = _name_seams(run, curves, compared)
    _accept(run)
    st.paths_scan = run.stage("frames", r.frames, lambda f, p: f(curves, p, ctx)) or []


def back(run: Any) -> None:
    """Process → solve → post → checks, for the run's cell (robot frame).

    A cell with robot stations (``Cell.stations``) plans them once per station,
    with that station's ``robot_from_tracker`` in the context (``_stations``):
    one program per station, checked on its own (the checks see that station's
    paths and program only; their reports are named ``<check>@<station>``).
    """
    st = run.state
    if not st.paths_scan:
        return
    if run.cell is not None and run.cell.stations:
        _stations(run)
        return
    if run.cell is not None and run.cell.robot.track is not None:
        _track(run)
        return
    robot = run.stage("process", run.recipe.process, lambda f, p: f(st.paths_scan, p, run.ctx))
    _back_robot(run, robot or [], "")


def _stations(run: Any) -> None:
    """Split the seams among the cell's stations and plan each station's share.

    Each station processes every seam (its robot frame); the check with a
    ``margins`` extra (the reach check) then scores each bead pose per station,
    and each stretch of a seam goes to the station whose reach passes there
    with the best joint margin (``gluekit.parts.split_among``: parts overlap by
    ``cell.station_overlap_mm`` at the joins). Without such a check the
    nearest base takes each pose. A station with nothing to seal writes no
    program.
    """
    r, ctx, st, cell = run.recipe, run.ctx, run.state, run.cell
    cal, scan_id = dict(ctx.calibration), ctx.scan_id
    robot: dict[str, list[ToolPath]] = {}
    scores: dict[str, list[np.ndarray]] = {}
    try:
        for station in cell.stations:
            _at_station(run, cal, scan_id, station)
            at = f"@{station.name}"
            paths = run.stage(f"process{at}", r.process, lambda f, p: f(st.paths_scan, p, ctx))
            if paths is None:
                return
            if len(paths) != len(st.paths_scan):
                raise StageError(
                    f"process: {len(paths)} paths for {len(st.paths_scan)} seams; a cell with "
                    "stations needs one processed path per seam, pose for pose"
                )
            robot[station.name] = list(paths)
            scores[station.name] = _scores(run, robot[station.name], station, at)
        shares = split_among(robot, scores, cell.station_overlap_mm)
        for station in cell.stations:
            if not shares[station.name]:
                ctx.info(f"station {station.name}: no seam to seal from here")
                continue
            _at_station(run, cal, scan_id, station)
            _back_robot(run, shares[station.name], station.name)
    finally:
        ctx.calibration, ctx.scan_id = cal, scan_id


def _track(run: Any) -> None:
    """The robot on the cell's linear track: where the track stands, or how it moves.

    The seams are processed once (robot frame, the track at its zero); the
    check with a ``margins`` extra scores every pose with the track at each
    candidate position (``TrackSpec.plan_step_mm`` apart over its travel).
    ``motion: continuous`` (a coordinated track): each seam in one piece, the
    track moving with the arm (``gluekit.trackplan.plan_continuous``: the least
    track travel within the positions that keep the joints' margins, within the
    track's top speed at the process speed); a seam no such curve exists for is
    sealed stop-and-seal instead, with a warning. ``motion: stops``: ``_stops``.
    Each path carries its readings as ``ToolPath.track_mm`` for the solve, the
    post (the extended axis) and the checks. One program.
    """
    r, ctx, st = run.recipe, run.ctx, run.state
    track = run.cell.robot.track
    robot = run.stage("process", r.process, lambda f, p: f(st.paths_scan, p, ctx))
    if not robot:
        return
    lo, hi = track.range_mm
    readings = np.unique(np.r_[np.arange(lo, hi, track.plan_step_mm), hi])
    planned: dict[int, list[ToolPath]] = {}
    if track.motion == "continuous":
        rated = [_margins(run, [_at(p, e) for p in robot], f"@track={e:g}") for e in readings]
        moving = []
        for i, path in enumerate(robot):
            plan = plan_continuous(
                readings,
                np.stack([row[i][0] for row in rated]),
                np.stack([row[i][1] for row in rated]),
                path.positions,
                path.speed_mm_s,
                track,
                ROOMY_MARGIN_DEG,
            )
            if plan.track_mm is None:
                ctx.warn(
                    f"track: seam {path.key} cannot be sealed with the track moving ({plan.why}); "
                    "sealed in stretches with the track standing still"
                )
                continue
            planned[i] = [replace(path, track_mm=plan.track_mm, joints_deg=None, postures=())]
            e = plan.track_mm
            moving.append(
                f"{path.key} {e[0]:.1f}→{e[-1]:.1f} mm (up to {plan.max_speed_mm_s:.0f} mm/s)"
            )
        if moving:
            ctx.info(f"track: coordinated motion: {', '.join(moving)}")
    rest = [i for i in range(len(robot)) if i not in planned]
    if rest:
        planned.update(zip(rest, _stops(run, [robot[i] for i in rest], readings), strict=True))
    _back_robot(run, [p for i in range(len(robot)) for p in planned[i]], "")


def _stops(run: Any, robot: list[ToolPath], readings: np.ndarray) -> list[list[ToolPath]]:
    """Stop-and-seal: each seam of ``robot`` in stretches, one track position each.

    ``gluekit.parts.plan_stops`` cuts each seam into the fewest stretches and
    gives each the candidate position (``readings``, mm) with the best joint
    margins — first asking every joint to stay ``ROOMY_MARGIN_DEG`` inside its
    limits where some position allows that at every pose, else only the check's
    own margin. Per seam, its stretches in bead order.
    """
    track = run.cell.robot.track
    # each seam with its approach and retract placed at every pose: where a stretch may end
    trials = [[path, *air_paths(path)] for path in robot]
    flat = [t for group in trials for t in group]
    rated = [_margins(run, [_at(p, e) for p in flat], f"@track={e:g}") for e in readings]
    out: list[list[ToolPath]] = []
    first = 0
    for path, group in zip(robot, trials, strict=True):
        rows = range(first, first + len(group))
        first += len(group)
        bead = bead_indices(path)
        if bead.size < 2:
            out.append([_at(path, float(readings[0]))])
            continue
        ok = np.stack([np.logical_and.reduce([r[i][0] for i in rows]) for r in rated])
        margin = np.stack([np.minimum.reduce([r[i][1] for i in rows]) for r in rated])
        ok, margin = fold_ends(path, ok, margin)
        roomy = ok & (margin >= ROOMY_MARGIN_DEG)
        if roomy.any(axis=0).all():  # stretches with room to move at every joint, if possible
            ok = roomy
        runs = plan_stops(np.asarray(path.s_mm)[bead], ok, margin, track.overlap_mm, lead_mm(path))
        if len(runs) == 1:
            out.append([_at(path, float(readings[runs[0][0]]))])
            continue
        parts = []
        for n, (k, a, b) in enumerate(runs, 1):
            part = cut_part(path, int(bead[a]), int(bead[b]), n)
            parts.append(_at(part, float(readings[k])))
        out.append(parts)
    paths = [p for parts in out for p in parts]
    stops = ", ".join(f"{p.key} at {p.track_mm[0]:g} mm" for p in paths if p.track_mm is not None)
    run.ctx.info(f"track: {len(paths)} stretches: {stops}")
    return out


def _at(path: ToolPath, e_mm: float) -> ToolPath:
    """``path`` sealed with the track standing at reading ``e_mm``."""
    return replace(path, track_mm=np.full(len(path.s_mm), e_mm), joints_deg=None, postures=())


def _margins(run: Any, paths: list[ToolPath], at: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """(passes, joint margin deg) per pose of each path from the first check with a
    ``margins`` extra; StageError when the recipe has none (a track needs it)."""
    for i, spec in enumerate(run.recipe.checks):
        margins = run.registry.get(spec.kind, spec.plugin).extras.get("margins")
        if margins is not None:
            out = run.stage(
                f"plan[{i}]:{spec.plugin}{at}", spec, lambda _f, p, m=margins: m(paths, p, run.ctx)
            )
            if out is not None:
                return [(np.asarray(ok, dtype=bool), np.asarray(m, dtype=float)) for ok, m in out]
    raise StageError(
        "a cell with a track needs a check that scores robot positions (the reach check's "
        "margins) to choose where the track stands: add `check: [{plugin: reach}]`"
    )


def _at_station(run: Any, cal: dict[str, Any], scan_id: str | None, station: Any) -> None:
    """The run's context as seen from ``station``: its calibration, program names with it."""
    run.ctx.calibration = {**cal, "robot_from_tracker": station.robot_from_tracker}
    run.ctx.scan_id = f"{scan_id or _stem(run)}_{station.name}"


def _stem(run: Any) -> str:
    return Path(str(run.scan)).name.split(".")[0] or "gluekit"


def _scores(run: Any, paths: list[ToolPath], station: Any, at: str) -> list[np.ndarray]:
    """Per path, per pose: how well ``station`` seals it (higher is better).

    From the first check with a ``margins`` extra: the joint margin (deg) where
    the check's per-pose tests pass, ``UNFIT_SCORE`` less where they do not.
    Without one: minus the distance (mm) from the station's base.
    """
    for i, spec in enumerate(run.recipe.checks):
        margins = run.registry.get(spec.kind, spec.plugin).extras.get("margins")
        if margins is None:
            continue
        out = run.stage(
            f"plan[{i}]:{spec.plugin}{at}", spec, lambda _f, p, m=margins: m(paths, p, run.ctx)
        )
        if out is not None:
            return [np.where(ok, m, m - UNFIT_SCORE) for ok, m in out]
    base = np.asarray(run.cell.robot.world_from_base, dtype=float)[:3, 3]
    return [-np.linalg.norm(p.positions - base, axis=1) for p in paths]


def _back_robot(run: Any, robot: list[ToolPath], station: str) -> None:
    """Solve → post → checks of robot-frame paths for one robot position (``station`` or "")."""
    r, ctx, st = run.recipe, run.ctx, run.state
    at = f"@{station}" if station else ""
    post = run.cell.post if run.cell else None
    if not robot:
        return
    done = list(st.paths_robot)
    if post is not None:
        robot = _solve(run, robot, at)
    if station:
        robot = [replace(p, meta={**p.meta, "station": station}) for p in robot]
    st.paths_robot = [*done, *robot]
    program = run.stage(f"post{at}", post, lambda f, p: f(robot, p, ctx))
    programs = [] if program is None else [program]
    if program is not None and station:
        programs = [replace(program, meta={**program.meta, "station": station})]
    st.programs = [*st.programs, *programs]
    for i, spec in enumerate(r.checks):
        report = run.stage(
            f"check[{i}]:{spec.plugin}{at}", spec, lambda f, p: f(robot, programs, p, ctx)
        )
        if station and report is not None:
            report = replace(report, name=f"{report.name}@{station}")
        st.checks.append(report)


def _name_seams(run: Any, curves: list[Curve], compared: Compared | None) -> list[Curve]:
    """Curves (and their support seams) renamed: design ids where the nominal stage
    assigned them, else by the datum rule (``gluekit.naming``)."""
    st = run.state
    st.naming = datum_names(curves, run.ctx.calibration.get("robot_from_tracker"))
    if compared is not None:
        st.naming = name_compared(run, st.naming, compared, curves)
        run.ctx.messages += held_messages(st.nominal)
    st.seams = rename_seams(st.seams, st.naming.renamed)
    return rename_curves(curves, st.naming.renamed)


def _accept(run: Any) -> None:
    """Judge every fitted seam against the recipe's ``acceptance:`` (timed like a stage)."""
    t0, cpu0 = time.perf_counter(), cpu_seconds()
    st = run.state
    st.acceptance = judge_seams(st.curves, st.seams, st.cloud, run.recipe.acceptance)
    seconds = round(time.perf_counter() - t0, 4)
    run.stages.append({"stage": "acceptance", "plugin": None, "status": "ok", "seconds": seconds})
    run.logger.info("[acceptance] done in %.3f s (cpu %.3f s)", seconds, cpu_seconds() - cpu0)
    for verdict in st.acceptance:
        for why in verdict.reasons():
            run.ctx.messages.append(Message("warning", "acceptance", why))


def _solve(run: Any, paths: list[ToolPath], at: str = "") -> list[ToolPath]:
    """Paths with the joint solution of each check that has a ``solve`` extra attached.

    Runs between process and post: ``extras["solve"](paths, params, ctx) ->
    paths`` of the recipe's check plugins (in recipe order), so the post
    writes the configuration (``ToolPath.joints_deg``, ``postures``) that the
    check verifies after it. Recorded as stage ``solve[i]:<plugin>``.
    """
    for i, spec in enumerate(run.recipe.checks):
        solve = run.registry.get(spec.kind, spec.plugin).extras.get("solve")
        if solve is not None:
            paths = run.stage(
                f"solve[{i}]:{spec.plugin}{at}",
                spec,
                lambda _f, p, s=solve, q=paths: s(q, p, run.ctx),
            )
    return paths


def cpu_seconds() -> float:
    """CPU time (user + sys, s) of this process's threads and its waited-for children
    (the extractor's forked fits): a stage's difference over its wall time is the cores
    it used (benchmarks/speed.py)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system
