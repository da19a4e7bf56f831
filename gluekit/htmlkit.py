"""HTML helpers shared by the QA report and the batch index: escaping, numbers, safe
links, status colours, the few values both pages read from a result, and the link
from a plan's report to the inspections of that plan.

One home for these rules (issue 19.2): a text from a result file reaches a page only
through ``esc``; a link made from data never carries a scheme (``javascript:``,
``http:``) taken from that data; a status has one colour everywhere. Stdlib only.

Plan ↔ inspection (issue 16.7). An inspection page links to its plan's report from
its own inspection.json. The other way, a plan's folder holds ``inspections.js``
(``INSPECTIONS_JS``): a script that sets ``window.gluekitInspections`` to a list of
``{href, status, after_scan, inspected_utc, defects, plan_sha256}``, ``href`` relative
to the plan's folder. The QA report writes it empty next to ``report.html`` and loads
it with ``<script src>`` (a script is what a page opened from ``file://`` may read; a
JSON file it may not), so the report stays one self-contained file whose inspection
links appear once an inspection exists, with nothing regenerated. Each inspection
page adds or replaces its own entry (``record_inspection``: under a lock on the
folder, written atomically), in a batch and for ``gluekit inspect -o`` elsewhere alike.
A re-planned panel gets a new folder, and so an empty list.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
from collections.abc import Iterator
from html import escape
from pathlib import Path, PurePosixPath
from typing import Any
from urllib.parse import quote

from gluekit.atomic import write_text

#: The verdict's colour, the same on the report and on the index; an inspection's
#: ``pass``/``rework`` look like ``released``/``held``.
STATUS_COLOURS = {
    "released": "#1e8e3e",
    "pass": "#1e8e3e",
    "held": "#e37400",
    "rework": "#e37400",
    "failed": "#c5221f",
    "skipped": "#5f6368",
}
#: Row colour under a status (a light tint of its colour).
STATUS_TINTS = {
    "released": "#e6f4ea",
    "pass": "#e6f4ea",
    "held": "#fef7e0",
    "rework": "#fef7e0",
    "failed": "#fde7e6",
    "skipped": "#f1f3f4",
}
#: Worst first: the order rows are listed in.
STATUS_ORDER = {"failed": 0, "held": 1, "rework": 1, "released": 2, "pass": 2, "skipped": 3}
UNKNOWN_COLOUR = "#5f6368"
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
_DRIVE = re.compile(r"^[A-Za-z]:[\\/]")
_SAFE_PATH_CHARS = "/._-~"


def esc(value: Any) -> str:
    """HTML-escape ``str(value)``, quotes included (None → empty)."""
    return escape("" if value is None else str(value), quote=True)


def num(value: Any, digits: int = 3) -> str:
    """A number for a page (``—`` when missing or not finite), escaped.

    ``digits`` after the point; very large or very small magnitudes in ``g`` form.
    """
    if isinstance(value, bool) or value is None:
        return esc(value) if isinstance(value, bool) else "—"
    try:
        v = float(value)
    except (TypeError, ValueError):
        return esc(value)
    if not math.isfinite(v):
        return "—"
    if digits == 0:
        return esc(f"{v:.0f}")
    if abs(v) >= 1e7 or (v != 0 and abs(v) < 10.0**-digits):
        return esc(f"{v:.{max(digits, 3)}g}")
    return esc(f"{v:.{digits}f}")


def status_colour(status: Any) -> str:
    """The colour of a status (grey for an unknown one)."""
    return STATUS_COLOURS.get(str(status), UNKNOWN_COLOUR)


def badge(status: Any, text: str | None = None, element_id: str = "") -> str:
    """A coloured status pill: ``<span class="badge" data-status=...>RELEASED</span>``."""
    s = str(status or "unknown")
    ident = f' id="{esc(element_id)}"' if element_id else ""
    label = s.upper() if text is None else text
    return (
        f'<span class="badge"{ident} data-status="{esc(s)}" '
        f'style="background:{status_colour(s)}">{esc(label)}</span>'
    )


def href(path: Any, base: Path | None = None) -> str:
    """A safe, escaped link target for a file path (relative to ``base`` when possible).

    A path that starts with a URL scheme gives ``#``; an absolute path outside ``base``
    gives a ``file://`` URI.
    """
    p = str(path)
    if _SCHEME.match(p) and not _DRIVE.match(p):
        return "#"
    pp = Path(p)
    if pp.is_absolute():
        if base is not None:
            try:
                return esc(quote(pp.relative_to(base).as_posix(), safe=_SAFE_PATH_CHARS))
            except ValueError:
                return esc(pp.as_uri())
        return esc(pp.as_uri())
    return esc(quote(pp.as_posix(), safe=_SAFE_PATH_CHARS))


def rel_link(*parts: Any) -> str:
    """An escaped relative link from path parts; ``#`` for a scheme or an absolute path."""
    joined = PurePosixPath(*[str(p).replace("\\", "/") for p in parts if str(p)])
    text = joined.as_posix()
    if _SCHEME.match(text) or text.startswith("/"):
        return "#"
    return esc(quote(text, safe=_SAFE_PATH_CHARS))


def _float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def fit_tolerance_mm(result: dict) -> float:
    """The recipe's ``acceptance.max_fit_residual_mm`` as run (NaN when not given)."""
    params = (result.get("recipe") or {}).get("params") or {}
    return _float((params.get("acceptance") or {}).get("max_fit_residual_mm"))


def reasons(result: dict) -> list[str]:
    """Why a scan is not released, in the result's own plain sentences.

    ``reasons`` when given; else its error messages, each said once (a text that
    already starts with its stage is not prefixed with it again).
    """
    out = [str(r) for r in result.get("reasons") or [] if str(r)]
    if out:
        return out
    for m in result.get("messages") or []:
        if m.get("level") == "error":
            stage, text = str(m.get("stage") or ""), str(m.get("text") or "")
            out.append(text if not stage or text.startswith(f"{stage}:") else f"{stage}: {text}")
    return out


#: The plan folder's list of its inspections (see the module docstring).
INSPECTIONS_JS = "inspections.js"
_JS_HEAD = (
    "/* gluekit: the bead inspections of the plan in this folder (report.html shows their "
    "links). Written by gluekit inspect; one entry per inspection page. */\n"
    "window.gluekitInspections = "
)
_JS_TAIL = ";\n"


def inspections_js(entries: list[dict[str, Any]]) -> str:
    """The text of ``inspections.js`` for ``entries`` (``</`` escaped for a script)."""
    return _JS_HEAD + json.dumps(entries, indent=1).replace("</", "<\\/") + _JS_TAIL


def read_inspections(folder: Path) -> list[dict[str, Any]]:
    """The entries of ``folder/inspections.js`` ([] when absent or not ours)."""
    try:
        text = (Path(folder) / INSPECTIONS_JS).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return []
    if not (text.startswith(_JS_HEAD) and text.endswith(_JS_TAIL)):
        return []
    try:
        data = json.loads(text[len(_JS_HEAD) : -len(_JS_TAIL)].replace("<\\/", "</"))
    except ValueError:
        return []
    return [e for e in data if isinstance(e, dict)] if isinstance(data, list) else []


def is_relative_link(link: Any) -> bool:
    """A relative path link: no scheme, not absolute, no backslash."""
    text = str(link or "")
    return bool(text) and not (_SCHEME.match(text) or text.startswith(("/", "\\")) or "\\" in text)


@contextlib.contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    """An exclusive lock on a folder (POSIX ``flock``; none where there is none)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: the write stays atomic, concurrent updates may race
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


def record_inspection(plan_dir: Path, page: Path, entry: dict[str, Any]) -> Path:
    """Add (or replace) the inspection page ``page``'s entry in ``plan_dir/inspections.js``.

    ``entry`` gives the rest (status, after_scan, inspected_utc, defects, plan_sha256);
    ``href`` is made here, relative to ``plan_dir``. Raises OSError when the folder
    cannot be written (the caller says so and goes on).
    """
    plan_dir = Path(plan_dir)
    rel = Path(os.path.relpath(Path(page).resolve(), plan_dir.resolve())).as_posix()
    with _folder_lock(plan_dir):
        kept = [e for e in read_inspections(plan_dir) if e.get("href") != rel]
        entries = [*kept, {**entry, "href": rel}]
        entries.sort(key=lambda e: str(e.get("inspected_utc") or ""))
        return write_text(plan_dir / INSPECTIONS_JS, inspections_js(entries))


def ensure_inspections(folder: Path) -> Path:
    """``folder/inspections.js`` as it is, or empty when there is none."""
    path = Path(folder) / INSPECTIONS_JS
    if not path.is_file():
        with _folder_lock(Path(folder)):
            if not path.is_file():
                write_text(path, inspections_js([]))
    return path
