"""The design layout in the QA report (issue 15.6): the placed design seams in the 3-D
view (dashed, grey where found, red where not, labelled with their design ids, a
layer and a legend entry), the design table with what holds the scan first, and the
found seam's deviation along each design seam against ``max_deviation_mm``. No
browser here (``test_report_browser`` toggles the layer in Chromium)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import umsgpack
from gluekit_plugins.reports import _scene
from gluekit_plugins.reports._analysis import skin_heights
from gluekit_plugins.reports._events import compute_deviations, place_markers
from gluekit_plugins.reports._guides import Placement
from gluekit_plugins.reports._nominal import design_seams
from gluekit_plugins.reports._plots import design_deviation_charts
from gluekit_plugins.reports._scene import (
    NOMINAL_RGB,
    UNCOVERED_RGB,
    SceneOptions,
    build_view,
    view_from_scan,
)
from gluekit_plugins.reports._viewer import static_view
from gluekit_plugins.reports.qa_html import plugin
from gluekit_testkit.report_synth import LENGTH_MM, SCAN_FROM_PANEL, design_layout, make_state

from gluekit.api import RunContext, apply_transform, invert_transform
from gluekit.result import validate_result


def _state(**kw):
    state, calib = make_state("released", n_points=4000, scan_path="nom.ply")
    state.result["nominal"] = design_layout(state, **kw)
    assert validate_result(state.result) == []  # exactly what result.json may hold
    return state, calib


def _report(state, calib, out: Path, **params) -> str:
    ctx = RunContext(scan_path=state.scan_path, out_dir=out, calibration=calib)
    plugin.run(state, plugin.params(**params), ctx)
    return (out / "report.html").read_text(encoding="utf-8")


def _view(state):
    devs = compute_deviations(state, 5.0)
    markers, _ = place_markers(state, np.eye(4))
    design = design_seams(state.result)
    view = build_view(state, devs, markers, np.eye(4), SceneOptions(), design)
    return view, devs, design


def _meshes(view) -> dict[str, dict]:
    """Path → the set_object command of every design seam mesh."""
    cmds = [umsgpack.unpackb(b) for b in view.blobs]
    return {
        c["path"].rsplit("/", 1)[1]: c
        for c in cmds
        if c.get("type") == "set_object" and "/gluekit/nominal/" in c.get("path", "")
    }


def _array(obj: dict, name: str) -> np.ndarray:
    attr = obj["object"]["geometries"][0]["data"]["attributes"][name]
    return np.frombuffer(attr["array"].data, dtype=np.float32).reshape(-1, attr["itemSize"])


def test_design_seams_are_dashed_on_their_place_grey_where_found_red_where_not() -> None:
    state, _ = _state()
    view, devs, design = _view(state)
    meshes = _meshes(view)
    assert set(meshes) == {"N-left", "N-right", "N-missing"}
    extent = _scene._extent_points(state, devs, design)
    origin = 0.5 * (extent.min(axis=0) + extent.max(axis=0))
    _, normal = skin_heights(extent, _scene._air_hint(state))
    place = Placement(origin, view_from_scan(extent, normal, origin)[:3, :3], extent)
    diag = np.linalg.norm(np.ptp(place.view_mm(extent), axis=0))
    radius = float(np.clip(0.004 * diag, 1.0, 15.0))  # the found seams' (build_view's rule)
    thin = _scene.NOMINAL_RADIUS * radius
    panel_from_scan = invert_transform(SCAN_FROM_PANEL)
    for seam in design:
        obj = meshes[seam.id]
        assert obj["object"]["materials"][0]["depthTest"] is False  # over the cloud
        verts_scan = _array(obj, "position").astype(float) / _scene._M + origin
        # every vertex within the thin radius of the design polyline (panel frame: a line
        # along x at the design's y and z = 0)
        local = apply_transform(panel_from_scan, verts_scan)
        y = seam.points[0]
        y_panel = apply_transform(panel_from_scan, y[None])[0, 1]
        off = np.hypot(local[:, 1] - y_panel, local[:, 2])
        assert np.all(np.abs(off - thin) < 0.01), (seam.id, off.min(), off.max())
        assert local[:, 0].min() >= -0.01 and local[:, 0].max() <= LENGTH_MM + 0.01
        # dashed: along x, a dash of DASH_RADII radii then a gap of GAP_RADII radii
        xs = np.unique(np.round(local[:, 0], 3))
        steps = np.diff(xs)
        assert np.isclose(steps.max(), _scene.GAP_RADII * thin, rtol=1e-3)
        assert len(xs) > 10
        colours = _array(obj, "color").astype(float)
        red = np.all(np.isclose(colours, UNCOVERED_RGB, atol=1e-3), axis=1)
        grey = np.all(np.isclose(colours, NOMINAL_RGB, atol=1e-3), axis=1)
        assert np.all(red | grey)
        x_red = local[red, 0]
        if seam.id == "N-missing":
            assert red.all()
        elif seam.id == "N-right":
            assert grey.all()
        else:  # found on s <= 300 mm only
            assert x_red.min() > 300.0 - 5.0 and abs(red.mean() - 0.25) < 0.05


def test_design_labels_layer_and_legend() -> None:
    state, _ = _state()
    view, _, _ = _view(state)
    labels = {lb["t"]: lb for lb in view.labels if lb["layer"] == "nominal"}
    assert set(labels) == {"N-left", "N-right", "N-missing"}
    assert labels["N-missing"]["c"] == "nominal bad" and labels["N-left"]["c"] == "nominal bad"
    assert labels["N-right"]["c"] == "nominal"
    assert "nominal" in view.layers
    page = static_view(view)
    layers = re.search(r'"layers": (\[.*?\]), "radius"', page).group(1)
    assert '"key": "nominal", "label": "design seams (nominal)", "on": true' in layers


def test_report_has_the_design_legend_only_with_a_design(tmp_path: Path) -> None:
    state, calib = _state()
    html = _report(state, calib, tmp_path / "a", max_points=4000)
    outside = re.sub(r'srcdoc="[^"]*"', "", html)
    assert 'id="nominal-legend"' in outside and "tracker_from_part" in outside
    state.result["nominal"] = None
    html = _report(state, calib, tmp_path / "b", max_points=4000)
    assert 'id="nominal-legend"' not in re.sub(r'srcdoc="[^"]*"', "", html)
    view, _, _ = _view(state)
    assert _meshes(view) == {} and "nominal" not in view.layers
    assert not any(lb["layer"] == "nominal" for lb in view.labels)


def test_design_table_lists_what_holds_first_with_the_limits(tmp_path: Path) -> None:
    state, calib = _state()
    html = _report(state, calib, tmp_path, show_3d=False)
    body = re.search(r'<section id="nominal".*?</section>', html, re.S).group(0)
    order = re.findall(r'<span class="sid">(.*?)</span>', body)
    assert order == ["N-missing", "N-left", "N-right"]
    assert "<th>found (≥ 98 %)</th>" in body and "<th>max off mm (≤ 2)</th>" in body
    bad = re.findall(r'<tr class="bad"><td><span class="sid">(.*?)</span>', body)
    assert bad == ["N-missing", "N-left"]


def _polyline_values(svg: str) -> tuple[np.ndarray, np.ndarray]:
    pts = re.search(r'<polyline points="([^"]+)"', svg).group(1)
    xy = np.array([[float(v) for v in p.split(",")] for p in pts.split()])
    return xy[:, 0], xy[:, 1]


def test_deviation_along_each_design_seam_against_the_tolerance(tmp_path: Path) -> None:
    state, calib = _state(offset_mm=0.8, max_deviation_mm=2.0)
    html = _report(state, calib, tmp_path, show_3d=False)
    block = re.search(r'<div class="charts" id="design-charts">(.*?)</div>', html, re.S).group(1)
    charts = re.findall(r"<svg.*?</svg>", block, re.S)
    titles = [re.search(r'class="ct">(.*?)<', c).group(1) for c in charts]
    assert titles == [
        "N-left: found seam&#x27;s distance from its design place",
        "N-right: found seam&#x27;s distance from its design place",
    ]
    assert all("<title>max deviation 2 mm</title>" in c for c in charts)
    left, right = charts
    assert "<title>not found, s = 302–400 mm</title>" in left and "not found" not in right
    # right: 0.8 mm at s = 0 rising linearly to 1.2 mm at 400 mm; pixel y falls as it rises
    x, y = _polyline_values(right)
    assert len(x) == 81 and np.all(np.diff(x) > 0) and np.all(np.diff(y) < 0)
    slope = (y[-1] - y[0]) / (y[40] - y[0])
    assert abs(slope - 2.0) < 0.05  # linear in s
    assert 'id="design-charts-none"' in html and "N-missing" in html


def test_deviation_plot_without_a_limit_draws_no_line() -> None:
    state, _ = _state(max_deviation_mm=None)
    charts, empty = design_deviation_charts(design_seams(state.result), None)
    assert len(charts) == 2 and empty == ["N-missing"]
    assert not any("max deviation" in c for c in charts)
    far, _ = design_deviation_charts(design_seams(state.result), 50.0)
    assert all("tolerance 50 mm lies above the chart" in c for c in far)  # named, not drawn
