"""The batch ``index.html``: one row per (scan, cell), failed and held first, sortable.

``write_index(out_dir, rows, summary)`` takes the batch's result.json dicts, each
with an extra ``"dir"`` (the run's output folder relative to ``out_dir``:
``<id>`` or, when the scan ran for several cells, ``<id>/<cell>``), optionally
``"rel"`` (the scan's path relative to the source folder) and ``"cell_name"``
(the cell it ran for when its ``cell`` section does not say), and a summary mapping
(counts, batch time; optional ``source``, ``cell``, ``started_utc``; any other
scalar keys are listed; ``flow_history`` and ``flow_tolerance`` feed the dispenser
flow table, ``gluekit.batch.index_trend.flow_html``).

Inspections: an inspection row (``kind: inspect``) links to its ``inspection.html``;
the row of the plan it inspected (same ``dir``) links to it too.

Several cells: when the rows name more than one cell the table gets a cell column
and a ``table#percell`` above it counts released/held/failed per cell; clicking a
cell there (or opening the page as ``index.html#cell=<name>``) shows only that
cell's rows, in the scan table and in the trend; rows without a cell (skipped
scans) stay shown. The trend (``gluekit.batch.index_trend``) has one row per (panel
type, cell).

The title names the date, the cell(s) and the source folder: from the summary
when it gives them, else from the rows (the earliest ``run.started_utc``, the
``cell`` sections, and ``scan.path`` minus ``rel``).

Core module: stdlib only. Every text from the rows is escaped (``gluekit.htmlkit``).
The page links only to files that are on disk when it is written (a report lost to
a full disk shows as "—", not as a dead link).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from pathlib import Path, PurePosixPath
from typing import Any

from gluekit.atomic import write_text
from gluekit.batch.index_trend import flow_html, panel_history, trend_html
from gluekit.htmlkit import STATUS_ORDER, badge, esc, fit_tolerance_mm, num, reasons, rel_link

__all__ = ["panel_history", "render_index", "title", "worst_deviation_mm", "write_index"]

#: Reasons shown per row before the rest are counted.
MAX_ROW_REASONS = 2


def _float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def worst_deviation_mm(result: dict) -> float:
    """Largest ``seams[].fit.max_mm`` of a result (NaN without seams)."""
    vals = [_float((s.get("fit") or {}).get("max_mm")) for s in result.get("seams") or []]
    vals = [v for v in vals if math.isfinite(v)]
    return max(vals) if vals else math.nan


def _reason_html(result: dict) -> tuple[str, str]:
    found = reasons(result) if result.get("status") != "released" else []
    if not found:
        return "", "—"
    items = "".join(f"<li>{esc(r)}</li>" for r in found[:MAX_ROW_REASONS])
    rest = len(found) - MAX_ROW_REASONS
    more = f'<li class="muted">… and {rest} more (see the report)</li>' if rest > 0 else ""
    return found[0], f'<ul class="why">{items}{more}</ul>'


def _programs_html(row: dict, d: str, exists: Callable[[str], bool]) -> str:
    out = []
    for p in row.get("programs") or []:
        path = str(p.get("path", ""))
        name = esc(PurePosixPath(path).name)
        if not (d and exists(f"{d}/{path}")):
            out.append(f'<span class="muted">{name} (not on disk)</span>')
        elif p.get("released", row.get("status") == "released"):
            out.append(f'<a href="{rel_link(d, path)}">{name}</a>')
        else:
            out.append(f'<span class="nfp" title="marked NOT FOR PRODUCTION">{name}</span>')
    return " ".join(out) or "—"


def _when(row: dict) -> str:
    run = row.get("run") or {}
    text = str(run.get("finished_utc") or run.get("started_utc") or "")
    return text.replace("T", " ").removesuffix("Z")[:16]


def _cell_name(row: dict) -> str:
    return str((row.get("cell") or {}).get("name") or row.get("cell_name") or "")


def _cell_html(row: dict) -> str:
    name = _cell_name(row)
    return f'<span class="cellname">{esc(name)}</span>' if name else "—"


def _row_html(
    row: dict,
    exists: Callable[[str], bool],
    with_cell: bool = False,
    inspected: dict[str, str] | None = None,
) -> str:
    """One table row; ``inspected``: plan folder → the status of its inspection in this
    batch (a plan's row then links to the inspection page as well)."""
    status = str(row.get("status") or "unknown")
    d = str(row.get("dir") or "")
    scan = Path(str((row.get("scan") or {}).get("path") or d or row.get("rel") or "")).name
    panel = (row.get("recipe") or {}).get("name", "")
    seams = row.get("seams") or []
    dev, tol = worst_deviation_mm(row), fit_tolerance_mm(row)
    over = math.isfinite(dev) and math.isfinite(tol) and dev > tol
    dev_html = f'<span class="{"ko" if over else ""}">{num(dev, 3)}</span>'
    if math.isfinite(tol):
        dev_html += f' <span class="muted">/ {num(tol, 2)}</span>'
    page = "inspection" if row.get("kind") == "inspect" else "report"  # an after-scan's verdict
    scan_html = (
        f'<a class="scan" href="{rel_link(d, f"{page}.html")}">{esc(scan)}</a>'
        if d and exists(f"{d}/{page}.html")
        else f'{esc(scan)} <span class="muted">(no {page})</span>'
    )
    insp = (inspected or {}).get(d) if page == "report" else None
    if insp is not None and exists(f"{d}/inspection.html"):
        scan_html += (
            f' <a class="insp" href="{rel_link(d, "inspection.html")}" '
            f'data-status="{esc(insp)}">inspection: {esc(insp)}</a>'
        )
    why_key, why_html = _reason_html(row)
    cells = [
        (STATUS_ORDER.get(status, 9), badge(status, status)),
        (scan, scan_html),
        (panel, esc(panel)),
        *([(_cell_name(row), _cell_html(row))] if with_cell else []),
        (_when(row), esc(_when(row)) or "—"),
        (len(seams), esc(len(seams))),
        _completeness(row),
        (dev if math.isfinite(dev) else -1, dev_html),
        (why_key, why_html),
        (len(row.get("programs") or []), _programs_html(row, d, exists)),
    ]
    tds = "".join(f'<td data-v="{esc(v)}">{h}</td>' for v, h in cells)
    attrs = f'class="{esc(status)}" data-status="{esc(status)}" data-cell="{esc(_cell_name(row))}"'
    return f"<tr {attrs}>{tds}</tr>"


def _completeness(row: dict) -> tuple[float, str]:
    """(sort key, cell): design seams found / expected (the nominal layout), "—" without one.

    Found means the nominal stage's verdict ``found``; partial, missing, deviating and
    unplaced seams are not, and the cell is marked when any is."""
    nominal = row.get("nominal")
    if not isinstance(nominal, dict) or not nominal.get("seams"):
        return -1.0, "—"
    design = nominal["seams"]
    found = sum(1 for s in design if isinstance(s, dict) and s.get("verdict") == "found")
    text = f"{found}/{len(design)}"
    return found / len(
        design
    ), f'<span class="{"" if found == len(design) else "ko"}">{text}</span>'


def _per_cell_html(rows: list[dict]) -> str:
    """``table#percell``: released/held/failed per cell, each row a filter ("" for one cell)."""
    by: dict[str, Counter] = {}
    for r in rows:
        if _cell_name(r):
            by.setdefault(_cell_name(r), Counter())[str(r.get("status") or "unknown")] += 1
    if len(by) < 2:
        return ""
    keys = ("released", "held", "failed")

    def tr(cell: str, n: Counter, label: str) -> str:
        tds = "".join(f'<td class="cnt {k}">{n[k]}</td>' for k in keys)
        return f'<tr data-cell="{esc(cell)}"><td>{label}</td>{tds}<td>{n.total()}</td></tr>'

    total = sum(by.values(), Counter())
    body = tr("", total, "<b>all cells</b>") + "".join(tr(c, by[c], esc(c)) for c in sorted(by))
    head = "".join(f"<th>{h}</th>" for h in ("cell (click to show only it)", *keys, "runs"))
    return f'<table id="percell"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _summary_html(rows: list[dict], summary: dict) -> str:
    counts = Counter(str(r.get("status") or "unknown") for r in rows)
    parts = []
    for key in ("released", "held", "failed", "skipped"):
        n = summary.get(key, summary.get(f"n_{key}", counts.get(key, 0)))
        parts.append(f'<span class="cnt {key}">{esc(n)} {key}</span>')
    secs = next(
        (summary[k] for k in ("batch_time_s", "seconds", "elapsed_s", "wall_s") if k in summary),
        None,
    )
    cells = {_cell_name(r) for r in rows} - {""}
    if len(cells) > 1:
        scans = {str(r.get("scan_id") or r.get("rel") or r.get("dir")) for r in rows}
        parts.append(f"{len(scans)} scans on {len(cells)} cells, one row per (scan, cell)")
    if secs is not None and math.isfinite(_float(secs)):
        parts.append(f"batch time {_float(secs):.1f} s")
    skip = {"history", "batch_time_s", "seconds", "elapsed_s", "wall_s", "title"}
    skip |= {"flow_history", "flow_tolerance"}
    skip |= {"source", "cell", "started_utc", *STATUS_ORDER, *(f"n_{k}" for k in STATUS_ORDER)}
    extra = [
        f"{esc(k)}: {esc(v)}"
        for k, v in summary.items()
        if k not in skip and not isinstance(v, dict | list)
    ]
    return '<p id="summary">' + " · ".join(parts + extra) + "</p>"


def _source(rows: list[dict]) -> str:
    """The folder the scans came from: ``scan.path`` with its ``rel`` part taken off."""
    found = []
    for r in rows:
        path, rel = str((r.get("scan") or {}).get("path") or ""), str(r.get("rel") or "")
        p, q = PurePosixPath(path.replace("\\", "/")), PurePosixPath(rel.replace("\\", "/"))
        if rel and len(p.parts) > len(q.parts) and p.parts[-len(q.parts) :] == q.parts:
            found.append(str(PurePosixPath(*p.parts[: -len(q.parts)])))
    return ", ".join(dict.fromkeys(found))


def _cells(rows: list[dict]) -> list[str]:
    names = []
    for r in rows:
        cell = r.get("cell") or {}
        if cell.get("name"):
            desc = cell.get("robot_description") or ""
            names.append(f"{cell['name']} ({desc})" if desc else str(cell["name"]))
        elif r.get("cell_name"):
            names.append(str(r["cell_name"]))
    return list(dict.fromkeys(names))


def _date(rows: list[dict]) -> str:
    starts = [str((r.get("run") or {}).get("started_utc") or "") for r in rows]
    starts = sorted(s for s in starts if s)
    return starts[0][:10] if starts else ""


def title(rows: list[dict], summary: dict) -> str:
    """``gluekit batch 2026-12-16 · cell … · samples/panels`` (parts that are known)."""
    if summary.get("title"):
        return str(summary["title"])
    date = str(summary.get("started_utc") or _date(rows))[:10]
    cells = [str(summary["cell"])] if summary.get("cell") else _cells(rows)
    cell = f"cell{'s' if len(cells) > 1 else ''} {', '.join(cells)}" if cells else ""
    source = str(summary.get("source") or _source(rows))
    parts = [p for p in (date, cell, source) if p]
    return "gluekit batch" + (" " + " · ".join(parts) if parts else "")


_SORT_JS = """
document.querySelectorAll("#scans th").forEach(function (th, col) {
  th.addEventListener("click", function () {
    var body = document.querySelector("#scans tbody");
    var asc = th.getAttribute("data-dir") !== "asc";
    document.querySelectorAll("#scans th").forEach(function (o) { o.removeAttribute("data-dir"); });
    th.setAttribute("data-dir", asc ? "asc" : "desc");
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = a.cells[col].getAttribute("data-v"), y = b.cells[col].getAttribute("data-v");
      var nx = parseFloat(x), ny = parseFloat(y);
      var c = (!isNaN(nx) && !isNaN(ny)) ? nx - ny : x.localeCompare(y);
      return asc ? c : -c;
    });
    rows.forEach(function (r) { body.appendChild(r); });
  });
});
function showCell(cell) {
  document.querySelectorAll("#scans tbody tr, #trend tbody tr, #flow tbody tr").forEach(
      function (tr) {
    var c = tr.getAttribute("data-cell") || "";
    tr.hidden = cell !== "" && c !== "" && c !== cell;
  });
  document.querySelectorAll("#percell tbody tr").forEach(function (tr) {
    tr.classList.toggle("on", tr.getAttribute("data-cell") === cell);
  });
}
document.querySelectorAll("#percell tbody tr").forEach(function (tr) {
  tr.addEventListener("click", function () {
    var cell = tr.getAttribute("data-cell");
    history.replaceState(null, "", cell ? "#cell=" + encodeURIComponent(cell) : "#");
    showCell(cell);
  });
});
if (document.getElementById("percell")) {
  var m = /^#cell=(.*)$/.exec(location.hash);
  showCell(m ? decodeURIComponent(m[1]) : "");
}
"""

_CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:20px;color:#202124;background:#fafafa}
h1{font-size:20px;margin:0 0 6px}h2{font-size:17px;margin:22px 0 6px}
table{border-collapse:collapse;background:#fff}th,td{border:1px solid #ddd;padding:3px 8px;
text-align:left;vertical-align:top}
th{background:#f1f3f4;cursor:pointer;user-select:none}th[data-dir=asc]::after{content:" ▲"}
th[data-dir=desc]::after{content:" ▼"}
.badge{color:#fff;font-weight:700;padding:1px 10px;border-radius:10px}
tr.failed td{background:#fde7e6}tr.held td{background:#fef7e0}
ul.why{margin:0;padding-left:16px;max-width:60em}
.cnt{font-weight:700}.cnt.released{color:#1e8e3e}.cnt.held{color:#e37400}.cnt.failed{color:#c5221f}
.muted{color:#5f6368}a{color:#1a73e8}.ko{color:#c5221f;font-weight:700}
.nfp{color:#5f6368;font-family:ui-monospace,monospace;font-size:12px}
.nfp::after{content:"NOT FOR PRODUCTION";display:inline-block;margin-left:4px;
font:700 10px system-ui,sans-serif;color:#c5221f;border:1px solid #c5221f;padding:0 3px}
a.scan,.cellname,a.insp{white-space:nowrap}a.insp{font-size:12px}
#percell{margin:0 0 10px}#percell tbody tr{cursor:pointer}#percell td.cnt{text-align:right}
#percell tr.on td{background:#e8f0fe;font-weight:700}
svg.spark .tol{stroke:#c5221f;stroke-dasharray:4 3}svg.spark .tl{font:9px sans-serif;
fill:#c5221f;text-anchor:end}
svg.spark.flow .ok{fill:#e6f4ea}svg.spark.flow .plan{stroke:#5f6368;stroke-dasharray:3 2}
svg.spark.flow .tl{fill:#5f6368}#flow td.suggest{color:#e37400;font-weight:700}
.fv{white-space:nowrap;font-size:12px}#flow td:first-child{white-space:nowrap}
@media print{th{cursor:auto}body{margin:8mm}}
"""


def render_index(
    rows: list[dict], summary: dict, exists: Callable[[str], bool] | None = None
) -> str:
    """The index page as HTML text; rows sorted failed, held, released, skipped.

    exists : whether a file (path relative to the page's folder) is there to link to;
        default: link to everything the rows name.
    """
    exists = exists or (lambda rel: True)
    ordered = sorted(
        rows,
        key=lambda r: (
            STATUS_ORDER.get(str(r.get("status")), 9),
            str((r.get("scan") or {}).get("path", r.get("dir", ""))),
            _cell_name(r),
        ),
    )
    with_cell = len({_cell_name(r) for r in rows}) > 1
    heads = [
        "status",
        "scan (its report)",
        "panel type",
        *(["cell"] if with_cell else []),
        "run (UTC)",
        "seams",
        "design seams found",
        "worst fit residual / tolerance mm",
        "why not released",
        "programs",
    ]
    thead = "".join(f"<th>{esc(h)}</th>" for h in heads)
    inspected = {
        str(r.get("dir")): str(r.get("status"))
        for r in rows
        if r.get("kind") == "inspect" and r.get("dir")
    }
    tbody = (
        "".join(_row_html(r, exists, with_cell, inspected) for r in ordered)
        or f'<tr><td colspan="{len(heads)}">no scans</td></tr>'
    )
    text = esc(title(rows, summary))
    return (
        f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{text}</title>'
        f"<style>{_CSS}</style></head><body><h1>{text}</h1>{_summary_html(rows, summary)}"
        f"{_per_cell_html(rows)}"
        f'<table id="scans"><thead><tr>{thead}</tr></thead><tbody>{tbody}</tbody></table>'
        f"{trend_html(rows, summary)}{flow_html(rows, summary)}"
        f"<script>{_SORT_JS}</script></body></html>"
    )


def write_index(out_dir: Path, rows: list[dict], summary: dict) -> Path:
    """Write ``out_dir/index.html`` atomically and return its path.

    rows : result.json dicts, each with ``"dir"``: the scan's folder relative to
        ``out_dir`` (links to its programs and ``report.html`` go there).
    summary : counts (``released``/``held``/``failed``/``skipped``; counted from
        the rows where absent), ``batch_time_s`` and any other scalar notes.
    """
    path = Path(out_dir) / "index.html"

    def exists(rel: str) -> bool:
        target = Path(out_dir) / rel
        return ".." not in PurePosixPath(rel).parts and target.is_file()

    write_text(path, render_index(list(rows), dict(summary or {}), exists))
    return path
