"""QA report and batch index: content, numbers, escaping, robustness, budget (no browser)."""

from __future__ import annotations

import base64
import html as htmllib
import re
import time
from pathlib import Path

import numpy as np
import pytest
import umsgpack
from gluekit_plugins.reports import _analysis as an
from gluekit_plugins.reports._events import place_markers
from gluekit_plugins.reports._guides import Placement, nice_length_mm
from gluekit_plugins.reports._plots import joint_series
from gluekit_plugins.reports._svg import nice_ticks
from gluekit_plugins.reports.qa_html import QaHtmlParams, index_links, plugin
from gluekit_testkit.report_synth import SCAN_FROM_PANEL, make_state, panel_cloud

from gluekit.api import CheckReport, Cloud, RunContext, ScanState, apply_transform, htmlkit
from gluekit.batch.index_page import panel_history, render_index, title, write_index


def _write(state: ScanState, calib: dict, out: Path, **params) -> str:
    ctx = RunContext(scan_path=state.scan_path, out_dir=out, calibration=calib)
    assert plugin.run(state, plugin.params(**params), ctx) == ["report.html", "inspections.js"]
    return (out / "report.html").read_text(encoding="utf-8")


def _viewer_doc(html: str) -> str:
    return htmllib.unescape(re.search(r'srcdoc="([^"]*)"', html).group(1))


def _scene_commands(html: str) -> list[dict]:
    """Decode the meshcat commands replayed by the embedded viewer."""
    block = _viewer_doc(html).split("var gkCommands = [", 1)[1].split("];", 1)[0]
    return [
        umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'"([A-Za-z0-9+/=]+)"', block)
    ]


def _outside_viewer(html: str) -> str:
    return re.sub(r'srcdoc="[^"]*"', "", html)


def test_released_report_has_header_seams_and_scene(tmp_path: Path) -> None:
    state, calib = make_state("released")
    html = _write(state, calib, tmp_path)
    page = _outside_viewer(html)
    assert 'data-status="released"' in page
    assert 'for cell <b id="cell-name">fanuc-m900ia</b> (FANUC M-900iA/260L)' in page
    assert '<span id="run-time">2026-12-16 07:41 UTC</span>' in page
    assert page.count('<span class="sid">s00-left-web</span>') == 1
    assert "every seam met the recipe&#x27;s acceptance criteria" in page
    assert 'id="naming-rule"' in page and "Stringers are numbered s00" in page
    cmds = _scene_commands(html)
    paths = {c.get("path") for c in cmds}
    assert "/meshcat/gluekit/cloud" in paths
    assert "/meshcat/gluekit/seams/s00-left-web" in paths
    assert "/meshcat/gluekit/gun/gun_on/0" in paths
    assert {"/meshcat/gluekit/guides/scale", "/meshcat/gluekit/guides/axes"} <= paths
    assert "/meshcat/gluekit/guides/base" in paths  # robot_from_tracker is known
    assert not any(p and p.startswith("/meshcat/gluekit/failed") for p in paths)
    cloud = next(c for c in cmds if c.get("path") == "/meshcat/gluekit/cloud")
    attrs = cloud["object"]["geometries"][0]["data"]["attributes"]
    assert attrs["color"]["type"] == "Uint8Array" and attrs["color"]["normalized"] is True
    assert len(attrs["position"]["array"].data) == 12 * len(state.cloud)
    seam = next(c for c in cmds if c.get("path") == "/meshcat/gluekit/seams/s00-left-web")
    assert seam["object"]["materials"][0]["depthTest"] is False  # drawn over everything
    charts = page.count('<svg xmlns="http://www.w3.org/2000/svg" class="chart"')
    assert charts == 2 + 2 + 4  # fit and joint margins per seam; speed and flow vary: charts


def test_constant_speed_and_flow_is_one_summary_line() -> None:
    from gluekit_plugins.reports._plots import process_summary

    from gluekit.api import GunEvent, ToolPath

    n = 12
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 0, 3] = np.linspace(0, 110, n)
    roles = ("approach", "lead_in", *["bead"] * (n - 4), "lead_out", "retract")
    speed = np.r_[500.0, np.full(n - 2, 100.0), 500.0]
    flow = np.r_[0.0, np.full(n - 2, 0.707), 0.0]
    events = (GunEvent(5.0, True, 1, 0.05, 5.0), GunEvent(100.0, False, n - 2, 0.03, 3.0))
    path = ToolPath(
        "s1", poses, poses[:, 0, 3], roles, "robot", speed, flow, 1.5, gun_events=events
    )
    rows, varying = process_summary([path])
    assert varying == [] and rows[0]["speed_mm_s"] == 100.0 and rows[0]["flow_ml_s"] == 0.707
    assert (rows[0]["gun_on_s_mm"], rows[0]["gun_off_s_mm"]) == (5.0, 100.0)
    wavy = ToolPath(
        "s2",
        poses,
        poses[:, 0, 3],
        roles,
        "robot",
        speed * np.r_[1, np.linspace(0.8, 1.2, n - 2), 1],
        flow,
        1.5,
        gun_events=events,
    )
    assert process_summary([wavy])[1] == [wavy]


def test_seam_colours_follow_the_fit_tolerance_and_grey_gaps() -> None:
    from gluekit_plugins.reports._scene import BEYOND_RGB, GAP_RGB, TOL_STOPS, seam_rgb

    rgb = seam_rgb(np.array([0.0, 0.25, 0.3, np.nan]), 0.25)
    np.testing.assert_allclose(rgb[0], TOL_STOPS[0])
    np.testing.assert_allclose(rgb[1], TOL_STOPS[-1])
    np.testing.assert_allclose(rgb[2], BEYOND_RGB)
    np.testing.assert_allclose(rgb[3], GAP_RGB)


def test_seam_tube_surrounds_its_polyline() -> None:
    from gluekit_plugins.reports._scene import TUBE_SIDES, tube

    x = np.linspace(0, 100, 11)
    line = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])
    verts, faces = tube(line, 2.0, np.array([0.0, 0.0, 1.0]))
    assert verts.shape == (11 * TUBE_SIDES, 3) and faces.max() < len(verts)
    ring = verts.reshape(11, TUBE_SIDES, 3) - line[:, None, :]
    np.testing.assert_allclose(np.linalg.norm(ring, axis=2), 2.0, atol=1e-9)
    np.testing.assert_allclose(ring[..., 0], 0.0, atol=1e-9)  # rings across the travel


def test_view_placement_centres_the_panel_and_round_trips() -> None:
    rng = np.random.default_rng(2)
    pts = apply_transform(SCAN_FROM_PANEL, panel_cloud(3000, rng))
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    rot *= np.linalg.det(rot)
    place = Placement(pts.mean(axis=0), rot, pts)
    box = place.box_mm()
    np.testing.assert_allclose(box[0], -box[1], atol=1e-9)  # centred on 0
    v = place.view_mm(pts[:5])
    world = (place.node_transform() @ np.c_[place.local(pts[:5]), np.ones(5)].T).T[:, :3]
    np.testing.assert_allclose(world * 1e3, v, atol=1e-6)  # the node shows points at view_mm
    np.testing.assert_allclose(place.local_from_view(v), place.local(pts[:5]), atol=1e-12)
    assert nice_length_mm(137.0) == 100.0 and nice_length_mm(1.0) == 5.0


@pytest.mark.parametrize("criterion", ["coverage", "unsupported", "fit_residual", "wall_height"])
def test_each_failed_criterion_is_a_fail_cell_and_its_reason(
    tmp_path: Path, criterion: str
) -> None:
    state, calib = make_state(failing=criterion, n_points=3000)
    html = _outside_viewer(_write(state, calib, tmp_path, show_3d=False))
    assert 'data-status="held"' in html
    for reason in state.result["reasons"]:
        assert f"<li>{htmllib.escape(reason)}</li>" in html
    fails = re.findall(rf'data-criterion="{criterion}"[^>]*><b class="ko">FAIL</b>', html)
    assert len(fails) == sum(
        1
        for s in state.result["seams"]
        for c in s["acceptance"]["criteria"]
        if c["name"] == criterion and not c["passed"]
    )


def test_held_report_lists_the_stretch_with_units(tmp_path: Path) -> None:
    state, calib = make_state("held")
    html = _outside_viewer(_write(state, calib, tmp_path))
    sentence = state.result["checks"][0]["failures"][0]["text"]
    assert sentence.startswith("J2 3.4° past its +75° limit on s00-left-web, s = 145–220 mm")
    assert f"<li>{htmllib.escape(sentence)}</li>" in html  # in the reasons
    row = re.search(r'<table class="failures">.*?</table>', html, re.S).group(0)
    for cell in ("s00-left-web", "145–220", "<b>J2</b>", "78.4°", "+75°", "16 of 83", "bead"):
        assert cell in row, cell
    cmds = _scene_commands(_write(state, calib, tmp_path))
    failed = next(c for c in cmds if c.get("path") == "/meshcat/gluekit/failed/poses")
    assert (
        len(failed["object"]["geometries"][0]["data"]["attributes"]["position"]["array"].data) == 12
    )
    assert 'class="band bad"' in html  # the joint-margin chart shades the failing stretch


def test_programs_not_for_production_are_stamped_not_linked(tmp_path: Path) -> None:
    state, calib = make_state("held")
    html = _outside_viewer(_write(state, calib, tmp_path))
    assert 'class="prog nfp">programs/PANEL_A.LS</span>' in html
    assert '<a class="prog"' not in html
    assert "NOT FOR PRODUCTION" in html
    state, calib = make_state("released")
    html = _outside_viewer(_write(state, calib, tmp_path))
    assert '<a class="prog" href="programs/PANEL_A.LS">programs/PANEL_A.LS</a>' in html


def test_report_stage_is_not_shown_as_failed(tmp_path: Path) -> None:
    state, calib = make_state("released")
    html = _outside_viewer(_write(state, calib, tmp_path))
    row = re.search(r"<tr><td>report\[0\]:qa_html</td>.*?</tr>", html).group(0)
    assert "writing" in row and "failed" not in row


def test_failed_scan_page_collapses_empty_sections_and_says_what_to_do(tmp_path: Path) -> None:
    state = ScanState(Path("broken.ply"))
    state.result = {
        "status": "failed",
        "reasons": ["load: broken.ply: the file is empty (0 bytes)"],
        "messages": [
            {
                "level": "error",
                "stage": "load",
                "text": "load: broken.ply: the file is empty (0 bytes)",
            }
        ],
        "scan": {"path": "broken.ply", "sha256": "00", "points": 0},
        "recipe": {"name": "hat_panel", "sha256": "11"},
        "cell": None,
    }
    html = _write(state, {}, tmp_path)
    assert 'data-status="failed"' in html
    assert "<li>load: broken.ply: the file is empty (0 bytes)</li>" in html
    assert "re-export the scan" in html
    assert re.findall(r'<section id="(\w+)"', html) == ["verdict", "trace"]
    assert "no cell: no robot program" in html


def test_every_text_is_escaped(tmp_path: Path) -> None:
    state, calib = make_state("held")
    evil = '<img src=x onerror="alert(1)">'
    state.result["messages"].append({"level": "error", "stage": "<b>x</b>", "text": evil})
    state.result["recipe"]["name"] = evil
    state.result["reasons"].append(evil)
    state.result["seams"][0]["id"] = evil
    state.result["cell"]["robot_description"] = evil
    state.result["programs"][0]["path"] = "javascript:alert(1)"
    state.result["programs"][0]["released"] = True
    html = _outside_viewer(_write(state, calib, tmp_path))
    assert "<img" not in html.replace('<img id="view-snapshot"', "")
    assert "<b>x</b>" not in html
    assert 'href="javascript' not in html
    assert '<a class="prog" href="#">javascript:alert(1)</a>' in html
    assert "&lt;img src=x onerror=&quot;alert(1)&quot;&gt;" in html


def test_index_link_only_inside_a_batch_output(tmp_path: Path) -> None:
    out = tmp_path / "out"
    stage = out / ".staging-p1-abcd" / "p1"
    stage.mkdir(parents=True)
    assert index_links(stage) == {}
    (out / "ledger.sqlite").write_text("")
    assert index_links(stage) == {"batch index": "../index.html"}
    cell_stage = out / "p1" / ".staging-fanuc-x1" / "fanuc"
    cell_stage.mkdir(parents=True)
    assert index_links(cell_stage) == {"batch index": "../../index.html"}


def test_seam_deviation_known_offset() -> None:
    poly = np.column_stack([np.arange(0, 101.0, 1.0), np.zeros(101), np.zeros(101)])
    x = np.arange(0.25, 60, 0.5)  # between the polyline's vertices
    support = np.column_stack([x, np.full_like(x, 0.3), np.zeros_like(x)])
    dev = an.seam_deviation("a", poly, support, 5.0)
    finite = np.isfinite(dev.bin_max_mm)
    np.testing.assert_allclose(dev.bin_max_mm[finite], 0.3, atol=1e-9)
    np.testing.assert_allclose(dev.bin_rms_mm[finite], 0.3, atol=1e-9)
    assert not np.isfinite(dev.bin_max_mm[dev.bin_s_mm > 62.5]).any()  # no support there


def test_failed_pose_is_placed_at_the_robot_pose_in_scan_frame() -> None:
    state, calib = make_state("held")
    markers, rows = place_markers(state, an.scan_from_robot(calib))
    assert [r["placed"] for r in rows] == [True]
    np.testing.assert_allclose(markers.failed_frames[0], state.paths_scan[0].poses[38], atol=1e-6)
    first_bead = state.paths_scan[0].poses[1][:3, 3]
    np.testing.assert_allclose(markers.gun_on[0], first_bead, atol=1e-6)


def test_skin_heights_on_curved_skin_in_any_orientation() -> None:
    rng = np.random.default_rng(3)
    n = 40_000
    u, v = rng.uniform(-500, 500, n), rng.uniform(-300, 300, n)
    z = 1500.0 - np.sqrt(1500.0**2 - u**2)  # skin curved about y (hoop radius 1.5 m)
    top = np.abs(v) < 20
    z = z + np.where(top, 25.0, 0.0) + rng.normal(0, 0.02, n)
    pts = np.column_stack([u, v, z])
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    rot *= np.linalg.det(rot)  # a proper rotation
    h, normal = an.skin_heights(pts @ rot.T + [900.0, -40.0, 1200.0])
    assert np.percentile(np.abs(h[~top]), 95) < 1.0
    assert abs(np.median(h[top]) - 25.0) < 1.0
    assert np.linalg.norm(normal) == pytest.approx(1.0)


def _check(series: dict) -> CheckReport:
    return CheckReport("reach", True, (), {}, series)


def test_joint_series_layouts() -> None:
    q = np.zeros((5, 6))
    lim = [[-10, 10]] * 6
    a, la = joint_series(
        _check({"s1": {"q_deg": q, "s_mm": np.arange(5.0)}, "joint_limits_deg": lim})
    )
    b, lb = joint_series(
        _check(
            {"joints_deg": {"s1": q, "s2": q}, "limits": {"lower": [-10] * 6, "upper": [10] * 6}}
        )
    )
    assert [t.label for t in a] == ["s1"]
    assert a[0].x_label.startswith("s along")
    assert sorted(t.label for t in b) == ["s1", "s2"]
    np.testing.assert_allclose(la, lb)


def test_joint_series_of_the_reach_check_layout() -> None:
    series = {
        "robot": "fanuc_m900ia_260l",
        "joint_names": ["J1", "J2", "J3", "J4", "J5", "J6"],
        "joint_limits_deg": [[-180.0, 180.0]] * 6,
        "max_joint_speed_deg_s": [100.0] * 6,
        "seams": {"s1": {"source": "readback", "joints_deg": np.zeros((4, 6)).tolist()}},
    }
    traj, lim = joint_series(_check(series))
    assert [t.label for t in traj] == ["s1"]
    assert traj[0].names == ["J1", "J2", "J3", "J4", "J5", "J6"]
    assert traj[0].q_deg.shape == (4, 6) and lim.shape == (6, 2)


def test_nice_ticks() -> None:
    assert nice_ticks(0.0, 1.0) == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert nice_ticks(-180, 180) == [-150.0, -100.0, -50.0, 0.0, 50.0, 100.0, 150.0]


@pytest.mark.slow
def test_budget_on_a_two_million_point_cloud(tmp_path: Path) -> None:
    state, calib = make_state("released")
    rng = np.random.default_rng(1)
    state.cloud = Cloud(apply_transform(SCAN_FROM_PANEL, panel_cloud(2_000_000, rng)))
    t0 = time.perf_counter()
    html = _write(state, calib, tmp_path)
    seconds = time.perf_counter() - t0
    size = (tmp_path / "report.html").stat().st_size
    assert size <= 8e6, size
    assert seconds <= 4.0, seconds  # 2 s target at 5 M points: see benchmarks/report.py
    cloud = next(c for c in _scene_commands(html) if c.get("path") == "/meshcat/gluekit/cloud")
    n_drawn = (
        len(cloud["object"]["geometries"][0]["data"]["attributes"]["position"]["array"].data) // 12
    )
    assert n_drawn == QaHtmlParams().max_points


def _index_rows(tmp_path: Path) -> list[dict]:
    rows = []
    for i, status in enumerate(("released", "held", "failed", "released")):
        state, _ = make_state(
            "released" if status == "failed" else status, n_points=500, scan_path=f"p{i}.ply"
        )
        r = dict(state.result, dir=f"scans/p{i}", rel=f"day1/p{i}.ply")
        r["scan"] = dict(r["scan"], path=f"/data/drop/day1/p{i}.ply")
        if status == "failed":
            r.update(status="failed", reasons=[], seams=[], programs=[])
            r["messages"] = [
                {"level": "error", "stage": "load", "text": "load: p2.ply: the file is empty"}
            ]
        rows.append(r)
    return rows


def test_index_orders_escapes_links_and_names_the_batch(tmp_path: Path) -> None:
    rows = _index_rows(tmp_path)
    rows[1]["recipe"] = dict(rows[1]["recipe"], name="<script>x</script>")
    for r in rows:  # the index links only to files on disk
        for rel in ["report.html", *(p["path"] for p in r.get("programs") or [])]:
            (tmp_path / r["dir"] / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / r["dir"] / rel).write_text("x")
    html = write_index(tmp_path, rows, {"batch_time_s": 12.5, "skipped": 1}).read_text()
    assert re.findall(r'<tr class="(\w+)" data-status', html) == [
        "failed",
        "held",
        "released",
        "released",
    ]
    assert "<script>x</script>" not in html and "&lt;script&gt;x&lt;/script&gt;" in html
    want = "gluekit batch 2026-12-16 · cell fanuc-m900ia (FANUC M-900iA/260L) · /data/drop"
    assert f"<title>{htmllib.escape(want)}</title>" in html
    assert '<a class="scan" href="scans/p0/report.html">p0.ply</a>' in html
    assert 'href="scans/p0/programs/P0.LS"' in html  # released: linked
    assert 'href="scans/p1/programs/P1.LS"' not in html  # held: stamped, not linked
    assert 'class="nfp"' in html
    assert "<li>load: p2.ply: the file is empty</li>" in html  # said once, no "load: load:"
    assert htmllib.escape(rows[1]["reasons"][0]) in html
    for text in ("2 released", "1 held", "1 failed", "1 skipped", "batch time 12.5 s"):
        assert text in html
    assert 'id="percell"' not in html and "<th>cell</th>" not in html  # one cell: no column


def test_index_trend_counts_each_run_once(tmp_path: Path) -> None:
    rows = _index_rows(tmp_path)
    history = [
        {"date": f"2026-12-{d:02d}T06:00:00Z", "status": s, "worst_deviation_mm": w, "scan_id": i}
        for d, s, w, i in (
            (1, "released", 0.05, "p0"),
            (2, "held", 0.09, "p1"),
            (3, "failed", None, "p2"),
            (4, "released", 0.06, "p0"),
        )
    ]
    for r in rows:  # as the batch passes it: every row of the type carries the whole history
        r["history"] = history
    html = render_index(rows, {})
    trend = re.search(r'<table id="trend">.*?</table>', html, re.S).group(0)
    assert '<td class="runs">4</td>' in trend
    assert "2 released" in trend and "1 held" in trend and "1 failed" in trend
    assert "2026-12-01 – 2026-12-04" in trend
    assert "tolerance 0.25 mm" in trend  # the recipe's fit tolerance
    assert len(panel_history(rows, {})[("hat_panel", "")]) == 4
    single = render_index(rows[:1], {"history": {"hat_panel": history[:1]}})
    assert "one run: no trend yet" in single and '<svg class="spark"' not in single


def test_index_title_prefers_what_the_batch_says() -> None:
    assert title([], {}) == "gluekit batch"
    given = {"source": "/drop", "cell": "kuka-kr240", "started_utc": "2026-12-17T01:00:00Z"}
    assert title([], given) == "gluekit batch 2026-12-17 · cell kuka-kr240 · /drop"


def test_htmlkit_links_refuse_schemes() -> None:
    assert htmlkit.href("javascript:alert(1)") == "#"
    assert htmlkit.rel_link("a b", "c.html") == "a%20b/c.html"
    assert htmlkit.rel_link("/etc/passwd") == "#"
    assert htmlkit.reasons(
        {"messages": [{"level": "error", "stage": "load", "text": "load: x"}]}
    ) == ["load: x"]
