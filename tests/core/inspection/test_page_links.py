"""The inspection page and the plan's report link both ways (issue 16.7), for
``gluekit inspect`` next to the plan, for ``-o`` elsewhere and in a batch; the batch's
index shows the dispenser flow trend of the cell (issue 16.6)."""

from __future__ import annotations

import re
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from gluekit import htmlkit
from gluekit.batch import run_batch
from gluekit.cli import main

from ._inspect_pair import CELL, RECIPE, Pair

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--no-first-run"]


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    if not CHROMIUM.exists():
        pytest.skip("needs Debian's chromium at /usr/bin/chromium")
    sync_api = pytest.importorskip("playwright.sync_api", reason="needs the playwright package")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        yield b
        b.close()


def _entries(plan_dir: Path) -> dict[Path, dict]:
    """inspections.js beside a plan: inspection page (resolved) → its entry."""
    out = {}
    for e in htmlkit.read_inspections(plan_dir):
        assert htmlkit.is_relative_link(e["href"]), e
        out[(plan_dir / e["href"]).resolve()] = e
    return out


def test_inspect_next_to_the_plan_and_elsewhere_both_link_from_the_plan(
    inspected: dict, pair: Pair, tmp_path: Path
) -> None:
    plan_dir = pair.plan.parent
    here = (plan_dir / "inspection.html").resolve()
    entry = _entries(plan_dir)[here]  # the session's inspection, written next to its plan
    assert entry["status"] == inspected["status"] == "rework"
    assert entry["after_scan"] == pair.after.name and entry["href"] == "inspection.html"
    assert entry["defects"] == sum(len(s["defects"]) for s in inspected["seams"])
    assert entry["plan_sha256"] == inspected["plan"]["sha256"]

    other = tmp_path / "elsewhere"
    assert main(["inspect", str(pair.after), "--plan", str(pair.plan), "-o", str(other)]) == 1
    there = (other / inspected["scan_id"] / "inspection.html").resolve()
    entries = _entries(plan_dir)
    assert there.is_file() and here in entries and there in entries
    assert not entries[there]["href"].startswith("/")  # relative, from the plan's folder
    page = there.read_text(encoding="utf-8")
    back = re.search(r'<a id="plan-report" href="([^"]+)"', page).group(1)
    assert (there.parent / back).resolve() == (plan_dir / "report.html").resolve()


@pytest.mark.browser
def test_report_to_inspection_and_back_in_chromium(browser, inspected: dict, pair: Pair) -> None:
    errors: list[str] = []
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    report = pair.plan.parent / "report.html"
    page.goto(report.as_uri())
    link = page.locator('#inspections a.inspection[href="inspection.html"]')
    assert link.locator(".badge").inner_text() == "REWORK"
    link.click()
    page.wait_for_load_state()
    assert page.url == (pair.plan.parent / "inspection.html").as_uri()
    assert page.locator("#status-badge").inner_text() == "REWORK"
    page.locator("#plan-report").click()
    page.wait_for_load_state()
    assert page.url == report.as_uri() and page.title().startswith("QA ")
    assert errors == []
    page.close()


def test_batch_links_plan_and_inspection_and_shows_the_flow_trend(
    pair: Pair, tmp_path: Path
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    scans.mkdir()
    shutil.copy(pair.before, scans / "pair.ply")
    shutil.copy(pair.after, scans / "pair-after.ply")
    summary = run_batch(scans, out, RECIPE, [CELL], progress=False)
    (insp,) = [r for r in summary.rows if r.get("kind") == "inspect"]
    entries = _entries(out / "pair")
    assert list(entries) == [(out / "pair" / "inspection.html").resolve()]
    index = (out / "index.html").read_text(encoding="utf-8")
    assert '<a class="insp" href="pair/inspection.html" data-status="rework">' in index
    flow = re.search(r'<table id="flow">.*?</table>', index, re.S).group(0)
    row = re.search(r'<tr data-cell="fanuc-m900ia">(.*?)</tr>', flow, re.S).group(1)
    assert '<td class="runs">1</td>' in row
    factor = insp["flow_correction"]["factor"]
    (ratio,) = re.findall(r'data-ratio="([0-9.]+)"', row)
    assert float(ratio) == pytest.approx(1.0 / factor, abs=1e-4)
    words = "suggested, not applied" if insp["flow_correction"]["suggest"] else "none: "
    assert words in row
