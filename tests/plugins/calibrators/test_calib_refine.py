"""refine: joint least squares of TCP and robot_from_tracker (casadi)."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.calibrators import refine
from gluekit_plugins.sim.nozzle import NozzleSet
from gluekit_testkit.rotations import rotation_error_deg
from scipy.spatial.transform import Rotation

from gluekit.api import RunContext, StageError, apply_transform, invert_transform


def _perturbed(s: NozzleSet) -> tuple[np.ndarray, np.ndarray]:
    tcp = s.flange_from_tcp.copy()
    tcp[:3, 3] += [0.3, -0.2, 0.25]
    rft = s.robot_from_tracker.copy()
    rft[:3, :3] = Rotation.from_rotvec([0.0, 0.0, 1e-3]).as_matrix() @ rft[:3, :3]
    rft[:3, 3] += [0.5, 0.0, -0.4]
    return tcp, rft


def test_exact_centres_recover_the_truth(exact_set: NozzleSet) -> None:
    """With the true centres and exact poses the joint fit lands on the truth."""
    s = exact_set
    tcp, rft = _perturbed(s)
    inputs = {
        "flange_poses": s.flange_poses,
        "points_in_tracker": s.centres_in_tracker,
        "flange_from_tcp": tcp,
        "robot_from_tracker": rft,
        "touch_poses": s.touch_poses,
    }
    out = refine.run(inputs, refine.RefineParams(tcp_prior_mm=1e6), RunContext())
    np.testing.assert_allclose(out["flange_from_tcp"], s.flange_from_tcp, atol=1e-7)
    assert rotation_error_deg(out["robot_from_tracker"], s.robot_from_tracker) < 1e-7
    np.testing.assert_allclose(
        out["robot_from_tracker"][:3, 3], s.robot_from_tracker[:3, 3], atol=1e-5
    )
    assert out["moved"]["tcp_mm"] == pytest.approx(np.linalg.norm([0.3, -0.2, 0.25]), abs=1e-6)
    assert out["moved"]["robot_from_tracker_deg"] == pytest.approx(np.degrees(1e-3), rel=1e-4)
    assert out["rms_mm"] < 1e-7 and out["touch_residuals_mm"].max() < 1e-7


def test_without_touches_the_scans_alone_fix_both(exact_set: NozzleSet) -> None:
    s = exact_set
    tcp, rft = _perturbed(s)
    inputs = {
        "flange_poses": s.flange_poses,
        "points_in_tracker": s.centres_in_tracker,
        "flange_from_tcp": tcp,
        "robot_from_tracker": rft,
    }
    out = refine.run(inputs, refine.RefineParams(tcp_prior_mm=1e6), RunContext())
    np.testing.assert_allclose(out["flange_from_tcp"][:3, 3], s.flange_from_tcp[:3, 3], atol=1e-6)
    assert out["point_in_robot"] is None
    assert out["sigma"]["tcp_mm"].shape == (3,)


def test_fitted_centres_keep_or_improve_accuracy(nozzle_set: NozzleSet) -> None:
    """Noisy centres: the refined transform maps the working volume within 0.05 mm."""
    s = nozzle_set
    rng = np.random.default_rng(0)
    q = s.centres_in_tracker + rng.normal(0, 0.01, s.centres_in_tracker.shape)
    tcp, rft = _perturbed(s)
    inputs = {
        "flange_poses": s.flange_poses,
        "points_in_tracker": q,
        "flange_from_tcp": tcp,
        "robot_from_tracker": rft,
        "touch_poses": s.touch_poses,
    }
    out = refine.run(inputs, refine.RefineParams(), RunContext())
    panel = apply_transform(invert_transform(s.robot_from_tracker), np.array([[1800.0, 0, 400]]))
    err = np.linalg.norm(apply_transform(out["robot_from_tracker"], panel) - [1800.0, 0, 400])
    assert err < 0.05
    assert np.linalg.norm(out["flange_from_tcp"][:3, 3] - s.flange_from_tcp[:3, 3]) < 0.05


def test_missing_input_refused(exact_set: NozzleSet) -> None:
    with pytest.raises(StageError, match="'robot_from_tracker' is missing"):
        refine.run(
            {
                "flange_poses": exact_set.flange_poses,
                "points_in_tracker": exact_set.centres_in_tracker,
                "flange_from_tcp": np.eye(4),
            },
            refine.RefineParams(),
            RunContext(),
        )
