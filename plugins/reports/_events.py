"""Where things happened: seam deviations, gun events and failed poses, in the scan frame."""

from __future__ import annotations

from typing import Any

import numpy as np

from gluekit.api import CheckFailure, ScanState, ToolPath

from ._analysis import FloatArray, SeamDeviation, curve_polyline, interp_along, seam_deviation
from ._scene import Markers


def compute_deviations(state: ScanState, bin_mm: float) -> list[SeamDeviation]:
    """One deviation profile per fitted seam (or per result seam when no curve is given)."""
    support = {s.id: s.points for s in state.seams}
    out = []
    for curve in state.curves:
        poly = curve_polyline(curve, 1.0)
        out.append(seam_deviation(curve.seam_id, poly, support.get(curve.seam_id), bin_mm))
    if out:
        return out
    for seam in state.result.get("seams") or []:
        pts = np.asarray(seam.get("points") or [], dtype=float).reshape(-1, 3)
        if len(pts) >= 2:
            sid = str(seam.get("id", ""))
            out.append(seam_deviation(sid, pts, support.get(sid), bin_mm))
    return out


def _robot_paths(state: ScanState) -> dict[str, ToolPath]:
    return {p.seam_id: p for p in state.paths_robot}


def _scan_paths(state: ScanState) -> dict[str, ToolPath]:
    return {p.seam_id: p for p in state.paths_scan}


def _pose_in_scan(
    seam_id: str, index: int, s_mm: float, state: ScanState, scan_from_robot: FloatArray
) -> FloatArray | None:
    """scan_from_tcp (4, 4) of a robot-path pose, or a position-only frame from ``s_mm``."""
    robot = _robot_paths(state).get(seam_id)
    if robot is not None and 0 <= index < len(robot.poses):
        return scan_from_robot @ robot.poses[index]
    scan = _scan_paths(state).get(seam_id)
    if scan is not None and robot is None and 0 <= index < len(scan.poses):
        return np.array(scan.poses[index])
    path = scan if scan is not None else robot
    p = None
    if path is not None:
        p = interp_along(path.positions, path.s_mm, s_mm)
        if p is not None and path is robot:
            p = (scan_from_robot @ np.append(p, 1.0))[:3]
    if p is None:
        return None
    out = np.full((4, 4), np.nan)
    out[:3, 3] = p
    return out


def place_markers(state: ScanState, scan_from_robot: FloatArray) -> tuple[Markers, list[dict]]:
    """Gun on/off and failed-pose positions (scan frame, mm) plus one row per failure.

    Failure rows: check, what, seam_id, pose_index, s_mm, value, limit, and
    ``placed`` (whether the pose could be located in 3-D).
    """
    on, off = [], []
    for path in state.paths_robot or state.paths_scan:
        in_robot = path.frame != "scan" and bool(state.paths_robot)
        for ev in path.gun_events:
            if 0 <= ev.pose_index < len(path.poses):
                p = path.poses[ev.pose_index][:3, 3]
            else:
                p = interp_along(path.positions, path.s_mm, ev.s_mm)
            if p is None:
                continue
            if in_robot:
                p = (scan_from_robot @ np.append(p, 1.0))[:3]
            (on if ev.on else off).append(p)
    rows, pos, frames = [], [], []
    for check in state.checks:
        for f in check.failures:
            frame = _pose_in_scan(f.seam_id, f.pose_index, f.s_mm, state, scan_from_robot)
            rows.append(_failure_row(f, frame is not None))
            if frame is not None:
                pos.append(frame[:3, 3])
                frames.append(frame)
    markers = Markers(
        gun_on=np.reshape(on, (-1, 3)),
        gun_off=np.reshape(off, (-1, 3)),
        failed=np.reshape(pos, (-1, 3)),
        failed_frames=np.reshape(frames, (-1, 4, 4)),
    )
    return markers, rows


def _failure_row(f: CheckFailure, placed: bool) -> dict[str, Any]:
    return {
        "check": f.check,
        "what": f.what,
        "seam_id": f.seam_id,
        "pose_index": f.pose_index,
        "s_mm": f.s_mm,
        "value": f.value,
        "limit": f.limit,
        "placed": placed,
    }


def failures_from_result(result: dict) -> list[dict]:
    """Failure rows from result.json ``checks[].failures`` (when no CheckReport is at hand)."""
    rows = []
    for check in result.get("checks") or []:
        for f in check.get("failures") or []:
            if isinstance(f, dict):
                row = {"check": check.get("name", "")} | f
                row.setdefault("placed", False)
                rows.append(row)
    return rows
