"""Scanner simulation: noise level, occlusion, determinism, frames and truth."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.geometry import stringer_centres
from gluekit_plugins.sim.scanner import make_scene
from scipy.spatial import cKDTree

from gluekit.api import apply_transform, invert_transform

CLEAN = {"outlier_fraction": 0.0, "stray_points": 0, "gaps_per_pass": 0.0}


def _small(sigma: float = 0.025, tilts: tuple[float, ...] = (0.0,), **scan: object) -> PanelSpec:
    sc = ScannerSpec(range_sigma_mm=sigma, tilts_deg=tilts, line_pitch_mm=1.0, **scan)
    return PanelSpec(
        skin=SkinSpec(length_mm=120),
        stringers=(StringerSpec(profile="t"), StringerSpec(profile="z")),
        scanner=sc,
    )


@pytest.mark.parametrize("sigma", [0.025, 0.1])
def test_range_noise_matches_requested_sigma(sigma: float) -> None:
    spec = _small(sigma, **CLEAN)
    scan = simulate_panel(spec, seed=3)
    pts = apply_transform(invert_transform(scan.tracker_from_panel), scan.points)
    centres = stringer_centres(spec)
    sc = spec.scanner
    resid = []
    for k, (stringer, tilt) in enumerate(scan.passes):
        assert tilt == 0.0
        p = pts[scan.pass_index == k]
        c = centres[stringer]
        p = p[np.abs(p[:, 1] - c) > 40]  # bare flat skin (z = 0), away from the stringer
        # tilt 0 on a flat skin: the line's rays lie in the plane x = const
        origin = np.stack([p[:, 0], np.full(len(p), c), np.full(len(p), 0.0)], 1)
        origin[:, 2] = sc.aim_height_mm + sc.standoff_mm
        ray = p - origin
        dist = np.linalg.norm(ray, axis=1)
        t_true = -origin[:, 2] / (ray[:, 2] / dist)
        resid.append(dist - t_true)
    resid = np.concatenate(resid)
    assert len(resid) > 20000
    assert abs(np.mean(resid)) < 0.1 * sigma
    assert np.std(resid) == pytest.approx(sigma, rel=0.2)


def test_points_lie_on_the_mesh_and_hidden_skin_is_not_seen() -> None:
    spec = _small(0.0, tilts=(-30.0, 30.0), **CLEAN)
    scan = simulate_panel(spec, seed=1)
    scene = make_scene(scan.mesh_vertices, scan.mesh_triangles)
    d = scene.compute_distance(o3d.core.Tensor(scan.points.astype(np.float32))).numpy()
    assert np.percentile(d, 99.9) < 2e-3
    # skin under the T's foot flanges (|v| < foot edge - 1 mm, z ~ 0) is occluded
    pts = apply_transform(invert_transform(scan.tracker_from_panel), scan.points)
    c = stringer_centres(spec)[0]
    under = (np.abs(pts[:, 1] - c) < 22.0) & (np.abs(pts[:, 2]) < 0.5)
    assert under.sum() == 0
    # but both foot-flange tops and the skin beside them are
    beside = (
        (np.abs(pts[:, 1] - c) > 26.0) & (np.abs(pts[:, 1] - c) < 40) & (np.abs(pts[:, 2]) < 0.5)
    )
    assert beside.sum() > 1000


def test_outliers_and_stray_points_are_off_the_surface() -> None:
    spec = _small(0.0, tilts=(0.0,), outlier_fraction=0.0, stray_points=25, gaps_per_pass=0.0)
    scan = simulate_panel(spec, seed=2)
    scene = make_scene(scan.mesh_vertices, scan.mesh_triangles)
    d = scene.compute_distance(o3d.core.Tensor(scan.points.astype(np.float32))).numpy()
    off = int((d > 0.5).sum())
    assert 25 <= off <= 2 * 25  # 25 per pass, two passes; a few may land near a wall


def test_gaps_drop_whole_stretches_of_lines() -> None:
    spec = _small(
        0.0,
        tilts=(0.0,),
        outlier_fraction=0.0,
        stray_points=0,
        gaps_per_pass=4.0,
        gap_length_mm=(8.0, 12.0),
    )
    scan = simulate_panel(spec, seed=5)
    lines = np.unique(scan.line_index[scan.pass_index == 0])
    missing = np.setdiff1d(np.arange(lines.min(), lines.max() + 1), lines)
    assert missing.size >= 7  # at least one gap of >= 8 lines (1 mm pitch)
    runs = np.split(missing, np.flatnonzero(np.diff(missing) > 1) + 1)
    assert max(len(r) for r in runs) >= 7


def test_deterministic_for_a_seed() -> None:
    spec = _small()
    a, b = simulate_panel(spec, seed=11), simulate_panel(spec, seed=11)
    c = simulate_panel(spec, seed=12)
    assert np.array_equal(a.points, b.points)
    assert a.truth == b.truth
    assert a.points.shape != c.points.shape or not np.array_equal(a.points, c.points)


def test_truth_moves_with_the_cloud_and_lands_in_the_robot_cell() -> None:
    spec = PanelSpec.example(profile="j", skin="cylinder", stringers=2, length_mm=120)
    spec = spec.model_copy(update={"scanner": ScannerSpec(line_pitch_mm=1.0)})
    a, b = simulate_panel(spec, seed=1), simulate_panel(spec, seed=2)
    in_panel = []
    for s in (a, b):
        panel_from_tracker = invert_transform(s.tracker_from_panel)
        seam = apply_transform(panel_from_tracker, np.array(s.truth["seams"][0]["points"]))
        in_panel.append(seam)
        rft = np.array(s.truth["robot_from_tracker"])
        robot_pts = apply_transform(rft, s.points)
        # skin faces +z, centred near (1800, 0, 400) mm; stringers along robot x
        assert np.median(robot_pts, axis=0) == pytest.approx([1800, 0, 400], abs=40)
        seam_r = apply_transform(rft, np.array(s.truth["seams"][0]["points"]))
        direction = seam_r[-1] - seam_r[0]
        assert abs(direction[0]) / np.linalg.norm(direction) > 0.999
        # scan points lie along the truth seam (1 mm line pitch; gaps allowed)
        dist, _ = cKDTree(s.points).query(np.array(s.truth["seams"][0]["points"]))
        assert np.median(dist) < 0.5
    assert not np.allclose(a.tracker_from_panel, b.tracker_from_panel)
    assert np.allclose(in_panel[0], in_panel[1], atol=1e-5)
