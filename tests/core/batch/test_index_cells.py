"""The batch index of a batch over several cells: one row per (scan, cell) linking to
``OUT/<id>/<cell>/report.html``, counts per cell, a cell filter, and the trend per
(panel type, cell) equal to the ledger's runs."""

from __future__ import annotations

import re
import sqlite3
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest
from gluekit_testkit.batch import stepped_scan, write_cell, write_recipe
from gluekit_testkit.browser import CHROMIUM, browser_session, open_page

from gluekit.batch import run_batch
from gluekit.batch.ledger import Ledger


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    yield from browser_session()


REPORT = "reports: [{plugin: qa_html, show_3d: false}]\n"


def _cell(path: Path, name: str) -> Path:
    cell = write_cell(path)
    cell.write_text(cell.read_text().replace("name: text-cell", f"name: {name}"))
    return cell


def _ledger_counts(ledger: Path) -> Counter:
    db = sqlite3.connect(ledger)
    try:
        rows = db.execute(
            "SELECT cell, status, COUNT(*) FROM runs WHERE retry = 0 GROUP BY cell, status"
        )
        return Counter({(c, s): n for c, s, n in rows})
    finally:
        db.close()


@pytest.fixture(scope="module")
def two_cell_batch(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """Two stepped scans and an empty file run twice for cells line-a and line-b."""
    root = tmp_path_factory.mktemp("cells")
    recipe = write_recipe(root / "r.yaml", extra=REPORT)
    cells = [_cell(root / "a.yaml", "line-a"), _cell(root / "b.yaml", "line-b")]
    scans, out = root / "scans", root / "out"
    stepped_scan(scans / "p1.ply", seed=1)
    stepped_scan(scans / "p2.ply", seed=2)
    (scans / "empty.ply").write_bytes(b"")
    run_batch(scans, out, recipe, cells, progress=False)
    s = run_batch(scans, out, recipe, cells, progress=False, force=True)
    return out, s.rows


@pytest.mark.browser
@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium")
def test_index_of_two_cells_links_counts_and_filters(browser, two_cell_batch) -> None:
    out, rows = two_cell_batch
    errors: list[str] = []
    page = open_page(browser, out / "index.html", errors)
    assert re.search(r"cells line-a \(.*\), line-b \(", page.title()), page.title()
    trs = page.locator("#scans tbody tr")
    assert trs.count() == 6
    pairs = {
        (trs.nth(i).locator("a.scan").inner_text(), trs.nth(i).get_attribute("data-cell"))
        for i in range(6)
    }
    assert pairs == {(f"{s}.ply", c) for s in ("p1", "p2", "empty") for c in ("line-a", "line-b")}
    for i in range(6):  # each row links to its own cell's report, which names that cell
        cell = trs.nth(i).get_attribute("data-cell")
        href = trs.nth(i).locator("a.scan").get_attribute("href")
        assert href.endswith(f"/{cell}/report.html") and (out / href).is_file(), href
        assert f'<b id="cell-name">{cell}</b>' in (out / href).read_text()
    want = Counter((r["cell_name"], r["status"]) for r in rows)
    for cell in ("line-a", "line-b"):
        tr = page.locator(f'#percell tr[data-cell="{cell}"]')
        got = [int(tr.locator(f"td.cnt.{k}").inner_text()) for k in ("released", "held", "failed")]
        assert got == [want[(cell, k)] for k in ("released", "held", "failed")], cell
    page.locator('#percell tr[data-cell="line-b"]').click()
    shown = page.locator("#scans tbody tr:visible").all()
    assert len(shown) == 3 and {t.get_attribute("data-cell") for t in shown} == {"line-b"}
    assert page.locator("#trend tbody tr:visible").count() == 1
    assert page.evaluate("location.hash") == "#cell=line-b"
    page.locator('#percell tr[data-cell=""]').click()
    assert page.locator("#scans tbody tr:visible").count() == 6
    page.close()
    page = open_page(browser, out / "index.html", errors, fragment="#cell=line-a")
    assert {
        t.get_attribute("data-cell") for t in page.locator("#scans tbody tr:visible").all()
    } == {"line-a"}
    page.close()
    assert errors == []


def test_trend_has_one_row_per_panel_type_and_cell_equal_to_the_ledger(two_cell_batch) -> None:
    out, _ = two_cell_batch
    html = (out / "index.html").read_text()
    ledger = _ledger_counts(out / "ledger.sqlite")
    assert {c for c, _ in ledger} == {"line-a", "line-b"}
    for cell in ("line-a", "line-b"):
        m = re.search(rf'<tr data-panel="step-panel" data-cell="{cell}">(.*?)</tr>', html, re.S)
        assert m, cell
        runs = int(re.search(r'<td class="runs">(\d+)</td>', m.group(1)).group(1))
        assert runs == sum(n for (c, _), n in ledger.items() if c == cell) == 6
        outcome = re.search(r'<td>(<span class="cnt.*?)</td>', m.group(1)).group(1)
        shown = {k: int(v) for v, k in re.findall(r"(\d+) (released|held|failed)", outcome)}
        assert shown == {s: n for (c, s), n in ledger.items() if c == cell}


def test_ledger_history_keeps_the_last_runs_of_each_cell(tmp_path: Path) -> None:
    base = {"recipe": {"name": "zed"}, "status": "released", "seams": []}
    with Ledger(tmp_path / "l.sqlite") as led:
        led.begin_batch(tmp_path, tmp_path)
        for i in range(5):  # a busy cell must not push the other one out of the trend
            led.record("p.ply", {**base, "scan_id": f"a{i}", "cell": {"name": "a"}}, "")
        led.record("p.ply", {**base, "scan_id": "b0", "cell": {"name": "b"}}, "")
        led.record("p.ply", {**base, "scan_id": "n0"}, "")
        got = led.history("zed", limit=3)
    assert [(h["cell"], h["scan_id"]) for h in got] == [
        ("a", "a2"),
        ("a", "a3"),
        ("a", "a4"),
        ("b", "b0"),
        (None, "n0"),
    ]
