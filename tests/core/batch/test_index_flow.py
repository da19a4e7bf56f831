"""The dispenser flow trend per cell on ``index.html`` (issue 16.6): each cell's
inspections from the ledger, measured/planned section and the suggested factor, worded
as a suggestion; and the plan ↔ inspection links (issue 16.7): ``inspections.js``
beside a plan, which its report reads in Chromium from file://."""

from __future__ import annotations

import json
import re
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from gluekit_plugins.reports.qa_html import plugin
from gluekit_testkit.browser import CHROMIUM, browser_session, open_page
from gluekit_testkit.report_synth import make_state

from gluekit.api import RunContext, htmlkit
from gluekit.batch.index_page import render_index, write_index
from gluekit.batch.index_trend import RECENT_FLOW, flow_suggestion
from gluekit.batch.ledger import Ledger

#: Per cell, the flow factors (planned / measured section) of its inspections, oldest first.
FACTORS = {
    "fanuc-m900ia": [1.30, 1.09, 1.11, 1.08, 1.12, 1.10],  # thin beads, steadily: suggest 1.10
    "kuka-kr240": [0.98, 1.02, 1.01],  # within ±5 %: nothing to suggest
}


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    if not CHROMIUM.exists():
        pytest.skip("needs Debian's chromium at /usr/bin/chromium")
    yield from browser_session()


def _inspection_row(cell: str, k: int, factor: float) -> dict:
    return {
        "kind": "inspect",
        "scan_id": f"p{k}-after",
        "status": "pass" if abs(factor - 1) <= 0.05 else "rework",
        "reasons": [],
        "scan": {"path": f"/scans/p{k}-after.ply", "sha256": f"{k:064x}"},
        "recipe": {"name": "l-panel", "sha256": "cd" * 32},
        "cell": {"name": cell, "sha256": "ef" * 32},
        "versions": {"gluekit": "0.1.0"},
        "seams": [],
        "programs": [],
        "plan_sha256": "aa" * 32,
        "flow_correction": {"cell": cell, "factor": factor, "tolerance": 0.05},
        "dir": f"p{k}",
    }


def _batch(out: Path) -> tuple[list[dict], dict]:
    """The rows and summary as the batch hands them over, from a ledger of inspections."""
    rows = []
    with Ledger(out / "ledger.sqlite") as led:
        led.begin_batch(out, out)
        for cell, factors in FACTORS.items():
            for k, f in enumerate(factors):
                row = _inspection_row(cell, k, f)
                led.record(f"p{k}-after.ply", row, started="2026-12-24T22:00:00Z")
                rows.append(row)
        hist = {c: led.flow_history(c) for c in FACTORS}
    return rows, {"flow_history": hist, "flow_tolerance": 0.05}


def test_flow_suggestion_is_the_median_of_the_recent_inspections() -> None:
    entries = [{"flow_factor": f} for f in FACTORS["fanuc-m900ia"]]
    med, words = flow_suggestion(entries, 0.05)
    assert RECENT_FLOW == 5 and med == pytest.approx(1.10)  # the old 1.30 is out of the window
    assert words.startswith("suggested, not applied: multiply the flow")
    assert "by 1.100" in words and "beads at 91 % of the planned section" in words
    med, words = flow_suggestion([{"flow_factor": f} for f in FACTORS["kuka-kr240"]], 0.05)
    assert med == pytest.approx(1.01) and words.startswith("none: beads at 99 %")
    assert flow_suggestion([{"flow_factor": None}], 0.05)[1] == "no measured section: no suggestion"


def test_index_shows_each_cells_flow_trend_from_the_ledger(tmp_path: Path) -> None:
    rows, summary = _batch(tmp_path)
    html = render_index(rows, summary)
    table = re.search(r'<table id="flow">.*?</table>', html, re.S).group(0)
    assert "gluekit never changes the flow" in table
    trs = dict(re.findall(r'<tr data-cell="([^"]+)">(.*?)</tr>', table, re.S))
    assert set(trs) == set(FACTORS)
    for cell, factors in FACTORS.items():
        tr = trs[cell]
        assert re.search(r'<td class="runs">(\d+)</td>', tr).group(1) == str(len(factors))
        ratios = [float(v) for v in re.findall(r'data-ratio="([0-9.]+)"', tr)]
        assert ratios == pytest.approx([1 / f for f in factors], abs=1e-4)  # measured/planned
        shown = [float(v) for v in re.findall(r'class="fv" data-factor="([0-9.]+)"', tr)]
        assert shown == pytest.approx(factors[-RECENT_FLOW:])
    fanuc, kuka = trs["fanuc-m900ia"], trs["kuka-kr240"]
    assert '<td class="suggest" data-factor="1.1000">suggested, not applied' in fanuc
    assert '<td class="" data-factor="1.0100">none: beads at 99 %' in kuka
    assert "flow_tolerance" not in re.search(r'<p id="summary">.*?</p>', html).group(0)


def test_no_inspection_no_flow_table(tmp_path: Path) -> None:
    assert 'id="flow"' not in render_index([], {"flow_history": {"fanuc-m900ia": []}})
    assert 'id="flow"' not in render_index([], {})


@pytest.mark.browser
def test_flow_rows_follow_the_cell_filter(browser, tmp_path: Path) -> None:
    rows, summary = _batch(tmp_path)
    path = write_index(tmp_path, rows, summary)
    errors: list[str] = []
    page = open_page(browser, path, errors, fragment="#cell=kuka-kr240")
    assert page.locator("#flow tbody tr:visible").count() == 1
    assert page.locator("#flow tbody tr:visible td").first.inner_text() == "kuka-kr240"
    page.locator('#percell tr[data-cell=""]').click()  # all cells again
    assert page.locator("#flow tbody tr:visible").count() == 2
    assert errors == []
    page.close()


def test_record_inspection_adds_replaces_and_survives_concurrent_writers(tmp_path: Path) -> None:
    plan = tmp_path / "out" / "p1"
    plan.mkdir(parents=True)
    htmlkit.ensure_inspections(plan)
    assert htmlkit.read_inspections(plan) == []
    pages = [tmp_path / f"other{k}" / "p1" / "inspection.html" for k in range(12)]

    def add(k: int) -> None:
        htmlkit.record_inspection(plan, pages[k], {"status": "pass", "inspected_utc": f"{k:02d}"})

    threads = [threading.Thread(target=add, args=(k,)) for k in range(len(pages))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    got = htmlkit.read_inspections(plan)
    assert [e["href"] for e in got] == [f"../../other{k}/p1/inspection.html" for k in range(12)]
    assert all((plan / e["href"]).resolve() == pages[k].resolve() for k, e in enumerate(got))
    htmlkit.record_inspection(plan, pages[3], {"status": "rework", "inspected_utc": "99"})
    got = htmlkit.read_inspections(plan)
    assert len(got) == 12 and got[-1] == {
        "status": "rework",
        "inspected_utc": "99",
        "href": "../../other3/p1/inspection.html",
    }
    htmlkit.ensure_inspections(plan)  # never empties an existing list
    assert len(htmlkit.read_inspections(plan)) == 12
    text = htmlkit.inspections_js([{"after_scan": "</script><b>"}])
    assert "</script>" not in text and json.loads(text.split("= ", 1)[1].rstrip(";\n")) == [
        {"after_scan": "</script><b>"}
    ]


def _plan_report(folder: Path) -> Path:
    state, calib = make_state("released", n_points=3000, scan_path="p1.ply")
    ctx = RunContext(scan_path=state.scan_path, out_dir=folder, calibration=calib)
    plugin.run(state, plugin.params(show_3d=False), ctx)
    return folder / "report.html"


@pytest.mark.browser
def test_plan_report_links_to_its_inspections_once_they_exist(browser, tmp_path: Path) -> None:
    plan = tmp_path / "out" / "p1"
    report = _plan_report(plan)
    errors: list[str] = []
    page = open_page(browser, report, errors)
    assert page.locator("#inspections").is_hidden()  # none yet: nothing shown, no dead link
    assert page.locator("#nav-inspection").count() == 0
    page.close()

    here, there = plan / "inspection.html", tmp_path / "elsewhere" / "p1" / "inspection.html"
    for p, status in ((here, "rework"), (there, "pass")):
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(f"<!DOCTYPE html><title>inspection {status}</title><h1>{status}</h1>")
    htmlkit.record_inspection(
        plan, here, {"status": "rework", "after_scan": "p1-after.ply", "defects": 3,
                     "inspected_utc": "2026-12-25T06:10:00Z"}
    )  # fmt: skip
    htmlkit.record_inspection(plan, there, {"status": "pass", "inspected_utc": "2026-12-25T07"})
    entries = htmlkit.read_inspections(plan)
    entries.append({"href": "javascript:alert(1)", "status": "pass"})  # a tampered entry
    (plan / htmlkit.INSPECTIONS_JS).write_text(htmlkit.inspections_js(entries))

    page = open_page(browser, report, errors)  # the same report.html, not regenerated
    links = page.locator("#inspections a.inspection")
    assert links.count() == 2  # the javascript: entry is not linked
    assert links.nth(0).get_attribute("href") == "inspection.html"
    assert links.nth(0).inner_text() == "REWORK p1-after.ply, 3 defects, 2026-12-25 06:10 UTC"
    assert links.nth(0).get_attribute("data-status") == "rework"
    assert links.nth(1).get_attribute("href") == "../../elsewhere/p1/inspection.html"
    assert page.locator("#inspections").is_visible()
    header = page.locator("header#top").evaluate("e => e.offsetHeight")
    hdr = page.evaluate("getComputedStyle(document.documentElement).getPropertyValue('--hdr')")
    assert hdr.strip() == f"{header}px"  # the sticky header's height counts the new line
    links.nth(1).click()
    page.wait_for_load_state()
    assert page.title() == "inspection pass"
    assert errors == []
    page.close()
