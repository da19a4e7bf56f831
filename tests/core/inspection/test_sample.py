"""The committed before/after pair: the after-scan is its spec's, of the same panel and in
the same tracker frame as samples/panels/z-flat (the before-scan)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from gluekit_plugins.loaders import ply
from gluekit_plugins.sim import PanelSpec, simulate_panel

from gluekit.api import RunContext

REPO = Path(__file__).resolve().parents[3]
FOLDER = REPO / "samples" / "inspection"


def test_the_after_scan_matches_its_spec_and_the_before_scans_panel() -> None:
    spec = PanelSpec.from_yaml(FOLDER / "z-flat-sealed.yaml")
    after = simulate_panel(spec, sealed=True)
    cloud = ply.run(FOLDER / "z-flat-after.ply", ply.plugin.params(), RunContext())
    assert np.array_equal(cloud.points, after.points.astype(np.float32))
    truth = json.loads((FOLDER / "z-flat.bead-truth.json").read_text())
    assert truth == json.loads(json.dumps(after.bead_truth))
    before = json.loads((REPO / "samples" / "panels" / "z-flat.truth.json").read_text())
    assert np.allclose(before["tracker_from_panel"], after.tracker_from_panel, atol=1e-9)
    for mine, theirs in zip(after.truth["seams"], before["seams"], strict=True):
        assert mine["id"] == theirs["id"]
        assert np.allclose(mine["points"], theirs["points"], atol=1e-4)
    assert (FOLDER / "z-flat-after.ply").stat().st_size < 800_000
