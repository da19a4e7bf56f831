"""Open the QA report and the batch index in headless Chromium from file://."""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from _report_synth import make_state
from gluekit_plugins.reports._scene import BACKGROUND_RGB
from gluekit_plugins.reports.qa_html import plugin

from gluekit.api import RunContext
from gluekit.index_html import write_index

CHROMIUM = Path("/usr/bin/chromium")
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium"
    ),
]


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    sync_api = pytest.importorskip("playwright.sync_api", reason="needs the playwright package")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def reports(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("batch")
    out = {}
    rows = []
    for status in ("released", "held"):
        state, calib = make_state(status, n_points=20_000, scan_path=f"panel_{status}.ply")
        d = root / status
        plugin.run(state, plugin.params(), RunContext(out_dir=d, calibration=calib))
        out[status] = d / "report.html"
        rows.append(dict(state.result, dir=status))
    out["index"] = write_index(root, rows, {"batch_time_s": 3.0})
    return out


def _open(browser, path: Path, errors: list[str]):
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    page.goto(path.as_uri())
    return page


def _drawn_fraction(png: bytes) -> float:
    """Share of pixels that differ from the viewer's background colour."""
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)
    bg = np.array([round(255 * c) for c in BACKGROUND_RGB])
    return float((np.abs(img - bg).max(axis=2) > 40).mean())


def _viewer_png(page) -> bytes:
    frame = page.frame_locator("#viewer")
    frame.locator("canvas").first.wait_for(state="attached", timeout=20_000)
    page.wait_for_timeout(1500)  # let the animation loop draw a few frames
    return page.locator("#viewer").screenshot()


def test_released_report_renders(browser, reports) -> None:
    errors: list[str] = []
    page = _open(browser, reports["released"], errors)
    png = _viewer_png(page)
    assert page.locator("#status-badge").inner_text() == "RELEASED"
    rows = page.locator("#seam-table tbody tr")
    assert rows.count() == 3  # two seams + total
    assert "s00-left-web" in rows.nth(0).inner_text()
    frac = _drawn_fraction(png)
    assert frac > 0.03, f"3-D view looks blank: {frac:.3%} non-background pixels"
    assert errors == []
    page.close()


def test_held_report_shows_failure(browser, reports) -> None:
    errors: list[str] = []
    page = _open(browser, reports["held"], errors)
    png = _viewer_png(page)
    assert page.locator("#status-badge").inner_text() == "HELD"
    assert "joint_limit" in page.locator("#reasons").inner_text()
    assert page.locator("table.failures tbody tr").count() == 2
    assert page.locator("#seam-table tbody tr").nth(0).locator("td").last.inner_text() == "2"
    assert _drawn_fraction(png) > 0.03
    assert errors == []
    page.close()


def test_index_renders_and_sorts(browser, reports) -> None:
    errors: list[str] = []
    page = _open(browser, reports["index"], errors)
    statuses = page.locator("#scans tbody tr").evaluate_all("rs => rs.map(r => r.dataset.status)")
    assert statuses == ["held", "released"]
    assert "1 released" in page.locator("#summary").inner_text()
    page.locator("#scans th", has_text="status").click()  # ascending: failed, held, released
    page.locator("#scans th", has_text="status").click()  # descending
    statuses = page.locator("#scans tbody tr").evaluate_all("rs => rs.map(r => r.dataset.status)")
    assert statuses == ["released", "held"]
    href = (
        page.locator("#scans tbody tr").first.locator("a", has_text="report").get_attribute("href")
    )
    assert (reports["index"].parent / href).exists()
    assert errors == []
    page.close()
