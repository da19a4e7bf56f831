"""``report.inspection_html``: the inspection page, ``inspection.html`` next to ``inspection.json``.

For the QA engineer the morning after: the verdict at the top (pass, rework or
failed, and why), the dispenser's flow correction when one is suggested, a link to
the plan's report; the after-scan in 3-D coloured by bead area deviation (legend in
mm² with the tolerance); skin and wall legs, area and offset along each seam with
their tolerance bands and the defect stretches shaded; the defects sorted by
severity with their arc lengths and positions; the rework programs and their gate;
registration, provenance, timings and messages. It also lists itself in the plan
folder's ``inspections.js``, so the plan's report links back here. Self-contained, opens from
``file://`` (the 3-D scene is recorded by meshcat into the page, as in ``qa_html``).

It reads inspections only (``extras["reads"]``: ``gluekit.inspection/1``), so
``gluekit.inspection`` runs it; in a plan's ``report:`` list it refuses to run.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from gluekit.api import (
    InputError,
    Params,
    Plugin,
    RunContext,
    ScanState,
    StageError,
    htmlkit,
    write_text,
)

from . import _page as pg
from ._inspection_scene import build as build_scene
from ._style import CSS, _gradient
from ._svg import Chart, Series, render

READS = "gluekit.inspection/1"
VERDICT_COLOURS = {"pass": "#1e8e3e", "rework": "#e37400", "failed": "#c5221f"}
KIND_RANK = {"gap": 0, "offset": 1, "thin": 2, "excess": 3}
UNITS = {"length_mm": "mm", "area_mm2": "mm²", "offset_mm": "mm"}


class InspectionHtmlParams(Params):
    """Options of the inspection page."""

    max_points: int = Field(
        200_000, ge=1_000, le=2_000_000, description="After-scan points drawn in 3-D."
    )
    point_size_mm: float = Field(1.2, gt=0.0, le=50.0, description="Drawn size of a point.")
    view_height_px: int = Field(560, ge=200, le=2000, description="Height of the 3-D view.")
    show_3d: bool = Field(True, description="Embed the 3-D view.")


def severity_key(d: dict[str, Any]) -> tuple[int, float]:
    """Sort key, most severe first: gap, offset, thin, excess; then how far past the limit
    times the length."""
    worst, limit = d.get("worst"), d.get("limit")
    past = 0.0
    if isinstance(worst, int | float) and isinstance(limit, int | float) and limit:
        past = abs(worst - limit) / abs(limit) if d["kind"] != "gap" else worst
    return KIND_RANK.get(d["kind"], 9), -past * float(d.get("length_mm") or 0.0)


def _status(res: dict[str, Any]) -> str:
    status = str(res.get("status", "unknown"))
    colour = VERDICT_COLOURS.get(status, "#5f6368")
    items = (
        "".join(f"<li>{pg.esc(r)}</li>" for r in res.get("reasons") or [])
        or "<li>every bead within its tolerances</li>"
    )
    flow = res.get("flow_correction") or {}
    note = ""
    if flow.get("suggest"):
        note = (
            f'<p id="flow-suggestion"><b>Dispenser:</b> {pg.esc(flow.get("note"))} '
            "(suggested; gluekit does not change the flow)</p>"
        )
    plan = res.get("plan") or {}
    link = (
        f'<a id="plan-report" href="{pg.href(plan["report"])}">the plan\'s report</a>'
        if plan.get("report")
        else '<span class="muted">the plan\'s report is not found</span>'
    )
    return (
        '<section id="status"><span class="badge" id="status-badge" '
        f'data-status="{pg.esc(status)}" '
        f'style="background:{colour}">{pg.esc(status.upper())}</span>'
        f'<ul class="reasons" id="reasons">{items}</ul>{note}<p>Plan: {link}</p></section>'
    )


def _legend(res: dict[str, Any], scale: float, drawn: int, total: int) -> str:
    from ._inspection_scene import DIVERGING, GAP_RGB, GREY_RGB

    lims = [s.get("limits") or {} for s in res.get("seams") or []]
    plans = [s.get("planned_area_mm2") for s in res.get("seams") or []]
    tol = ""
    if lims and lims[0].get("area_min_mm2") is not None and isinstance(plans[0], int | float):
        lo, hi = lims[0]["area_min_mm2"] - plans[0], lims[0].get("area_max_mm2", np.nan) - plans[0]
        tol = f" tolerance {pg.num(lo, 2)} … +{pg.num(hi, 2)} mm²"

    def dot(rgb: Any) -> str:
        r, g, b = (int(255 * c) for c in rgb)
        return f'<span class="dot" style="background:rgb({r},{g},{b})"></span>'

    return (
        '<div class="legend" id="legend">area − planned: '
        f"−{pg.num(scale, 2)} mm² "
        f'<span class="ramp" style="background:{_gradient(DIVERGING)}"></span> '
        f"+{pg.num(scale, 2)} mm²"
        f"{tol} {dot(GAP_RGB)}no bead {dot(GREY_RGB)}away from the seams / not seen"
        f" ({pg.num(drawn, 0)} of {pg.num(total, 0)} points drawn)."
        " Drag to orbit, scroll to zoom.</div>"
    )


def _view(state: ScanState, res: dict[str, Any], p: InspectionHtmlParams) -> str:
    if not p.show_3d:
        return '<p class="muted">3-D view turned off</p>'
    pts = state.cloud.points if state.cloud is not None else np.zeros((0, 3))
    planned = [s.get("planned_area_mm2") for s in res.get("seams") or []]
    finite = [float(a) for a in planned if isinstance(a, int | float)]
    scale = max(finite) if finite else 5.0
    normals = [c.skin_normals for c in state.curves if len(c.skin_normals)]
    hint = np.concatenate(normals).mean(axis=0) if normals else None
    scene = build_scene(pts, res, scale, p.max_points, p.point_size_mm, hint)
    if not scene:
        return '<p class="muted">nothing to draw</p>'
    srcdoc = scene.replace("&", "&amp;").replace('"', "&quot;")
    drawn = min(len(pts), p.max_points)
    return (
        f'<iframe id="viewer" title="3-D view" style="height:{p.view_height_px}px" '
        f'srcdoc="{srcdoc}"></iframe>' + _legend(res, scale, drawn, len(pts))
    )


def _median(values: list[Any]) -> float:
    arr = np.array([v for v in values if isinstance(v, int | float)], float)
    return float(np.median(arr)) if arr.size else float("nan")


def _verdict(v: Any) -> str:
    return f'<span class="{"ok" if v == "pass" else "ko"}">{pg.esc(v)}</span>'


def _seam_table(res: dict[str, Any]) -> str:
    rows, cls = [], []
    for s in res.get("seams") or []:
        st = s.get("stations") or {}
        obs = np.asarray(st.get("observed") or [], bool)
        rows.append(
            [
                pg.esc(s.get("id")),
                pg.esc(s.get("kind")),
                _verdict(s.get("verdict")),
                pg.num(st.get("s_mm", [0])[-1] if st.get("s_mm") else None, 1),
                pg.num(100.0 * obs.mean() if obs.size else None, 1),
                pg.num(_median(st.get("skin_leg_mm") or []), 2),
                pg.num(_median(st.get("wall_leg_mm") or []), 2),
                pg.num(s.get("measured_area_mm2"), 2),
                pg.num(s.get("planned_area_mm2"), 2),
                pg.num(s.get("flow_correction"), 3),
                pg.num(s.get("volume_ml"), 3),
                pg.num(s.get("planned_volume_ml"), 3),
                pg.esc(len(s.get("defects") or [])),
            ]
        )
        cls.append("" if s.get("verdict") == "pass" else "bad")
    if not rows:
        return '<p class="muted" id="seam-table">no seams inspected</p>'
    head = [
        "seam",
        "kind",
        "verdict",
        "length mm",
        "seen %",
        "skin leg mm",
        "wall leg mm",
        "area mm²",
        "planned mm²",
        "flow factor",
        "volume ml",
        "planned ml",
        "defects",
    ]
    return '<div id="seam-table">' + pg.table(head, rows, "seams", cls) + "</div>"


def _defect_table(res: dict[str, Any]) -> str:
    found = [
        {**d, "seam": s.get("id")} for s in res.get("seams") or [] for d in s.get("defects") or []
    ]
    if not found:
        return '<p class="muted" id="defect-table">no defects</p>'
    found.sort(key=severity_key)
    rows = []
    for d in found:
        unit = UNITS.get(str(d.get("worst_of")), "")
        robot = d.get("start_xyz_robot")
        rows.append(
            [
                pg.esc(d["seam"]),
                pg.esc(d["kind"]),
                pg.num(d["s0_mm"], 1),
                pg.num(d["s1_mm"], 1),
                pg.num(d["length_mm"], 1),
                f"{pg.num(d.get('worst'), 2)} {pg.esc(unit)}",
                f"{pg.num(d.get('limit'), 2)} {pg.esc(unit)}",
                pg.esc(d.get("rework")),
                pg.esc(", ".join(pg.num(v, 1) for v in d["start_xyz"])),
                pg.esc(", ".join(pg.num(v, 1) for v in robot)) if robot else "—",
            ]
        )
    head = [
        "seam",
        "kind",
        "s0 mm",
        "s1 mm",
        "length mm",
        "worst",
        "limit",
        "rework",
        "start xyz (scan)",
        "start xyz (robot)",
    ]
    return (
        '<div id="defect-table">' + pg.table(head, rows, "defects", ["bad"] * len(rows)) + "</div>"
    )


def _values(st: dict[str, Any], key: str) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in st.get(key) or []], float)


def _charts(res: dict[str, Any]) -> str:
    out = []
    for s in res.get("seams") or []:
        st = s.get("stations") or {}
        x = np.asarray(st.get("s_mm") or [], float)
        if x.size < 2:
            continue
        lim = s.get("limits") or {}
        bands = [(d["s0_mm"], d["s1_mm"]) for d in s.get("defects") or []]
        sid = str(s.get("id"))
        legs = Chart(f"{sid}: legs", "s mm", "mm", xbands=bands, width=440)
        legs.series = [
            Series(x, _values(st, "skin_leg_mm"), "skin leg"),
            Series(x, _values(st, "wall_leg_mm"), "wall leg"),
        ]
        legs.hlines = [(lim[k], k) for k in ("skin_leg_min_mm", "skin_leg_max_mm") if k in lim]
        area = Chart(f"{sid}: area", "s mm", "mm²", xbands=bands, width=440)
        area.series = [Series(x, _values(st, "area_mm2"), "area")]
        if isinstance(s.get("planned_area_mm2"), int | float):
            area.series.append(
                Series(x, np.full(x.size, s["planned_area_mm2"]), "planned", "#5f6368", dashed=True)
            )
        area.hlines = [(lim[k], k) for k in ("area_min_mm2", "area_max_mm2") if k in lim]
        off = Chart(f"{sid}: offset", "s mm", "mm", xbands=bands, width=440)
        off.series = [Series(x, _values(st, "offset_mm"), "offset")]
        off.hlines = [(lim["max_offset_mm"], "max_offset_mm")] if "max_offset_mm" in lim else []
        out.append(
            f'<div class="charts" data-seam="{pg.esc(sid)}">'
            + "".join(render(c) for c in (legs, area, off))
            + "</div>"
        )
    return "".join(out) or '<p class="muted">no stations</p>'


def _rework(res: dict[str, Any], base: Path | None) -> str:
    rw = res.get("rework")
    if not rw:
        return '<p class="muted">no rework program (nothing to add, or no cell)</p>'
    rows = [
        [
            pg.esc(s["program"]),
            pg.esc(s["seam_id"]),
            pg.num(s["s0_mm"], 1),
            pg.num(s["s1_mm"], 1),
            pg.esc(", ".join(s.get("kinds") or [])),
        ]
        for s in rw.get("stretches") or []
    ]
    why = pg.esc("; ".join(rw.get("reasons") or []))
    gate = f'<p id="rework-status">rework programs: <b>{pg.esc(rw.get("status"))}</b> {why}</p>'
    return (
        gate
        + pg.table(["program", "seam", "s0 mm", "s1 mm", "for"], rows, "rework")
        + pg.programs_section(res, base)
        + pg.checks_section(rw.get("checks") or [], [])
    )


def render_page(state: ScanState, p: InspectionHtmlParams, ctx: RunContext) -> str:
    """The whole inspection page as HTML text."""
    res = state.result or {}
    if res.get("schema") != READS:
        raise StageError(
            f"inspection_html reads inspection results ({READS}), not {res.get('schema')!r}"
        )
    after = Path(str((res.get("after_scan") or {}).get("path") or state.scan_path)).name
    flow = res.get("flow_correction") or {}
    sections = [
        ("view", "3-D view: area deviation", _view(state, res, p)),
        ("seams", "Seams", _seam_table(res)),
        ("defects", "Defects, most severe first", _defect_table(res)),
        ("plots", "Along each seam", _charts(res)),
        ("flow", "Dispenser feedback", pg.kv_table(flow) if flow else '<p class="muted">none</p>'),
        ("rework", "Rework", _rework(res, ctx.out_dir)),
        ("registration", "Registration", pg.kv_table(res.get("registration") or {})),
        (
            "provenance",
            "Plan, scans, recipe, cell, versions",
            pg.kv_table(
                {
                    k: res.get(k)
                    for k in (
                        "plan",
                        "after_scan",
                        "before_scan",
                        "recipe",
                        "cell",
                        "inspect",
                        "versions",
                    )
                }
            ),
        ),
        ("timings", "Timings", pg.kv_table(res.get("timings_s") or {})),
        ("messages", "Messages", pg.messages_section(res)),
    ]
    nav = " · ".join(f'<a href="#{sid}">{pg.esc(t)}</a>' for sid, t, _ in sections)
    body = "".join(
        f'<section id="{sid}"><h2>{pg.esc(t)}</h2>{h}</section>' for sid, t, h in sections
    )
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f"<title>Inspection {pg.esc(after)}: {pg.esc(res.get('status'))}</title>"
        f"<style>{CSS}</style></head><body><header><h1>Bead inspection: {pg.esc(after)}</h1>"
        f'<p class="muted">scan {pg.esc(res.get("scan_id"))}</p>{_status(res)}'
        f"<nav>{nav}</nav></header>"
        f"<main>{body}</main></body></html>"
    )


def link_from_plan(res: dict[str, Any], page: Path, ctx: RunContext) -> None:
    """Add this page to its plan folder's ``inspections.js`` so that the plan's report
    links here (``gluekit.htmlkit.record_inspection``); a warning when it cannot."""
    plan = (res.get("plan") or {}).get("path")
    if not plan:
        return
    folder = Path(str(plan)).parent
    defects = sum(len(s.get("defects") or []) for s in res.get("seams") or [])
    entry = {
        "status": res.get("status"),
        "after_scan": Path(str((res.get("after_scan") or {}).get("path") or "")).name,
        "inspected_utc": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "defects": defects,
        "plan_sha256": (res.get("plan") or {}).get("sha256"),
    }
    try:
        htmlkit.record_inspection(folder, page, entry)
    except OSError as err:
        ctx.warn(
            f"inspection_html: the plan's report will not link to this page: cannot write "
            f"{folder / htmlkit.INSPECTIONS_JS}: {err.strerror or err}"
        )


def run(state: ScanState, params: InspectionHtmlParams, ctx: RunContext) -> list[str]:
    """Write ``inspection.html`` into ``ctx.out_dir`` and list it in the plan folder's
    ``inspections.js``; return ``["inspection.html"]``."""
    if ctx.out_dir is None:
        raise InputError(f"inspection_html: no output folder for {state.scan_path!s}")
    page = Path(ctx.out_dir) / "inspection.html"
    write_text(page, render_page(state, params, ctx))
    link_from_plan(state.result or {}, page, ctx)
    return ["inspection.html"]


plugin = Plugin(
    kind="report",
    name="inspection_html",
    summary="Inspection page: verdict, after-scan by area deviation in 3-D, legs, defects.",
    params=InspectionHtmlParams,
    run=run,
    example={"max_points": 50_000},
    needs=("meshcat",),
    extras={"reads": READS},
)
