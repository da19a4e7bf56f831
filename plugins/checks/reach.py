"""Check plugin ``reach``: can the robot run the program as written?

Two halves (``_configure``). Before the post, the ``solve`` extra attaches to
every robot-frame path the joint solution the check chooses (closed-form OPW
start nearest home, then damped least-squares CLIK seeded from the previous
pose) as ``ToolPath.joints_deg`` and ``ToolPath.postures``; the post writes
that solution's configuration. After the post, ``run`` checks the poses and
configurations parsed back from the written program (``Program.readback``,
``Program.readback_config``): it solves each written pose under its written
configuration — the joints the controller will take — and fails with
``configuration`` where that leaves no or several solutions or joints more
than ``config_tol_deg`` from the solved ones. Then, per pose: joint limits
with a margin, manipulability, configuration flips between neighbours, joint
speeds at the programmed TCP speed, and the gun's clearance from the scanned
panel. Without a readback the plan is checked (joints by tracking); a readback
that differs from the plan is itself a failure, and so is one without a
written configuration.

Frames: tool paths and readback are ``robot_from_tcp`` (mm), robot frame =
the cell's world; ``world_from_base`` places the controller's base frame
in it. The cloud (scan frame) is mapped with ``robot_from_tracker``.

Both halves, and the ``margins`` extra (a track's positions rated), use the cores this
process may (``gluekit.api.fork_map``): the solve and the margins per path, the check per
seam with the gun clearance of every pose as one more job beside
the seams (its KD-tree built once; a seam's other tests do not need it).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from gluekit_plugins.checks._clearance import Clearance, GunShape
from gluekit_plugins.checks._configure import pose_margins, seam_joints, solve_path
from gluekit_plugins.checks._evaluate import (
    SeamVerdict,
    evaluate_seam,
    failures_of,
    with_clearance,
)
from gluekit_plugins.checks._kin import Arm
from gluekit_plugins.checks._rail import (
    Rails,
    carried,
    cell_track,
    chain_failures,
    on_carriage,
    reading,
    reading_failures,
    track_speed_failures,
)
from gluekit_plugins.checks._spin import FIXABLE, suggest_spin
from gluekit_plugins.checks._track import IkSettings
from gluekit_plugins.checks.robots.models import (
    RobotModel,
    generic_model,
    get_model,
    model_names,
)
from pydantic import Field

from gluekit.api import (
    CheckFailure,
    CheckReport,
    Params,
    Plugin,
    PoseConfig,
    StageError,
    ToolPath,
    calibration_transform,
    fork_map,
)


class ReachParams(Params):
    """Parameters of the reach check."""

    model: str | None = Field(None, description="Robot model name; overrides the cell's.")
    urdf_path: str | None = Field(None, description="URDF file; overrides the cell's.")
    joint_margin_deg: float = Field(
        2.0, ge=0.0, le=90.0, description="Least distance to a joint limit."
    )
    min_manipulability: float = Field(
        0.1, ge=0.0, le=100.0, description="Least |det J| of the 6×6 Jacobian (m, rad)."
    )
    max_speed_ratio: float = Field(
        1.0, gt=0.0, le=10.0, description="Largest joint speed as a fraction of its maximum."
    )
    max_joint_step_deg: float = Field(
        10.0, gt=0.0, le=360.0, description="Largest joint step between neighbouring poses."
    )
    min_clearance_mm: float = Field(
        2.0, ge=0.0, le=500.0, description="Least gun-to-panel gap (reported up to 25 mm)."
    )
    nozzle_length_mm: float = Field(
        60.0, gt=0.0, le=1000.0, description="Nozzle length from the TCP."
    )
    nozzle_radius_mm: float = Field(3.0, gt=0.0, le=200.0, description="Nozzle radius.")
    body_length_mm: float = Field(
        250.0, ge=0.0, le=3000.0, description="Gun body length behind the nozzle."
    )
    body_radius_mm: float = Field(30.0, gt=0.0, le=500.0, description="Gun body radius.")
    tcp_ignore_radius_mm: float = Field(
        10.0,
        ge=0.0,
        le=200.0,
        description="Cloud points this close to the TCP are the corner itself.",
    )
    clearance_voxel_mm: float = Field(
        1.0, ge=0.0, le=20.0, description="Cloud thinning cube for the clearance test (0: none)."
    )
    ik_tol_mm: float = Field(0.01, gt=0.0, le=10.0, description="IK position tolerance.")
    ik_tol_deg: float = Field(0.01, gt=0.0, le=10.0, description="IK orientation tolerance.")
    readback_tol_mm: float = Field(
        0.01, gt=0.0, le=10.0, description="Allowed readback-vs-plan gap."
    )
    readback_tol_deg: float = Field(
        0.01, gt=0.0, le=10.0, description="Allowed readback-vs-plan angle."
    )
    config_tol_deg: float = Field(
        0.01,
        gt=0.0,
        le=10.0,
        description="Largest joint difference between the solved joints and those the written "
        "configuration gives at the written pose.",
    )
    config_boundary_deg: float = Field(
        0.001,
        ge=0.0,
        le=0.1,
        description="Joints this close to a boundary of the written configuration (a sign, "
        "quadrant or turn) count on either side: the rounding of the written pose.",
    )
    tool_spin_deg: float = Field(
        20.0,
        ge=0.0,
        le=180.0,
        description="Recipe bound on the free rotation about the tool axis: a seam failing on "
        "joint limits, flips or speeds is re-solved with spins within ±this to suggest a fix "
        "(0: no suggestion). The check itself verifies the program as written.",
    )
    tool_spin_steps: int = Field(
        4, ge=1, le=36, description="Trial spins per side within ±tool_spin_deg."
    )


def _robot_model(p: ReachParams, ctx: Any) -> RobotModel | None:
    cell = getattr(ctx, "cell", None)
    robot = getattr(cell, "robot", None)
    name = p.model or getattr(robot, "model", None)
    urdf = Path(p.urdf_path) if p.urdf_path else getattr(robot, "urdf", None)
    if not name and urdf is None:
        return None
    if urdf is not None and not Path(urdf).is_file():
        raise StageError(f"reach: robot URDF {str(urdf)!r} does not exist")
    try:
        spec = get_model(name) if name else None
    except KeyError as err:
        if urdf is None:
            raise StageError(f"reach: {err.args[0]}") from err
        spec = None
    if spec is None:
        return generic_model(Path(urdf), name or "")
    return spec.with_urdf(Path(urdf)) if urdf is not None else spec


def _transform(ctx: Any, key: str) -> np.ndarray:
    try:
        return calibration_transform(ctx, key)
    except ValueError as err:
        raise StageError(f"reach: {err}") from err


def _world_from_base(ctx: Any) -> np.ndarray:
    robot = getattr(getattr(ctx, "cell", None), "robot", None)
    t = getattr(robot, "world_from_base", None)
    return np.eye(4) if t is None else np.asarray(t, dtype=float)


def _readback(
    programs: list[Any],
) -> tuple[dict[str, np.ndarray], dict[str, tuple], dict[str, np.ndarray]]:
    """Parsed-back poses and configurations per path key (``ToolPath.key``; the first program
    that has them)."""
    poses: dict[str, np.ndarray] = {}
    configs: dict[str, tuple[PoseConfig, ...]] = {}
    tracks: dict[str, np.ndarray] = {}
    for prog in programs:
        for sid, rb in (prog.readback or {}).items():
            poses.setdefault(sid, np.asarray(rb, dtype=float))
        for sid, cfg in (getattr(prog, "readback_config", None) or {}).items():
            configs.setdefault(sid, tuple(cfg))
        for sid, e in (getattr(prog, "readback_track", None) or {}).items():
            tracks.setdefault(sid, np.asarray(e, dtype=float))
    return poses, configs, tracks


def _readback_failures(path: ToolPath, rb: np.ndarray, p: ReachParams) -> list[CheckFailure]:
    """Failures where the written poses differ from the plan."""
    plan, s = np.asarray(path.poses), np.asarray(path.s_mm)
    if rb.shape != plan.shape:
        return [
            CheckFailure(
                "reach",
                "readback",
                path.seam_id,
                -1,
                float("nan"),
                float(rb.shape[0]),
                float(plan.shape[0]),
            )
        ]
    dpos = np.linalg.norm(rb[:, :3, 3] - plan[:, :3, 3], axis=1)
    rel = np.einsum("mji,mjk->mik", plan[:, :3, :3], rb[:, :3, :3])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    drot = np.degrees(np.arccos(cos))
    fails = failures_of(
        "readback",
        dpos > p.readback_tol_mm,
        dpos,
        p.readback_tol_mm,
        path.seam_id,
        s,
        "max",
        quantity="position",
        unit="mm",
        roles=tuple(path.roles),
    )
    return fails + failures_of(
        "readback",
        (drot > p.readback_tol_deg) & (dpos <= p.readback_tol_mm),
        drot,
        p.readback_tol_deg,
        path.seam_id,
        s,
        "max",
        quantity="orientation",
        unit="deg",
        roles=tuple(path.roles),
    )


def _clearance(ctx: Any, checked: list[np.ndarray], p: ReachParams) -> Clearance | None:
    cloud = getattr(ctx, "cloud", None)
    if cloud is None or len(cloud) == 0:
        ctx.warn("no scan cloud in the context: gun clearance not checked")
        return None
    pts = np.asarray(cloud.points)
    robot_from_cloud = None
    if getattr(cloud, "frame", "scan") != "robot":
        robot_from_cloud = _transform(ctx, "robot_from_tracker")
    tip = min(p.tcp_ignore_radius_mm, p.nozzle_length_mm)
    if tip < p.nozzle_radius_mm + p.min_clearance_mm:
        ctx.warn(
            f"tcp_ignore_radius_mm {p.tcp_ignore_radius_mm} is less than nozzle radius plus "
            "min_clearance_mm: the corner being sealed may itself count as a collision"
        )
    gun = GunShape(
        segments=(
            (-tip, -p.nozzle_length_mm, p.nozzle_radius_mm),
            (-p.nozzle_length_mm, -p.nozzle_length_mm - p.body_length_mm, p.body_radius_mm),
        ),
        cap_mm=max(25.0, 2.0 * p.min_clearance_mm + 5.0),
        voxel_mm=p.clearance_voxel_mm,
    )
    pos = np.concatenate([c[:, :3, 3] for c in checked]) if checked else np.zeros((1, 3))
    region = np.stack([pos.min(axis=0), pos.max(axis=0)])
    return Clearance(pts, gun, region, robot_from_cloud)


def _summary(
    arm: Arm,
    verdicts: dict[str, SeamVerdict],
    sources: dict[str, str],
    spins: dict[str, float | None],
) -> tuple:
    reach = np.concatenate([v.reachable for v in verdicts.values()])
    metrics: dict[str, float] = {"poses": float(reach.size)}
    metrics["reachable_pct"] = float(100.0 * reach.mean())
    if reach.any():
        pick = [(v, v.reachable) for v in verdicts.values()]
        metrics["worst_joint_margin_deg"] = float(
            min(v.margin_deg[m].min() for v, m in pick if m.any())
        )
        metrics["min_manipulability"] = float(
            min(v.manipulability[m].min() for v, m in pick if m.any())
        )
        metrics["max_joint_speed_ratio"] = float(max(v.speed_ratio.max() for v, _ in pick))
    clear = [v.clearance_mm for v in verdicts.values() if v.clearance_mm is not None]
    if clear:
        metrics["min_clearance_mm"] = float(min(c.min() for c in clear))
    if spins:
        metrics["seams_fixable_by_spin"] = float(sum(v is not None for v in spins.values()))
    spec = arm.spec
    series: dict[str, Any] = {
        "robot": spec.name,
        "joint_names": list(spec.joint_names),
        "joint_limits_deg": [list(map(float, lim)) for lim in spec.limits_deg],
        "max_joint_speed_deg_s": list(map(float, spec.max_speed_deg_s)),
        "seams": {
            sid: {
                "source": sources[sid],
                "joints_deg": v.q_deg.round(6).tolist(),
                "reachable": v.reachable.tolist(),
                "manipulability": v.manipulability.round(5).tolist(),
                "joint_speed_ratio": v.speed_ratio.round(4).tolist(),
                **({} if sid not in spins else {"fixable_by_spin_deg": spins[sid]}),
                **(
                    {}
                    if v.clearance_mm is None
                    else {"clearance_mm": v.clearance_mm.round(3).tolist()}
                ),
            }
            for sid, v in verdicts.items()
        },
    }
    return metrics, series


def _spin_note(
    arm: Arm,
    poses: np.ndarray,
    path: ToolPath,
    verdict: SeamVerdict,
    settings: IkSettings,
    p: ReachParams,
    ctx: Any,
    spins: dict[str, float | None],
) -> None:
    """Record (in ``spins``, and as a warning) the tool spin that would fix the seam."""
    fixable = sorted({f.what for f in verdict.failures} & FIXABLE)
    if not fixable or p.tool_spin_deg <= 0:
        return
    deg = suggest_spin(arm, poses, path, verdict.failures, settings, p)
    spins[path.key] = deg
    if deg is not None:
        ctx.warn(
            f"reach: seam {path.seam_id} fails on {', '.join(fixable)} as written; it would "
            f"pass with the tool spun {deg:+.1f}° about its axis (set the recipe's frame spin)"
        )


def _arm(params: ReachParams, ctx: Any) -> tuple[Rails, IkSettings] | None:
    """The cell's arm with its TCP and base pose (on its track, if any), and the IK settings;
    None without a cell."""
    spec = _robot_model(params, ctx)
    if spec is None:
        return None
    flange_from_tcp = _transform(ctx, "flange_from_tcp")  # said once per run when missing
    rails = Rails(spec, flange_from_tcp, _world_from_base(ctx), cell_track(ctx))
    return rails, IkSettings(tol_mm=params.ik_tol_mm, tol_deg=params.ik_tol_deg)


def solve(paths: list[ToolPath], params: ReachParams, ctx: Any) -> list[ToolPath]:
    """The ``solve`` extra: robot-frame ``paths`` with the check's joint solution attached.

    Sets ``ToolPath.joints_deg`` ((M, 6), controller degrees) and
    ``ToolPath.postures`` from the same tracking the check uses, so the post
    can write that solution's configuration; without a cell the paths come
    back unchanged. Unreachable poses get the closest posture found (the
    check then fails them).
    """
    setup = _arm(params, ctx)
    if setup is None:
        ctx.warn("no cell: no joint solution for the post to write")
        return paths
    rails, settings = setup
    lim = (params.joint_margin_deg, params.min_manipulability)

    # the pose as the base sees it on a moving track; the arms built here, once, before
    # the paths are split among processes
    seen = [on_carriage(rails, p) if len(p.s_mm) else None for p in paths]

    def one(i: int, _ctx: Any) -> ToolPath:
        if seen[i] is None:
            return paths[i]
        arm, local = seen[i]
        return replace(solve_path(arm, local, settings, *lim), poses=paths[i].poses)

    return fork_map(one, range(len(paths)))


def margins(
    paths: list[ToolPath], params: ReachParams, ctx: Any
) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """The ``margins`` extra: per path (robot frame), per pose, (passes (M,) bool, smallest
    joint margin (M,) deg) of the check's own solution; None without a cell."""
    setup = _arm(params, ctx)
    if setup is None:
        return None
    rails, settings = setup
    lim = (params.joint_margin_deg, params.min_manipulability)
    seen = [on_carriage(rails, p) for p in paths]  # the arms built here, before the split

    def one(i: int, _ctx: Any) -> tuple[np.ndarray, np.ndarray]:
        return pose_margins(*seen[i], settings, *lim)

    return fork_map(one, range(len(paths)))


def run(paths: list[ToolPath], programs: list[Any], params: ReachParams, ctx: Any) -> CheckReport:
    """Check every pose of every seam; see the module docstring."""
    setup = _arm(params, ctx)
    if setup is None:
        ctx.warn("no cell: reach check skipped")
        return CheckReport(name="reach", passed=True)
    rails, settings = setup
    readback, configs, tracks = _readback(programs)
    failures: list[CheckFailure] = []
    checked, sources = [], {}
    for path in paths:
        rb = readback.get(path.key)
        if rb is not None:
            failures += _readback_failures(path, rb, params)
        use_rb = rb is not None and rb.shape == path.poses.shape
        checked.append(rb if use_rb else np.asarray(path.poses))
        sources[path.key] = "readback" if use_rb else "plan"
    # built on first use, by whichever process takes the clearance job below
    clearance = _clearance(ctx, checked, params) if paths else None
    todo = [(path, poses) for path, poses in zip(paths, checked, strict=True) if len(poses)]

    # per seam: the track reading checked and its failures, the arm (built here, once) and
    # the poses as the base sees them (moving track)
    views = []
    for path, poses in todo:
        e, fails = _reading(rails, path, sources[path.key] == "readback", tracks, params)
        views.append((e, fails, *carried(rails, e, poses)))

    def seam(k: int, sub: Any) -> tuple:
        """The seam's tests but the clearance's (``with_clearance`` adds them)."""
        (path, poses), (e, fails, arm, seen) = todo[k], views[k]
        from_rb = sources[path.key] == "readback"
        fails = list(fails)
        joints, more = seam_joints(
            arm, path, seen, configs.get(path.key), from_rb, settings, params, sub
        )
        verdict = evaluate_seam(arm, joints, poses, path, params)
        if e is not None:
            tol = params.readback_tol_mm + params.ik_tol_mm
            fails += chain_failures(rails, path, e, joints.q, poses, joints.ok, tol)
            fails += track_speed_failures(path, e, poses, rails.track)
        spin: dict[str, float | None] = {}
        _spin_note(arm, seen, path, verdict, settings, params, sub, spin)  # kinematic only
        return verdict, fails + more, spin

    def job(i: int, sub: Any) -> Any:
        """Job 0: every seam's clearance (the cloud's tree built once); job i: seam i - 1."""
        if i == 0:
            return None if clearance is None else [clearance(poses) for _, poses in todo]
        return seam(i - 1, sub)

    arm = rails.at(None)
    clear, *seams = fork_map(job, range(len(todo) + 1), ctx)
    verdicts: dict[str, SeamVerdict] = {}
    spins: dict[str, float | None] = {}
    for k, ((path, _), (verdict, fails, spin)) in enumerate(zip(todo, seams, strict=True)):
        if clear is not None:
            verdict = with_clearance(verdict, clear[k], path, params)
        verdicts[path.key] = verdict
        failures += fails + verdict.failures
        spins.update(spin)
    if not verdicts:
        return CheckReport(name="reach", passed=not failures, failures=tuple(failures))
    metrics, series = _summary(arm, verdicts, sources, spins)
    return CheckReport(
        name="reach", passed=not failures, failures=tuple(failures), metrics=metrics, series=series
    )


def _reading(
    rails: Rails, path: ToolPath, from_rb: bool, tracks: dict[str, np.ndarray], p: ReachParams
) -> tuple[float | np.ndarray | None, list[CheckFailure]]:
    """The track reading to check ``path`` at — the written one when the program is read
    back — and failures of the written reading; (None, []) in a cell without a track."""
    e = reading(path, rails.track)
    if e is None or rails.track is None or not from_rb:
        return e, []
    return reading_failures(path, e, tracks.get(path.key), rails.track, p.readback_tol_mm)


plugin = Plugin(
    kind="check",
    name="reach",
    summary="Pinocchio simulation: reach, limits, singularities, flips, joint speeds, clearance.",
    params=ReachParams,
    run=run,
    example={"model": "fanuc_m900ia_260l", "joint_margin_deg": 2.0, "min_clearance_mm": 2.0},
    needs=("pinocchio",),
    # robot_models() -> {model name: one-line description}: the models a cell may name
    # under robot.model (without urdf:); the cell loader validates against it.
    # solve(paths, params, ctx) -> paths with joints_deg/postures: run by the orchestrator
    # after process and before post, so the post writes the configuration checked here.
    # margins(paths, params, ctx) -> per path (passes (M,), joint margin (M,) deg) or None:
    # how the plan chooses among robot stations (gluekit.pipeline).
    extras={"robot_models": model_names, "solve": solve, "margins": margins},
)
