"""The QA report's sections: a list of small functions, each turning the run into one
``Section`` (or None when it has nothing to show, so a failed scan's page carries no
empty tables).

Adding a section (the nominal layout below is one; bead inspection is next):

1. Write ``def my_part(rep: Report) -> Section | None`` here (its HTML builder in a
   module of its own, ``_my_part.py``, taking the result dict). Read only ``rep``:
   ``rep.result`` is result.json as on disk (``gluekit.result.ScanResult``), plus the
   run's state and what the page derived once (deviations, markers, failure rows).
   Return None when the result has nothing for it (e.g. ``result.get("bead")`` is
   missing): the page then has no empty heading and no navigation link for it.
2. Return ``Section(id, title, html, cls)``: ``id`` is the anchor and the navigation
   link (unique on the page, ``[a-z-]``); ``title`` the ``<h2>``; ``html`` the body,
   every text from the result through ``esc``; ``cls`` ``"newpage"`` to start a printed
   page, ``"appendix"`` for small print.
3. Put it into ``SECTIONS`` where it belongs on the page, top to bottom: what the QA
   engineer signs first (verdict, view, seams, design layout), then checks and
   programs, then plots, the traceability appendix last.
4. Test it on a hand-made result (``tests/plugins/reports/test_report_html.py``) and, when it
   holds a scan, that its reason shows in the verdict.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from gluekit.api import RunContext, ScanState, htmlkit

from ._analysis import FloatArray, SeamDeviation
from ._checks import checks_section
from ._html import esc, num, table
from ._nominal import DesignSeam, design_seams, nominal_section
from ._plots import (
    design_deviation_charts,
    deviation_charts,
    joint_margin_charts,
    process_charts,
    process_summary,
)
from ._scene import Markers, SceneOptions, build_view
from ._seams import seams_section
from ._style import view_legend
from ._trace import programs_section, trace_section
from ._verdict import verdict_html
from ._viewer import static_view

#: Colour tolerance of the seams when neither the report nor the recipe gives one, mm.
DEFAULT_COLOUR_TOL_MM = 0.25


@dataclass
class Report:
    """What the sections read: the run, and what the page computed from it once."""

    state: ScanState
    result: dict[str, Any]
    params: Any
    ctx: RunContext
    devs: list[SeamDeviation]
    markers: Markers
    failures: list[dict[str, Any]]
    checks: list[dict[str, Any]]
    scan_from_robot: FloatArray
    links: dict[str, str]

    @property
    def fit_tol_mm(self) -> float | None:
        """The recipe's fit tolerance (None when the result does not give it)."""
        tol = htmlkit.fit_tolerance_mm(self.result)
        return tol if math.isfinite(tol) else None

    @property
    def colour_tol_mm(self) -> float:
        """The seams' colour tolerance: the report's own, else the recipe's fit tolerance."""
        own = getattr(self.params, "deviation_scale_mm", None)
        return float(own or self.fit_tol_mm or DEFAULT_COLOUR_TOL_MM)

    @cached_property
    def design(self) -> list[DesignSeam]:
        """The result's design seams (``nominal``), read once for the view and the charts."""
        return design_seams(self.result)

    def seam_ok(self) -> dict[str, bool]:
        """Seam id → accepted and without failed check stretches."""
        bad = {str(f.get("seam_id")) for f in self.failures}
        return {
            str(s.get("id")): bool((s.get("acceptance") or {}).get("passed", True))
            and str(s.get("id")) not in bad
            for s in self.result.get("seams") or []
        }


@dataclass(frozen=True)
class Section:
    """One section: its anchor id, heading, HTML body and CSS class (``newpage``)."""

    id: str
    title: str
    html: str
    cls: str = ""


def verdict(rep: Report) -> Section:
    """Why the scan is released, held or failed, and what to do."""
    status = str(rep.result.get("status") or "unknown")
    title = {"released": "Verdict", "held": "Why it is held", "failed": "Why it failed"}
    return Section("verdict", title.get(status, "Verdict"), verdict_html(rep.result))


def view(rep: Report) -> Section | None:
    """The interactive 3-D view, its print snapshot and its legend."""
    p = rep.params
    if not p.show_3d:
        return Section("view", "3-D view", '<p class="muted">3-D view turned off</p>')
    cell = rep.result.get("cell") or {}
    opts = SceneOptions(
        max_points=p.max_points,
        cloud_colour=p.cloud_colour,
        point_size_mm=p.point_size_mm,
        triad_every=p.triad_every,
        triad_size_mm=p.triad_size_mm,
        deviation_scale_mm=rep.colour_tol_mm,
        gaps_mm={str(s.get("id")): s.get("gaps_mm") or [] for s in rep.result.get("seams") or []},
        seam_ok=rep.seam_ok(),
        robot_text=f"robot base ({cell.get('robot_description') or cell.get('robot') or '?'})",
        has_robot="robot_from_tracker" in (rep.ctx.calibration or {}),
    )
    scene = build_view(rep.state, rep.devs, rep.markers, rep.scan_from_robot, opts, rep.design)
    if scene is None:
        return None
    srcdoc = static_view(scene).replace("&", "&amp;").replace('"', "&quot;")
    body = (
        f'<iframe id="viewer" title="3-D view" style="height:{p.view_height_px}px" '
        f'srcdoc="{srcdoc}"></iframe>'
        '<img id="view-snapshot" alt="3-D view of the scan (snapshot)">'
        '<p id="snap-missing" class="muted">No 3-D snapshot: the browser could not draw the '
        "view (WebGL).</p>"
        + view_legend(
            scene.height_top_mm,
            rep.colour_tol_mm,
            scene.scale_mm,
            scene.drawn_points,
            scene.total_points,
            nominal="nominal" in scene.layers,
        )
    )
    return Section("view", "3-D view", body)


def seams(rep: Report) -> Section | None:
    """Per seam: PASS/FAIL per acceptance criterion, fit and process numbers."""
    html = seams_section(rep.result, rep.failures)
    return Section("seams", "Seams and their acceptance", html) if html else None


def nominal(rep: Report) -> Section | None:
    """The design layout: every design seam found, partly found, missing or off its place
    (only when the result has ``nominal``)."""
    html = nominal_section(rep.result)
    return Section("nominal", "Design layout", html) if html else None


def checks(rep: Report) -> Section | None:
    """The checks and every failed stretch."""
    html = checks_section(rep.checks, rep.failures)
    return Section("checks", "Checks", html) if html else None


def _fit_titles(result: dict) -> dict[str, str]:
    out = {}
    for s in result.get("seams") or []:
        crit = {c.get("name"): c for c in (s.get("acceptance") or {}).get("criteria") or []}
        fit = crit.get("fit_residual")
        word = "" if fit is None else (" — PASS" if fit.get("passed") else " — FAIL")
        out[str(s.get("id"))] = f"{s.get('id')}: distance of scan points from the seam{word}"
    return out


def _process_html(rep: Report) -> str:
    rows, varying = process_summary(rep.state.paths_robot or rep.state.paths_scan)
    out = ""
    if rows:
        cells = [
            [
                esc(r["seam"]),
                num(r["speed_mm_s"], 0),
                num(r["flow_ml_s"], 3),
                num(r["bead_radius_mm"], 2),
                num(r["gun_on_s_mm"], 1),
                num(r["gun_off_s_mm"], 1),
                num(r["bead_s"], 1),
            ]
            for r in rows
        ]
        heads = ["seam", "speed mm/s", "flow ml/s", "bead radius mm", "gun on at s mm"]
        heads += ["gun off at s mm", "bead time s"]
        out += '<p class="muted">Speed and flow are constant along these beads:</p>' + table(
            heads, cells, "proc mini"
        )
    charts = process_charts(varying)
    if charts:
        out += f'<div class="charts">{"".join(charts)}</div>'
    return out


def _design_html(rep: Report) -> str:
    """The deviation-along-seam charts of the design seams, and which have none."""
    nom = rep.result.get("nominal")
    if not isinstance(nom, dict):
        return ""
    lim = nom.get("max_deviation_mm")
    charts, empty = design_deviation_charts(
        rep.design, float(lim) if isinstance(lim, int | float) else None
    )
    out = f'<div class="charts" id="design-charts">{"".join(charts)}</div>' if charts else ""
    if empty:
        out += (
            '<p id="design-charts-none" class="ko">Nothing found on design seam(s) '
            f"{esc(', '.join(empty))}: no deviation to plot.</p>"
        )
    return out


def plots(rep: Report) -> Section | None:
    """Fit residual per seam, joint margins per seam, the process."""
    blocks = []
    gaps = {str(s.get("id")): s.get("gaps_mm") or [] for s in rep.result.get("seams") or []}
    fit = deviation_charts(rep.devs, rep.fit_tol_mm, gaps, _fit_titles(rep.result))
    if fit:
        blocks.append(("Fit along each seam", "".join(fit)))
    design = _design_html(rep)
    if design:
        blocks.append(("Found seams against the design, along each design seam", design))
    margins = {}
    for spec in ((rep.result.get("recipe") or {}).get("params") or {}).get("check") or []:
        if isinstance(spec, dict) and spec.get("joint_margin_deg") is not None:
            margins[str(spec.get("plugin"))] = float(spec["joint_margin_deg"])
    joints = joint_margin_charts(rep.state, margins)
    if joints:
        blocks.append(("Joint margins along each seam", "".join(joints)))
    proc = _process_html(rep)
    if proc:
        blocks.append(("Process", proc))
    if not blocks:
        return None
    html = "".join(
        f'<h3>{esc(t)}</h3><div class="charts">{b}</div>'
        if "<svg" in b and "<table" not in b
        else f"<h3>{esc(t)}</h3>{b}"
        for t, b in blocks
    )
    return Section("plots", "Plots", html, "newpage")


def programs(rep: Report) -> Section | None:
    """The program files (released or not for production) and the upload."""
    html = programs_section(rep.result, Path(rep.ctx.out_dir) if rep.ctx.out_dir else None)
    return Section("programs", "Programs", html) if html else None


def trace(rep: Report) -> Section:
    """The traceability appendix."""
    return Section("trace", "Traceability", trace_section(rep.result, rep.links), "appendix")


SectionFn = Callable[[Report], Section | None]
#: The page, top to bottom.
SECTIONS: list[SectionFn] = [verdict, view, seams, nominal, checks, programs, plots, trace]
