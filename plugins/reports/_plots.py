"""The report's plots: fit residual along each seam against its tolerance, the found
seam's distance from each design seam along it (against ``max_deviation_mm``), one
joint-margin chart per seam against arc length, and the process (a one-line summary
when speed and flow are constant, charts otherwise).

Lines drawn on a chart are real limits, labelled on the chart (the recipe's fit
tolerance, the check's required joint margin, the joint limit itself); y is fitted
to the data, and a tolerance far above the data is named in a note instead of
squashing the curve against the axis.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from gluekit.api import CheckReport, ScanState, ToolPath

from ._analysis import FloatArray, SeamDeviation
from ._joints import JointSeries, joint_series
from ._nominal import DesignSeam
from ._svg import Band, Chart, Series, render

_BEAD_ROLES = ("lead_in", "bead", "lead_out")
#: A tolerance above this many times the data's maximum is named, not drawn.
TOL_DRAW_FACTOR = 1.6
#: The same for a design seam's deviation: its limit matters even well above the data.
DESIGN_TOL_DRAW_FACTOR = 4.0
#: Joint margins above max(this, 1.5 × the largest per-pose smallest margin) are cut off.
MARGIN_CAP_DEG = 30.0
#: Speed or flow varying less than this fraction of its median counts as constant.
CONSTANT_REL = 0.01

__all__ = [
    "JointSeries",
    "design_deviation_charts",
    "deviation_charts",
    "joint_charts",
    "joint_margin_charts",
    "joint_series",
    "process_charts",
    "process_summary",
]


def _y_range(
    data_max: float, tol: float | None, factor: float = TOL_DRAW_FACTOR
) -> tuple[tuple[float, float], list[str]]:
    """(y0, y1) for data in [0, data_max] and whether the tolerance fits (else a note):
    it is drawn up to ``factor`` times the data's maximum."""
    top = max(data_max * 1.15, 1e-3)
    if tol is None or not math.isfinite(tol):
        return (0.0, top), []
    if tol <= factor * data_max:
        return (0.0, max(top, tol * 1.12)), []
    return (0.0, top), [f"tolerance {tol:g} mm lies above the chart (largest here {data_max:.3f})"]


def deviation_charts(
    devs: list[SeamDeviation],
    limit_mm: float | None,
    gaps_mm: dict[str, list] | None = None,
    titles: dict[str, str] | None = None,
) -> list[str]:
    """Per seam: max and RMS distance of the scan points from the fitted seam per bin
    along s (mm), the bridged gaps (``gaps_mm``: seam id → [[s0, s1], …]) shaded, the
    fit tolerance ``limit_mm`` drawn and labelled."""
    out = []
    for dev in devs:
        finite = dev.bin_max_mm[np.isfinite(dev.bin_max_mm)]
        (y0, y1), notes = _y_range(float(finite.max()) if finite.size else 0.0, limit_mm)
        bands = [
            Band(float(a), float(b), f"bridged gap, s = {a:.1f}–{b:.1f} mm", "gap")
            for a, b in (gaps_mm or {}).get(dev.seam_id) or []
        ]
        hl = [(float(limit_mm), f"fit tolerance {limit_mm:g} mm")] if limit_mm else []
        chart = Chart(
            title=(titles or {}).get(dev.seam_id, f"{dev.seam_id}: scan points' distance"),
            x_label="s along seam (mm)",
            y_label="distance (mm)",
            series=[
                Series(dev.bin_s_mm, dev.bin_max_mm, "max", "#d62728"),
                Series(dev.bin_s_mm, dev.bin_rms_mm, "RMS", "#1f77b4"),
            ],
            hlines=hl,
            bands=bands,
            y_range=(y0, y1),
            notes=notes,
            width=430,
            height=180,
        )
        out.append(render(chart))
    return out


def _uncovered(seam: DesignSeam) -> list[tuple[float, float]]:
    """[s0, s1] stretches of a design seam no found seam covers (half a station wide
    around a lone uncovered station)."""
    s, cov = seam.s_mm, seam.covered
    half = 0.5 * float(np.median(np.diff(s))) if len(s) > 1 else 0.5
    out, start = [], None
    for k in range(len(s) + 1):
        if k < len(s) and not cov[k]:
            start = k if start is None else start
        elif start is not None:
            out.append(
                (
                    max(float(s[start]) - half, float(s[0])),
                    min(float(s[k - 1]) + half, float(s[-1])),
                )
            )
            start = None
    return out


def design_deviation_charts(
    design: list[DesignSeam], max_deviation_mm: float | None
) -> tuple[list[str], list[str]]:
    """Per placed design seam with something found on it: the found seam's distance
    from its design place (mm) against arc length along the design seam (mm), the
    uncovered stretches shaded ("not found"), ``max_deviation_mm`` drawn when set.

    Returns (charts, ids of the design seams with nothing found on them: no chart).
    """
    charts, empty = [], []
    lim = max_deviation_mm if max_deviation_mm and math.isfinite(max_deviation_mm) else None
    for seam in design:
        order = np.argsort(seam.s_mm, kind="stable")
        s, d = seam.s_mm[order], seam.deviation_mm[order]
        if not np.isfinite(d).any():
            empty.append(seam.id)
            continue
        seam = DesignSeam(seam.id, seam.points[order], s, d, seam.verdict)
        (y0, y1), notes = _y_range(float(np.nanmax(d)), lim, DESIGN_TOL_DRAW_FACTOR)
        bands = [
            Band(a, b, f"not found, s = {a:.0f}–{b:.0f} mm", "uncovered")
            for a, b in _uncovered(seam)
        ]
        charts.append(
            render(
                Chart(
                    title=f"{seam.id}: found seam's distance from its design place",
                    x_label="s along the design seam (mm)",
                    y_label="deviation (mm)",
                    series=[Series(s, d, "deviation", "#9467bd")],
                    hlines=[(float(lim), f"max deviation {lim:g} mm")] if lim else [],
                    bands=bands,
                    y_range=(y0, y1),
                    notes=notes,
                    width=430,
                    height=180,
                    x_range=(float(s[0]), float(s[-1])),  # the whole design seam
                )
            )
        )
    return charts, empty


def _s_of(label: str, n: int, paths: dict[str, ToolPath]) -> tuple[FloatArray, str]:
    path = paths.get(label)
    if path is not None and len(path.s_mm) == n:
        return np.asarray(path.s_mm, dtype=float), "s along seam (mm)"
    return np.arange(n, dtype=float), "pose index"


def _failure_bands(check: CheckReport, seam_id: str, x: FloatArray, by_s: bool) -> list[Band]:
    half = 0.5 * float(np.median(np.diff(x))) if len(x) > 1 else 0.5
    out = []
    for f in check.failures:
        if f.seam_id != seam_id:
            continue
        if by_s and math.isfinite(f.s_start_mm) and math.isfinite(f.s_end_mm):
            a, b = f.s_start_mm, f.s_end_mm
        else:
            k = f.pose_index
            a = b = float(x[k]) if 0 <= k < len(x) else float("nan")
        if math.isfinite(a):
            label = f"{f.what} {f.quantity}".strip() + f", s = {a:.0f}–{b:.0f}"
            out.append(Band(a - half, b + half, label, "bad"))
    return out


def short_joint(name: str, j: int) -> str:
    """``J2`` for ``joint_2``, ``A2`` for ``joint_a2``; the name itself otherwise."""
    m = re.match(r"^joint_?([a-z]?)(\d+)$", name, re.IGNORECASE)
    if m:
        return (m.group(1).upper() or "J") + m.group(2)
    return name or f"J{j + 1}"


def _margin_chart(
    tr: JointSeries, limits: FloatArray, x: FloatArray, x_label: str, bands, margin_deg
) -> str:
    margin = np.minimum(tr.q_deg - limits[:, 0], limits[:, 1] - tr.q_deg)  # (M, J) deg
    worst = np.nanmin(margin, axis=1)
    finite = margin[np.isfinite(margin)]
    lo = min(0.0, float(finite.min())) if finite.size else 0.0
    cap = max(MARGIN_CAP_DEG, 1.5 * float(np.nanmax(worst))) if np.isfinite(worst).any() else 90.0
    hi = min(float(finite.max()) if finite.size else cap, cap)
    pad = 0.06 * max(hi - lo, 1.0)
    hl: list[tuple] = [(0.0, "joint limit", "hard")]
    if margin_deg:
        hl.append((float(margin_deg), f"required margin {margin_deg:g}°"))
    names = [
        short_joint(tr.names[j] if j < len(tr.names) else "", j) for j in range(margin.shape[1])
    ]
    j_worst = int(np.nanargmin(np.nanmin(margin, axis=0))) if finite.size else 0
    note = [f"closest: {names[j_worst]} at {np.nanmin(margin[:, j_worst]):.1f}° from its limit"]
    return render(
        Chart(
            f"{tr.label}: margin of each joint to its limit",
            x_label,
            "margin (deg)",
            [Series(x, margin[:, j], names[j]) for j in range(margin.shape[1])],
            hlines=hl,
            bands=bands,
            y_range=(lo - pad, hi + pad),
            notes=[*note, f"margins above {hi:.0f}° cut off"] if hi < finite.max() else note,
            width=430,
            height=190,
        )
    )


def joint_margin_charts(state: ScanState, margin_deg: dict[str, float] | None = None) -> list[str]:
    """One chart per seam and check with joint series: every joint's margin to its
    limit (deg) against arc length, failing stretches shaded, the required margin
    (``margin_deg``: check name → deg) and the limit drawn."""
    paths = {p.seam_id: p for p in state.paths_robot or state.paths_scan}
    out = []
    for check in state.checks:
        traj, limits = joint_series(check)
        if limits is None:
            continue
        for tr in traj:
            x, x_label = (
                (tr.x, tr.x_label)
                if tr.x_label.startswith("s ")
                else _s_of(tr.label, len(tr.q_deg), paths)
            )
            bands = _failure_bands(check, tr.label, x, x_label.startswith("s "))
            want = (margin_deg or {}).get(check.name)
            out.append(_margin_chart(tr, limits, x, x_label, bands, want))
    return out


def joint_charts(state: ScanState) -> list[str]:
    """One joint-margin chart per seam (``joint_margin_charts`` without a required margin)."""
    return joint_margin_charts(state)


def _bead(path: ToolPath) -> np.ndarray:
    sel = np.isin(np.asarray(path.roles), _BEAD_ROLES)
    return sel if sel.sum() >= 2 else np.ones(len(path.roles), dtype=bool)


def _constant(v: Any, sel: np.ndarray) -> float | None:
    """The value of ``v[sel]`` when it is constant (within ``CONSTANT_REL``), else None."""
    if v is None:
        return math.nan
    a = np.asarray(v, dtype=float)[sel]
    a = a[np.isfinite(a)]
    if a.size == 0:
        return math.nan
    med = float(np.median(a))
    return med if float(np.ptp(a)) <= CONSTANT_REL * max(abs(med), 1e-9) else None


def process_summary(paths: list[ToolPath]) -> tuple[list[dict[str, Any]], list[ToolPath]]:
    """Per seam with constant speed and flow: one summary row; the other paths apart.

    Row: seam, speed_mm_s, flow_ml_s, bead_radius_mm, gun_on_s_mm, gun_off_s_mm, bead_s.
    """
    rows, varying = [], []
    for path in paths:
        sel = _bead(path)
        speed, flow = _constant(path.speed_mm_s, sel), _constant(path.flow_ml_s, sel)
        # Flow follows speed on the bead's first segment: judge flow where the gun is on.
        on = sel & (np.asarray(path.flow_ml_s) > 0) if path.flow_ml_s is not None else sel
        flow = _constant(path.flow_ml_s, on) if on.sum() >= 2 else flow
        if speed is None or flow is None:
            varying.append(path)
            continue
        ons = [e.s_mm for e in path.gun_events if e.on]
        offs = [e.s_mm for e in path.gun_events if not e.on]
        s_bead = np.asarray(path.s_mm)[sel]
        length = float(s_bead.max() - s_bead.min()) if s_bead.size else math.nan
        rows.append(
            {
                "seam": path.seam_id,
                "speed_mm_s": speed,
                "flow_ml_s": flow,
                "bead_radius_mm": path.bead_radius_mm,
                "gun_on_s_mm": ons[0] if ons else math.nan,
                "gun_off_s_mm": offs[-1] if offs else math.nan,
                "bead_s": length / speed if speed and math.isfinite(speed) else math.nan,
            }
        )
    return rows, varying


def process_charts(paths: list[ToolPath]) -> list[str]:
    """Per seam: programmed speed (mm/s) and flow (ml/s) along s, gun events marked."""
    out = []
    for path in paths:
        sel = _bead(path)
        s = path.s_mm[sel]
        events = [(ev.s_mm, "gun on" if ev.on else "gun off") for ev in path.gun_events]
        for values, what, unit, colour in (
            (path.speed_mm_s, "TCP speed", "speed (mm/s)", "#1f77b4"),
            (path.flow_ml_s, "sealant flow", "flow (ml/s)", "#2ca02c"),
        ):
            if values is None:
                continue
            y = np.asarray(values, dtype=float)[sel]
            top = float(np.nanmax(y)) if np.isfinite(y).any() else 1.0
            out.append(
                render(
                    Chart(
                        f"{path.seam_id}: {what}",
                        "s along seam (mm)",
                        unit,
                        [Series(s, y, what, colour)],
                        vlines=events,
                        y_range=(0.0, max(top * 1.1, 1e-6)),
                        width=430,
                        height=170,
                    )
                )
            )
    return out
