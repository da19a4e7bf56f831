"""Arm configuration: solve it before the post, verify it after (the reach check's two halves).

Solve (``solve_path``, the check's ``solve`` extra): the joint trajectory the
check follows for a robot-frame path (``_track.track``: closed-form start
nearest home, then seeded CLIK) is attached to the path as
``ToolPath.joints_deg`` (controller degrees) with one ``ArmPosture`` per pose,
so the post writes that solution's configuration in its maker's notation.

Verify (``select``, ``configured_joints``): the joints the controller will
take for a pose and configuration parsed back from the written program.
Every closed-form solution of the parsed-back pose (the eight OPW branches,
each with every turn of the joints within the controller's limits) is kept
when its posture (front, elbow_up) and joint values match the written
``PoseConfig``; exactly one must remain. It is polished with CLIK (residual,
manipulability) and compared with the solved joints (``config_failures``): a
difference over the tolerance means the program would make the robot take
another configuration than the one the check verified.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from gluekit_plugins.checks._evaluate import failures_of, joint_margin
from gluekit_plugins.checks._kin import Arm
from gluekit_plugins.checks._track import IkSettings, SeamJoints, track
from numpy.typing import NDArray

from gluekit.api import CheckFailure, FloatArray, PoseConfig, ToolPath

IntArray = NDArray[np.int64]

#: ``configured_joints`` count of a pose the closed form proves out of reach
OUT_OF_REACH = -1


def solve_path(
    arm: Arm, path: ToolPath, settings: IkSettings, margin_deg: float = 0.0, min_manip: float = 0.0
) -> ToolPath:
    """``path`` (robot frame) with the check's joint solution and postures attached.

    Tracked from both ends (``tracked``): a CLIK trajectory started at one end
    can stay lost where one started at the other end goes through. The check
    then verifies the configuration written from it.
    """
    joints, _, _ = tracked(arm, path, settings, margin_deg, min_manip)
    q_deg = arm.spec.controller_from_urdf(joints.q)
    return replace(path, joints_deg=q_deg, postures=arm.postures(joints.q))


def tracked(
    arm: Arm, path: ToolPath, settings: IkSettings, margin_deg: float, min_manip: float
) -> tuple[SeamJoints, NDArray[np.bool_], FloatArray]:
    """The better of the forward and the backward tracking of ``path`` (robot frame).

    Better: more poses pass the per-pose reach tests (reached, every joint
    ``margin_deg`` inside its limits, |det J| ≥ ``min_manip``), then the larger
    smallest joint margin. Returns the joints, and per pose whether it passes and
    its smallest joint margin (deg, < 0 outside a limit): how a plan compares
    robot positions (``pose_margins``), from the very solution the post writes.
    """
    targets = arm.targets(np.asarray(path.poses))
    best: tuple[SeamJoints, NDArray[np.bool_], FloatArray] | None = None
    rank: tuple[int, float] | None = None
    for order in (slice(None), slice(None, None, -1)):
        j = track(arm, targets[order], settings)
        fields = (j.q, j.ok, j.pos_err_mm, j.rot_err_deg, j.manipulability)
        j = SeamJoints(*(np.asarray(v)[order] for v in fields))
        margin = joint_margin(arm.spec, arm.spec.controller_from_urdf(j.q))
        ok = j.ok & (margin >= margin_deg) & (j.manipulability >= min_manip)
        r = (int(ok.sum()), float(margin[j.ok].min()) if j.ok.any() else -np.inf)
        if rank is None or r > rank:
            best, rank = (j, ok, margin), r
    assert best is not None
    return best


def pose_margins(
    arm: Arm, path: ToolPath, settings: IkSettings, margin_deg: float, min_manip: float
) -> tuple[NDArray[np.bool_], FloatArray]:
    """Per pose of ``path``: passes the per-pose reach tests, smallest joint margin (deg)."""
    _, ok, margin = tracked(arm, path, settings, margin_deg, min_manip)
    return ok, margin


#: turns tried per joint around the closed form's own angle (controller degrees)
_TURNS_DEG = 360.0 * np.arange(-2, 3)


def _windows(configs: tuple[PoseConfig, ...]) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per pose (M): joint windows lo, hi (M, 6), degrees, and wanted (front, elbow_up) (M, 2),
    NaN where the configuration leaves it free."""
    m = len(configs)
    lo, hi = np.full((m, 6), -np.inf), np.full((m, 6), np.inf)
    want = np.full((m, 2), np.nan)
    for i, cfg in enumerate(configs):
        for j, win in enumerate(cfg.joint_windows_deg):
            if win is not None:
                lo[i, j], hi[i, j] = win
        want[i] = [np.nan if v is None else float(v) for v in (cfg.front, cfg.elbow_up)]
    return lo, hi, want


def select(
    arm: Arm, poses_mm: FloatArray, configs: tuple[PoseConfig, ...], slack_deg: float = 0.0
) -> tuple[FloatArray, IntArray]:
    """The solution each written configuration selects at its written pose (M, 4, 4), mm.

    Every branch of the closed form, with every turn of each joint inside the
    controller's limits (the controller takes no other), is kept when its
    posture and joint values match the written ``PoseConfig``; ``slack_deg``
    widens the joint windows (``PoseConfig.joint_windows_deg``) on both sides. Returns the selected
    controller joints (M, 6), degrees (meaningful where the count is 1), and
    per pose how many solutions match (``OUT_OF_REACH`` when none exists at all).
    """
    urdf = arm.branches(poses_mm)
    m = urdf.shape[0]
    reach = ~np.isnan(urdf).any(axis=2)
    q0 = np.nan_to_num(urdf)
    signs = arm.config(q0.reshape(-1, 6)).reshape(m, 8, 3)
    cand = arm.spec.controller_from_urdf(q0)[..., None] + _TURNS_DEG  # (M, 8, 6, turns)
    lim = np.asarray(arm.spec.limits_deg, dtype=float)
    ok = (cand >= lim[:, 0, None] - 1e-6) & (cand <= lim[:, 1, None] + 1e-6)
    lo, hi, want = _windows(configs)
    ok &= (cand >= lo[:, None, :, None] - slack_deg) & (cand < hi[:, None, :, None] + slack_deg)
    posture = reach.copy()
    for f in range(2):  # front, elbow_up
        free = np.isnan(want[:, f])[:, None]
        posture &= free | ((signs[..., f] > 0) == (want[:, f] == 1.0)[:, None])
    combos = np.where(posture, ok.sum(axis=3).prod(axis=2), 0)
    count = np.where(reach.any(axis=1), combos.sum(axis=1), OUT_OF_REACH)
    branch = combos.argmax(axis=1)
    rows = np.arange(m)
    turn = ok[rows, branch].argmax(axis=2)
    q_deg = cand[rows[:, None], branch[:, None], np.arange(6)[None, :], turn]
    return q_deg, count.astype(np.int64)


def _nearest(arm: Arm, target: object, q_ref: FloatArray) -> FloatArray:
    """The closed-form solution (any turn) nearest ``q_ref`` (URDF rad), else ``q_ref``."""
    cands = arm.candidates(target)
    if cands.shape[0] == 0:
        return q_ref
    return cands[int(np.argmin(np.abs(cands - q_ref).max(axis=1)))]


def configured_joints(
    arm: Arm,
    poses_mm: FloatArray,
    configs: tuple[PoseConfig, ...],
    solved_deg: FloatArray | None,
    s: IkSettings,
    slack_deg: float = 0.0,
) -> tuple[SeamJoints, IntArray]:
    """Joints (URDF rad) the written configurations give at the written poses (M, 4, 4).

    ``select`` picks them; each is polished with CLIK (residual, manipulability).
    Where a configuration is not determined (no or several solutions), the
    solution nearest the solved joints is evaluated instead, so the seam's
    other checks still run; the count says why. ``slack_deg``: joint values
    this close to a boundary of the notation (a sign, a quadrant, a turn) count
    on either side of it. Why: the written pose is rounded (0.001 mm, 0.001°),
    so a joint the solution has exactly on a boundary (J4 = 0 for a tool in the
    arm's plane) comes back from the written pose a few 1e-5° to either side;
    the joints compared afterwards still have to agree within the tolerance.
    """
    targets = arm.targets(poses_mm)
    m = len(targets)
    q_sel, count = select(arm, poses_mm, configs, slack_deg)
    seeds = None if solved_deg is None else arm.spec.urdf_from_controller(solved_deg)
    q, err, man = np.zeros((m, 6)), np.zeros((m, 2)), np.zeros(m)
    ok = np.zeros(m, dtype=bool)
    for i, target in enumerate(targets):
        ref = seeds[i] if seeds is not None else (q[i - 1] if i else arm.home)
        if count[i] == 1:
            start = arm.spec.urdf_from_controller(q_sel[i])
        else:
            start = ref if count[i] == OUT_OF_REACH else _nearest(arm, target, ref)
        r = arm.clik(target, start, s.max_iter, s.damping)
        q[i], man[i], err[i] = r.q, r.manipulability, (r.pos_err_mm, r.rot_err_deg)
        ok[i] = r.ok or (r.pos_err_mm <= s.tol_mm and r.rot_err_deg <= s.tol_deg)
    return SeamJoints(q, ok, err[:, 0], err[:, 1], man), count


def config_failures(
    path: ToolPath,
    q_run_deg: FloatArray,
    count: IntArray,
    tol_deg: float,
) -> list[CheckFailure]:
    """``configuration`` failures of one seam: undetermined, or other joints than solved.

    Undetermined poses (the written configuration allows no or several
    solutions) fail with value ``inf``; determined ones whose joints
    (controller degrees) differ from ``path.joints_deg`` by more than
    ``tol_deg`` fail with that difference. One failure per run of poses.
    """
    sid, s_mm = path.seam_id, np.asarray(path.s_mm)
    undetermined = (count != 1) & (count != OUT_OF_REACH)
    roles = tuple(path.roles)
    fails = failures_of(
        "configuration",
        undetermined,
        np.full(len(count), np.inf),
        tol_deg,
        sid,
        s_mm,
        "max",
        quantity="configuration",
        unit="deg",
        roles=roles,
    )
    if path.joints_deg is None:
        return fails
    diff = np.abs(q_run_deg - np.asarray(path.joints_deg)).max(axis=1)
    diff[count != 1] = 0.0
    return fails + failures_of(
        "configuration",
        diff > tol_deg,
        diff,
        tol_deg,
        sid,
        s_mm,
        "max",
        quantity="configuration",
        unit="deg",
        roles=roles,
    )


def _unverified(path: ToolPath, why: str, p: Any, ctx: Any) -> CheckFailure:
    ctx.warn(f"reach: seam {path.seam_id}: {why}")
    return CheckFailure(
        "reach", "configuration", path.seam_id, -1, float("nan"), float("nan"), p.config_tol_deg
    )


def seam_joints(
    arm: Arm,
    path: ToolPath,
    poses: np.ndarray,
    configs: tuple[PoseConfig, ...] | None,
    from_readback: bool,
    settings: IkSettings,
    p: Any,
    ctx: Any,
) -> tuple[SeamJoints, list[CheckFailure]]:
    """The joints the check evaluates for one seam, and its configuration failures.

    From the plan (no readback): tracked, nothing to verify. From the
    readback: the joints its written configurations give (``configured_joints``),
    compared with the solved ones; a readback without a written configuration,
    or a model without a closed form, fails once per seam. ``p`` is the
    check's parameter object (``config_tol_deg``).
    """
    if not from_readback:
        return track(arm, arm.targets(poses), settings), []
    if configs is None or len(configs) != poses.shape[0] or not any(c.text for c in configs):
        why = "the program writes no arm configuration: the controller would choose one "
        fail = _unverified(path, why + "the check did not verify", p, ctx)
        return track(arm, arm.targets(poses), settings), [fail]
    if arm.flange_from_opw is None:
        why = f"robot model {arm.spec.name!r} has no closed-form (OPW) kinematics: the "
        fail = _unverified(path, why + "written configuration cannot be verified", p, ctx)
        return track(arm, arm.targets(poses), settings), [fail]
    joints, count = configured_joints(
        arm, poses, configs, path.joints_deg, settings, p.config_boundary_deg
    )
    fails = config_failures(path, arm.spec.controller_from_urdf(joints.q), count, p.config_tol_deg)
    for f in fails:
        text = configs[f.pose_index].text
        how = (
            f"allows {count[f.pose_index]} solutions"
            if not np.isfinite(f.value)
            else f"gives joints {f.value:.4f}° from the solved ones (limit {f.limit:g}°)"
        )
        ctx.warn(f"reach: seam {path.seam_id} pose {f.pose_index}: configuration {text!r} {how}")
    return joints, fails
