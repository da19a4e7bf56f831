"""Page CSS (screen and print) and the 3-D view's legend.

Print: the header is static (not sticky), the navigation, the live viewer and the
layer toggles are not printed, the view's PNG snapshot is; the plots and the
appendix start on new pages and the appendix is set small, so a report of a
typical panel prints on at most four A4 pages (``tests/plugins/reports``).
"""

from __future__ import annotations

from ._analysis import _VIRIDIS
from ._html import esc, num
from ._scene import AIR_RGB, BEYOND_RGB, GAP_RGB, NOMINAL_RGB, TOL_STOPS, UNCOVERED_RGB
from ._svg import SVG_CSS, nice_ticks


def _gradient(stops) -> str:
    cols = ", ".join(f"rgb({int(r * 255)},{int(g * 255)},{int(b * 255)})" for r, g, b in stops)
    return f"linear-gradient(to right, {cols})"


def _rgb(c) -> str:
    return f"rgb({int(c[0] * 255)},{int(c[1] * 255)},{int(c[2] * 255)})"


CSS = (
    """
:root{--hdr:120px}
html{scroll-padding-top:calc(var(--hdr) + 8px)}
body{font:14px/1.4 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#202124;
background:#fafafa}
header{background:#fff;border-bottom:1px solid #ddd;padding:8px 20px 6px;position:sticky;top:0;
z-index:5}
header .title{display:flex;align-items:center;gap:12px;flex-wrap:wrap}
h1{font-size:19px;margin:0}h2{font-size:17px;margin:18px 0 8px}h3{font-size:14px;margin:10px 0 4px}
section{scroll-margin-top:calc(var(--hdr) + 8px)}
header .meta{margin:3px 0;color:#3c4043;font-size:13px}
main{padding:0 20px 40px}
nav a{margin-right:10px;color:#1a73e8;text-decoration:none;white-space:nowrap}
.badge{display:inline-block;color:#fff;font-weight:700;padding:3px 14px;border-radius:14px;
font-size:16px}
ul.reasons{margin:6px 0;padding-left:20px;font-size:15px}
ul.reasons[data-status=held] li,ul.reasons[data-status=failed] li{color:#7a1a12}
.todo-h{font-weight:700;margin:8px 0 2px}#advice{margin:0 0 6px;padding-left:20px}
.muted{color:#5f6368}
table{border-collapse:collapse;background:#fff;margin:4px 0}
th,td{border:1px solid #ddd;padding:3px 7px;text-align:right;vertical-align:top}
th{background:#f1f3f4;font-weight:600}th small{font-weight:400;color:#5f6368}
td:first-child,th:first-child{text-align:left}
table.kv td,table.params td{text-align:left;font-family:ui-monospace,monospace;font-size:12px;
word-break:break-all}
table.kv td:first-child,table.params td:first-child{word-break:normal;white-space:nowrap}
table.failures td:last-child,table.messages td,table.checks td:last-child{text-align:left}
table.failures td:nth-child(2),table.failures td:nth-child(4){text-align:left}
tr.bad td{background:#fde7e6}tr.error td{background:#fde7e6}tr.warning td{background:#fef7e0}
tr.total td{background:#f1f3f4}tr.nfp-row td{background:#fff4f3}
.badge.mini{font-size:11px;padding:0 7px;border-radius:8px}
#inspections a{color:#1a73e8;text-decoration:none}
.ok{color:#1e8e3e;font-weight:600}.ko{color:#c5221f;font-weight:700}
.crit{white-space:nowrap}
.nfp-stamp{display:inline-block;border:2px solid #c5221f;color:#c5221f;font-weight:800;
padding:0 6px;transform:rotate(-2deg);letter-spacing:.5px}
.prog.nfp{font-family:ui-monospace,monospace;color:#5f6368}
a.review{font-size:12px;color:#5f6368}
.nfp-note{color:#a50e0e}
.bar{display:inline-block;height:8px;background:#8ab4f8;margin-left:6px}
iframe#viewer{width:100%;border:1px solid #ccc;background:#f5f5f5;display:block}
#view-snapshot{display:none;width:100%;border:1px solid #ccc}
#snap-missing{display:none}
.legend{margin:6px 0;font-size:12px;display:flex;flex-wrap:wrap;gap:4px 18px;align-items:center}
.legend .item{display:inline-flex;align-items:center;gap:4px}
.legend span.dot{display:inline-block;width:10px;height:10px;border-radius:5px}
.legend span.sw{display:inline-block;width:14px;height:10px}
.legend span.ln{display:inline-block;width:18px;height:3px}
.legend span.dash{display:inline-block;width:20px;height:0;border-top:3px dashed #6b7078;
margin-left:6px}
.legend svg text{font:10px sans-serif;fill:#333}
.charts{display:flex;flex-wrap:wrap}
.proc td:first-child{font-family:ui-monospace,monospace}
.sid{font-family:ui-monospace,monospace;white-space:nowrap}
.naming{font-size:13px;color:#3c4043;max-width:70em}
.tgrid{display:grid;grid-template-columns:repeat(auto-fit,minmax(300px,1fr));gap:0 16px}
.tgrid2{display:grid;grid-template-columns:repeat(auto-fit,minmax(420px,1fr));gap:0 16px}
table.mini{font-size:12px}table.mini td,table.mini th{padding:1px 5px}
.pv{font-size:11px}
details summary{cursor:pointer;font-weight:600;margin:6px 0}
@media print{
@page{size:A4;margin:9mm}
:root{--hdr:0px}
body{background:#fff;font-size:10px}
header{position:static;border:0;padding:0 0 3px}
h1{font-size:15px}.badge{font-size:12px;padding:1px 10px}
nav,iframe#viewer,.noprint{display:none}
main{padding:0}
h2{font-size:13px;margin:8px 0 3px;break-after:avoid}h3{font-size:11px;margin:5px 0 2px}
ul.reasons{font-size:10.5px;margin:2px 0}#advice{font-size:10px}
#view-snapshot[data-ready]{display:block;max-height:80mm;object-fit:contain}
#view-snapshot:not([data-ready])+#snap-missing{display:block}
section.newpage{break-before:page}
table{font-size:9px}th,td{padding:1px 3px}
svg.chart{width:24%;height:auto;margin:1px}
.charts{display:block}
.legend{font-size:8.5px;gap:1px 10px}
section#trace{font-size:8.5px}section#trace table{font-size:8px}
section#trace .pv{font-size:7.5px}
table.messages tr.info{display:none}
tr{break-inside:avoid}
}
"""
    + SVG_CSS
)


def _ramp_svg(stops, ticks: list[tuple[float, str]], gid: str, width: int = 150) -> str:
    """A colour ramp with tick labels under it; ticks: (fraction 0..1, text)."""
    grad = "".join(
        f'<stop offset="{k / (len(stops) - 1):.3f}" stop-color="{_rgb(c)}"/>'
        for k, c in enumerate(stops)
    )
    labels = "".join(
        f'<text x="{4 + f * (width - 8):.1f}" y="24" text-anchor="middle">{esc(t)}</text>'
        for f, t in ticks
    )
    return (
        f'<svg width="{width}" height="27"><defs><linearGradient id="{gid}">{grad}'
        f'</linearGradient></defs><rect x="4" y="2" width="{width - 8}" height="10" '
        f'fill="url(#{gid})"/>{labels}</svg>'
    )


def height_legend(top_mm: float) -> str:
    """The cloud's colour: height over the skin, 0 … ``top_mm`` with numbered ticks."""
    ticks = [(t / top_mm, f"{t:g}") for t in nice_ticks(0.0, top_mm, 4) if 0 <= t <= top_mm]
    return (
        '<span class="item" id="height-legend">scan points: height over the skin, mm '
        f"{_ramp_svg(_VIRIDIS, ticks, 'ramp-height')}</span>"
    )


def seam_legend(tol_mm: float) -> str:
    """The seams' colour against the fit tolerance, stated in mm."""
    ticks = [(0.0, "0"), (0.5, f"{tol_mm / 2:g}"), (1.0, f"±{tol_mm:g} mm")]
    return (
        '<span class="item" id="seam-legend">seams: scan points\' distance from the fitted '
        f"seam {_ramp_svg(TOL_STOPS, ticks, 'ramp-seam', 130)}"
        f'<span class="sw" style="background:{_rgb(BEYOND_RGB)}"></span> beyond the tolerance'
        f'<span class="sw" style="background:{_rgb(GAP_RGB)}"></span> no scan data (bridged)'
        "</span>"
    )


def nominal_legend() -> str:
    """The design seams' dashes: placed by ``tracker_from_part``, red where not found."""
    return (
        '<span class="item" id="nominal-legend">'
        f'<span class="dash" style="border-color:{_rgb(NOMINAL_RGB)}"></span>design seam '
        "(nominal, placed into the scan frame by tracker_from_part; its id in italics)"
        f'<span class="dash" style="border-color:{_rgb(UNCOVERED_RGB)}"></span>'
        "design seam not found there</span>"
    )


def view_legend(
    top_mm: float | None,
    tol_mm: float,
    scale_mm: float,
    drawn: int,
    total: int,
    nominal: bool = False,
) -> str:
    """Legend of the 3-D view: both colour scales, the design seams (when drawn),
    markers, lines, guides."""
    items = [seam_legend(tol_mm)]
    if nominal:
        items.append(nominal_legend())
    if top_mm is not None:
        items.append(height_legend(top_mm))
    marks = (
        ("dot", "#20b030", "gun on"),
        ("dot", "#202020", "gun off"),
        ("dot", "#e00000", "failed pose"),
        ("ln", "#333333", "tool path"),
        ("ln", _rgb(AIR_RGB), "approach / retract"),
        ("ln", "#8c33b3", "towards the robot base"),
    )
    items += [
        f'<span class="item"><span class="{k}" style="background:{c}"></span>{esc(t)}</span>'
        for k, c, t in marks
    ]
    items.append(
        f'<span class="item">scale bar {num(scale_mm, 0)} mm; axes X red, Y green, Z blue; '
        "tool frames x travel, z tool axis</span>"
    )
    items.append(f'<span class="item muted">{num(drawn, 0)} of {num(total, 0)} points drawn</span>')
    return '<div class="legend" id="view-legend">' + "".join(items) + "</div>"
