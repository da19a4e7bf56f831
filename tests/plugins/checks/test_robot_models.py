"""Robot models: FK against published home positions, an independent OPW oracle,
maker conventions (FANUC J2/J3 coupling, KUKA A1 sign) and the closed-form IK."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.checks._kin import Arm
from gluekit_plugins.checks._opw import opw_forward, opw_inverse
from gluekit_plugins.checks.robots import MODELS, get_model, straight_flange_from_tcp
from hypothesis import given, settings
from hypothesis import strategies as st

NAMES = sorted(MODELS)


def _arm(name: str, tcp_mm: float = 0.0) -> Arm:
    m = MODELS[name]
    return Arm(m, straight_flange_from_tcp(m, tcp_mm), np.eye(4))


@pytest.mark.parametrize(
    ("name", "home_deg", "flange_mm"),
    [
        # ROS-I m900ia260l xacro: flange at (2.345, 0, 2.200) m in base_link at zero,
        # base (FANUC world) 0.950 m above base_link.
        ("fanuc_m900ia_260l", (0, 0, 0, 0, 0, 0), (2345.0, 0.0, 1250.0)),
        # kroshu kuka_robot_descriptions: home (0, -90, 90, 0, 0, 0) flange positions.
        ("kuka_kr210_r2700_2", (0, -90, 90, 0, 0, 0), (1765.0, 0.0, 1910.0)),
        ("kuka_kr240_r2900_2", (0, -90, 90, 0, 0, 0), (1790.0, 0.0, 2110.0)),
        # ros-industrial abb_irb6700_support irb6700_200_260: J2 at (0.320, 0.780), upper
        # arm 1.125, forearm offset 0.200, 1.1425 to the wrist, flange 0.200 further.
        ("abb_irb6700_200_260", (0, 0, 0, 0, 0, 0), (1662.5, 0.0, 2105.0)),
        # lower arm leant forward to horizontal, upper arm raised back to horizontal
        ("abb_irb6700_200_260", (0, 90, -90, 0, 0, 0), (2787.5, 0.0, 980.0)),
    ],
)
def test_home_flange_position(name: str, home_deg: tuple, flange_mm: tuple) -> None:
    arm = _arm(name)
    q = MODELS[name].urdf_from_controller(np.array(home_deg, dtype=float))
    np.testing.assert_allclose(arm.world_from_tcp(q)[:3, 3], flange_mm, atol=1e-6)


def test_flange_frames_follow_the_controllers() -> None:
    # FANUC faceplate at zero: z out of the flange (+x), x up; KUKA FLANGE at home = base axes.
    fanuc = _arm("fanuc_m900ia_260l").world_from_tcp(np.zeros(6))[:3, :3]
    np.testing.assert_allclose(fanuc, [[0, 0, 1], [0, -1, 0], [1, 0, 0]], atol=1e-12)
    m = MODELS["kuka_kr210_r2700_2"]
    kuka = Arm(m, np.eye(4), np.eye(4)).world_from_tcp(
        m.urdf_from_controller(np.array([0.0, -90, 90, 0, 0, 0]))
    )[:3, :3]
    np.testing.assert_allclose(kuka, np.eye(3), atol=1e-12)


def test_straight_tcp_points_along_the_tool_axis() -> None:
    for name in NAMES:
        m = MODELS[name]
        arm = _arm(name, 300.0)
        q = m.urdf_from_controller(np.array(m.home_deg))
        flange = Arm(m, np.eye(4), np.eye(4)).world_from_tcp(q)
        tcp = arm.world_from_tcp(q)
        np.testing.assert_allclose(tcp[:3, 3] - flange[:3, 3], 300.0 * tcp[:3, 2], atol=1e-9)
        # Home postures with a straight gun point the tool straight down.
        np.testing.assert_allclose(tcp[:3, 2], [0, 0, -1], atol=1e-9)


def test_fanuc_j3_is_measured_from_horizontal() -> None:
    """FANUC (J2 = 10°, J3 = 0°) keeps the forearm level: the J3→J5 vector is unchanged."""
    arm = _arm("fanuc_m900ia_260l")
    m = MODELS["fanuc_m900ia_260l"]

    def forearm(q_deg: list[float]) -> np.ndarray:
        q = m.urdf_from_controller(np.array(q_deg))
        arm.pin.forwardKinematics(arm.model, arm.data, q)
        return arm.data.oMi[5].translation - arm.data.oMi[3].translation

    np.testing.assert_allclose(
        forearm([0, 10, 0, 0, 0, 0]), forearm([0, 0, 0, 0, 0, 0]), atol=1e-12
    )
    np.testing.assert_allclose(forearm([0, 0, 0, 0, 0, 0]), [1.705, 0, 0.2], atol=1e-12)
    up = forearm([0, 0, 30, 0, 0, 0])  # FANUC J3 positive raises the forearm
    assert up[2] > 0.2 + 0.5


def test_abb_axis_directions_and_tool0() -> None:
    """ABB: axis 2 positive leans the lower arm forward, axis 3 positive lowers the upper arm,
    axis 1 positive turns counter-clockwise seen from above; tool0 at zero has z forward
    (out of the flange) and x down."""
    m = MODELS["abb_irb6700_200_260"]
    arm = _arm("abb_irb6700_200_260")

    def flange(q_deg) -> np.ndarray:
        return arm.world_from_tcp(m.urdf_from_controller(np.array(q_deg, dtype=float)))

    zero = flange([0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(zero[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)
    assert flange([0, 20, 0, 0, 0, 0])[0, 3] > zero[0, 3] + 300
    assert flange([0, 0, 20, 0, 0, 0])[2, 3] < zero[2, 3] - 300
    p = flange([30, 0, 0, 0, 0, 0])[:3, 3]
    np.testing.assert_allclose(np.degrees(np.arctan2(p[1], p[0])), 30.0, atol=1e-9)


def test_kuka_a1_positive_turns_clockwise_from_above() -> None:
    m = MODELS["kuka_kr240_r2900_2"]
    arm = _arm("kuka_kr240_r2900_2")
    p = arm.world_from_tcp(m.urdf_from_controller(np.array([30.0, -90, 90, 0, 0, 0])))[:3, 3]
    np.testing.assert_allclose(np.degrees(np.arctan2(p[1], p[0])), -30.0, atol=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_fk_matches_independent_opw_library(name: str) -> None:
    opw = pytest.importorskip("py_opw_kinematics")
    o = MODELS[name].opw
    km = opw.KinematicModel(
        a1=o.a1,
        a2=o.a2,
        b=o.b,
        c1=o.c1,
        c2=o.c2,
        c3=o.c3,
        c4=o.c4,
        offsets=tuple(o.offset_rad),
        flip_axes=tuple(bool(s < 0) for s in o.sign),
    )
    robot = opw.Robot(km, degrees=False)
    arm = Arm(MODELS[name], np.eye(4), np.eye(4))
    rng = np.random.default_rng(7)
    rels = []
    for q in rng.uniform(-2.0, 2.0, (25, 6)):
        theirs = robot.forward(tuple(q)).as_matrix()
        ours = arm.fk(q, arm.fid_flange)
        np.testing.assert_allclose(ours[:3, 3], theirs[:3, 3], atol=1e-9)  # metres
        rels.append(np.linalg.inv(ours) @ theirs)
    np.testing.assert_allclose(np.array(rels), np.repeat(rels[:1], len(rels), axis=0), atol=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_closed_form_ik_recovers_every_pose(name: str) -> None:
    p = MODELS[name].opw
    rng = np.random.default_rng(3)
    for q in rng.uniform(-2.5, 2.5, (100, 6)):
        pose = opw_forward(p, q)
        sols = opw_inverse(p, pose)
        assert sols.shape[0] >= 2
        for s in sols:
            np.testing.assert_allclose(opw_forward(p, s), pose, atol=1e-9)
        wrapped = np.abs(np.angle(np.exp(1j * (sols - q)))).max(axis=1)
        assert wrapped.min() < 1e-9


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-170, 170), min_size=6, max_size=6), st.sampled_from(NAMES))
def test_joint_convention_round_trip(q_deg: list[float], name: str) -> None:
    m = MODELS[name]
    back = m.controller_from_urdf(m.urdf_from_controller(np.array(q_deg)))
    np.testing.assert_allclose(back, q_deg, atol=1e-9)


def test_unknown_model_suggests_the_closest() -> None:
    assert get_model("FANUC-M900iA-260L").name == "fanuc_m900ia_260l"
    with pytest.raises(KeyError, match="did you mean 'kuka_kr240_r2900_2'"):
        get_model("kuka_kr240_r2900")
