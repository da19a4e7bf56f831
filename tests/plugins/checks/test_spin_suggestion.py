"""The tool-spin suggestion: a seam failing on a joint limit that a turn about the tool
axis would clear keeps failing (the program is checked as written) but names the spin;
the spun seam really passes; a failure no spin can clear names none."""

from __future__ import annotations

import numpy as np
from gluekit_plugins.checks._kin import Arm
from gluekit_plugins.checks._spin import spin_angles, spun
from gluekit_plugins.checks.reach import ReachParams, plugin
from gluekit_plugins.checks.robots import MODELS, straight_flange_from_tcp

from gluekit.api import RunContext, ToolPath, rotation_about

NAME = "fanuc_m900ia_260l"
DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def tilted_tcp(tilt_deg: float = 30.0) -> np.ndarray:
    """FANUC gun 300 mm out of the flange, its axis tilted ``tilt_deg`` about TCP x."""
    tilt = np.eye(4)
    tilt[:3, :3] = rotation_about([1.0, 0.0, 0.0], np.radians(tilt_deg))
    return straight_flange_from_tcp(MODELS[NAME], 300.0) @ tilt


def seam_at(q_deg, flange_from_tcp: np.ndarray, n: int = 11, step: float = 2.0) -> ToolPath:
    """Seam along tool x through the TCP pose at controller joints ``q_deg``."""
    m = MODELS[NAME]
    t = Arm(m, flange_from_tcp, np.eye(4)).world_from_tcp(
        m.urdf_from_controller(np.asarray(q_deg, dtype=float))
    )
    s = np.arange(n) * step
    poses = np.repeat(t[None], n, axis=0)
    poses[:, :3, 3] += np.outer(s - s.mean(), t[:3, 0])
    return ToolPath("lim", poses, s, ("bead",) * n, frame="robot", speed_mm_s=np.full(n, 100.0))


def check(path: ToolPath, flange_from_tcp: np.ndarray, **params):
    ctx = RunContext(calibration={"flange_from_tcp": flange_from_tcp})
    rep = plugin.run([path], [], ReachParams(model=NAME, **params), ctx)
    return rep, [m.text for m in ctx.messages]


def test_spin_angles_and_spun_poses() -> None:
    assert spin_angles(20.0, 4) == [5.0, -5.0, 10.0, -10.0, 15.0, -15.0, 20.0, -20.0]
    assert spin_angles(0.0, 4) == []
    pose = np.eye(4)
    pose[:3, 3] = (1.0, 2.0, 3.0)
    out = spun(pose[None], 90.0)[0]
    np.testing.assert_allclose(out[:3, 3], (1.0, 2.0, 3.0))  # TCP fixed
    np.testing.assert_allclose(out[:3, 2], (0.0, 0.0, 1.0), atol=1e-12)  # tool z kept
    np.testing.assert_allclose(out[:3, 0], (0.0, 1.0, 0.0), atol=1e-12)  # x turned +90°


def test_joint_limit_fixable_by_spin_is_reported_not_passed() -> None:
    tcp = tilted_tcp()
    # J5 at −124° (limit ±125°): both wrist configurations sit 1° from a limit.
    path = seam_at((0, 10, -10, 0, -124, 0), tcp)
    rep, notes = check(path, tcp)
    assert not rep.passed
    assert {f.what for f in rep.failures} == {"joint_limit"}
    spin = rep.series["seams"]["lim"]["fixable_by_spin_deg"]
    assert spin is not None and 0.0 < abs(spin) <= 20.0
    assert rep.metrics["seams_fixable_by_spin"] == 1.0
    assert any("spun" in t and f"{spin:+.1f}" in t for t in notes)
    # The suggestion holds: the seam spun by it passes, with the margin restored.
    fixed = ToolPath("lim", spun(path.poses, spin), path.s_mm, path.roles, "robot", path.speed_mm_s)
    rep2, _ = check(fixed, tcp)
    assert rep2.passed, rep2.failures
    assert rep2.metrics["worst_joint_margin_deg"] >= 2.0
    # Without a bound there is no suggestion, and the failure is unchanged.
    rep3, _ = check(path, tcp, tool_spin_deg=0.0)
    assert "fixable_by_spin_deg" not in rep3.series["seams"]["lim"]
    assert [f.what for f in rep3.failures] == ["joint_limit"]


def test_failure_no_spin_can_fix_names_none() -> None:
    # Straight gun directly behind the robot: J1 at ±180°; a spin only turns J6.
    n = 31
    s = np.linspace(0.0, 300.0, n)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = DOWN @ np.diag([-1.0, -1.0, 1.0])
    poses[:, :3, 3] = np.c_[np.full(n, -1800.0), s - 150.0, np.full(n, 400.0)]
    path = ToolPath("back", poses, s, ("bead",) * n, frame="robot", speed_mm_s=np.full(n, 200.0))
    rep, notes = check(path, straight_flange_from_tcp(MODELS[NAME], 300.0))
    assert "joint_limit" in {f.what for f in rep.failures}
    assert rep.series["seams"]["back"]["fixable_by_spin_deg"] is None
    assert rep.metrics["seams_fixable_by_spin"] == 0.0
    assert not any("spun" in t for t in notes)


def test_spin_is_not_tried_for_reach_alone() -> None:
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, :3, :3] = DOWN
    poses[:, :3, 3] = np.c_[np.full(3, 4200.0), np.arange(3.0), np.full(3, 400.0)]
    path = ToolPath("far", poses, np.arange(3.0), ("bead",) * 3, "robot", np.full(3, 100.0))
    rep, _ = check(path, straight_flange_from_tcp(MODELS[NAME], 300.0))
    assert {f.what for f in rep.failures} == {"unreachable"}
    assert "fixable_by_spin_deg" not in rep.series["seams"]["far"]


def test_spin_of_a_straight_gun_cannot_leave_the_wrist_singularity() -> None:
    # J5 = 0: the straight gun's axis is the J4/J6 axis; a spin about it changes nothing.
    tcp = straight_flange_from_tcp(MODELS[NAME], 300.0)
    rep, _ = check(seam_at((0, 10, -10, 0, 0, 0), tcp, n=5), tcp)
    assert "singularity" in {f.what for f in rep.failures}
    assert rep.series["seams"]["lim"].get("fixable_by_spin_deg") is None
