"""The ISS3D baseline: unordered seams of keypoints with two perpendicular normal families."""

from __future__ import annotations

import numpy as np
from gluekit_plugins.extractors.iss3d import plugin

from gluekit.api import Cloud, RunContext
from tests.plugins.extractors._synthetic import make_panel


def test_iss3d_keypoints_have_two_perpendicular_normals():
    panel = make_panel(profile="t", stringers=1, length_mm=50.0, spacing_mm=0.4, seed=7)
    seams = plugin.run(
        Cloud(panel.points), plugin.params(gamma_21=0.975, gamma_32=0.975), RunContext()
    )
    assert seams, "no keypoint kept"
    kept = np.concatenate([s.points for s in seams])
    for s in seams:
        assert not s.ordered
        assert np.all(np.abs(np.sum(s.skin_normals * s.wall_normals, 1)) < np.sin(np.deg2rad(20)))
        assert np.all(np.abs(s.skin_normals[:, 2]) > 0.9)  # skin normal: panel z
    # keypoints sit on stringer edges (within the salient radius of a face corner), never
    # in the middle of the skin
    y_edges = np.array([-20.0, -1.0, 1.0, 20.0])
    assert np.all(np.min(np.abs(kept[:, 1:2] - y_edges), axis=1) < 7.0)
