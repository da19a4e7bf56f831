"""Report sections on hand-made results: the design layout (``nominal``) and the
traceability appendix (no browser)."""

from __future__ import annotations

import html as htmllib
import re
from pathlib import Path

from gluekit_plugins.reports.qa_html import plugin
from gluekit_testkit.report_synth import make_state

from gluekit.api import RunContext
from gluekit.result import ScanResult, validate_result


def _write(state, calib, out: Path) -> str:
    ctx = RunContext(scan_path=state.scan_path, out_dir=out, calibration=calib)
    assert plugin.run(state, plugin.params(show_3d=False), ctx) == ["report.html", "inspections.js"]
    return (out / "report.html").read_text(encoding="utf-8")


def _design_seam(sid: str, found: list[str], cov, mean, worst, verdict: str) -> dict:
    return {
        "id": sid,
        "found_ids": found,
        "length_mm": 400.0,
        "coverage": cov,
        "deviation_mean_mm": mean,
        "deviation_max_mm": worst,
        "second_look": False,
        "verdict": verdict,
        "s_mm": [0.0, 400.0],
        "points": [[0.0, 0.0, 0.0], [400.0, 0.0, 0.0]],
        "deviation_along_mm": [mean, worst],
    }


NOMINAL = {
    "file": "/plant/designs/hat.nominal.csv",
    "sha256": "ee" * 32,
    "frame": "part",
    "placed_frame": "scan",
    "tracker_from_part": [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]],
    "registration": "auto",
    "registration_rms_mm": 0.31,
    "match_mm": 5.0,
    "min_coverage": 0.9,
    "max_deviation_mm": 2.0,
    "unexpected_policy": "warn",
    "seams": [
        _design_seam("s00-left-web", ["s00-left-web"], 0.98, 0.2, 0.6, "found"),
        _design_seam("s00-right-web", ["s00-right-web"], 0.95, 1.4, 3.1, "deviates"),
        _design_seam("s01-<left>-web", [], 0.0, None, None, "missing"),
    ],
    "missing": ["s01-<left>-web"],
    "unexpected": ["s07-stray"],
    "reasons": ["design seam s01-<left>-web: not found (0 % of 400 mm)"],
}


def test_nominal_section_shows_every_design_seam_and_holds_with_its_reason(
    tmp_path: Path,
) -> None:
    state, calib = make_state("released", n_points=2000)
    state.result["nominal"] = NOMINAL
    if "nominal" in ScanResult.model_fields:  # the model has the section: the dict is one
        assert validate_result(state.result) == []
    html = _write(state, calib, tmp_path)
    assert '<a href="#nominal">Design layout</a>' in html
    sections = re.findall(r'<section id="([\w-]+)"', html)
    assert sections.index("nominal") == sections.index("seams") + 1
    body = re.search(r'<section id="nominal".*?</section>', html, re.S).group(0)
    assert "3 design seam(s)</b>: 1 found, 1 off its design place, 1 missing." in body
    assert "Placed by registration on the found seams (RMS 0.31 mm)." in body
    assert "at least 90 % of its length found, within 5 mm" in body
    rows = re.findall(r"<tr( class=\"bad\")?><td><span class=\"sid\">(.*?)</span>", body)
    assert rows == [  # what holds the scan first: missing, then off its place, then found
        (' class="bad"', htmllib.escape("s01-<left>-web")),
        (' class="bad"', "s00-right-web"),
        ("", "s00-left-web"),
    ]
    assert '<span class="ko">3.10</span>' in body  # beyond max_deviation_mm
    assert '<span class="ko">0 %</span>' in body  # below min_coverage
    assert "<b>Found seams on no design seam:</b> s07-stray" in body
    assert "s01-<left>-web" not in html  # escaped everywhere
    assert f"<li>{htmllib.escape(NOMINAL['reasons'][0])}</li>" in body


def test_no_nominal_no_section(tmp_path: Path) -> None:
    state, calib = make_state("released", n_points=2000)
    html = _write(state, calib, tmp_path)
    assert 'id="nominal"' not in html and "Design layout" not in html
    state.result["nominal"] = None  # the model's "the recipe has no nominal:"
    assert 'id="nominal"' not in _write(state, calib, tmp_path)


def test_traceability_names_run_recipe_calibration_programs_and_links(tmp_path: Path) -> None:
    out = tmp_path / "out"
    (out / "scan-1").mkdir(parents=True)
    (out / "ledger.sqlite").write_bytes(b"")  # inside a batch output: a link back to the index
    state, calib = make_state("released", n_points=2000)
    html = _write(state, calib, out / "scan-1")
    trace = re.search(r'<section id="trace".*?</section>', html, re.S).group(0)
    r = state.result
    for text in (
        r["run"]["host"],
        r["run"]["gluekit_version"],
        r["run"]["git_commit"],
        r["cell"]["sha256"],
        r["scan"]["sha256"],
        r["recipe"]["sha256"],
        "robot_from_tracker.yaml",
        "age days",
    ):
        assert text in trace, text
    age = r["calibration"]["robot_from_tracker"]["age_days"]
    assert f"<td>{age:.1f}</td>" in trace
    for stage, spec in r["recipe"]["params"].items():  # the parameters themselves
        if isinstance(spec, dict) and spec.get("plugin"):
            assert f"<td>{stage}</td><td>{spec['plugin']}</td>" in trace, stage
    for name in ('href="result.json"', 'href="log.txt"', 'href="../index.html"', ">the scan<"):
        assert name in trace, name
    progs = re.search(r'<table class="programs">.*?</table>', html, re.S).group(0)
    for p in r["programs"]:
        assert p["sha256"][:16] in progs


def test_fit_plot_shades_exactly_the_seams_gaps_and_scales_to_the_data() -> None:
    import numpy as np
    from gluekit_plugins.reports._analysis import SeamDeviation
    from gluekit_plugins.reports._plots import deviation_charts

    s = np.linspace(2.5, 197.5, 40)
    dev = SeamDeviation(
        "s00-left-web", s, np.zeros((40, 3)), np.full(40, 0.02), s, np.full(40, 0.03), s * 0 + 0.01
    )
    gaps = {"s00-left-web": [[20.0, 40.0], [120.0, 125.0]], "other": [[0.0, 200.0]]}
    (svg,) = deviation_charts([dev], 0.25, gaps)
    rects = re.findall(r'<rect x="([\d.]+)"[^>]*width="([\d.]+)"[^>]*class="band gap">', svg)
    assert len(rects) == 2  # the seam's own two gaps, not the other seam's
    (x1, w1), (x2, w2) = ((float(x), float(w)) for x, w in rects)
    px_per_mm = (x2 - x1) / (120.0 - 20.0)
    assert abs(w1 - 20.0 * px_per_mm) < 1.0 and abs(w2 - 5.0 * px_per_mm) < 1.0
    assert "bridged gap, s = 20.0–40.0 mm" in svg
    # y is scaled to the data: a tolerance far above it is said, not drawn at the top
    assert "tolerance 0.25 mm lies above the chart (largest here 0.030)" in svg
    (near,) = deviation_charts([dev], 0.04, gaps)
    assert "fit tolerance 0.04 mm" in near and "lies above" not in near
