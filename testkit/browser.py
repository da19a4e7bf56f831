"""Headless Debian chromium for the report and index tests (driven by playwright).

A test module defines its fixture as ``yield from browser_session()`` (no
``conftest.py`` here: it would shadow ``tests/conftest.py``, which other tests import
as ``conftest``).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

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
#: Marks for a browser test module: ``pytestmark = BROWSER_MARKS``.
BROWSER_MARKS = [
    pytest.mark.browser,
    pytest.mark.skipif(
        not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium"
    ),
]


def open_page(browser, path: Path, errors: list[str], size=(1366, 768), fragment: str = ""):
    """A new page on ``path`` (file://); console errors, page errors and failed requests
    are appended to ``errors``."""
    page = browser.new_page(viewport={"width": size[0], "height": size[1]})
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    page.goto(path.as_uri() + fragment)
    return page


def browser_session() -> Iterator[object]:
    """A headless chromium, closed when the generator is (a module fixture's body)."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="needs the playwright package")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        yield b
        b.close()
