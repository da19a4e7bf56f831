"""Small inline SVG line charts (no JS, no external fonts); every label is HTML-escaped."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from html import escape

import numpy as np

from ._analysis import FloatArray

PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf")


@dataclass
class Series:
    """One polyline: x (N,), y (N,); NaN in y breaks the line."""

    x: FloatArray
    y: FloatArray
    label: str
    color: str = ""
    dashed: bool = False


@dataclass
class Chart:
    """A line chart: series, axis labels, horizontal limit lines and shaded x-bands."""

    title: str
    x_label: str
    y_label: str
    series: list[Series] = field(default_factory=list)
    hlines: list[tuple[float, str]] = field(default_factory=list)
    xbands: list[tuple[float, float]] = field(default_factory=list)
    vlines: list[tuple[float, str]] = field(default_factory=list)
    width: int = 460
    height: int = 200


def nice_ticks(lo: float, hi: float, n: int = 6) -> list[float]:
    """About ``n`` round tick values covering [lo, hi]."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo] if math.isfinite(lo) else []
    raw = (hi - lo) / max(n, 1)
    mag = 10 ** math.floor(math.log10(raw))
    step = min((m * mag for m in (1, 2, 2.5, 5, 10)), key=lambda st: abs((hi - lo) / st - n))
    start = math.ceil(lo / step - 1e-9) * step
    ticks = []
    t = start
    while t <= hi + 1e-9 * step:
        ticks.append(round(t, 10))
        t += step
    return ticks


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _bounds(chart: Chart) -> tuple[float, float, float, float]:
    xs = [s.x[np.isfinite(s.y)] for s in chart.series]
    ys = [s.y[np.isfinite(s.y)] for s in chart.series]
    xs = np.concatenate(xs) if xs else np.zeros(0)
    ys = np.concatenate([*ys, np.array([h for h, _ in chart.hlines])]) if ys else np.zeros(0)
    if xs.size == 0:
        return 0.0, 1.0, 0.0, 1.0
    x0, x1 = float(xs.min()), float(xs.max())
    y0, y1 = float(ys.min()), float(ys.max())
    if x1 <= x0:
        x0, x1 = x0 - 0.5, x1 + 0.5
    pad = 0.05 * (y1 - y0) if y1 > y0 else max(abs(y0) * 0.1, 0.5)
    return x0, x1, min(y0 - pad, 0.0) if y0 >= 0 else y0 - pad, y1 + pad


def _polyline_paths(x: FloatArray, y: FloatArray, sx, sy) -> list[str]:
    """SVG point lists, one per finite run of y (max ~1500 points each)."""
    keep = np.isfinite(y) & np.isfinite(x)
    out, start = [], None
    for i in range(len(y) + 1):
        if i < len(y) and keep[i]:
            start = i if start is None else start
        elif start is not None:
            idx = np.arange(start, i)
            if idx.size > 1500:
                idx = idx[np.linspace(0, idx.size - 1, 1500).astype(int)]
            out.append(" ".join(f"{sx(x[j]):.1f},{sy(y[j]):.1f}" for j in idx))
            start = None
    return out


def render(chart: Chart) -> str:
    """The chart as an ``<svg>`` element string."""
    w, h, ml, mr, mt, mb = chart.width, chart.height, 52, 10, 32, 34
    x0, x1, y0, y1 = _bounds(chart)

    def sx(v: float) -> float:
        return ml + (v - x0) / (x1 - x0) * (w - ml - mr)

    def sy(v: float) -> float:
        return h - mb - (v - y0) / (y1 - y0) * (h - mt - mb)

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" class="chart" width="{w}" height="{h}" '
        f'viewBox="0 0 {w} {h}" role="img" aria-label="{escape(chart.title)}">',
        f'<text x="{ml}" y="14" class="ct">{escape(chart.title)}</text>',
    ]
    for a, b in chart.xbands:
        xa, xb = sx(max(a, x0)), sx(min(b, x1))
        parts.append(
            f'<rect x="{xa:.1f}" y="{mt}" width="{max(xb - xa, 1):.1f}" '
            f'height="{h - mt - mb}" fill="#f4d0d0"/>'
        )
    for t in nice_ticks(y0, y1):
        parts.append(
            f'<line x1="{ml}" x2="{w - mr}" y1="{sy(t):.1f}" y2="{sy(t):.1f}" class="gr"/>'
        )
        parts.append(
            f'<text x="{ml - 4}" y="{sy(t) + 4:.1f}" class="tl" text-anchor="end">{_fmt(t)}</text>'
        )
    for t in nice_ticks(x0, x1):
        parts.append(
            f'<text x="{sx(t):.1f}" y="{h - mb + 14}" class="tl" '
            f'text-anchor="middle">{_fmt(t)}</text>'
        )
    parts.append(
        f'<rect x="{ml}" y="{mt}" width="{w - ml - mr}" height="{h - mt - mb}" class="fr"/>'
    )
    for v, label in chart.hlines:
        parts.append(
            f'<line x1="{ml}" x2="{w - mr}" y1="{sy(v):.1f}" y2="{sy(v):.1f}" class="lim">'
            f"<title>{escape(label)}</title></line>"
        )
    for v, label in chart.vlines:
        if x0 <= v <= x1:
            parts.append(
                f'<line x1="{sx(v):.1f}" x2="{sx(v):.1f}" y1="{mt}" y2="{h - mb}" '
                f'class="{"ev" if label.startswith("gun") else "ev bad"}">'
                f"<title>{escape(label)}</title></line>"
            )
    for k, s in enumerate(chart.series):
        color = escape(s.color or PALETTE[k % len(PALETTE)])
        dash = ' stroke-dasharray="4 3"' if s.dashed else ""
        for pts in _polyline_paths(np.asarray(s.x, float), np.asarray(s.y, float), sx, sy):
            parts.append(
                f'<polyline points="{pts}" fill="none" stroke="{color}" stroke-width="1.4"{dash}>'
                f"<title>{escape(s.label)}</title></polyline>"
            )
    parts.append(_legend(chart, w))
    parts.append(
        f'<text x="{(ml + w - mr) / 2:.0f}" y="{h - 4}" class="al" '
        f'text-anchor="middle">{escape(chart.x_label)}</text>'
    )
    parts.append(
        f'<text x="12" y="{(mt + h - mb) / 2:.0f}" class="al" text-anchor="middle" '
        f'transform="rotate(-90 12 {(mt + h - mb) / 2:.0f})">{escape(chart.y_label)}</text>'
    )
    parts.append("</svg>")
    return "".join(parts)


def _legend(chart: Chart, w: int) -> str:
    out, x = [], w - 10
    for k, s in reversed(list(enumerate(chart.series))):
        label = escape(s.label[:24])
        x -= 14 + 6 * len(label)
        color = escape(s.color or PALETTE[k % len(PALETTE)])
        out.append(
            f'<rect x="{x}" y="22" width="10" height="3" fill="{color}"/>'
            f'<text x="{x + 13}" y="27" class="lg">{label}</text>'
        )
    return "".join(out)


SVG_CSS = """
svg.chart{background:#fff;border:1px solid #ddd;margin:4px}
svg.chart .ct{font:600 12px sans-serif;fill:#222}
svg.chart .tl{font:10px sans-serif;fill:#555}
svg.chart .al{font:11px sans-serif;fill:#333}
svg.chart .lg{font:10px sans-serif;fill:#333}
svg.chart .gr{stroke:#eee;stroke-width:1}
svg.chart .fr{fill:none;stroke:#999;stroke-width:1}
svg.chart .lim{stroke:#d62728;stroke-width:1.2;stroke-dasharray:6 3}
svg.chart .ev{stroke:#2ca02c;stroke-width:1;stroke-dasharray:2 2}
svg.chart .ev.bad{stroke:#d62728;stroke-width:1.5}
"""
