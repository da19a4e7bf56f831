"""A synthetic ScanState for the report tests: a skin plane with one stringer block.

Built here (numpy only) so the report tests depend on no other engineer's
plugin. The panel lies in its own frame (skin z = 0, stringer along x, web
height 25 mm) and is moved into the scan frame by ``scan_from_panel``.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from gluekit.api import (
    CheckFailure,
    CheckReport,
    Cloud,
    Curve,
    FitStats,
    GunEvent,
    ScanState,
    SeamPoints,
    ToolPath,
    apply_transform,
    make_transform,
    rotation_about,
)

LENGTH_MM = 400.0
WEB_Y_MM = (140.0, 160.0)
WEB_H_MM = 25.0
ROBOT_FROM_TRACKER = make_transform(rotation_about([0, 0, 1], np.pi / 2), [1800.0, -200.0, 400.0])
SCAN_FROM_PANEL = make_transform(rotation_about([1, 1, 0], 0.4), [2500.0, -1200.0, 300.0])


def panel_cloud(n: int, rng: np.random.Generator, noise_mm: float = 0.02) -> np.ndarray:
    """(n, 3) points on skin (300 mm wide) + stringer block, panel frame, mm."""
    pts = []
    n_skin = int(0.7 * n)
    skin = np.column_stack(
        [rng.uniform(0, LENGTH_MM, n_skin), rng.uniform(0, 300, n_skin), np.zeros(n_skin)]
    )
    skin = skin[(skin[:, 1] < WEB_Y_MM[0]) | (skin[:, 1] > WEB_Y_MM[1])]
    pts.append(skin)
    n_top = int(0.1 * n)
    pts.append(
        np.column_stack(
            [
                rng.uniform(0, LENGTH_MM, n_top),
                rng.uniform(*WEB_Y_MM, n_top),
                np.full(n_top, WEB_H_MM),
            ]
        )
    )
    n_wall = int(0.1 * n)
    for y in WEB_Y_MM:
        pts.append(
            np.column_stack(
                [
                    rng.uniform(0, LENGTH_MM, n_wall),
                    np.full(n_wall, y),
                    rng.uniform(0, WEB_H_MM, n_wall),
                ]
            )
        )
    out = np.concatenate(pts)
    return out + rng.normal(0.0, noise_mm, out.shape)


def _seam(side: str, y: float, wall_sign: float, rng: np.random.Generator, step_mm: float):
    """Support points, a degree-1 Curve and a scan-frame ToolPath for one corner (panel frame)."""
    x = np.arange(0.0, LENGTH_MM + 1e-9, 1.0)
    support = np.column_stack([x, np.full_like(x, y), np.zeros_like(x)]) + rng.normal(
        0, 0.02, (len(x), 3)
    )
    support = support[(x < 200) | (x > 220)]  # a bridged 20 mm gap
    skin_n = np.tile([0.0, 0.0, 1.0], (len(support), 1))
    wall_n = np.tile([0.0, wall_sign, 0.0], (len(support), 1))
    sid = f"s00-{side}-web"
    seam = SeamPoints(
        sid,
        "web",
        support,
        skin_n,
        wall_n,
        stringer="s00",
        side=side,
        wall_height_mm=WEB_H_MM,
        gaps_mm=[[200.0, 220.0]],
    )
    ctrl = np.array([[0.0, y, 0.0], [LENGTH_MM / 2, y, 0.0], [LENGTH_MM, y, 0.0]])
    curve = Curve(
        sid,
        "web",
        1,
        np.array([0, 0, 0.5, 1, 1.0]),
        ctrl,
        np.array([0.0, 1.0]),
        skin_n[:2],
        wall_n[:2],
        FitStats(0.02, 0.07, 0.95, 1),
        stringer="s00",
        side=side,
        gaps_mm=[[200.0, 220.0]],
    )
    s = np.arange(0.0, LENGTH_MM + 1e-9, step_mm)
    z_axis = -(np.array([0, 0, 1.0]) + np.array([0, wall_sign, 0])) / np.sqrt(2)
    x_axis = np.array([1.0, 0, 0])
    rot = np.column_stack([x_axis, np.cross(z_axis, x_axis), z_axis])
    poses = np.array([make_transform(rot, [si, y, 0.0]) for si in s])
    approach = poses[0].copy()
    approach[:3, 3] -= 50 * z_axis
    retract = poses[-1].copy()
    retract[:3, 3] -= 50 * z_axis
    poses = np.concatenate([[approach], poses, [retract]])
    s_all = np.concatenate([[0.0], s, [LENGTH_MM]])
    roles = ("approach", "lead_in", *["bead"] * (len(s) - 2), "lead_out", "retract")
    speed = np.where(
        np.isin(roles, ["approach", "retract"]), 250.0, 80.0 + 20.0 * np.sin(s_all / 60.0)
    )
    flow = np.pi * 1.5**2 * speed / 1000.0
    flow[[0, -1]] = 0.0
    events = (
        GunEvent(0.0, True, 1, 0.005, 0.4),
        GunEvent(LENGTH_MM, False, len(poses) - 2, 0.005, 0.4),
    )
    path = ToolPath(sid, poses, s_all, roles, "panel", speed, flow, 1.5, events)
    return seam, curve, path


def _move(t: np.ndarray, seam: SeamPoints, curve: Curve, path: ToolPath, frame: str):
    r = t[:3, :3]
    seam2 = SeamPoints(
        seam.id,
        seam.kind,
        apply_transform(t, seam.points),
        seam.skin_normals @ r.T,
        seam.wall_normals @ r.T,
        frame,
        seam.stringer,
        seam.side,
        True,
        seam.wall_height_mm,
        seam.gaps_mm,
    )
    curve2 = Curve(
        curve.seam_id,
        curve.kind,
        curve.degree,
        curve.knots,
        apply_transform(t, curve.control_points),
        curve.normal_u,
        curve.skin_normals @ r.T,
        curve.wall_normals @ r.T,
        curve.fit,
        frame,
        curve.stringer,
        curve.side,
        False,
        curve.gaps_mm,
    )
    path2 = ToolPath(
        path.seam_id,
        t @ path.poses,
        path.s_mm,
        path.roles,
        frame,
        path.speed_mm_s,
        path.flow_ml_s,
        path.bead_radius_mm,
        path.gun_events,
    )
    return seam2, curve2, path2


def joint_series(n_poses: int) -> dict:
    """A plausible reach-check ``series``: per seam q (deg) and s, plus limits (6, 2)."""
    t = np.linspace(0, 1, n_poses)
    q = np.column_stack([10 + 20 * t, -20 + 5 * t, 30 - 10 * t, 150 * t, -60 + 10 * t, 90 * t])
    return {
        "s00-left-web": {"q_deg": q, "s_mm": np.linspace(0, LENGTH_MM, n_poses)},
        "s00-right-web": {"q_deg": q[::-1], "s_mm": np.linspace(0, LENGTH_MM, n_poses)},
        "joint_limits_deg": [
            [-180, 180],
            [-75, 75],
            [-121.3, 90],
            [-360, 360],
            [-125, 125],
            [-360, 360],
        ],
    }


def make_state(
    status: str = "released", n_points: int = 6000, seed: int = 0, scan_path: str = "panel_a.ply"
) -> tuple[ScanState, dict]:
    """(ScanState, calibration) of a synthetic scan; ``status`` held adds a failed check."""
    rng = np.random.default_rng(seed)
    t = SCAN_FROM_PANEL
    cloud = Cloud(apply_transform(t, panel_cloud(n_points, rng)))
    seams, curves, paths_scan, paths_robot = [], [], [], []
    for side, y, sign in (("left", WEB_Y_MM[0], 1.0), ("right", WEB_Y_MM[1], -1.0)):
        seam, curve, path = _move(t, *_seam(side, y, sign, rng, 5.0), "scan")
        seams.append(seam)
        curves.append(curve)
        paths_scan.append(path)
        rp = ToolPath(
            path.seam_id,
            ROBOT_FROM_TRACKER @ path.poses,
            path.s_mm,
            path.roles,
            "robot",
            path.speed_mm_s,
            path.flow_ml_s,
            path.bead_radius_mm,
            path.gun_events,
        )
        paths_robot.append(rp)
    failures: tuple[CheckFailure, ...] = ()
    if status == "held":
        failures = (
            CheckFailure("reach", "joint_limit", "s00-left-web", 12, 55.0, 73.2, 70.0),
            CheckFailure("reach", "joint_limit", "s00-left-web", 13, 60.0, 74.0, 70.0),
        )
    series = joint_series(len(paths_robot[0].poses))
    checks = [
        CheckReport(
            "reach",
            not failures,
            failures,
            {"reachable_pct": 100.0, "worst_joint_margin_deg": -4.0 if failures else 12.5},
            series,
        )
    ]
    state = ScanState(
        Path(scan_path), cloud, n_points, seams, curves, paths_scan, paths_robot, [], checks
    )
    state.result = make_result(state, status)
    return state, {
        "robot_from_tracker": ROBOT_FROM_TRACKER,
        "flange_from_tcp": np.eye(4),
        "meta": {"rms_mm": 0.012},
    }


def make_result(state: ScanState, status: str) -> dict:
    """A result.json dict as the orchestrator writes it, for ``state``."""
    seams = []
    for c in state.curves:
        seams.append(
            {
                "id": c.seam_id,
                "kind": c.kind,
                "frame": "scan",
                "points": c.sample(1.0)[2].tolist(),
                "length_mm": c.length_mm,
                "fit": {
                    "rms_mm": c.fit.rms_mm,
                    "max_mm": c.fit.max_mm,
                    "coverage": c.fit.coverage,
                    "gaps_bridged": c.fit.gaps_bridged,
                },
                "process": {"speed_mm_s": 80.0, "volume_ml": 2.83, "time_s": 5.0},
            }
        )
    checks = [
        {
            "name": c.name,
            "passed": c.passed,
            "metrics": c.metrics,
            "failures": [asdict(f) for f in c.failures],
        }
        for c in state.checks
    ]
    msgs = [{"level": "info", "stage": "loader", "text": "read 6000 points"}]
    if status == "held":
        msgs.append(
            {
                "level": "warning",
                "stage": "check",
                "text": "reach: 2 poses beyond joint limits <J5>",
            }
        )
    return {
        "status": status,
        "messages": msgs,
        "scan": {
            "path": str(state.scan_path),
            "sha256": "ab" * 32,
            "points": len(state.cloud) if state.cloud else 0,
        },
        "recipe": {"name": "hat_panel", "sha256": "cd" * 32},
        "cell": {"name": "fanuc-m900ia", "post": "fanuc_ls"},
        "versions": {"gluekit": "0.1.0", "numpy": np.__version__},
        "seams": seams,
        "programs": [{"path": "programs/S00.ls", "post": "fanuc_ls", "lines": 120}],
        "checks": checks,
        "calibration": {
            "robot_from_tracker": {"rms_mm": 0.012, "residuals_mm": [0.01, 0.015, 0.009]},
            "flange_from_tcp": {"rms_mm": 0.02},
        },
        "timings_s": {"loader": 0.2, "filter": 0.5},
        "stages": [
            {
                "stage": "loader",
                "plugin": "ply",
                "status": "ok",
                "seconds": 0.2,
                "points_in": 0,
                "points_out": 6000,
            },
            {
                "stage": "filter",
                "plugin": "voxel_grid",
                "status": "ok",
                "seconds": 0.5,
                "points_in": 6000,
                "points_out": 5800,
            },
        ],
    }
