"""The reach check end to end: good seams pass on all three robots; a pose beyond
reach, a wrist singularity, a collision, a joint limit, a too-fast seam, a
configuration flip and a readback mismatch are each caught with the right reason."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from gluekit_plugins.checks._kin import Arm
from gluekit_plugins.checks.reach import ReachParams, plugin
from gluekit_plugins.checks.robots import MODELS, straight_flange_from_tcp

from gluekit.api import Cloud, Program, RunContext, ToolPath

NAMES = sorted(MODELS)
# Tool pointing down (z = −z_robot), travel along +y (x_tcp = +y_robot).
DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def seam(centre=(1800.0, 0.0, 400.0), length=300.0, step=5.0, speed=200.0, rot=DOWN, sid="s00"):
    """A straight seam along robot y through ``centre`` (mm), ``step`` mm apart."""
    n = round(length / step) + 1
    s = np.linspace(0.0, length, n)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = rot
    poses[:, :3, 3] = np.asarray(centre) + np.outer(s - length / 2, [0.0, 1.0, 0.0])
    return ToolPath(sid, poses, s, ("bead",) * n, frame="robot", speed_mm_s=np.full(n, speed))


def ctx_for(name: str, tcp_mm: float = 300.0, **kw) -> RunContext:
    cal = {"flange_from_tcp": straight_flange_from_tcp(MODELS[name], tcp_mm)}
    return RunContext(calibration=cal, **kw)


def check(paths, name="fanuc_m900ia_260l", programs=(), ctx=None, **params):
    ctx = ctx or ctx_for(name)
    return plugin.run(list(paths), list(programs), ReachParams(model=name, **params), ctx)


def whats(report) -> set[str]:
    return {f.what for f in report.failures}


@pytest.mark.parametrize("name", NAMES)
def test_seam_in_front_of_the_robot_passes(name: str) -> None:
    rep = check([seam()], name)
    assert rep.passed, rep.failures
    assert rep.metrics["reachable_pct"] == 100.0
    assert rep.metrics["worst_joint_margin_deg"] > 20.0
    assert rep.metrics["max_joint_speed_ratio"] < 0.5
    joints = np.array(rep.series["seams"]["s00"]["joints_deg"])
    assert joints.shape == (61, 6)
    # The joint trajectory really reaches the poses (closed loop through FK).
    m = MODELS[name]
    arm = Arm(m, straight_flange_from_tcp(m, 300.0), np.eye(4))
    tcp = np.array([arm.world_from_tcp(m.urdf_from_controller(q)) for q in joints])
    np.testing.assert_allclose(tcp, seam().poses, atol=1e-3)


def test_pose_beyond_reach_is_unreachable() -> None:
    path = seam(centre=(4200.0, 0.0, 400.0), length=20.0)
    rep = check([path])
    assert not rep.passed
    fail = next(f for f in rep.failures if f.what == "unreachable")
    assert fail.seam_id == "s00" and fail.value > 100.0  # mm short of the pose
    assert rep.metrics["reachable_pct"] == 0.0


def _fk_seam(name: str, q_deg, n=5, step=2.0, speed=100.0) -> ToolPath:
    """Seam through the TCP pose at controller joints ``q_deg``, moving along tool x."""
    m = MODELS[name]
    arm = Arm(m, straight_flange_from_tcp(m, 300.0), np.eye(4))
    t = arm.world_from_tcp(m.urdf_from_controller(np.asarray(q_deg, dtype=float)))
    s = np.arange(n) * step
    poses = np.repeat(t[None], n, axis=0)
    poses[:, :3, 3] += np.outer(s - s.mean(), t[:3, 0])
    return ToolPath("sing", poses, s, ("bead",) * n, frame="robot", speed_mm_s=np.full(n, speed))


@pytest.mark.parametrize("name", ["fanuc_m900ia_260l", "kuka_kr240_r2900_2"])
def test_wrist_singularity_is_caught(name: str) -> None:
    q = (0, 10, -10, 0, 0, 0) if name.startswith("fanuc") else (0, -70, 100, 0, 0, 0)
    rep = check([_fk_seam(name, q)], name)
    assert "singularity" in whats(rep)
    fail = next(f for f in rep.failures if f.what == "singularity")
    assert fail.value < 0.01 and fail.limit == pytest.approx(0.1)
    assert "unreachable" not in whats(rep)


def test_passing_through_the_wrist_singularity_is_a_flip() -> None:
    # Tool tilting through the forearm axis: J5 changes sign along the seam.
    m, name = MODELS["fanuc_m900ia_260l"], "fanuc_m900ia_260l"
    arm = Arm(m, straight_flange_from_tcp(m, 300.0), np.eye(4))
    j5 = np.linspace(-6.0, 6.0, 13)
    poses = np.array(
        [arm.world_from_tcp(m.urdf_from_controller(np.array([0, 10, -10, 0, a, 0]))) for a in j5]
    )
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1))])
    path = ToolPath("flip", poses, s, ("bead",) * 13, frame="robot", speed_mm_s=np.full(13, 50.0))
    rep = check([path], name, min_manipulability=0.0)
    assert "config_flip" in whats(rep)


def test_joint_limit_behind_the_robot() -> None:
    # Directly behind the FANUC, J1 sits at ±180°: no margin left.
    rep = check([seam(centre=(-1800.0, 0.0, 400.0), rot=DOWN @ np.diag([-1.0, -1.0, 1.0]))])
    fail = next(f for f in rep.failures if f.what == "joint_limit")
    # J1 within the 2° margin of its ±180° limit, named with its angle and the bound
    assert fail.quantity == "J1" and fail.unit == "deg" and abs(fail.limit) == 180.0
    assert np.sign(fail.limit) * (fail.limit - fail.value) < 2.0  # inside the margin or past
    assert fail.seam_poses > 0 and 0 < fail.poses <= fail.seam_poses


def test_too_fast_seam_exceeds_joint_speed() -> None:
    rep = check([seam(centre=(1000.0, 0.0, 400.0), speed=8000.0)])
    assert whats(rep) == {"joint_speed"}
    fail = rep.failures[0]
    assert fail.value > 1.0 and fail.limit == 1.0
    slow = check([seam(centre=(1000.0, 0.0, 400.0), speed=200.0)])
    assert slow.passed


def _corner_cloud(wall_x: float | None) -> Cloud:
    """Skin plane z = 400 (0.5 mm grid) around the seam, optionally a wall at x = wall_x."""
    g = np.arange(-60.0, 60.0, 0.5)
    yy = np.arange(-200.0, 200.0, 1.0)
    gx, gy = np.meshgrid(g, yy)
    skin = np.c_[1800.0 + gx.ravel(), gy.ravel(), np.full(gx.size, 400.0)]
    pts = [skin]
    if wall_x is not None:
        gz, gy2 = np.meshgrid(np.arange(400.0, 700.0, 1.0), yy)
        pts.append(np.c_[np.full(gz.size, wall_x), gy2.ravel(), gz.ravel()])
    return Cloud(np.concatenate(pts), frame="scan")


def test_gun_body_against_a_wall_is_a_collision() -> None:
    eye = {"robot_from_tracker": np.eye(4)}
    clear_ctx = ctx_for("fanuc_m900ia_260l", cloud=_corner_cloud(None))
    clear_ctx.calibration.update(eye)
    rep = check([seam()], ctx=clear_ctx)
    assert rep.passed, rep.failures
    # Nozzle axis normal to the skin, radius 3 mm, ignore ball 10 mm: 7 mm to the skin.
    assert rep.metrics["min_clearance_mm"] == pytest.approx(7.0, abs=0.6)
    wall_ctx = ctx_for("fanuc_m900ia_260l", cloud=_corner_cloud(1820.0))
    wall_ctx.calibration.update(eye)
    rep = check([seam()], ctx=wall_ctx)
    assert whats(rep) == {"collision"}
    fail = rep.failures[0]
    # Body radius 30 mm with its axis 20 mm from the wall: 10 mm inside it.
    assert fail.value == pytest.approx(-10.0, abs=0.6) and fail.limit == 2.0


def test_readback_is_checked_and_compared_with_the_plan() -> None:
    plan = seam()
    written = np.array(plan.poses)
    written[10:, 2, 3] += 0.05  # the post wrote 0.05 mm too high from pose 10 on
    prog = Program(name="P", post="fanuc_ls", files={}, readback={"s00": written})
    rep = check([plan], programs=[prog])
    fail = next(f for f in rep.failures if f.what == "readback")
    assert fail.pose_index == 10 and fail.value == pytest.approx(0.05, abs=1e-9)
    assert rep.series["seams"]["s00"]["source"] == "readback"
    # A readback that pushes the seam out of reach is caught even though the plan is fine.
    far = np.array(plan.poses)
    far[:, 0, 3] += 3000.0
    rep = check([plan], programs=[Program("P", "fanuc_ls", {}, readback={"s00": far})])
    assert {"readback", "unreachable"} <= whats(rep)


def test_cell_base_pose_and_no_cell() -> None:
    ctx = RunContext()
    rep = plugin.run([seam()], [], ReachParams(), ctx)
    assert rep.passed and not rep.metrics
    assert any("no cell" in m.text for m in ctx.messages)
    # The robot base 1 m along +y in the world: the seam shifted by 1 m still passes,
    # a seam 2 m farther out than before does not.
    world_from_base = np.eye(4)
    world_from_base[1, 3] = 1000.0
    robot = SimpleNamespace(model="kuka_kr210_r2700_2", urdf=None, world_from_base=world_from_base)
    cal = {"flange_from_tcp": straight_flange_from_tcp(MODELS["kuka_kr210_r2700_2"], 300.0)}
    ctx = RunContext(cell=SimpleNamespace(robot=robot), calibration=cal)
    assert plugin.run([seam(centre=(1800.0, 1000.0, 400.0))], [], ReachParams(), ctx).passed
    rep = plugin.run([seam(centre=(3800.0, 1000.0, 400.0))], [], ReachParams(), ctx)
    assert "unreachable" in whats(rep)


def test_example_params_build() -> None:
    params = plugin.params(**plugin.example)
    assert params.model in MODELS
