"""The nozzle calibration simulator: truth consistency and files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from gluekit_plugins.loaders import ply
from gluekit_plugins.sim.nozzle import (
    SAMPLE_ROBOT_FROM_TRACKER,
    NozzleSet,
    simulate_nozzle_set,
    write_nozzle_set,
)

from gluekit.api import RunContext, apply_transform, invert_transform
from gluekit.calibrate import read_poses_csv


def test_truth_is_consistent(nozzle_set: NozzleSet) -> None:
    s = nozzle_set
    tips = s.flange_poses @ s.flange_from_tcp
    centres = apply_transform(invert_transform(s.robot_from_tracker), tips[:, :3, 3])
    np.testing.assert_allclose(centres, s.centres_in_tracker, atol=1e-9)
    touch_tips = (s.touch_poses @ s.flange_from_tcp)[:, :3, 3]
    assert np.abs(touch_tips - s.touch_point_in_robot).max() < 0.1  # σ 0.02 touch noise
    for scan, centre, axis in zip(s.scans, s.centres_in_tracker, s.axes_in_tracker, strict=True):
        d = (scan - centre) @ axis
        assert np.mean(d > 0.2) < 0.01  # nothing of the nozzle in front of its face
        assert np.mean(np.abs(d) < 0.1) > 0.05  # the face is there


def test_sample_cell_puts_the_panels_in_front_of_the_tracker() -> None:
    tracker_in_robot = SAMPLE_ROBOT_FROM_TRACKER[:3, 3]
    dist = np.linalg.norm(tracker_in_robot - [1800.0, 0, 400])
    assert 2500 < dist < 3500
    assert SAMPLE_ROBOT_FROM_TRACKER[2, 2] > 0.999  # tracker z up


def test_written_set_reads_back(tmp_path: Path) -> None:
    s = simulate_nozzle_set(3, seed=2, n_touch=4, crop_length_mm=4.0)
    write_nozzle_set(s, tmp_path, convention="kuka_abc")
    cloud = ply.plugin.run(tmp_path / "nozzle_01.ply", ply.plugin.params(), RunContext())
    np.testing.assert_array_equal(cloud.points, s.scans[1])
    poses, conv = read_poses_csv(tmp_path / "nozzle_poses.csv")
    assert conv == "kuka_abc"
    np.testing.assert_allclose(poses[:, :3, 3], s.flange_poses[:, :3, 3], atol=1e-4)
    np.testing.assert_allclose(poses[:, :3, :3], s.flange_poses[:, :3, :3], atol=1e-5)
    truth = json.loads((tmp_path / "truth.json").read_text())
    np.testing.assert_allclose(truth["robot_from_tracker"], s.robot_from_tracker)
    assert len(read_poses_csv(tmp_path / "touch_poses.csv")[0]) == 4
