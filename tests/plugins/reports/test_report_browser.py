"""The QA report and the batch index in headless Chromium, opened from file:// offline.

What a QA engineer relies on: every acceptance criterion held with its reason; the
reason sentences of limit, reach, clearance and flip failures; the header naming the
cell and the time; the index trend counting what the ledger holds; no heading hidden
under the sticky header after a navigation click; the print on at most four A4 pages
with a drawn 3-D snapshot; a failed scan's page saying what is wrong and what to do.
Every page must load with no console error and no failed request.
"""

from __future__ import annotations

import base64
import io
import re
import sqlite3
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.reports._scene import BACKGROUND_RGB
from gluekit_plugins.reports.qa_html import plugin
from gluekit_testkit.browser import BROWSER_MARKS, browser_session, open_page
from gluekit_testkit.report_synth import FAILING_LIMITS, design_layout, make_state

from gluekit.api import CheckFailure, RunContext
from gluekit.batch.index_page import write_index
from gluekit.batch.ledger import Ledger
from gluekit.orchestrator import run_scan
from gluekit.recipe import load_cell, load_recipe

REPO = Path(__file__).resolve().parents[3]
#: One failed stretch of each kind the brief names, as the reach check reports them.
STRETCH = {"seam_id": "s00-left-web", "seam_poses": 83, "role": "bead"}
CHECK_FAILURES = {
    "limit": CheckFailure(
        "reach",
        "joint_limit",
        pose_index=40,
        s_mm=190.0,
        value=95.0,
        limit=75.0,
        quantity="J2",
        unit="deg",
        s_start_mm=8.0,
        s_end_mm=160.0,
        poses=34,
        bound="upper",
        **STRETCH,
    ),
    "reach": CheckFailure(
        "reach",
        "unreachable",
        pose_index=0,
        s_mm=0.0,
        value=9256.0,
        limit=0.01,
        unit="mm",
        s_start_mm=0.0,
        s_end_mm=0.0,
        poses=1,
        seam_id="s00-left-web",
        seam_poses=83,
        role="approach",
    ),
    "clearance": CheckFailure(
        "reach",
        "collision",
        pose_index=30,
        s_mm=140.0,
        value=2.3,
        limit=5.0,
        quantity="clearance",
        unit="mm",
        s_start_mm=120.0,
        s_end_mm=150.0,
        poses=7,
        **STRETCH,
    ),
    "flip": CheckFailure(
        "reach",
        "config_flip",
        pose_index=60,
        s_mm=290.0,
        value=175.0,
        limit=10.0,
        unit="deg",
        s_start_mm=290.0,
        s_end_mm=290.0,
        poses=1,
        **STRETCH,
    ),
}
#: What each sentence must say (gluekit.reasons words it; the page shows it as is).
SENTENCES = {
    "limit": "J2 20.0° past its +75° limit on s00-left-web, s = 8–160 mm (34 of 83 poses)",
    "reach": "approach of s00-left-web out of reach by 9.3 m",
    "clearance": "gun clearance 2.3 mm < 5 mm on s00-left-web, s = 120–150 mm",
    "flip": "the arm changes configuration (a 175° joint step > 10°) on s00-left-web, s = 290 mm",
}

pytestmark = BROWSER_MARKS


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    yield from browser_session()


def _report(root: Path, name: str, show_3d: bool = True, **kw) -> Path:
    state, calib = make_state(scan_path=f"{name}.ply", **kw)
    out = root / name
    ctx = RunContext(scan_path=state.scan_path, out_dir=out, calibration=calib)
    plugin.run(state, plugin.params(show_3d=show_3d, max_points=20_000), ctx)
    return out / "report.html"


@pytest.fixture(scope="module")
def synth(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("synth")
    out = {
        "released": _report(root, "released", n_points=20_000),
        "held": _report(root, "held", status="held", n_points=20_000),
        "checks": _report(root, "checks", False, failures=tuple(CHECK_FAILURES.values())),
    }
    for criterion in FAILING_LIMITS:
        out[criterion] = _report(root, criterion, False, failing=criterion, n_points=20_000)
    return out


@pytest.fixture(scope="module")
def sample(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The real pipeline on the t-double sample with the FANUC cell (a held scan)."""
    out = tmp_path_factory.mktemp("sample")
    cell = load_cell(REPO / "recipes/cells/fanuc-m900ia.yaml")
    recipe = load_recipe(REPO / "recipes/t-stringer.yaml")
    result = run_scan(REPO / "samples/panels/t-double.ply", recipe, cell, out)
    assert result["status"] == "held", result["reasons"]
    return out / result["scan_id"] / "report.html"


_open = open_page


def _snapshot_png(page) -> bytes:
    page.wait_for_selector("#view-snapshot[data-ready]", state="attached", timeout=30_000)
    src = page.locator("#view-snapshot").get_attribute("src")
    assert src.startswith("data:image/png;base64,")
    return base64.b64decode(src.split(",", 1)[1])


def _drawn_fraction(png: bytes) -> float:
    """Share of pixels that differ from the viewer's background colour."""
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)
    bg = np.array([round(255 * c) for c in BACKGROUND_RGB])
    return float((np.abs(img - bg).max(axis=2) > 40).mean())


def test_released_report_names_the_cell_and_time_and_draws_the_view(browser, synth) -> None:
    errors: list[str] = []
    page = _open(browser, synth["released"], errors)
    assert page.locator("#status-badge").inner_text() == "RELEASED"
    header = page.locator("header#top").inner_text()
    assert "for cell fanuc-m900ia (FANUC M-900iA/260L)" in header
    assert "run 2026-12-16 07:41 UTC" in header
    assert "recipe hat_panel" in header and "sha256 abababababab" in header
    rows = page.locator("#seam-table tbody tr")
    assert rows.count() == 3  # two seams + total
    frac = _drawn_fraction(_snapshot_png(page))
    assert frac > 0.03, f"3-D snapshot looks blank: {frac:.3%} non-background pixels"
    frame = page.frame_locator("#viewer")
    labels = frame.locator("#gk-labels span").all_inner_texts()
    assert {"s00-left-web", "s00-right-web", "100 mm", "robot X"} <= set(labels)
    assert frame.locator(".dg.main").evaluate("e => getComputedStyle(e).display") == "none"
    assert errors == []
    page.close()


@pytest.mark.slow
def test_layer_toggle_hides_the_cloud_and_the_wheel_scrolls_the_page(browser, synth) -> None:
    errors: list[str] = []
    page = _open(browser, synth["released"], errors)
    before = _drawn_fraction(_snapshot_png(page))
    frame = page.frame_locator("#viewer")
    page.evaluate("document.getElementById('view-snapshot').removeAttribute('data-ready')")
    frame.locator('input[data-layer="cloud"]').uncheck()
    after = _drawn_fraction(_snapshot_png(page))  # a new snapshot follows every change
    assert after < 0.5 * before, (before, after)
    box = page.locator("#viewer").bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    y0 = page.evaluate("window.scrollY")
    page.mouse.wheel(0, 300)
    page.wait_for_timeout(300)
    assert page.evaluate("window.scrollY") > y0  # not trapped by the view before a click
    assert errors == []
    page.close()


@pytest.mark.parametrize("criterion", list(FAILING_LIMITS))
def test_each_acceptance_criterion_holds_with_its_reason(browser, synth, criterion) -> None:
    errors: list[str] = []
    page = _open(browser, synth[criterion], errors)
    assert page.locator("#status-badge").inner_text() == "HELD"
    reasons = page.locator("#reasons li").all_inner_texts()
    first = page.locator("#seam-table tbody tr").first
    cell = first.locator(f'[data-criterion="{criterion}"]')
    assert cell.inner_text().startswith("FAIL"), cell.inner_text()
    assert cell.get_attribute("title") in reasons  # the seam's own sentence is a reason
    assert any(r.startswith("seam s00-") for r in reasons), reasons
    assert page.locator("#advice li").count() >= 1
    assert errors == []
    page.close()


def test_reasons_for_limit_reach_clearance_and_flip(browser, synth) -> None:
    errors: list[str] = []
    page = _open(browser, synth["checks"], errors)
    reasons = page.locator("#reasons li").all_inner_texts()
    rows = page.locator("table.failures tbody tr").all_inner_texts()
    for kind, words in SENTENCES.items():
        assert any(words in r for r in reasons), (kind, reasons)
        assert any(words in r for r in rows), (kind, rows)
    limit_row = next(r for r in rows if "J2" in r)
    for cell in ("s00-left-web", "8–160", "95.0°", "+75°", "34 of 83"):
        assert cell in limit_row, (cell, limit_row)
    clearance = next(r for r in rows if "gun clearance" in r)
    assert "2.3 mm" in clearance and "5.0 mm" in clearance
    reach = next(r for r in rows if "out of reach" in r)
    assert "9.26 m" in reach and "approach" in reach
    assert errors == []
    page.close()


@pytest.mark.slow
def test_no_heading_hides_under_the_sticky_header(browser, sample) -> None:
    errors: list[str] = []
    page = _open(browser, sample, errors)
    for width, height in ((1366, 768), (900, 700)):  # the narrow one wraps the navigation
        page.set_viewport_size({"width": width, "height": height})
        page.wait_for_timeout(100)
        links = page.locator("nav a[href^='#']")
        assert links.count() >= 6
        for i in range(links.count()):
            target = links.nth(i).get_attribute("href")
            links.nth(i).click()
            page.wait_for_timeout(50)
            top = page.locator(f"{target} > h2").evaluate("e => e.getBoundingClientRect().top")
            bottom = page.locator("header#top").evaluate("e => e.getBoundingClientRect().bottom")
            assert bottom <= top < height, (width, target, bottom, top)
    assert errors == []
    page.close()


@pytest.mark.slow
def test_print_fits_four_a4_pages_with_the_3d_snapshot(browser, sample) -> None:
    errors: list[str] = []
    page = _open(browser, sample, errors)
    frac = _drawn_fraction(_snapshot_png(page))
    assert frac > 0.03, f"3-D snapshot looks blank: {frac:.3%}"
    page.emulate_media(media="print")
    shown = page.locator("#view-snapshot").evaluate("e => getComputedStyle(e).display")
    live = page.locator("#viewer").evaluate("e => getComputedStyle(e).display")
    sticky = page.locator("header#top").evaluate("e => getComputedStyle(e).position")
    assert (shown, live, sticky) == ("block", "none", "static")
    pdf = page.pdf(format="A4", print_background=True)
    pages = len(re.findall(rb"/Type\s*/Page[^s]", pdf))  # Chromium writes one object per page
    assert 1 <= pages <= 4, pages
    assert errors == []
    page.close()


def test_failed_empty_scan_page_says_what_to_do(browser, tmp_path) -> None:
    empty = tmp_path / "scans" / "panel-empty.ply"
    empty.parent.mkdir()
    empty.write_bytes(b"")
    cell = load_cell(REPO / "recipes/cells/fanuc-m900ia.yaml")
    result = run_scan(empty, load_recipe(REPO / "recipes/z-stringer.yaml"), cell, tmp_path / "out")
    assert result["status"] == "failed"
    errors: list[str] = []
    page = _open(browser, tmp_path / "out" / result["scan_id"] / "report.html", errors)
    assert page.locator("#status-badge").inner_text() == "FAILED"
    assert "the file is empty (0 bytes)" in page.locator("#reasons").inner_text()
    assert "re-export the scan" in page.locator("#advice").inner_text()
    sections = page.locator("main > section").evaluate_all("s => s.map(e => e.id)")
    assert sections == ["verdict", "trace"]  # nothing empty shown
    assert errors == []
    page.close()


@pytest.mark.slow
def test_skin_only_scan_fails_with_the_plain_message(browser, tmp_path) -> None:
    from gluekit_plugins.sim.cli import main as simulate

    spec = tmp_path / "skin-only.yaml"
    spec.write_text(
        "gluekit: 1\nname: skin-only\nseed: 5\nskin: {shape: flat, length_mm: 120}\n"
        "stringers:\n  - {profile: z, present: false}\n"
        "scanner: {line_pitch_mm: 2.0, point_pitch_mm: 0.5, tilts_deg: [-30, 30]}\n"
        "outputs: {formats: [ply]}\n"
    )
    assert simulate([str(spec), "-o", str(tmp_path)]) == 0
    cell = load_cell(REPO / "recipes/cells/fanuc-m900ia.yaml")
    recipe = load_recipe(REPO / "recipes/z-stringer.yaml")
    result = run_scan(tmp_path / "skin-only.ply", recipe, cell, tmp_path / "out")
    assert result["status"] == "failed", result["reasons"]
    errors: list[str] = []
    page = _open(browser, tmp_path / "out" / "skin-only" / "report.html", errors)
    assert "no seam found" in page.locator("#reasons").inner_text()
    advice = page.locator("#advice").inner_text()
    assert "skin-only scan has nothing to seal" in advice and "z-stringer" in advice
    assert "Error" not in page.locator("#reasons").inner_text()  # no raw exception
    assert errors == []
    page.close()


def _ledger_batch(out: Path) -> list[dict]:
    """Three scans of one panel type run over four nights, one of another type once; the
    rows as the batch hands them to the index (each with its type's whole history)."""
    nights = [
        ("released", "held", "released"),
        ("released", "failed", "held"),
        ("held", "released", "released"),
        ("released", "released", "failed"),
    ]
    states = [make_state("released", n_points=500, scan_path=f"p{i}.ply")[0] for i in range(3)]
    odd = make_state("released", n_points=500, scan_path="odd.ply")[0]
    odd.result["recipe"] = dict(odd.result["recipe"], name="z_panel")
    with Ledger(out / "ledger.sqlite") as led:
        for night in nights:
            led.begin_batch(out, out)
            for st, status in zip(states, night, strict=True):
                led.record(f"{st.scan_path}", dict(st.result, status=status), started="")
        led.record("odd.ply", odd.result, started="")
        rows = []
        for st, status in zip([*states, odd], [*nights[-1], "released"], strict=True):
            r = dict(st.result, status=status, dir=st.scan_path.stem, rel=str(st.scan_path))
            r["history"] = led.history(r["recipe"]["name"])
            (out / r["dir"]).mkdir(exist_ok=True)
            (out / r["dir"] / "report.html").write_text("a report")
            rows.append(r)
    return rows


def test_index_trend_counts_equal_the_ledgers(browser, tmp_path) -> None:
    rows = _ledger_batch(tmp_path)
    path = write_index(tmp_path, rows, {"batch_time_s": 3.0})
    db = sqlite3.connect(tmp_path / "ledger.sqlite")
    want = {
        (name, status): n
        for name, status, n in db.execute(
            "SELECT recipe_name, status, COUNT(*) FROM runs WHERE retry = 0 "
            "GROUP BY recipe_name, status"
        )
    }
    db.close()
    errors: list[str] = []
    page = _open(browser, path, errors)
    for panel in ("hat_panel", "z_panel"):
        row = page.locator(f'#trend tr[data-panel="{panel}"]')
        runs = int(row.locator("td.runs").inner_text())
        assert runs == sum(n for (p, _), n in want.items() if p == panel), panel
        shown = Counter(
            {k: int(v) for v, k in re.findall(r"(\d+) (released|held|failed)", row.inner_text())}
        )
        assert shown == Counter({s: n for (p, s), n in want.items() if p == panel}), panel
    dots = page.locator('#trend tr[data-panel="hat_panel"] circle').count()
    assert dots == 12
    assert "one run: no trend yet" in page.locator('#trend tr[data-panel="z_panel"]').inner_text()
    title = page.title()
    assert title.startswith("gluekit batch 2026-12-16 · cell fanuc-m900ia (FANUC M-900iA/260L)")
    href = page.locator("#scans a.scan").first.get_attribute("href")
    assert href.endswith("/report.html")
    assert errors == []
    page.close()


def _red_fraction(png: bytes) -> float:
    """Share of strongly red pixels (the missing design seam's dashes, red labels)."""
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)
    return float(((img[..., 0] > 170) & (img[..., 1] < 90) & (img[..., 2] < 90)).mean())


def test_design_seams_layer_shows_the_missing_one_red_and_toggles(browser, tmp_path) -> None:
    state, calib = make_state("released", n_points=20_000, scan_path="nominal.ply")
    state.result["nominal"] = design_layout(state)
    out = tmp_path / "nominal"
    ctx = RunContext(scan_path=state.scan_path, out_dir=out, calibration=calib)
    plugin.run(state, plugin.params(max_points=20_000), ctx)
    errors: list[str] = []
    page = _open(browser, out / "report.html", errors)
    red_on = _red_fraction(_snapshot_png(page))
    frame = page.frame_locator("#viewer")
    missing = frame.locator("#gk-labels span.nominal.bad", has_text="N-missing")
    assert missing.is_visible()
    assert missing.evaluate("e => getComputedStyle(e).color") == "rgb(197, 34, 31)"
    found = frame.locator("#gk-labels span.nominal:not(.bad)", has_text="N-right")
    assert found.is_visible() and found.evaluate("e => getComputedStyle(e).fontStyle") == "italic"
    assert page.locator("#nominal-legend").is_visible()
    toggle = frame.locator('input[data-layer="nominal"]')
    assert toggle.is_checked()
    assert frame.locator("#gk-layers label", has=toggle).inner_text().strip() == (
        "design seams (nominal)"
    )
    page.evaluate("document.getElementById('view-snapshot').removeAttribute('data-ready')")
    toggle.uncheck()
    red_off = _red_fraction(_snapshot_png(page))
    assert red_on > 2e-4 and red_off < 0.5 * red_on, (red_on, red_off)
    assert missing.is_hidden() and found.is_hidden()
    page.emulate_media(media="print")  # the design table and plots keep the print short
    pdf = page.pdf(format="A4", print_background=True)
    assert 1 <= len(re.findall(rb"/Type\s*/Page[^s]", pdf)) <= 4
    assert errors == []
    page.close()
