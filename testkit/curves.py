"""Seams as B-spline curves with known normals, and a calibrated run context, for the
frames, process and post tests (tracker frame, mm)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.interpolate import make_lsq_spline
from scipy.spatial.transform import Rotation

from gluekit.api import Curve, FitStats, RunContext


def spline_curve(
    seam_id: str,
    pts: np.ndarray,
    skin: np.ndarray,
    wall: np.ndarray,
    closed: bool = False,
    n_int: int = 14,
) -> Curve:
    """Degree-3 least-squares B-spline through ``pts`` (M, 3) with normals at each point."""
    u = np.linspace(0.0, 1.0, len(pts))
    knots = np.r_[[0.0] * 4, np.linspace(0, 1, n_int)[1:-1], [1.0] * 4]
    spl = make_lsq_spline(u, pts, knots, 3)
    return Curve(
        seam_id=seam_id,
        kind="web",
        degree=3,
        knots=knots,
        control_points=spl.c,
        normal_u=u,
        skin_normals=skin,
        wall_normals=wall,
        fit=FitStats(0.0, 0.0),
        closed=closed,
    )


def line_seam(
    seam_id: str, length: float = 300.0, bow: float = 5.0, offset=(0.0, 0.0, 0.0)
) -> Curve:
    """A gently bowed seam along +x on a flat skin (normal +z) at a wall (normal +y)."""
    x = np.linspace(0.0, length, 301)
    pts = np.stack([x, bow * np.sin(np.pi * x / length), 0 * x], 1) + np.asarray(offset)
    n = len(x)
    return spline_curve(seam_id, pts, np.tile([0, 0, 1.0], (n, 1)), np.tile([0, 1.0, 0], (n, 1)))


def ring_seam(seam_id: str, radius: float = 60.0, centre=(600.0, 0.0, 0.0)) -> Curve:
    """Closed seam around the foot of a cylindrical boss (wall normal radial, outward)."""
    t = np.linspace(0.0, 2 * np.pi, 721)
    radial = np.stack([np.cos(t), np.sin(t), 0 * t], 1)
    pts = np.asarray(centre) + radius * radial
    pts[-1] = pts[0]
    n = len(t)
    return spline_curve(seam_id, pts, np.tile([0, 0, 1.0], (n, 1)), radial, True, n_int=40)


ROBOT_FROM_TRACKER = np.eye(4)
ROBOT_FROM_TRACKER[:3, :3] = Rotation.from_euler(
    "ZYX", [30.0, 5.0, -170.0], degrees=True
).as_matrix()
ROBOT_FROM_TRACKER[:3, 3] = [1500.0, -400.0, 900.0]
FLANGE_FROM_TCP = np.eye(4)
FLANGE_FROM_TCP[:3, :3] = Rotation.from_euler("y", 30.0, degrees=True).as_matrix()
FLANGE_FROM_TCP[:3, 3] = [0.0, 12.5, 310.0]


def make_ctx(stem: str = "panel-07 A.ply") -> RunContext:
    return RunContext(
        scan_path=Path("/scans") / stem,
        calibration={"robot_from_tracker": ROBOT_FROM_TRACKER, "flange_from_tcp": FLANGE_FROM_TCP},
    )
