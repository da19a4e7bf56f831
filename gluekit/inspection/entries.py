"""inspection.json's sections from an ``Inspection`` (``gluekit.inspection.result`` models).

Dispenser feedback (``flow``): the bead section measured against the process
stage's planned πr², as a flow correction factor = planned / measured: per seam the
median section of its present stations outside gap and offset defects; per scan the
seams' medians weighted by their station counts (a median over all seams together
would jump between seams of different sections). It is a suggestion for the process
engineer (``suggest`` when it is further from 1 than ``FLOW_TOLERANCE``); gluekit never
applies it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from gluekit.geometry.transforms import apply_transform
from gluekit.inspection.result import (
    DefectEntry,
    FlowCorrection,
    RegistrationInfo,
    SeamInspectionEntry,
    Stations,
)
from gluekit.result import clean
from gluekit.types import Defect, Inspection, Registration, SeamInspection

#: A flow factor this far from 1 is suggested on the page.
FLOW_TOLERANCE = 0.05
#: Defects whose stations do not count as a measure of the flow.
NOT_FLOW = ("gap", "offset")


def registration_entry(reg: Registration, limit_mm: float | None) -> RegistrationInfo:
    """The ``registration`` section."""
    return RegistrationInfo(
        moved=reg.moved,
        rms_mm=clean(reg.rms_mm) if np.isfinite(reg.rms_mm) else -1.0,
        overlap=float(np.clip(reg.overlap, 0.0, 1.0)),
        reference=reg.reference,  # type: ignore[arg-type]
        points=reg.points,
        limit_mm=limit_mm,
        plan_from_after=reg.plan_from_after.tolist(),
    )


def _flow_mask(seam: SeamInspection) -> NDArray[np.bool_]:
    """Present stations outside gap and offset stretches."""
    st = seam.stations
    keep = st.present.copy()
    for d in seam.defects:
        if d.kind in NOT_FLOW:
            keep &= ~((st.s_mm >= d.s0_mm) & (st.s_mm <= d.s1_mm))
    return keep


def _median_area(seam: SeamInspection) -> tuple[float, int]:
    keep = _flow_mask(seam)
    if not keep.any():
        return float("nan"), 0
    return float(np.median(seam.stations.area_mm2[keep])), int(keep.sum())


def _defect(d: Defect, robot_from_scan: NDArray[np.float64] | None) -> DefectEntry:
    robot = None
    if robot_from_scan is not None:
        robot = apply_transform(robot_from_scan, np.stack([d.start_xyz, d.end_xyz]))
    return DefectEntry(
        kind=d.kind,
        s0_mm=round(d.s0_mm, 3),
        s1_mm=round(d.s1_mm, 3),
        length_mm=round(d.length_mm, 3),
        start_xyz=np.round(d.start_xyz, 4).tolist(),
        end_xyz=np.round(d.end_xyz, 4).tolist(),
        start_xyz_robot=None if robot is None else np.round(robot[0], 4).tolist(),
        end_xyz_robot=None if robot is None else np.round(robot[1], 4).tolist(),
        worst=clean(round(d.worst, 4)),
        worst_of=d.worst_of,
        limit=clean(d.limit),
        rework="manual" if d.kind == "excess" else "program",
    )


def _values(a: NDArray[np.float64]) -> list[float | None]:
    """Rounded to 0.1 µm, NaN and inf as None (``clean``, on the whole array at once)."""
    out = np.round(np.asarray(a, dtype=float), 4).astype(object)
    out[~np.isfinite(np.asarray(a, dtype=float))] = None
    return out.tolist()


def seam_entry(
    seam: SeamInspection, kind: str, robot_from_scan: NDArray[np.float64] | None
) -> SeamInspectionEntry:
    """One seam's section of inspection.json."""
    st = seam.stations
    measured, _ = _median_area(seam)
    planned = seam.planned_area_mm2
    factor = planned / measured if np.isfinite(planned) and measured > 0 else float("nan")
    return SeamInspectionEntry(
        id=seam.seam_id,
        kind=kind,
        verdict=seam.verdict,
        stations=Stations(
            s_mm=np.round(st.s_mm, 4).tolist(),
            xyz=np.round(st.xyz, 4).tolist(),
            observed=st.observed.tolist(),
            present=st.present.tolist(),
            skin_leg_mm=_values(st.skin_leg_mm),
            wall_leg_mm=_values(st.wall_leg_mm),
            area_mm2=_values(st.area_mm2),
            offset_mm=_values(st.offset_mm),
            throat_mm=_values(st.throat_mm),
        ),
        volume_ml=clean(seam.volume_ml),
        planned_volume_ml=clean(seam.planned_volume_ml),
        planned_area_mm2=clean(planned),
        measured_area_mm2=clean(measured),
        flow_correction=clean(factor),
        limits={k: float(v) for k, v in seam.limits.items()},
        unseen_mm=np.round(seam.unseen_mm, 3).tolist(),
        defects=[_defect(d, robot_from_scan) for d in seam.defects],
    )


def flow(seams: tuple[SeamInspection, ...], cell: str | None) -> FlowCorrection:
    """The per-scan flow correction (see the module docstring)."""
    planned, measured, n = 0.0, 0.0, 0
    for seam in seams:
        area, count = _median_area(seam)
        if count and np.isfinite(seam.planned_area_mm2):
            planned += seam.planned_area_mm2 * count
            measured += area * count
            n += count
    plan = planned / n if n else float("nan")
    got = measured / n if n else float("nan")
    factor = plan / got if n and got > 0 else float("nan")
    suggest = bool(np.isfinite(factor) and abs(factor - 1.0) > FLOW_TOLERANCE)
    if not np.isfinite(factor):
        note = "no planned section (process stage) or no bead measured: no correction"
    elif suggest:
        note = (
            f"beads are {100.0 / factor:.0f} % of the planned section: multiply the flow "
            f"(or bead_radius_mm²) by {factor:.3f}{f' for cell {cell}' if cell else ''}"
        )
    else:
        note = f"beads are {100.0 / factor:.0f} % of the planned section: within ±5 %"
    return FlowCorrection(
        cell=cell,
        planned_area_mm2=clean(plan),
        measured_area_mm2=clean(got),
        stations=n,
        factor=clean(factor),
        suggest=suggest,
        tolerance=FLOW_TOLERANCE,
        note=note,
    )


def defect_summary(seams: tuple[SeamInspection, ...]) -> list[str]:
    """One reason line per seam to rework: its defects by kind and stretch."""
    out = []
    for seam in seams:
        if not seam.defects:
            continue
        parts = [f"{d.kind} {d.s0_mm:.0f}–{d.s1_mm:.0f} mm" for d in seam.defects]
        out.append(f"seam {seam.seam_id}: {', '.join(parts)}")
    return out


def robot_from_scan(calibration: dict[str, Any]) -> NDArray[np.float64] | None:
    """The cell's ``robot_from_tracker`` (the scan frame is the tracker's), if calibrated."""
    t = calibration.get("robot_from_tracker")
    return None if t is None else np.asarray(t, dtype=float)


def found_fields(
    found: Inspection | None,
    kinds: dict[str, str],
    robot: NDArray[np.float64] | None,
    cell: str | None,
    limit_mm: float | None,
) -> dict[str, Any]:
    """inspection.json's ``registration``, ``seams`` and ``flow_correction``."""
    if found is None:
        return {"registration": None, "seams": [], "flow_correction": None}
    return {
        "registration": registration_entry(found.registration, limit_mm),
        "seams": [seam_entry(s, kinds.get(s.seam_id, ""), robot) for s in found.seams],
        "flow_correction": flow(found.seams, cell),
    }
