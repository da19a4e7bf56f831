"""HTML sections of the QA report. Every value that reaches the page goes through ``esc``."""

from __future__ import annotations

import math
import re
from collections import Counter
from html import escape
from pathlib import Path
from typing import Any
from urllib.parse import quote

STATUS_COLOURS = {
    "released": "#1e8e3e",
    "held": "#e37400",
    "failed": "#c5221f",
    "skipped": "#5f6368",
}


def esc(value: Any) -> str:
    """HTML-escape ``str(value)``, quotes included."""
    return escape("" if value is None else str(value), quote=True)


def num(value: Any, digits: int = 3) -> str:
    """A number for a table cell (``—`` when missing or not finite), escaped."""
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


def href(path: Any, base: Path | None = None) -> str:
    """A safe, escaped link target for a file path (relative to ``base`` when possible)."""
    p = str(path)
    if re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", p) and not re.match(r"^[A-Za-z]:[\\/]", p):
        return "#"  # never emit a scheme (javascript:, http:) taken from data
    pp = Path(p)
    if pp.is_absolute():
        if base is not None:
            try:
                return esc(quote(pp.relative_to(base).as_posix(), safe="/._-~"))
            except ValueError:
                return esc(pp.as_uri())
        return esc(pp.as_uri())
    return esc(quote(pp.as_posix(), safe="/._-~"))


def table(
    headers: list[str], rows: list[list[str]], cls: str = "", row_cls: list[str] | None = None
) -> str:
    """A table; ``headers`` are escaped here, cells must already be escaped HTML."""
    head = "".join(f"<th>{esc(h)}</th>" for h in headers)
    body = []
    for i, r in enumerate(rows):
        rc = f' class="{esc(row_cls[i])}"' if row_cls and row_cls[i] else ""
        body.append(f"<tr{rc}>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>")
    return (
        f'<table class="{esc(cls)}"><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(body)}</tbody></table>"
    )


def kv_table(items: dict[str, Any]) -> str:
    """Two-column key/value table of a flattened mapping."""
    rows = [[esc(k), _cell(v)] for k, v in _flatten(items).items()]
    return table(["key", "value"], rows, "kv") if rows else "<p class=muted>none</p>"


def _cell(v: Any) -> str:
    if isinstance(v, int) and not isinstance(v, bool):
        return esc(v)
    if isinstance(v, float):
        return num(v, 4)
    if isinstance(v, list) and v and all(isinstance(x, int | float) for x in v) and len(v) <= 16:
        return esc(", ".join(num(x, 4) for x in v))
    text = str(v)
    return esc(text if len(text) <= 300 else text[:300] + " …")


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in (d or {}).items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out |= _flatten(v, key + ".")
        else:
            out[key] = v
    return out


def status_section(result: dict, failures: list[dict], checks: list[dict]) -> str:
    """Badge plus the reasons for the status (failed checks, errors, warnings)."""
    status = str(result.get("status") or "unknown")
    colour = STATUS_COLOURS.get(status, "#5f6368")
    reasons = []
    for chk in checks:
        if not chk.get("passed", True):
            mine = [f for f in failures if f.get("check") == chk.get("name")]
            what = Counter(str(f.get("what", "")) for f in mine)
            seams = sorted({str(f.get("seam_id", "")) for f in mine if f.get("seam_id")})
            detail = ", ".join(
                f"{w or 'failure'} ×{n}{_worst(mine, w)}" for w, n in what.most_common()
            )
            reasons.append(
                f"check <b>{esc(chk.get('name'))}</b> failed: {esc(detail or 'no details')}"
                + (f" on {esc(', '.join(seams))}" if seams else "")
            )
    msgs = result.get("messages") or []
    for m in msgs:
        if m.get("level") == "error":
            reasons.append(f"error in <b>{esc(m.get('stage'))}</b>: {esc(m.get('text'))}")
    n_warn = sum(1 for m in msgs if m.get("level") == "warning")
    if n_warn:
        reasons.append(f"{n_warn} warning(s), see Messages")
    if not reasons and status == "released":
        reasons.append("all checks passed")
    items = "".join(f"<li>{r}</li>" for r in reasons)
    return (
        f'<section id="status"><span class="badge" id="status-badge" data-status="{esc(status)}" '
        f'style="background:{colour}">{esc(status.upper())}</span>'
        f'<ul class="reasons" id="reasons">{items}</ul></section>'
    )


def _worst(failures: list[dict], what: str) -> str:
    """ " (worst 74.0 vs limit 70.0)" for the failure of kind ``what`` furthest past its limit."""
    best, excess = None, -math.inf
    for f in failures:
        if str(f.get("what", "")) != what:
            continue
        try:
            v, lim = float(f.get("value")), float(f.get("limit"))
        except (TypeError, ValueError):
            continue
        if math.isfinite(v) and math.isfinite(lim) and abs(v - lim) > excess:
            best, excess = (v, lim), abs(v - lim)
    return "" if best is None else f" (worst {best[0]:.4g} vs limit {best[1]:.4g})"


def seam_table(result: dict, failures: list[dict], dev_max: dict[str, float]) -> str:
    """Per seam: length, fit, coverage, gaps, sealant volume, speed, time, failures."""
    seams = result.get("seams") or []
    if not seams:
        return '<p class="muted" id="seam-table">no seams in this result</p>'
    n_fail = Counter(str(f.get("seam_id", "")) for f in failures)
    rows, cls = [], []
    tot = {"len": 0.0, "vol": 0.0, "time": 0.0}
    for s in seams:
        fit, proc = s.get("fit") or {}, s.get("process") or {}
        sid = str(s.get("id", ""))
        cov = fit.get("coverage")
        rows.append(
            [
                esc(sid),
                esc(s.get("kind", "")),
                num(s.get("length_mm"), 1),
                num(fit.get("rms_mm"), 3),
                num(fit.get("max_mm"), 3),
                num(dev_max.get(sid), 3),
                num(100.0 * float(cov), 1) if isinstance(cov, int | float) else "—",
                num(fit.get("gaps_bridged"), 0),
                num(proc.get("volume_ml"), 2),
                num(proc.get("speed_mm_s"), 1),
                num(proc.get("time_s"), 1),
                esc(n_fail.get(sid, 0)),
            ]
        )
        cls.append("bad" if n_fail.get(sid) else "")
        for key, src in (
            ("len", s.get("length_mm")),
            ("vol", proc.get("volume_ml")),
            ("time", proc.get("time_s")),
        ):
            tot[key] += float(src) if isinstance(src, int | float) else 0.0
    rows.append(
        [
            "<b>total</b>",
            "",
            num(tot["len"], 1),
            "",
            "",
            "",
            "",
            "",
            num(tot["vol"], 2),
            "",
            num(tot["time"], 1),
            esc(sum(n_fail.values())),
        ]
    )
    cls.append("total")
    headers = [
        "seam",
        "kind",
        "length mm",
        "fit RMS mm",
        "fit max mm",
        "support max mm",
        "coverage %",
        "gaps bridged",
        "volume ml",
        "speed mm/s",
        "time s",
        "failures",
    ]
    return '<div id="seam-table">' + table(headers, rows, "seams", cls) + "</div>"


def checks_section(checks: list[dict], failures: list[dict], max_rows: int = 200) -> str:
    """Checks with their metrics (worst margins), then the failures (first ``max_rows``)."""
    if not checks:
        return '<p class="muted">no checks ran</p>'
    rows = [
        [
            esc(c.get("name")),
            '<span class="ok">passed</span>'
            if c.get("passed")
            else '<span class="ko">FAILED</span>',
            esc(sum(1 for f in failures if f.get("check") == c.get("name"))),
            "<br>".join(f"{esc(k)} = {num(v, 4)}" for k, v in (c.get("metrics") or {}).items())
            or "—",
        ]
        for c in checks
    ]
    out = table(["check", "result", "failures", "metrics (worst margins)"], rows, "checks")
    if failures:
        frows = [
            [
                esc(f.get("check")),
                esc(f.get("what")),
                esc(f.get("seam_id")),
                num(f.get("pose_index"), 0),
                num(f.get("s_mm"), 1),
                num(f.get("value"), 4),
                num(f.get("limit"), 4),
            ]
            for f in failures[:max_rows]
        ]
        out += "<h3>Failures</h3>" + table(
            ["check", "what", "seam", "pose", "s mm", "value", "limit"],
            frows,
            "failures",
            ["bad"] * len(frows),
        )
        if len(failures) > max_rows:
            out += f"<p class=muted>… and {len(failures) - max_rows} more</p>"
    return out


def provenance_section(result: dict) -> str:
    """Scan, recipe, cell, input hashes and versions."""
    items = {
        "scan": result.get("scan") or {},
        "recipe": result.get("recipe") or {},
        "cell": result.get("cell") or "none",
        "versions": result.get("versions") or {},
    }
    return kv_table(items)


def timings_section(result: dict) -> str:
    """Stage table (plugin, status, seconds, points in/out) with inline bars."""
    stages = result.get("stages") or []
    if not stages:
        timings = result.get("timings_s") or {}
        stages = [{"stage": k, "seconds": v} for k, v in timings.items()]
    if not stages:
        return "<p class=muted>no timings</p>"
    secs = [float(s.get("seconds") or 0.0) for s in stages]
    top = max(max(secs), 1e-9)
    rows = []
    for s, t in zip(stages, secs, strict=True):
        bar = f'<span class="bar" style="width:{100.0 * t / top:.0f}px"></span>'
        rows.append(
            [
                esc(s.get("stage")),
                esc(s.get("plugin", "")),
                esc(s.get("status", "")),
                num(t, 3) + " " + bar,
                num(s.get("points_in"), 0),
                num(s.get("points_out"), 0),
            ]
        )
    rows.append(["<b>total</b>", "", "", num(sum(secs), 3), "", ""])
    return table(
        ["stage", "plugin", "status", "seconds", "points in", "points out"], rows, "timings"
    )


def messages_section(result: dict) -> str:
    """All run messages, errors first."""
    order = {"error": 0, "warning": 1, "info": 2}
    msgs = sorted(result.get("messages") or [], key=lambda m: order.get(m.get("level"), 3))
    if not msgs:
        return "<p class=muted>no messages</p>"
    rows = [[esc(m.get("level")), esc(m.get("stage")), esc(m.get("text"))] for m in msgs]
    return table(
        ["level", "stage", "text"], rows, "messages", [str(m.get("level", "")) for m in msgs]
    )


def programs_section(result: dict, base: Path | None) -> str:
    """Links to the written robot programs."""
    progs = result.get("programs") or []
    if not progs:
        return "<p class=muted>no programs written</p>"
    rows = [
        [
            f'<a href="{href(p.get("path", ""), base)}">{esc(p.get("path", ""))}</a>',
            esc(p.get("post", "")),
            num(p.get("lines"), 0),
        ]
        for p in progs
    ]
    return table(["program", "post", "lines"], rows, "programs")
