"""tracker_svd: known answers, agreement with open3d and scipy, refusals, outliers."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.calibrators import tracker_svd
from gluekit_plugins.sim.nozzle import SAMPLE_ROBOT_FROM_TRACKER
from scipy.spatial.transform import Rotation

from gluekit.api import RunContext, StageError, apply_transform, make_transform


def _points(n: int, seed: int, sigma: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    robot = rng.uniform([1100, -400, 500], [1900, 400, 1300], (n, 3))
    tracker = apply_transform(np.linalg.inv(SAMPLE_ROBOT_FROM_TRACKER), robot)
    return tracker + rng.normal(0, sigma, tracker.shape), robot


def _run(q: np.ndarray, p: np.ndarray, **kw: object) -> dict:
    params = tracker_svd.TrackerSvdParams(**kw)
    return tracker_svd.run({"points_in_tracker": q, "points_in_robot": p}, params, RunContext())


def test_exact_points_recover_the_transform() -> None:
    q, p = _points(6, 0)
    out = _run(q, p)
    np.testing.assert_allclose(out["robot_from_tracker"], SAMPLE_ROBOT_FROM_TRACKER, atol=1e-9)
    assert out["rms_mm"] < 1e-9 and out["outliers"] == []


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_agrees_with_open3d_and_scipy(seed: int) -> None:
    import open3d as o3d

    q, p = _points(3 + 2 * seed, seed, sigma=0.5)
    out = _run(q, p, drop_outliers=False)["robot_from_tracker"]
    est = o3d.pipelines.registration.TransformationEstimationPointToPoint(False)
    corr = o3d.utility.Vector2iVector(np.column_stack([np.arange(len(q))] * 2))
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(q))
    dst = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
    ref = est.compute_transformation(src, dst, corr)
    np.testing.assert_allclose(out, ref, atol=1e-9 * 3000)
    np.testing.assert_allclose(out[:3, :3], ref[:3, :3], atol=1e-9)
    rot, _ = Rotation.align_vectors(p - p.mean(0), q - q.mean(0))
    np.testing.assert_allclose(out[:3, :3], rot.as_matrix(), atol=1e-9)


def test_determinant_fix_never_returns_a_reflection() -> None:
    """Mirror images: the best proper rotation, det +1, as open3d's Umeyama."""
    rng = np.random.default_rng(7)
    q = rng.uniform(-100, 100, (8, 3))
    p = q * [1.0, 1.0, -1.0] + [10.0, 0, 0]
    out = _run(q, p, drop_outliers=False, outlier_mm=1e6)["robot_from_tracker"]
    assert np.linalg.det(out[:3, :3]) == pytest.approx(1.0)
    u, _, vt = np.linalg.svd((q - q.mean(0)).T @ (p - p.mean(0)))
    assert np.linalg.det(vt.T @ u.T) < 0  # the unfixed solution would reflect


def test_collinear_points_refused() -> None:
    t = np.linspace(0, 500, 5)[:, None]
    q = np.hstack([t, 2 * t, -t]) + 1000.0
    with pytest.raises(StageError, match="collinear"):
        _run(q, q + 5.0)


def test_too_few_points_refused() -> None:
    q, p = _points(2, 0)
    with pytest.raises(StageError, match="2 point pairs given, at least 3"):
        _run(q, p)


def test_mismatched_counts_refused() -> None:
    q, p = _points(5, 0)
    with pytest.raises(StageError, match="must pair up"):
        _run(q, p[:4])


def test_outlier_flagged_by_index_and_left_out() -> None:
    q, p = _points(7, 4, sigma=0.01)
    p[5] += [0.0, 1.5, 0.0]
    out = _run(q, p)
    assert out["outliers"] == [5]
    assert not out["used"][5] and out["used"].sum() == 6
    assert any("point 5 is an outlier" in w for w in out["warnings"])
    assert out["residuals_mm"][5] > 1.0
    assert out["rms_mm"] < 0.05
    clean = _run(q[np.arange(7) != 5], p[np.arange(7) != 5])
    np.testing.assert_allclose(out["robot_from_tracker"], clean["robot_from_tracker"], atol=1e-9)


def test_no_false_outlier_on_clean_data() -> None:
    q, p = _points(8, 5, sigma=0.02)
    assert _run(q, p)["outliers"] == []


def test_round_trip_maps_a_tracker_point_into_the_robot_frame() -> None:
    q, p = _points(6, 6, sigma=0.01)
    out = _run(q, p)["robot_from_tracker"]
    panel_in_robot = np.array([[1800.0, 0.0, 400.0]])
    panel_in_tracker = apply_transform(np.linalg.inv(SAMPLE_ROBOT_FROM_TRACKER), panel_in_robot)
    err = np.linalg.norm(apply_transform(out, panel_in_tracker) - panel_in_robot)
    assert err < 0.03
    assert err > 0  # noise is there: the test can fail
    back = apply_transform(np.linalg.inv(out), apply_transform(out, panel_in_tracker))
    np.testing.assert_allclose(back, panel_in_tracker, atol=1e-9)
    assert make_transform(out[:3, :3], out[:3, 3]).shape == (4, 4)
