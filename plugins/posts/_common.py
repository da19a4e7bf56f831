"""Helpers shared by the FANUC, KUKA and ABB posts (private to ``posts``)."""

from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from gluekit.api import (
    RunContext,
    StageError,
    ToolPath,
    abb_quaternion_from_rotation,
    fanuc_wpr_deg_from_rotation,
    kuka_abc_deg_from_rotation,
    rotation_from_abb_quaternion,
    rotation_from_fanuc_wpr_deg,
    rotation_from_kuka_abc_deg,
)

__all__ = [
    "Trigger",
    "abb_quaternion_from_rotation",
    "check_paths",
    "fanuc_wpr_deg_from_rotation",
    "kuka_abc_deg_from_rotation",
    "listing_time",
    "program_stem",
    "rotation_from_abb_quaternion",
    "rotation_from_fanuc_wpr_deg",
    "rotation_from_kuka_abc_deg",
    "sanitize_name",
    "triggers",
    "user_frame",
]


def sanitize_name(
    stem: str,
    *,
    max_chars: int,
    prefix: str = "",
    upper: bool = True,
    reserved: frozenset[str] = frozenset(),
    fallback: str = "GLUEKIT",
) -> str:
    """A controller-safe program name from ``prefix + stem``.

    Letters, digits and ``_`` only (others become ``_``, runs collapse), starts
    with a letter (``P`` is prepended otherwise), at most ``max_chars`` long,
    not one of ``reserved`` (a ``_P`` suffix is added, within the length).
    """
    name = re.sub(r"[^A-Za-z0-9_]+", "_", prefix + stem)
    name = re.sub(r"_+", "_", name).strip("_") or fallback
    name = name.upper() if upper else name
    if not name[0].isalpha():
        name = ("P" if upper else "p") + name
    name = name[:max_chars].rstrip("_") or fallback[:max_chars]
    if name.upper() in reserved:
        name = name[: max_chars - 2] + ("_P" if upper else "_p")
    return name


def program_stem(ctx: RunContext) -> str:
    """The scan id (the output folder's name, unique in a batch), else the scan's stem.

    The batch gives two scans with one stem different ids, so their programs do
    not overwrite each other on the controller.
    """
    if ctx.out_dir is not None:
        return ctx.out_dir.name or "gluekit"
    if ctx.scan_path is None:
        return "gluekit"
    return ctx.scan_path.name.split(".")[0] or "gluekit"


def listing_time() -> time.struct_time:
    """UTC time for listing headers; ``SOURCE_DATE_EPOCH`` makes it reproducible."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    return time.gmtime(int(epoch) if epoch and epoch.isdigit() else None)


def check_paths(paths: list[ToolPath], post: str) -> None:
    """Raise StageError unless every path is processed and in the robot frame."""
    if not paths:
        raise StageError(f"{post}: no tool paths to write")
    for p in paths:
        if p.frame != "robot":
            raise StageError(
                f"{post}: seam {p.seam_id!r} is in frame {p.frame!r}; run the process stage "
                "first (posts need robot-frame paths)"
            )
        if p.speed_mm_s is None:
            raise StageError(f"{post}: seam {p.seam_id!r} has no speeds (process stage missing)")


def user_frame(values: list[float] | None, euler: str) -> np.ndarray:
    """``robot_from_user`` 4×4 from the controller's user-frame values.

    values : [x, y, z, a1, a2, a3] in mm and degrees — FANUC W, P, R or KUKA
        A, B, C as ``euler`` says — or None for the identity (the user frame
        coincides with the robot frame the calibration maps into).
    """
    out = np.eye(4)
    if values is None:
        return out
    x, y, z, a1, a2, a3 = values
    if euler == "wpr":
        rot = rotation_from_fanuc_wpr_deg(a1, a2, a3)
    else:
        rot = rotation_from_kuka_abc_deg(a1, a2, a3)
    out[:3, :3] = rot
    out[:3, 3] = [x, y, z]
    return out


@dataclass(frozen=True)
class Trigger:
    """A gun switch as a post writes it: so far/long before reaching ``pose_index``."""

    pose_index: int
    on: bool
    dist_before_mm: float
    time_before_s: float
    s_trigger_mm: float


def triggers(path: ToolPath) -> dict[int, list[Trigger]]:
    """Gun triggers of ``path`` keyed by the pose they are attached to.

    The signal fires at arc length ``s_mm − lead_mm``; it is expressed as a
    distance (mm) and a time (s, at the speed arriving at the pose) before the
    attached pose.
    """
    speed = path.speed_mm_s if path.speed_mm_s is not None else np.ones(len(path.s_mm))
    out: dict[int, list[Trigger]] = {}
    for ev in path.gun_events:
        s_trig = ev.s_mm - ev.lead_mm
        dist = max(0.0, float(path.s_mm[ev.pose_index]) - s_trig)
        t = dist / float(speed[ev.pose_index])
        out.setdefault(ev.pose_index, []).append(Trigger(ev.pose_index, ev.on, dist, t, s_trig))
    return out


def tool_data(ctx: RunContext) -> np.ndarray:
    """``flange_from_tcp`` from the calibration (identity when absent)."""
    t: Any = ctx.calibration.get("flange_from_tcp")
    return np.eye(4) if t is None else np.asarray(t, dtype=float)
