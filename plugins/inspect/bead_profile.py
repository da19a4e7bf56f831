"""Inspect plugin ``bead_profile``: every planned bead measured on the after-scan.

1. Registration (``_register``): the after-scan against the plan's scan (ICP when it
   moved) or, without one, against the plan's fitted faces; the inspection stops
   with a clear message above the limit or when the after-scan is of another panel.
2. Stations ≤ ``step_mm`` apart along each planned curve, and both scans cropped once to
   the bands around them, each point at its nearest station (``_bands``); then per seam,
   at each station, the cross-section plane (``_stations``), the after-scan's and the
   bare surfaces' profiles seen from a view point in the air (``_profile``), and the
   bead's legs, area, offset and throat (``_measure``).
3. Defects and the verdict from the tolerances (``_defects``): area limits default
   to ``area_min_ratio`` / ``area_max_ratio`` of the process stage's planned section
   (πr²); legs are judged only when limits are set.

All coordinates are in the plan's frame (the before-scan's tracker frame); a moved
after-scan is brought into it first. The crop's chunks and the seams run on a thread
per core (numpy and scipy's tree release the GIL); ``timings_s`` holds each step's wall
time (``benchmarks/inspection.py --speed``: where the time goes).
"""

from __future__ import annotations

import time
from concurrent.futures import Executor, ThreadPoolExecutor
from contextlib import nullcontext
from typing import Literal

import numpy as np
from gluekit_plugins.inspect import _defects, _register
from gluekit_plugins.inspect._bands import Bands
from gluekit_plugins.inspect._measure import Measured, Settings
from gluekit_plugins.inspect._seam import grid_of, measure_seam
from gluekit_plugins.inspect._stations import Assigned, Sections, sections
from pydantic import Field

from gluekit.api import (
    BeadStations,
    Cloud,
    Inspection,
    InspectionJob,
    Params,
    Plugin,
    Registration,
    RunContext,
    SeamInspection,
    StageError,
    apply_transform,
    usable_cores,
)

#: A station is seen when the after-scan covers half of its section this near the corner.
OBSERVE_MM = 3.0


class BeadProfileParams(Params):
    """Tolerances and measurement settings of the bead inspection."""

    area_min_mm2: float | None = Field(
        None, gt=0, le=1000, description="Least bead section (None: area_min_ratio × planned)."
    )
    area_max_mm2: float | None = Field(
        None, gt=0, le=1000, description="Largest bead section (None: area_max_ratio × planned)."
    )
    area_min_ratio: float = Field(
        0.7, gt=0, le=1, description="Least section as a fraction of the planned πr²."
    )
    area_max_ratio: float = Field(
        1.6, ge=1, le=10, description="Largest section as a multiple of the planned πr²."
    )
    skin_leg_min_mm: float | None = Field(
        None, ge=0, le=100, description="Least skin leg (None: not judged)."
    )
    skin_leg_max_mm: float | None = Field(
        None, gt=0, le=100, description="Largest skin leg (None: not judged)."
    )
    max_offset_mm: float = Field(
        0.5, ge=0, le=50, description="Largest distance of the bead's near toe from the corner."
    )
    max_gap_mm: float = Field(0.0, ge=0, le=1000, description="Longest stretch without bead.")
    min_defect_mm: float = Field(
        2.0, ge=0, le=1000, description="Shortest thin, excess or offset stretch reported."
    )
    merge_mm: float = Field(
        2.0, ge=0, le=100, description="Stretches of one kind closer than this are one."
    )
    overlap_mm: float = Field(
        10.0, ge=0, le=500, description="Rework: each stretch extended by this at both ends."
    )
    registration_limit_mm: float = Field(
        0.1, gt=0, le=10, description="Largest registration residual (RMS) to inspect."
    )
    move_tolerance_mm: float = Field(
        0.04, gt=0, le=10, description="Residual above which the after-scan is moved by ICP."
    )
    min_overlap: float = Field(
        0.9, gt=0, le=1, description="Least fraction of after-scan points on the reference."
    )
    bare_surface: Literal["auto", "faces"] = Field(
        "auto", description="Bare surface: the plan's scan when there is one, or its faces."
    )
    step_mm: float = Field(1.0, gt=0.05, le=1.0, description="Largest spacing of stations.")
    view_mm: float = Field(
        10.0, gt=2, le=100, description="Section view point's distance from the corner."
    )
    window_mm: float = Field(
        12.0, gt=2, le=100, description="Section extent along each face from the corner."
    )
    bin_mm: float = Field(0.25, gt=0.01, le=5, description="Profile bin size at the corner.")
    band_mm: float = Field(
        0.15, gt=0, le=5, description="Points further than this from a bin's median are left out."
    )
    low_mm: float = Field(
        0.05, gt=0, le=5, description="Thickness above which a bin counts as bead."
    )
    min_thickness_mm: float = Field(
        0.2, gt=0, le=20, description="A bead is at least this thick somewhere."
    )
    min_width_mm: float = Field(1.0, gt=0, le=50, description="A bead is at least this wide.")
    present_area_mm2: float = Field(
        0.5, gt=0, le=100, description="Section below which there is no bead."
    )
    max_hole_mm: float = Field(
        3.0, ge=0, le=20, description="Holes in a section's data up to this are interpolated."
    )
    fit_mm: float = Field(
        1.0, gt=0, le=10, description="Length of the bead's edge fitted to find a toe."
    )
    bead_zone_mm: float = Field(
        12.0, gt=0, le=200, description="Registration ignores points this close to a corner."
    )
    max_unseen_mm: float = Field(
        5.0, ge=0, le=1000, description="Longest stretch the after-scan may miss."
    )
    end_margin_mm: float = Field(
        1.0, ge=0, le=100, description="Seam ends not judged (half-covered sections)."
    )


def _settings(p: BeadProfileParams) -> Settings:
    return Settings(
        p.low_mm,
        p.min_thickness_mm,
        p.min_width_mm,
        p.present_area_mm2,
        p.fit_mm,
        OBSERVE_MM,
        min(p.window_mm, 6.0),
    )


def _tolerances(p: BeadProfileParams) -> _register.Tolerances:
    return _register.Tolerances(
        p.registration_limit_mm, p.move_tolerance_mm, p.min_overlap, p.bead_zone_mm
    )


def _limits(p: BeadProfileParams, planned_area: float) -> _defects.Limits:
    known = np.isfinite(planned_area)
    lo = p.area_min_mm2 or (p.area_min_ratio * planned_area if known else None)
    hi = p.area_max_mm2 or (p.area_max_ratio * planned_area if known else None)
    return _defects.Limits(
        lo,
        hi,
        p.skin_leg_min_mm,
        p.skin_leg_max_mm,
        p.max_offset_mm,
        p.max_gap_mm,
        p.min_defect_mm,
        p.merge_mm,
        p.end_margin_mm,
    )


def _seam(
    sec: Sections, m: Measured, job: InspectionJob, p: BeadProfileParams
) -> tuple[SeamInspection, list[tuple[float, float]]]:
    planned = job.planned_area_mm2.get(sec.seam_id, float("nan"))
    lim = _limits(p, planned)
    values = {
        "skin_leg_mm": m.skin_leg_mm,
        "wall_leg_mm": m.wall_leg_mm,
        "area_mm2": m.area_mm2,
        "offset_mm": m.offset_mm,
    }
    stations = BeadStations(
        sec.s, sec.corner, m.observed, m.present, throat_mm=m.throat_mm, **values
    )
    defects = _defects.find_defects(
        sec.seam_id, sec.s, sec.corner, values, m.observed, m.present, lim
    )
    holes = _defects.unseen(m.observed, sec.s, p.max_unseen_mm)
    seam = SeamInspection(
        seam_id=sec.seam_id,
        stations=stations,
        defects=tuple(defects),
        verdict="rework" if defects else "pass",
        volume_ml=_defects.volume_ml(sec.s, m.area_mm2, m.observed),
        planned_area_mm2=planned,
        planned_volume_ml=job.planned_volume_ml.get(sec.seam_id, float("nan")),
        unseen_mm=np.array(holes).reshape(-1, 2),
        limits=lim.as_dict(),
    )
    return seam, holes


def run(job: InspectionJob, params: BeadProfileParams, ctx: RunContext) -> Inspection:
    """Register, measure and judge every planned seam of ``job`` (see the module docstring)."""
    label = str(ctx.scan_path) if ctx.scan_path else "after-scan"
    if not job.curves:
        raise StageError(f"{label}: the plan has no seams to inspect")
    n = usable_cores()
    with ThreadPoolExecutor(n) if n > 1 else nullcontext() as pool:
        return _run(job, params, ctx, label, pool)


def _run(
    job: InspectionJob,
    params: BeadProfileParams,
    ctx: RunContext,
    label: str,
    pool: Executor | None,
) -> Inspection:
    """The steps, each timed (wall, s): register, crop, measure, judge."""
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    secs = [sections(c, params.step_mm, params.view_mm) for c in job.curves]
    before = job.before if params.bare_surface == "auto" else None
    after, reg = _register_after(job.after, before, secs, params, ctx, label)
    times["register"] = time.perf_counter() - t0
    t = time.perf_counter()
    a_after, a_before = _crop(secs, after, before, params, pool)
    times["crop"] = time.perf_counter() - t
    t = time.perf_counter()
    measured = _measure_seams(secs, a_after, a_before, params, pool)
    times["measure"] = time.perf_counter() - t
    t = time.perf_counter()
    if reg is None:
        bare = np.concatenate([m.bare_mm for m in measured])
        reg = _register.register_to_faces(bare, _tolerances(params), label)
    seams, reasons = _judge(secs, measured, job, params)
    times["judge"] = time.perf_counter() - t
    times["total"] = time.perf_counter() - t0
    return Inspection(reg, tuple(seams), tuple(reasons), params.overlap_mm, times)


def _register_after(
    after: Cloud,
    before: Cloud | None,
    secs: list[Sections],
    params: BeadProfileParams,
    ctx: RunContext,
    label: str,
) -> tuple[Cloud, Registration | None]:
    """The after-scan in the plan's frame and its registration on the plan's scan (None
    without one: judged on the faces after the measurement)."""
    if before is None:
        return after, None
    corners = np.concatenate([s.corner for s in secs])
    reg = _register.register_to_before(after, before, corners, _tolerances(params), label)
    if reg.moved:
        after = Cloud(apply_transform(reg.plan_from_after, after.points), frame="scan")
        ctx.info(f"the after-scan moved: refined onto the plan's scan, rms {reg.rms_mm:.3f} mm")
    return after, reg


def _crop(
    secs: list[Sections],
    after: Cloud,
    before: Cloud | None,
    params: BeadProfileParams,
    pool: Executor | None,
) -> tuple[list[Assigned], list[Assigned | None]]:
    """Both scans cropped to the seams' bands, each point at its nearest station."""
    bands = Bands.around(secs, params.window_mm + 1.0)  # every point a section's window can hold
    a_after = bands.crop(after.points, pool)
    a_before = bands.crop(before.points, pool) if before is not None else [None] * len(secs)
    return a_after, list(a_before)


def _measure_seams(
    secs: list[Sections],
    a_after: list[Assigned],
    a_before: list[Assigned | None],
    params: BeadProfileParams,
    pool: Executor | None,
) -> list[Measured]:
    """Every seam measured (one task per seam on the pool's threads)."""

    def one(k: int) -> Measured:
        sec = secs[k]
        grid = grid_of(sec, params.window_mm, params.bin_mm)
        return measure_seam(
            sec,
            a_after[k],
            a_before[k],
            grid,
            _settings(params),
            params.band_mm,
            params.bin_mm,
            params.max_hole_mm,
        )

    ks = range(len(secs))
    return list(pool.map(one, ks) if pool else map(one, ks))


def _judge(
    secs: list[Sections], measured: list[Measured], job: InspectionJob, p: BeadProfileParams
) -> tuple[list[SeamInspection], list[str]]:
    """Defects and verdicts per seam, and the stretches to rescan."""
    seams, reasons = [], []
    for sec, m in zip(secs, measured, strict=True):
        seam, holes = _seam(sec, m, job, p)
        seams.append(seam)
        reasons += [
            f"seam {sec.seam_id}: the after-scan misses {s1 - s0:.1f} mm at s = {s0:.1f}–"
            f"{s1:.1f} mm (more than inspect.max_unseen_mm {p.max_unseen_mm} mm): rescan"
            for s0, s1 in holes
        ]
    return seams, reasons


plugin = Plugin(
    kind="inspect",
    name="bead_profile",
    summary="Bead legs, area, offset and gaps every ≤ 1 mm along each planned seam; defects.",
    params=BeadProfileParams,
    run=run,
    example={"max_offset_mm": 0.5, "area_min_ratio": 0.7, "overlap_mm": 10.0},
    needs=("open3d",),
)
