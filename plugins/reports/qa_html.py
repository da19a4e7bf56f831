"""``report.qa_html``: one self-contained HTML page per scan for the QA engineer.

The page answers at a glance what the QA engineer signs: released, held or failed,
for which cell and robot, when, with which recipe and scan (hashes), and why — in
the result's own plain sentences, with what to do. Then the 3-D view (seams thick
and coloured against the fit tolerance, labelled, layer toggles, scale bar, robot
axes and base direction, a PNG snapshot for print), per seam PASS/FAIL per acceptance
criterion, the checks' failed stretches with units, the programs (not-for-production
ones stamped so), plots (fit against its tolerance, one joint-margin chart per seam,
the process) and a traceability appendix. It opens from ``file://`` with no network
and no server; it prints on a few A4 pages. What each part shows and why:
``docs/report.md``.

The bead inspections of the plan link here from their pages; the header links to them
once they exist: the page loads ``inspections.js`` from its folder, which it writes
empty and each inspection page fills in (``gluekit.htmlkit``: ``record_inspection``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

from pydantic import Field

from gluekit.api import InputError, Params, Plugin, RunContext, ScanState, htmlkit, write_text

from ._analysis import scan_from_robot
from ._events import compute_deviations, failures_from_result, place_markers
from ._html import esc
from ._sections import SECTIONS, Report, Section
from ._style import CSS
from ._verdict import header_html, scan_name

#: The staging holder's name prefix (``gluekit.staging``): the folder moves out of it.
_STAGING_PREFIX = ".staging-"


class QaHtmlParams(Params):
    """Options of the QA report."""

    max_points: int = Field(
        200_000,
        ge=1_000,
        le=2_000_000,
        description="Cloud points drawn in the 3-D view (random subset).",
    )
    cloud_colour: Literal["height", "grey", "native"] = Field(
        "height",
        description="Colour the cloud by height over the skin, grey, or the scan's own colours.",
    )
    point_size_mm: float = Field(1.5, gt=0.0, le=50.0, description="Drawn size of a cloud point.")
    triad_every: int = Field(
        10,
        ge=1,
        le=10_000,
        description="Draw the tool frame at every n-th pose (plus the first and last bead pose).",
    )
    triad_size_mm: float = Field(
        15.0, gt=0.0, le=500.0, description="Length of the drawn tool-frame axes."
    )
    deviation_scale_mm: float | None = Field(
        None,
        gt=0.0,
        le=50.0,
        description="Seam colour tolerance (amber there, red beyond); None: the recipe's "
        "acceptance max_fit_residual_mm.",
    )
    deviation_bin_mm: float = Field(
        5.0, gt=0.0, le=500.0, description="Bin length along the seam for the deviation profile."
    )
    view_height_px: int = Field(
        560, ge=200, le=2000, description="Height of the embedded 3-D view."
    )
    show_3d: bool = Field(True, description="Embed the 3-D view (turn off for very small reports).")


_PAGE_JS = """
(function () {
  var top = document.getElementById("top");
  function hdr() {
    document.documentElement.style.setProperty("--hdr", top.offsetHeight + "px");
  }
  function inspections() {   /* inspections.js (beside this page) lists this plan's */
    var list = window.gluekitInspections, box = document.getElementById("inspections");
    if (!box || !Array.isArray(list)) { return; }
    var ok = list.filter(function (e) {
      return e && typeof e.href === "string" && e.href &&
        !/^[A-Za-z][A-Za-z0-9+.-]*:|^[\\/\\\\]|\\\\/.test(e.href);
    });
    if (!ok.length) { return; }
    var head = ok.length > 1 ? "Bead inspections: " : "Bead inspection: ";
    box.appendChild(document.createTextNode(head));
    ok.forEach(function (e, i) {
      var a = document.createElement("a"), b = document.createElement("span");
      var status = String(e.status || "unknown");
      a.href = e.href; a.className = "inspection"; a.setAttribute("data-status", status);
      b.className = "badge mini"; b.textContent = status.toUpperCase();
      b.style.background = GK_STATUS[status] || "#5f6368";
      var what = [e.after_scan || "after-scan"];
      if (typeof e.defects === "number") {
        what.push(e.defects + " defect" + (e.defects === 1 ? "" : "s"));
      }
      if (e.inspected_utc) {
        what.push(String(e.inspected_utc).replace("T", " ").slice(0, 16) + " UTC");
      }
      a.appendChild(b); a.appendChild(document.createTextNode(" " + what.join(", ")));
      if (i) { box.appendChild(document.createTextNode(" · ")); }
      box.appendChild(a);
    });
    var nav = top.querySelector("nav"), n = document.createElement("a");
    n.href = ok[ok.length - 1].href; n.id = "nav-inspection"; n.textContent = "inspection";
    nav.appendChild(n);
    box.hidden = false;
  }
  inspections(); hdr(); window.addEventListener("resize", hdr);
  window.addEventListener("message", function (e) {
    var f = document.getElementById("viewer"), img = document.getElementById("view-snapshot");
    if (!f || !img || e.source !== f.contentWindow || !e.data) { return; }
    if (e.data.gluekit === "snapshot" && /^data:image\\/png;base64,/.test(e.data.png)) {
      img.src = e.data.png; img.setAttribute("data-ready", "1");
    }
  });
})();
"""


def _checks(state: ScanState) -> list[dict]:
    """Checks as dicts (name, passed, metrics, failure_count), from result.json or the run."""
    res = [c for c in state.result.get("checks") or [] if isinstance(c, dict)]
    if res:
        return res
    return [
        {
            "name": c.name,
            "passed": c.passed,
            "metrics": dict(c.metrics),
            "failure_count": len(c.failures),
        }
        for c in state.checks
    ]


def index_links(out_dir: Path | None) -> dict[str, str]:
    """``{"batch index": "../index.html"}`` when the scan's folder is in a batch's output.

    A batch's output root holds its ledger (``ledger.sqlite``, there from the batch's
    start) or its ``index.html``; the scan's folder is ``OUT/<id>`` or ``OUT/<id>/<cell>``
    once it leaves its staging holder.
    """
    if out_dir is None:
        return {}
    final = Path(out_dir)
    if final.parent.name.startswith(_STAGING_PREFIX):
        final = final.parent.parent / final.name
    for up, root in enumerate(final.parents[:2], start=1):
        if (root / "ledger.sqlite").is_file() or (root / "index.html").is_file():
            return {"batch index": "../" * up + "index.html"}
    return {}


def build_report(state: ScanState, params: QaHtmlParams, ctx: RunContext) -> Report:
    """Everything the sections read, computed once."""
    result = state.result or {}
    to_scan = scan_from_robot(ctx.calibration)
    markers, rows = place_markers(state, to_scan)
    from_result = failures_from_result(result)
    return Report(
        state=state,
        result=result,
        params=params,
        ctx=ctx,
        devs=compute_deviations(state, params.deviation_bin_mm),
        markers=markers,
        failures=from_result if result.get("checks") else rows,
        checks=_checks(state),
        scan_from_robot=to_scan,
        links=index_links(ctx.out_dir),
    )


def render_page(rep: Report, sections: list[Section]) -> str:
    """The page from its sections: header with the navigation, then each section."""
    result = rep.result
    status = str(result.get("status") or "unknown")
    nav = "".join(f'<a href="#{esc(s.id)}">{esc(s.title)}</a>' for s in sections)
    nav += "".join(f'<a href="{htmlkit.href(t)}">{esc(k)}</a>' for k, t in rep.links.items())
    body = "".join(
        f'<section id="{esc(s.id)}" class="{esc(s.cls)}"><h2>{esc(s.title)}</h2>{s.html}</section>'
        for s in sections
    )
    name = scan_name(result, rep.state.scan_path)
    badge = htmlkit.badge(status, element_id="status-badge")
    links = '<p class="meta" id="inspections" hidden></p>'
    colours = json.dumps(htmlkit.STATUS_COLOURS)
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f"<title>QA {esc(name)}: {esc(status)}</title>"
        f"<style>{CSS}</style></head><body>"
        f"{header_html(result, rep.state.scan_path, nav, badge, links)}"
        f'<main>{body}</main><script src="{htmlkit.INSPECTIONS_JS}"></script>'
        f"<script>var GK_STATUS = {colours};{_PAGE_JS}</script></body></html>"
    )


def render_report(state: ScanState, params: QaHtmlParams, ctx: RunContext) -> str:
    """The whole report page as HTML text."""
    rep = build_report(state, params, ctx)
    sections = [s for fn in SECTIONS if (s := fn(rep)) is not None]
    return render_page(rep, sections)


def run(state: ScanState, params: QaHtmlParams, ctx: RunContext) -> list[str]:
    """Write ``report.html`` and (when absent) an empty ``inspections.js`` into
    ``ctx.out_dir``; return both names."""
    if ctx.out_dir is None:
        raise InputError(f"qa_html: no output folder for scan {state.scan_path!s}")
    html = render_report(state, params, ctx)
    write_text(Path(ctx.out_dir) / "report.html", html)
    htmlkit.ensure_inspections(Path(ctx.out_dir))
    return ["report.html", htmlkit.INSPECTIONS_JS]


plugin = Plugin(
    kind="report",
    name="qa_html",
    summary="Self-contained HTML QA report with a meshcat 3-D view, tables and SVG plots.",
    params=QaHtmlParams,
    run=run,
    example={"max_points": 50_000},
    needs=("meshcat",),
)
