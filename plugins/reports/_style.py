"""Page CSS and the 3-D view's legend."""

from __future__ import annotations

from ._analysis import _TRAFFIC, _VIRIDIS
from ._page import num
from ._svg import SVG_CSS


def _gradient(stops) -> str:
    cols = ", ".join(f"rgb({int(r * 255)},{int(g * 255)},{int(b * 255)})" for r, g, b in stops)
    return f"linear-gradient(to right, {cols})"


CSS = (
    """
body{font:14px/1.4 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#202124;
background:#fafafa}
header{background:#fff;border-bottom:1px solid #ddd;padding:10px 20px;position:sticky;top:0;
z-index:2}
h1{font-size:20px;margin:0 0 4px}h2{font-size:17px;margin:18px 0 8px}h3{font-size:15px}
main{padding:0 20px 40px}
nav a{margin-right:2px;color:#1a73e8;text-decoration:none}
.badge{display:inline-block;color:#fff;font-weight:700;padding:4px 14px;border-radius:14px;
font-size:16px;vertical-align:top}
ul.reasons{display:inline-block;margin:0 0 6px 10px;padding-left:18px}
.muted{color:#5f6368}
table{border-collapse:collapse;background:#fff;margin:4px 0}
th,td{border:1px solid #ddd;padding:3px 8px;text-align:right;vertical-align:top}
th{background:#f1f3f4;font-weight:600}
td:first-child,th:first-child{text-align:left}
table.kv td{text-align:left;font-family:ui-monospace,monospace;font-size:12px;word-break:break-all}
table.messages td{text-align:left}
tr.bad td{background:#fde7e6}tr.error td{background:#fde7e6}tr.warning td{background:#fef7e0}
tr.total td{background:#f1f3f4}
.ok{color:#1e8e3e;font-weight:600}.ko{color:#c5221f;font-weight:700}
.bar{display:inline-block;height:8px;background:#8ab4f8;margin-left:6px}
iframe#viewer{width:100%;border:1px solid #ccc;background:#f5f5f5;display:block}
.legend{margin:6px 0;font-size:12px}
.legend span.ramp{display:inline-block;width:120px;height:10px;vertical-align:middle;margin:0 4px}
.legend span.dot{display:inline-block;width:10px;height:10px;border-radius:5px;
vertical-align:middle;margin:0 3px 0 12px}
.charts{display:flex;flex-wrap:wrap}
details summary{cursor:pointer;font-weight:600;margin:6px 0}
"""
    + SVG_CSS
)


def legend_html(deviation_scale_mm: float, drawn: int, total: int) -> str:
    """Legend of the 3-D view's colours and markers."""
    return (
        '<div class="legend">'
        "cloud: height over skin 0 "
        f'<span class="ramp" style="background:{_gradient(_VIRIDIS)}"></span> top'
        f" ({num(drawn, 0)} of {num(total, 0)} points drawn) &nbsp; "
        f'seam deviation 0 <span class="ramp" style="background:{_gradient(_TRAFFIC)}"></span> '
        f"{num(deviation_scale_mm, 3)} mm (grey: no support points)"
        '<span class="dot" style="background:#20b030"></span>gun on'
        '<span class="dot" style="background:#202020"></span>gun off'
        '<span class="dot" style="background:#e00000"></span>failed pose'
        " &nbsp; tool frames: x red (travel), y green, z blue (tool axis)."
        " Drag to orbit, scroll to zoom, right-drag to pan.</div>"
    )
