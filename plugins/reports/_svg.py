"""Small inline SVG line charts (no JS, no external fonts); every label is HTML-escaped."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from html import escape

import numpy as np

from ._analysis import FloatArray

_CLIP_IDS = itertools.count()
#: What a band kind means, for the legend.
BAND_LEGEND = {
    "gap": "no scan data",
    "bad": "failing",
    "legacy": "no support points",
    "uncovered": "not found",
}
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
class Band:
    """A shaded x-interval [x0, x1] with its meaning (``kind`` picks the CSS class)."""

    x0: float
    x1: float
    label: str
    kind: str = "bad"


@dataclass
class Chart:
    """A line chart: series, axis labels, horizontal limit lines and shaded x-bands.

    hlines : (y, label) limit lines, drawn dashed with their label written on the chart
        (optionally (y, label, css class): ``lim`` dashed, ``hard`` solid).
    xbands : legacy red x-intervals; bands : ``Band`` intervals with a meaning.
    y_range : fixed (y0, y1); None: fitted to the series and the hlines.
    x_range : fixed (x0, x1); None: the series' finite stretch.
    notes : short texts under the title (e.g. a tolerance that lies off the chart).
    """

    title: str
    x_label: str
    y_label: str
    series: list[Series] = field(default_factory=list)
    hlines: list[tuple] = field(default_factory=list)
    xbands: list[tuple[float, float]] = field(default_factory=list)
    vlines: list[tuple[float, str]] = field(default_factory=list)
    width: int = 460
    height: int = 200
    bands: list[Band] = field(default_factory=list)
    y_range: tuple[float, float] | None = None
    notes: list[str] = field(default_factory=list)
    x_range: tuple[float, float] | None = None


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
    ys = np.concatenate([*ys, np.array([h[0] for h in chart.hlines])]) if ys else np.zeros(0)
    if xs.size == 0:
        return 0.0, 1.0, 0.0, 1.0
    x0, x1 = float(xs.min()), float(xs.max())
    y0, y1 = float(ys.min()), float(ys.max())
    if chart.x_range is not None:
        x0, x1 = float(chart.x_range[0]), float(chart.x_range[1])
    if x1 <= x0:
        x0, x1 = x0 - 0.5, x1 + 0.5
    if chart.y_range is not None:
        return x0, x1, float(chart.y_range[0]), float(chart.y_range[1])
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
    w, h, ml, mr, mb = chart.width, chart.height, 52, 10, 34
    mt = 34 + 12 * len(chart.notes)
    x0, x1, y0, y1 = _bounds(chart)
    clip = f"gkc{next(_CLIP_IDS)}"

    def sx(v: float) -> float:
        return ml + (v - x0) / (x1 - x0) * (w - ml - mr)

    def sy(v: float) -> float:
        return h - mb - (v - y0) / (y1 - y0) * (h - mt - mb)

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" class="chart" width="{w}" height="{h}" '
        f'viewBox="0 0 {w} {h}" role="img" aria-label="{escape(chart.title)}">',
        f'<clipPath id="{clip}"><rect x="{ml}" y="{mt}" width="{w - ml - mr}" '
        f'height="{h - mt - mb}"/></clipPath>',
        f'<text x="{ml}" y="14" class="ct">{escape(chart.title)}</text>',
    ]
    parts += [
        f'<text x="{ml}" y="{40 + 12 * k}" class="nt">{escape(n)}</text>'
        for k, n in enumerate(chart.notes)
    ]
    bands = [Band(a, b, "", "legacy") for a, b in chart.xbands] + list(chart.bands)
    for band in bands:
        xa, xb = sx(max(band.x0, x0)), sx(min(band.x1, x1))
        if xb < xa:
            continue
        parts.append(
            f'<rect x="{xa:.1f}" y="{mt}" width="{max(xb - xa, 1):.1f}" '
            f'height="{h - mt - mb}" class="band {escape(band.kind)}">'
            f"<title>{escape(band.label)}</title></rect>"
        )
    parts += _grid(chart, (ml, mr, mt, mb), (x0, x1, y0, y1), sx, sy)
    for k, line in enumerate(chart.hlines):
        v, label = line[0], line[1]
        kind = line[2] if len(line) > 2 else "lim"
        if not y0 <= v <= y1:
            continue
        x_text, anchor = (w - mr - 3, "end") if k % 2 == 0 else (ml + 3, "start")
        parts.append(
            f'<line x1="{ml}" x2="{w - mr}" y1="{sy(v):.1f}" y2="{sy(v):.1f}" '
            f'class="{escape(kind)}"><title>{escape(label)}</title></line>'
            f'<text x="{x_text}" y="{sy(v) - 3:.1f}" class="ll" text-anchor="{anchor}">'
            f"{escape(label)}</text>"
        )
    for v, label in chart.vlines:
        if x0 <= v <= x1:
            parts.append(
                f'<line x1="{sx(v):.1f}" x2="{sx(v):.1f}" y1="{mt}" y2="{h - mb}" '
                f'class="{"ev" if label.startswith("gun") else "ev bad"}">'
                f"<title>{escape(label)}</title></line>"
            )
    parts.append(f'<g clip-path="url(#{clip})">')
    for k, s in enumerate(chart.series):
        color = _colour(s, k)
        dash = ' stroke-dasharray="4 3"' if s.dashed else ""
        for pts in _polyline_paths(np.asarray(s.x, float), np.asarray(s.y, float), sx, sy):
            parts.append(
                f'<polyline points="{pts}" fill="none" stroke="{color}" stroke-width="1.4"{dash}>'
                f"<title>{escape(s.label)}</title></polyline>"
            )
    parts.append("</g>")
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


def _grid(chart: Chart, margins, bounds, sx, sy) -> list[str]:
    """Tick lines and labels, and the frame of the plot area."""
    ml, mr, mt, mb = margins
    x0, x1, y0, y1 = bounds
    w, h = chart.width, chart.height
    out = []
    for t in nice_ticks(y0, y1, 5 if h < 180 else 6):
        out.append(f'<line x1="{ml}" x2="{w - mr}" y1="{sy(t):.1f}" y2="{sy(t):.1f}" class="gr"/>')
        out.append(
            f'<text x="{ml - 4}" y="{sy(t) + 4:.1f}" class="tl" text-anchor="end">{_fmt(t)}</text>'
        )
    for t in nice_ticks(x0, x1):
        out.append(
            f'<text x="{sx(t):.1f}" y="{h - mb + 14}" class="tl" '
            f'text-anchor="middle">{_fmt(t)}</text>'
        )
    out.append(f'<rect x="{ml}" y="{mt}" width="{w - ml - mr}" height="{h - mt - mb}" class="fr"/>')
    return out


def _colour(s: Series, k: int) -> str:
    return escape(s.color or PALETTE[k % len(PALETTE)])


def _legend(chart: Chart, w: int) -> str:
    """Series and band kinds, right-aligned under the title."""
    items = [
        (
            f'<rect x="{{x}}" y="21" width="10" height="3" fill="{_colour(s, k)}"/>',
            s.label[:24],
        )
        for k, s in enumerate(chart.series)
    ]
    kinds = dict.fromkeys(b.kind for b in chart.bands)
    if chart.xbands:
        kinds = {"legacy": None, **kinds}
    items += [
        (
            f'<rect x="{{x}}" y="17" width="10" height="9" class="band {escape(k)}"/>',
            BAND_LEGEND.get(k, k),
        )
        for k in kinds
    ]
    out, x = [], w - 10
    for swatch, label in reversed(items):
        x -= 22 + 6 * len(label)
        out.append(
            swatch.format(x=x) + f'<text x="{x + 13}" y="26" class="lg">{escape(label)}</text>'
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
svg.chart .hard{stroke:#a50e0e;stroke-width:1.4}
svg.chart .ll{font:10px sans-serif;fill:#d62728}
svg.chart .nt{font:10px sans-serif;fill:#5f6368}
svg.chart .band.legacy,svg.chart .band.bad{fill:#f4c7c3}
svg.chart .band.gap{fill:#dadce0}
svg.chart .band.uncovered{fill:#f4c7c3;stroke:#c5221f;stroke-width:.6;stroke-dasharray:3 2}
"""
