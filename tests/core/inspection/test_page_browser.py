"""The inspection page in headless Chromium from file://: verdict, 3-D view, tables."""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.reports._scene import BACKGROUND_RGB

from ._inspect_pair import Pair

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--no-first-run"]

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


def test_the_page_renders_the_verdict_the_view_and_the_defects(
    browser, inspected: dict, pair: Pair
) -> None:
    from PIL import Image

    errors: list[str] = []
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    page.goto((pair.plan.parent / "inspection.html").as_uri())
    assert page.locator("#status-badge").inner_text() == "REWORK"
    assert page.locator("#defect-table tbody tr").count() == 4
    assert page.locator("#defect-table tbody tr").nth(0).locator("td").nth(1).inner_text() == "gap"
    assert page.locator("#seam-table tbody tr").count() == len(inspected["seams"])
    assert page.locator("div.charts svg").count() == 3 * len(inspected["seams"])
    frame = page.frame_locator("#viewer")
    frame.locator("canvas").first.wait_for(state="attached", timeout=20_000)
    page.wait_for_timeout(1500)
    img = np.asarray(Image.open(io.BytesIO(page.locator("#viewer").screenshot())).convert("RGB"))
    bg = np.array([round(255 * c) for c in BACKGROUND_RGB])
    drawn = float((np.abs(img.astype(int) - bg).max(axis=2) > 40).mean())
    assert drawn > 0.03, f"3-D view looks blank: {drawn:.3%} non-background pixels"
    assert errors == []
    page.close()
