"""tcp4: 4-point TCP known answers and refusals."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.calibrators import tcp4
from gluekit_plugins.sim.nozzle import SAMPLE_FLANGE_FROM_TCP, touch_poses

from gluekit.api import RunContext, StageError, make_transform


def _run(poses: np.ndarray, **kw: float) -> tuple[dict, RunContext]:
    ctx = RunContext()
    return tcp4.run({"flange_poses": poses}, tcp4.Tcp4Params(**kw), ctx), ctx


def test_exact_poses_give_the_tcp_to_1e9() -> None:
    tcp = make_transform(None, [12.5, -30.0, 255.0])
    poses = touch_poses(np.random.default_rng(1), tcp, np.array([900.0, -50, 200]), 4, 30.0, 0.0)
    out, _ = _run(poses)
    np.testing.assert_allclose(out["flange_from_tcp"], tcp, atol=1e-9)
    np.testing.assert_allclose(out["point_in_robot"], [900.0, -50, 200], atol=1e-9)
    assert out["rms_mm"] < 1e-9
    assert out["condition_number"] < 5


def test_noisy_touches_within_005_mm() -> None:
    poses = touch_poses(
        np.random.default_rng(2),
        SAMPLE_FLANGE_FROM_TCP,
        np.array([1400.0, 200, 300]),
        6,
        40.0,
        0.02,
    )
    out, ctx = _run(poses)
    err = np.linalg.norm(out["flange_from_tcp"][:3, 3] - SAMPLE_FLANGE_FROM_TCP[:3, 3])
    assert err < 0.05
    assert 0.005 < out["rms_mm"] < 0.05
    assert out["residuals_mm"].shape == (6,)
    assert not out["warnings"] and not ctx.messages


def test_paper_pairwise_form_agrees() -> None:
    """Eq. 4-5 with consecutive pairs gives the same TCP on exact data."""
    tcp = make_transform(None, [3.0, 4.0, 200.0])
    poses = touch_poses(np.random.default_rng(5), tcp, np.array([1000.0, 0, 0]), 4, 35.0, 0.0)
    rot, t = poses[:, :3, :3], poses[:, :3, 3]
    a = np.vstack([rot[i] - rot[i + 1] for i in range(3)])
    b = np.concatenate([t[i + 1] - t[i] for i in range(3)])
    paper = np.linalg.pinv(a) @ b
    out, _ = _run(poses)
    np.testing.assert_allclose(out["flange_from_tcp"][:3, 3], paper, atol=1e-9)


def test_too_few_poses_refused() -> None:
    poses = touch_poses(np.random.default_rng(1), SAMPLE_FLANGE_FROM_TCP, np.zeros(3), 3)
    with pytest.raises(StageError, match="3 flange poses given, at least 4"):
        _run(poses)


def test_rotation_about_one_axis_refused() -> None:
    poses = []
    for ang in (0.0, 20.0, 40.0, 60.0):
        c, s = np.cos(np.radians(ang)), np.sin(np.radians(ang))
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        poses.append(make_transform(rot, -rot @ [5.0, 0, 200]))
    with pytest.raises(StageError, match="do not rotate about enough axes"):
        _run(np.array(poses))


def test_ill_conditioned_poses_warn() -> None:
    poses = touch_poses(np.random.default_rng(4), SAMPLE_FLANGE_FROM_TCP, np.zeros(3), 5, 40.0, 0)
    # squash the rotations towards one axis: yaw spread large, tilt small
    flat = touch_poses(np.random.default_rng(4), SAMPLE_FLANGE_FROM_TCP, np.zeros(3), 5, 1.5, 0)
    out, ctx = _run(flat)
    good, _ = _run(poses)
    assert out["condition_number"] > 20 > good["condition_number"]
    assert any("ill-conditioned" in w for w in out["warnings"])
    assert any(m.level == "warning" and "ill-conditioned" in m.text for m in ctx.messages)


def test_bad_pose_is_named() -> None:
    poses = touch_poses(np.random.default_rng(6), SAMPLE_FLANGE_FROM_TCP, np.zeros(3), 6, 40.0, 0)
    poses[2, :3, 3] += [2.0, 0.0, 0.0]
    out, _ = _run(poses)
    assert any("pose 2 is" in w for w in out["warnings"])


def test_not_a_rotation_refused() -> None:
    poses = touch_poses(np.random.default_rng(1), SAMPLE_FLANGE_FROM_TCP, np.zeros(3), 4)
    poses[1, :3, :3] *= 1.1
    with pytest.raises(StageError, match="not a rotation"):
        _run(poses)
