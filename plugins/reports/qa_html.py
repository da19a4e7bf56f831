"""``report.qa_html``: one self-contained HTML page per scan for the QA engineer.

The page answers at a glance: released, held or failed and why; per seam the
fit, coverage and process numbers; checks with their worst margins;
calibration, provenance and stage timings; inline SVG plots; and an
interactive meshcat 3-D view of the downsampled cloud, the seams coloured by
deviation, tool frames, gun events and failed poses. It opens from
``file://`` with no network and no server: the meshcat scene is recorded in
memory and replayed by meshcat's bundled viewer, inlined in an iframe
``srcdoc``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field

from gluekit.api import InputError, Params, Plugin, RunContext, ScanState, write_text

from . import _page as pg
from ._analysis import scan_from_robot
from ._events import compute_deviations, failures_from_result, place_markers
from ._plots import deviation_charts, joint_charts, process_charts
from ._scene import SceneOptions, build_scene
from ._style import CSS, legend_html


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
    deviation_scale_mm: float = Field(
        0.5, gt=0.0, le=50.0, description="Seam deviation drawn fully red (green at 0)."
    )
    deviation_bin_mm: float = Field(
        5.0, gt=0.0, le=500.0, description="Bin length along the seam for the deviation profile."
    )
    view_height_px: int = Field(
        560, ge=200, le=2000, description="Height of the embedded 3-D view."
    )
    show_3d: bool = Field(True, description="Embed the 3-D view (turn off for very small reports).")


def _checks(state: ScanState) -> tuple[list[dict], list[dict] | None]:
    """Checks as dicts (name, passed, metrics) from the CheckReports or result.json."""
    if state.checks:
        return [
            {"name": c.name, "passed": c.passed, "metrics": dict(c.metrics)} for c in state.checks
        ], None
    res = [c for c in state.result.get("checks") or [] if isinstance(c, dict)]
    return res, failures_from_result(state.result)


def _plots_html(state: ScanState, devs, params: QaHtmlParams) -> str:
    blocks = [
        ("Deviation along each seam", deviation_charts(devs, params.deviation_scale_mm)),
        ("Speed and flow along the path", process_charts(state.paths_robot or state.paths_scan)),
        ("Joint positions against limits", joint_charts(state)),
    ]
    out = []
    for title, charts in blocks:
        body = "".join(charts) if charts else '<p class="muted">no data</p>'
        out.append(
            f"<details open><summary>{pg.esc(title)}</summary>"
            f'<div class="charts">{body}</div></details>'
        )
    return "".join(out)


def _view_html(state: ScanState, devs, markers, ctx: RunContext, params: QaHtmlParams) -> str:
    if not params.show_3d:
        return '<p class="muted">3-D view turned off</p>'
    opts = SceneOptions(
        max_points=params.max_points,
        cloud_colour=params.cloud_colour,
        point_size_mm=params.point_size_mm,
        triad_every=params.triad_every,
        triad_size_mm=params.triad_size_mm,
        deviation_scale_mm=params.deviation_scale_mm,
    )
    scene = build_scene(state, devs, markers, scan_from_robot(ctx.calibration), opts)
    if not scene:
        return '<p class="muted">nothing to draw: no cloud and no seams</p>'
    n_pts = min(len(state.cloud), params.max_points) if state.cloud is not None else 0
    srcdoc = scene.replace("&", "&amp;").replace('"', "&quot;")
    return (
        f'<iframe id="viewer" title="3-D view" style="height:{params.view_height_px}px" '
        f'srcdoc="{srcdoc}"></iframe>'
        + legend_html(
            params.deviation_scale_mm, n_pts, len(state.cloud) if state.cloud is not None else 0
        )
    )


def render_report(state: ScanState, params: QaHtmlParams, ctx: RunContext) -> str:
    """The whole report page as HTML text."""
    result = state.result or {}
    devs = compute_deviations(state, params.deviation_bin_mm)
    markers, failures = place_markers(state, scan_from_robot(ctx.calibration))
    checks, result_failures = _checks(state)
    failures = failures if state.checks else (result_failures or [])
    dev_max = {
        d.seam_id: float(np.nanmax(d.bin_max_mm)) for d in devs if np.isfinite(d.bin_max_mm).any()
    }
    calib: dict[str, Any] = result.get("calibration") or ctx.calibration.get("meta") or {}
    scan_name = Path(str((result.get("scan") or {}).get("path") or state.scan_path)).name
    sections = [
        ("view", "3-D view", _view_html(state, devs, markers, ctx, params)),
        ("seams", "Seams", pg.seam_table(result, failures, dev_max)),
        ("checks", "Checks", pg.checks_section(checks, failures)),
        ("plots", "Plots", _plots_html(state, devs, params)),
        ("programs", "Programs", pg.programs_section(result, ctx.out_dir)),
        ("calibration", "Calibration", pg.kv_table(calib)),
        ("provenance", "Recipe, cell, inputs and versions", pg.provenance_section(result)),
        ("timings", "Stage timings", pg.timings_section(result)),
        ("messages", "Messages", pg.messages_section(result)),
    ]
    nav = " · ".join(f'<a href="#{sid}">{pg.esc(title)}</a>' for sid, title, _ in sections)
    body = "".join(
        f'<section id="{sid}"><h2>{pg.esc(t)}</h2>{html}</section>' for sid, t, html in sections
    )
    recipe = (result.get("recipe") or {}).get("name", "")
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f"<title>QA {pg.esc(scan_name)}: {pg.esc(result.get('status', 'unknown'))}</title>"
        f"<style>{CSS}</style></head><body>"
        f"<header><h1>QA report: {pg.esc(scan_name)}</h1>"
        f'<p class="muted">recipe {pg.esc(recipe)}</p>'
        f"{pg.status_section(result, failures, checks)}<nav>{nav}</nav></header>"
        f"<main>{body}</main></body></html>"
    )


def run(state: ScanState, params: QaHtmlParams, ctx: RunContext) -> list[str]:
    """Write ``report.html`` into ``ctx.out_dir``; return ``["report.html"]``."""
    if ctx.out_dir is None:
        raise InputError(f"qa_html: no output folder for scan {state.scan_path!s}")
    html = render_report(state, params, ctx)
    write_text(Path(ctx.out_dir) / "report.html", html)
    return ["report.html"]


plugin = Plugin(
    kind="report",
    name="qa_html",
    summary="Self-contained HTML QA report with a meshcat 3-D view, tables and SVG plots.",
    params=QaHtmlParams,
    run=run,
    example={"max_points": 50_000, "deviation_scale_mm": 0.5},
    needs=("meshcat",),
)
