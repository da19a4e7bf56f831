"""The makers' configuration rules: known postures, and round trips through all IK branches.

Written (post) and read (check) sides are tested against each other on every
closed-form solution of random poses of every built-in robot: the text a
solution is written with must select that solution and no other.
"""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.checks._configure import select
from gluekit_plugins.checks._kin import Arm
from gluekit_plugins.checks._opw import opw_config, opw_forward, opw_inverse
from gluekit_plugins.checks.robots import MODELS, OpwParams
from gluekit_plugins.posts._configs import (
    abb_confdata,
    abb_pose_config,
    fanuc_config,
    fanuc_pose_config,
    kuka_pose_config,
    kuka_status_turn,
)

from gluekit.api import ArmPosture

NAMES = sorted(MODELS)


def _posture(name: str, q_deg) -> ArmPosture:
    m = MODELS[name]
    arm = Arm(m, np.eye(4), np.eye(4))
    return arm.postures(m.urdf_from_controller(np.asarray(q_deg, dtype=float))[None])[0]


def _write(maker: str, q: np.ndarray, posture: ArmPosture):
    """(text, PoseConfig) of a joint solution in ``maker``'s notation, read back."""
    if maker == "fanuc":
        text = fanuc_config(q, posture)
        return text, fanuc_pose_config(text)
    if maker == "kuka":
        s, t = kuka_status_turn(q, posture)
        return f"S {s},T {t}", kuka_pose_config(s, t)
    conf = abb_confdata(q, posture)
    return str(list(conf)), abb_pose_config(conf)


@pytest.mark.parametrize(
    ("q_deg", "want"),
    [
        # FANUC's default configuration: tool down in front, wrist not flipped (J5 < 0)
        ((0, 0, 0, 0, -90, 0), "N U T, 0, 0, 0"),
        ((0, 0, 0, 0, 90, 0), "F U T, 0, 0, 0"),  # J5 ≥ 0: flipped
        ((10, 20, -30, 200, -60, -200), "N U T, 1, 0, -1"),  # J4/J6 turns: J ≥ 180 is turn 1
        ((10, 20, -30, -180, -60, 179.9), "N U T, 0, 0, 0"),  # -180 ≤ J < 180 is turn 0
        ((0, 0, 88, 0, -90, 0), "N D T, 0, 0, 0"),  # forearm past the stretched arm
    ],
)
def test_fanuc_known_configurations(q_deg, want) -> None:
    q = np.asarray(q_deg, dtype=float)
    assert fanuc_config(q, _posture("fanuc_m900ia_260l", q)) == want


def test_fanuc_turn_axes_follow_the_controller() -> None:
    q = np.array([10.0, 20, -30, 200, -60, -200])
    post = _posture("fanuc_m900ia_260l", q)
    assert fanuc_config(q, post, (1, 4, 6)) == "N U T, 0, 1, -1"  # RoboDK's J1/J4/J6 order
    cfg = fanuc_pose_config("N U T, 0, 1, -1", (1, 4, 6))
    assert cfg.joint_windows_deg[3] == (180.0, 540.0) and cfg.joint_windows_deg[5] == (-540, -180)


@pytest.mark.parametrize(
    ("q_deg", "want"),
    [
        ((0, -90, 90, 0, 0, 0), (2, 2)),  # KUKA HOME: basic area, A3 ≥ φ, A5 ≥ 0; A2 < 0
        ((0, -90, 90, 0, 90, 0), (2, 2)),  # gluekit's tool-down home
        ((0, -90, 90, 0, -45, 0), (6, 18)),  # A5 < 0: S bit 2 and T bit 4
        ((30, -60, 100, -10, 45, -100), (2, 2 + 8 + 32)),  # T bit i: A(i+1) < 0
        ((0, -60, -20, 0, 45, 0), (0, 6)),  # A3 < φ = atan(0.115 / 1.22) = 5.4°: bit 1 clear
    ],
)
def test_kuka_known_status_and_turn(q_deg, want) -> None:
    q = np.asarray(q_deg, dtype=float)
    assert kuka_status_turn(q, _posture("kuka_kr240_r2900_2", q)) == want


def test_kuka_status_bit1_switches_at_the_stretched_arm() -> None:
    phi = np.degrees(np.arctan2(0.115, 1.22))
    for a3, bit in ((phi - 0.01, 0), (phi + 0.01, 2)):
        q = np.array([0.0, -80.0, a3, 0.0, 45.0, 0.0])
        assert kuka_status_turn(q, _posture("kuka_kr240_r2900_2", q))[0] & 2 == bit


# ABB IRB 1660 (OPW parameters as in py-opw-kinematics' ABB test) and joint values with the
# cfx that test gives them (wrist centre behind axis 1, in front of the lower arm, axis 5
# negative / positive).
IRB1660 = OpwParams(
    0.150, -0.110, 0.0, 0.4865, 0.700, 0.678, 0.135, (1,) * 6, (0, 0, -np.pi / 2, 0, 0, 0)
)


@pytest.mark.parametrize(
    ("q_deg", "cfx"),
    [
        ((-103.1, -85.03, 19.06, -70.19, -35.87, 185.01), 5),
        ((-124.68, -61.16, -20.4, 56.41, -38.79, -24.56), 5),
        ((-103.1, -85.03, 19.06, 109.81, 35.87, 5.01), 4),
        ((-127.36, -62.29, -16.83, -120.65, 35.14, 156.58), 4),
        ((0, 0, 0, 0, 0, 0), 0),  # the calibration position
        ((0, 0, 0, 0, 90, 0), 0),
    ],
)
def test_abb_known_confdata(q_deg, cfx) -> None:
    q = np.asarray(q_deg, dtype=float)
    signs = opw_config(IRB1660, np.radians(q) - np.asarray(IRB1660.offset_rad))[0]
    posture = ArmPosture(front=signs[0] > 0, elbow_up=signs[1] > 0, wrist_flipped=signs[2] < 0)
    conf = abb_confdata(q, posture)
    assert conf == (*(int(np.floor(q[j] / 90.0)) for j in (0, 3, 5)), cfx)


@pytest.mark.parametrize("name", NAMES)
def test_eight_branches_have_eight_postures(name: str) -> None:
    p = MODELS[name].opw
    rng = np.random.default_rng(11)
    full = 0
    for q in rng.uniform(-2.5, 2.5, (200, 6)):
        sols = opw_inverse(p, opw_forward(p, q))
        assert sols.shape[0] in (4, 8)  # the back branches need the wrist within reach
        if sols.shape[0] == 8:
            full += 1
            assert len({tuple(s) for s in opw_config(p, sols)}) == 8
    assert full >= 20


def _j5_rule(maker: str, q5: float) -> bool:
    """The maker's own wrist rule: is this J5 value 'flipped'?"""
    return q5 >= 0.0 if maker == "fanuc" else q5 < 0.0


@pytest.mark.parametrize("name", NAMES)
def test_every_solution_round_trips_through_its_written_configuration(name: str) -> None:
    """Each closed-form solution (8 branches × every turn within the joint limits) of random
    poses, written in the maker's notation and read back, selects exactly itself (the
    check's ``select``, which the reach check runs on every written pose)."""
    m = MODELS[name]
    arm = Arm(m, np.eye(4), np.eye(4))
    rng = np.random.default_rng(5)
    lo, hi = np.asarray(m.limits_deg).T
    checked = 0
    for q_deg in rng.uniform(lo + 5, hi - 5, (25, 6)):
        pose = arm.world_from_tcp(m.urdf_from_controller(q_deg))
        cands = arm.candidates(arm.targets(pose[None])[0])
        qc = m.controller_from_urdf(cands)
        inside = np.flatnonzero(((qc >= lo) & (qc <= hi)).all(axis=1))
        assert len(inside) >= 1
        written = []
        for k in inside:
            posture = arm.postures(cands[k][None])[0]
            if abs(qc[k, 4]) > 1e-6:
                assert posture.wrist_flipped == _j5_rule(m.maker, qc[k, 4])
            written.append(_write(m.maker, qc[k], posture))
        got, count = select(
            arm, np.repeat(pose[None], len(inside), 0), tuple(c for _, c in written)
        )
        assert count.tolist() == [1] * len(inside), [t for t, _ in written]
        np.testing.assert_allclose(got, qc[inside], atol=1e-9)
        checked += len(inside)
    assert checked > 100
