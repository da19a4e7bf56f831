"""The page header (verdict, cell, time, recipe, scan) and the verdict section.

The header states what the QA engineer signs: the verdict, the cell and robot the
programs are for, when the run was, the recipe and the scan with their hashes. The
verdict section lists the reasons in the result's own plain sentences (``reasons``,
made by ``gluekit.reasons`` and ``gluekit.acceptance``; never re-worded here) and
says what to do about each kind of reason.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from ._html import esc, short_hash, when

#: What to do, by the reason's wording (first match per reason; each advice said once).
ADVICE: tuple[tuple[str, str], ...] = (
    (
        r"empty \(0 bytes\)",
        "The scan file is empty (0 bytes): re-export the scan from the tracker software "
        "and put it in the drop folder again.",
    ),
    (
        r"no seam found|no skin.stringer corner",
        "No stringer corner was found: check that the scan covers the stringers (a "
        "skin-only scan has nothing to seal) and that recipe {recipe} is this panel's type.",
    ),
    (
        r"^load:",
        "The scan could not be read: check that it opens in the tracker software, "
        "re-export it, and check the recipe's scan format and units.",
    ),
    (
        r"bridged without scan data|backed by scan points",
        "Rescan the stretches without data (grey on the seams in the 3-D view and in the "
        "plots), or widen the recipe's acceptance if the process engineer agrees.",
    ),
    (
        r"short of where the scan shows its wall ending",
        "A seam stops before its stringer does: look at that end in the 3-D view and "
        "rescan it; the program would leave the rest of the corner unsealed.",
    ),
    (
        r"from the fitted curve",
        "A scan point lies far from the fitted seam: look for debris, sealant or damage "
        "at that place on the part.",
    ),
    (r"wall", "Check the stringer's height at that seam against the drawing."),
    (
        r"out of reach",
        "The robot cannot reach the path: check the panel's place in the fixture and "
        "the cell's robot_from_tracker calibration.",
    ),
    (
        r"past its .* limit|safety margin of its",
        "A joint runs at its limit: place the panel differently in the cell, or change "
        "the tool's work or travel angle in the recipe.",
    ),
    (
        r"clearance",
        "The gun comes too close to the part: check the stand-off and the tool's "
        "orientation in the recipe.",
    ),
    (
        r"changes configuration|arm configuration|singularity|top speed",
        "The arm's motion is not safe as planned: place the panel differently or change "
        "the tool's orientation; the joint-margin plots show where.",
    ),
    (
        r"calibration",
        "Calibrate the cell (gluekit calibrate tcp / nozzle) and name the files in the "
        "cell's calibration: section.",
    ),
    (
        r"upload",
        "The controller did not take the program: check its network; the next batch retries.",
    ),
    (r"program name", "Two scans would write the same program name on this cell: rename one scan."),
)
FALLBACK_ADVICE = "log.txt in this folder has the full messages."


def advice(reasons: list[str], recipe: str) -> list[str]:
    """One line of advice per kind of reason, in the order the reasons come."""
    out: list[str] = []
    for reason in reasons:
        text = next((a for pat, a in ADVICE if re.search(pat, reason, re.IGNORECASE)), "")
        out.append((text or FALLBACK_ADVICE).replace("{recipe}", recipe or "(none)"))
    return list(dict.fromkeys(out))


def scan_name(result: dict, state_path: Any) -> str:
    """The scan file's name."""
    return Path(str((result.get("scan") or {}).get("path") or state_path)).name


def cell_text(result: dict) -> str:
    """``for cell <b>fanuc-m900ia</b> (FANUC M-900iA/260L)``, or that there is none."""
    cell = result.get("cell") or {}
    if not cell.get("name"):
        return '<span class="ko">no cell: no robot program</span>'
    desc = cell.get("robot_description") or cell.get("robot") or ""
    robot = f" ({esc(desc)})" if desc else ""
    return f'for cell <b id="cell-name">{esc(cell["name"])}</b>{robot}'


def header_html(result: dict, state_path: Any, nav: str, badge: str, extra: str = "") -> str:
    """The page header: verdict, cell, run time, recipe and scan with their hashes,
    ``extra`` (HTML, e.g. the inspection links), nav."""
    run, recipe, scan = (
        result.get("run") or {},
        result.get("recipe") or {},
        result.get("scan") or {},
    )
    meta = [
        f'run <span id="run-time">{esc(when(run.get("started_utc")))}</span>'
        if run.get("started_utc")
        else "run time not recorded",
        f"recipe <b>{esc(recipe.get('name') or '—')}</b> {short_hash(recipe.get('sha256'), 8)}",
        f"scan <b>{esc(scan_name(result, state_path))}</b> sha256 "
        f"{short_hash(scan.get('sha256'), 12)}",
    ]
    return (
        f'<header id="top"><div class="title">{badge}'
        f"<h1>QA report {esc(scan_name(result, state_path))}</h1>"
        f'<span class="cellline">{cell_text(result)}</span></div>'
        f'<p class="meta" id="run-meta">{" · ".join(meta)}</p>{extra}<nav>{nav}</nav></header>'
    )


def _summary(result: dict) -> str:
    seams = result.get("seams") or []
    judged = [s for s in seams if s.get("acceptance")]
    ok = sum(1 for s in judged if s["acceptance"].get("passed"))
    parts = []
    if seams:
        text = f"{len(seams)} seam{'s' if len(seams) != 1 else ''}"
        if judged:
            text += f": {ok} accepted, {len(judged) - ok} not"
        parts.append(text)
    for c in result.get("checks") or []:
        parts.append(f"check {c.get('name')}: {'passed' if c.get('passed') else 'FAILED'}")
    up = result.get("upload")
    if up:
        parts.append(f"upload: {up.get('reason')}")
    return esc(" · ".join(parts))


def verdict_html(result: dict) -> str:
    """The reasons (plain sentences), what to do, and a one-line summary."""
    status = str(result.get("status") or "unknown")
    found = [str(r) for r in result.get("reasons") or []]
    if not found and status != "released":
        found = [
            str(m.get("text")) for m in result.get("messages") or [] if m.get("level") == "error"
        ]
    if status == "released":
        found = found or [
            "every seam met the recipe's acceptance criteria and every check passed: "
            "the program may go to the cell"
        ]
    items = "".join(f"<li>{esc(r)}</li>" for r in found) or "<li>no reason recorded</li>"
    out = f'<ul class="reasons" id="reasons" data-status="{esc(status)}">{items}</ul>'
    if status != "released":
        recipe = str((result.get("recipe") or {}).get("name") or "")
        todo = "".join(f"<li>{esc(a)}</li>" for a in advice(found, recipe))
        out += f'<p class="todo-h">What to do</p><ul id="advice">{todo}</ul>'
    summary = _summary(result)
    return out + (f'<p class="muted" id="summary">{summary}</p>' if summary else "")
