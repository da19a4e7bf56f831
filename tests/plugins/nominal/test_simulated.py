"""End to end: a simulated panel, the recipe's extract and fit, then nominal.layout."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from gluekit_plugins.nominal._geometry import Polylines
from gluekit_plugins.nominal.layout import NominalParams, plugin
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.nominal import nominal_csv
from scipy.spatial import cKDTree

from gluekit.api import RunContext, apply_transform
from gluekit.registry import get_registry

REPO = Path(__file__).resolve().parents[3]


def _fit(cloud):
    """The sample recipe's filters, extractor and fitter."""
    recipe = yaml.safe_load((REPO / "recipes" / "stringer-panel.yaml").read_text())
    reg, ctx = get_registry(), RunContext()

    def make(kind: str, entry: dict):
        p = reg.get(kind, entry["plugin"])
        return p, p.params.model_validate({k: v for k, v in entry.items() if k != "plugin"})

    for entry in recipe["filters"]:
        p, params = make("filter", entry)
        cloud = p.run(cloud, params, ctx)
    p, params = make("extractor", recipe["extract"])
    seams = p.run(cloud, params, ctx)
    p, params = make("fitter", recipe["fit"])
    return [p.run(s, params, ctx) for s in seams]


@pytest.fixture(scope="module")
def panel():
    spec = PanelSpec(
        name="nominal-e2e",
        skin=SkinSpec(
            shape="cylinder", length_mm=220.0, margin_mm=80.0, sag_mm=2.0, twist_rad=0.004
        ),
        stringers=(
            StringerSpec(profile="z", offset_mm=-90.0, bow_mm=2.0),
            StringerSpec(profile="hat", offset_mm=60.0, bow_mm=-1.5, shift_mm=3.0),
            StringerSpec(profile="t", offset_mm=210.0, present=False),
        ),
        scanner=ScannerSpec(line_pitch_mm=1.2, point_pitch_mm=0.4, stripe_width_mm=180.0),
        seed=3,
    )
    scan = simulate_panel(spec)
    return spec, scan.truth, _fit(scan.to_cloud())


def _true_ids(curves, truth) -> dict[str, str]:
    trees = [(t["id"], cKDTree(np.asarray(t["points"]))) for t in truth["seams"]]
    out = {}
    for c in curves:
        pts = c.sample(2.0)[2]
        d, sid = min((float(np.median(tree.query(pts)[0])), sid) for sid, tree in trees)
        if d < 0.5:
            out[c.seam_id] = sid
    return out


def _true_deviation(true_pts, nominal_part, truth, seam) -> tuple[float, float]:
    """The simulator's true deviation (true seam from the placed design seam) over the
    stretches the found seams cover: mean and max."""
    part_from_scan = np.linalg.inv(np.asarray(truth["tracker_from_part"]))
    pr = Polylines([(nominal_part, None, None)], 1.0).project(
        apply_transform(part_from_scan, true_pts)
    )
    inside = np.zeros(len(true_pts), dtype=bool)
    for a, b in seam.covered_s_mm:
        inside |= (pr.s >= a) & (pr.s <= b)
    return float(pr.dist[inside].mean()), float(pr.dist[inside].max())


@pytest.mark.slow
def test_simulated_panel_placed_given_and_auto(tmp_path: Path, panel) -> None:
    spec, truth, curves = panel
    design = tmp_path / "design.csv"
    design.write_text(nominal_csv(spec))
    fixture = tmp_path / "fixture.yaml"
    doc = {
        "gluekit": 1,
        "kind": "tracker_from_part",
        "tracker_from_part": truth["tracker_from_part"],
    }
    fixture.write_text(yaml.safe_dump(doc))
    ids = _true_ids(curves, truth)
    assert len(ids) == 4  # the two built stringers' seams were found

    given = NominalParams.model_validate({"seams": str(design), "tracker_from_part": str(fixture)})
    report = plugin.run(curves, given, RunContext())
    assert report.assignment == ids
    assert (
        set(report.missing)
        == set(truth["nominal"]["missing"])
        == {"s02-right-step", "s02-left-step"}
    )
    true_seams = {t["id"]: np.asarray(t["points"]) for t in truth["seams"]}
    nominal = {s.id: s.points for s in given.layout.seams}
    for seam in report.seams:
        if seam.id in true_seams:
            assert seam.coverage > 0.97
            mean, worst = _true_deviation(true_seams[seam.id], nominal[seam.id], truth, seam)
            assert seam.deviation_max_mm == pytest.approx(worst, abs=0.05)
            assert seam.deviation_mean_mm == pytest.approx(mean, abs=0.05)

    auto = plugin.run(curves, NominalParams.model_validate({"seams": str(design)}), RunContext())
    assert auto.registration == "auto" and auto.assignment == ids
    assert auto.missing == report.missing
    err = np.linalg.inv(auto.tracker_from_part) @ np.asarray(truth["tracker_from_part"])
    assert np.linalg.norm(err[:3, 3]) < 5.0  # a rigid fit to the deformed panel
