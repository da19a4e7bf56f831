"""The batch index's trend tables: every ledger run of each panel type on each cell,
and the dispenser flow feedback of each cell's inspections (``flow_html``).

A row of the batch may carry ``"history"``, the ledger's runs of its panel type
(recipe name), oldest first: ``[{"date", "status", "worst_deviation_mm", "scan_id",
"cell"}]`` (``Ledger.history``; ``cell`` is the cell's name, absent or None for a run
without one); ``summary["history"]`` may instead map panel type → such a list. Every
row of a panel type carries the same history, so it is shown once per (panel type,
cell), never once per row (that counted each run once per row).

Core module: stdlib only; every text is escaped (``gluekit.htmlkit``).
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

from gluekit.htmlkit import esc, fit_tolerance_mm, status_colour

_TREND_W, _TREND_H = 260, 54


def _float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def panel_history(rows: list[dict], summary: dict) -> dict[tuple[str, str], list[dict]]:
    """(panel type, cell name) → its runs, oldest first (cell ``""``: runs without one).

    ``summary["history"]`` when it names the panel type, else the longest history a row
    of that type carries (every row of a type carries the whole of it).
    """
    out: dict[str, list[dict]] = {}
    given = summary.get("history") or {}
    for panel, entries in given.items():
        out[str(panel)] = [e for e in entries or [] if isinstance(e, dict)]
    for r in rows:
        panel = str((r.get("recipe") or {}).get("name", ""))
        entries = [e for e in r.get("history") or [] if isinstance(e, dict)]
        if panel not in given and len(entries) > len(out.get(panel, [])):
            out[panel] = entries
    split: dict[tuple[str, str], list[dict]] = {}
    for panel, entries in out.items():
        for e in sorted(entries, key=lambda e: str(e.get("date", ""))):
            split.setdefault((panel, str(e.get("cell") or "")), []).append(e)
    return split


def _sparkline(entries: list[dict], tol_mm: float) -> str:
    """Worst fit residual per run (mm), dots coloured by status, the tolerance dashed."""
    ys = [_float(e.get("worst_deviation_mm", e.get("max_mm"))) for e in entries]
    finite = [y for y in ys if math.isfinite(y)]
    w, h, pad = _TREND_W, _TREND_H, 6
    top = max([*finite, tol_mm if math.isfinite(tol_mm) else 0.0, 1e-9]) * 1.15

    def y_px(v: float) -> float:
        return h - pad - v / top * (h - 2 * pad)

    dx = (w - 2 * pad) / max(len(ys) - 1, 1)
    pts, dots = [], []
    for i, (e, y) in enumerate(zip(entries, ys, strict=True)):
        x = pad + i * dx
        tip = f"{e.get('date', '')} {e.get('scan_id', '')} {e.get('status', '')}: "
        tip += f"{y:.3f} mm" if math.isfinite(y) else "no seams"
        yy = y_px(y) if math.isfinite(y) else h - pad
        if math.isfinite(y):
            pts.append(f"{x:.1f},{yy:.1f}")
        dots.append(
            f'<circle cx="{x:.1f}" cy="{yy:.1f}" r="3" fill="{status_colour(e.get("status"))}" '
            f'data-status="{esc(e.get("status"))}"><title>{esc(tip)}</title></circle>'
        )
    tol = ""
    if math.isfinite(tol_mm):
        tol = (
            f'<line x1="{pad}" x2="{w - pad}" y1="{y_px(tol_mm):.1f}" y2="{y_px(tol_mm):.1f}" '
            f'class="tol"><title>fit tolerance {tol_mm:g} mm</title></line>'
            f'<text x="{w - pad}" y="{y_px(tol_mm) - 2:.1f}" class="tl">tolerance {tol_mm:g} mm'
            "</text>"
        )
    line = f'<polyline points="{" ".join(pts)}" fill="none" stroke="#1a73e8"/>' if pts else ""
    return f'<svg class="spark" width="{w}" height="{h}">{tol}{line}{"".join(dots)}</svg>'


def _trend_row(panel: str, cell: str, entries: list[dict], tol_mm: float, with_cell: bool) -> str:
    n = Counter(str(e.get("status")) for e in entries)
    counts = " · ".join(
        f'<span class="cnt {k}">{n[k]} {k}</span>' for k in ("released", "held", "failed") if n[k]
    )
    dates = [str(e.get("date", ""))[:10] for e in entries]
    span = dates[0] if dates[0] == dates[-1] else f"{dates[0]} – {dates[-1]}"
    chart = (
        _sparkline(entries, tol_mm)
        if len(entries) > 1
        else '<span class="muted">one run: no trend yet</span>'
    )
    cell_td = f"<td>{esc(cell) or '—'}</td>" if with_cell else ""
    return (
        f'<tr data-panel="{esc(panel)}" data-cell="{esc(cell)}"><td>{esc(panel)}</td>{cell_td}'
        f'<td class="runs">{len(entries)}</td><td>{esc(span)}</td><td>{counts}</td>'
        f"<td>{chart}</td></tr>"
    )


def trend_html(rows: list[dict], summary: dict) -> str:
    """The trend section (``<h2>`` and ``table#trend``), "" when no row has a history.

    One row per (panel type, cell), with a cell column when the runs name more than one.
    """
    hist = panel_history(rows, summary)
    if not hist:
        return ""
    tol: dict[str, float] = {}
    for r in rows:
        tol.setdefault(str((r.get("recipe") or {}).get("name", "")), fit_tolerance_mm(r))
    with_cell = len({cell for _, cell in hist}) > 1
    trs = "".join(
        _trend_row(p, c, hist[(p, c)], tol.get(p, math.nan), with_cell) for p, c in sorted(hist)
    )
    heads = ["panel type", *(["cell"] if with_cell else []), "runs", "dates", "outcome"]
    head = "".join(f"<th>{h}</th>" for h in [*heads, "worst fit residual per run (mm)"])
    per = "panel type and cell" if with_cell else "panel type"
    return (
        f'<h2>Trend per {per}</h2><p class="muted">From the batch ledger: every run of '
        f"each {per}, oldest first; dots coloured by status, the dashed line is the "
        'recipe\'s fit tolerance.</p><table id="trend"><thead><tr>'
        f"{head}</tr></thead><tbody>{trs}</tbody></table>"
    )


#: The cell's suggestion is the median factor of its last this many inspections.
RECENT_FLOW = 5


def _flow_tolerance(rows: list[dict], summary: dict, cell: str) -> float:
    """The suggestion threshold: the latest inspection row of ``cell``'s, else the
    summary's ``flow_tolerance`` (NaN when neither gives one)."""
    for r in reversed(rows):
        fc = r.get("flow_correction") or {}
        if r.get("kind") == "inspect" and str(fc.get("cell") or "") == cell:
            tol = _float(fc.get("tolerance"))
            if math.isfinite(tol):
                return tol
    return _float(summary.get("flow_tolerance"))


def flow_suggestion(entries: list[dict], tol: float) -> tuple[float, str]:
    """(median factor of the last ``RECENT_FLOW`` inspections, the suggestion in words).

    The factor is planned / measured bead section: > 1 means the beads are thin. A
    suggestion only, never applied: the process engineer changes the flow.
    """
    recent = [_float(e.get("flow_factor")) for e in entries[-RECENT_FLOW:]]
    recent = [f for f in recent if math.isfinite(f) and f > 0]
    if not recent:
        return math.nan, "no measured section: no suggestion"
    recent.sort()
    k = len(recent)
    med = recent[k // 2] if k % 2 else 0.5 * (recent[k // 2 - 1] + recent[k // 2])
    over = f"median of the last {k} inspection{'s' if k > 1 else ''}"
    pct = f"beads at {100.0 / med:.0f} % of the planned section"
    if not math.isfinite(tol):
        return med, f"factor {med:.3f} ({over}; {pct}); no tolerance known"
    if abs(med - 1.0) <= tol:
        return med, f"none: {pct} ({over}), within ±{100.0 * tol:g} %"
    return med, (
        f"suggested, not applied: multiply the flow (or bead_radius_mm²) by {med:.3f} "
        f"({over}; {pct})"
    )


def _flow_spark(entries: list[dict], tol: float) -> str:
    """Measured / planned section per inspection (%), the band where no change is
    suggested shaded, 100 % drawn; dots coloured by the inspection's status."""
    ys = [100.0 / f if math.isfinite(f) and f > 0 else math.nan for f in
          (_float(e.get("flow_factor")) for e in entries)]  # fmt: skip
    finite = [y for y in ys if math.isfinite(y)]
    band = (100.0 / (1.0 + tol), 100.0 / (1.0 - tol)) if math.isfinite(tol) and tol < 1 else None
    lo = min([*finite, 100.0, *(band or ())]) - 2.0
    hi = max([*finite, 100.0, *(band or ())]) + 2.0
    w, h, pad = _TREND_W, _TREND_H, 6

    def y_px(v: float) -> float:
        return h - pad - (v - lo) / (hi - lo) * (h - 2 * pad)

    dx = (w - 2 * pad) / max(len(ys) - 1, 1)
    parts = []
    if band:
        parts.append(
            f'<rect x="{pad}" y="{y_px(band[1]):.1f}" width="{w - 2 * pad}" '
            f'height="{y_px(band[0]) - y_px(band[1]):.1f}" class="ok">'
            f"<title>within ±{100.0 * tol:g} %: no change suggested</title></rect>"
        )
    parts.append(
        f'<line x1="{pad}" x2="{w - pad}" y1="{y_px(100.0):.1f}" y2="{y_px(100.0):.1f}" '
        'class="plan"><title>as planned (100 %)</title></line>'
        f'<text x="{w - pad}" y="{y_px(100.0) - 2:.1f}" class="tl">planned 100 %</text>'
    )
    pts, dots = [], []
    for i, (e, y) in enumerate(zip(entries, ys, strict=True)):
        x = pad + i * dx
        if not math.isfinite(y):
            continue
        pts.append(f"{x:.1f},{y_px(y):.1f}")
        tip = (
            f"{str(e.get('finished', ''))[:16]} {e.get('scan_id', '')} {e.get('status', '')}: "
            f"section {y:.0f} % of planned, factor {_float(e.get('flow_factor')):.3f}"
        )
        dots.append(
            f'<circle cx="{x:.1f}" cy="{y_px(y):.1f}" r="3" '
            f'fill="{status_colour(e.get("status"))}" data-ratio="{y / 100.0:.4f}">'
            f"<title>{esc(tip)}</title></circle>"
        )
    line = f'<polyline points="{" ".join(pts)}" fill="none" stroke="#1a73e8"/>' if pts else ""
    body = "".join(parts) + line + "".join(dots)
    return f'<svg class="spark flow" width="{w}" height="{h}">{body}</svg>'


def _flow_row(cell: str, entries: list[dict], tol: float) -> str:
    med, words = flow_suggestion(entries, tol)
    dates = [str(e.get("finished", ""))[:10] for e in entries]
    span = dates[0] if dates[0] == dates[-1] else f"{dates[0]} – {dates[-1]}"
    recent = " · ".join(
        f'<span class="fv" data-factor="{esc(e.get("flow_factor"))}">'
        f"{100.0 / f:.0f} % ×{f:.3f}</span>"
        for e in entries[-RECENT_FLOW:]
        if math.isfinite(f := _float(e.get("flow_factor"))) and f > 0
    )
    cls = "suggest" if words.startswith("suggested") else ""
    return (
        f'<tr data-cell="{esc(cell)}"><td>{esc(cell)}</td><td class="runs">{len(entries)}</td>'
        f"<td>{esc(span)}</td><td>{_flow_spark(entries, tol)}</td><td>{recent or '—'}</td>"
        f'<td class="{cls}" data-factor="{"" if not math.isfinite(med) else f"{med:.4f}"}">'
        f"{esc(words)}</td></tr>"
    )


def flow_html(rows: list[dict], summary: dict) -> str:
    """The dispenser feedback section (``<h2>`` and ``table#flow``), "" without one.

    ``summary["flow_history"]``: cell name → its inspections, oldest first
    (``Ledger.flow_history``: ``{finished, scan_id, status, flow_factor}``);
    ``summary["flow_tolerance"]``: the factor's distance from 1 that is suggested
    (an inspection row's own ``flow_correction.tolerance`` wins).
    """
    hist = {
        str(c): [e for e in v or [] if isinstance(e, dict)]
        for c, v in (summary.get("flow_history") or {}).items()
    }
    hist = {c: v for c, v in hist.items() if v}
    if not hist:
        return ""
    trs = "".join(_flow_row(c, hist[c], _flow_tolerance(rows, summary, c)) for c in sorted(hist))
    heads = [
        "cell",
        "inspections",
        "dates",
        "measured / planned bead section per inspection",
        f"last {RECENT_FLOW}: section, factor",
        "flow correction (a suggestion: gluekit never changes the flow)",
    ]
    head = "".join(f"<th>{esc(h)}</th>" for h in heads)
    return (
        '<h2>Dispenser flow per cell</h2><p class="muted">From the batch ledger: each '
        "inspection's measured bead section against the planned πr², oldest first; the "
        "shaded band is where no change is suggested. The factor (planned / measured) is "
        "for the process engineer to apply, or not: gluekit does not change the flow.</p>"
        f'<table id="flow"><thead><tr>{head}</tr></thead><tbody>{trs}</tbody></table>'
    )
