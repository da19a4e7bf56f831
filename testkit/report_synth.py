"""A synthetic ScanState and its result.json for the report tests: a skin plane with
one stringer block.

Built here (numpy only) so the report tests depend on no other engineer's plugin.
The panel lies in its own frame (skin z = 0, stringer along x, web height 25 mm) and
is moved into the scan frame by ``scan_from_panel``. The result is made by the core's
own builders (``gluekit.acceptance.judge_seams``, ``gluekit.run_result.seam_entries``
and ``check_entry``, ``gluekit.reasons``) and validated against ``ScanResult``, so the
page is tested on exactly what the orchestrator writes.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from gluekit.acceptance import SeamAcceptance, judge_seams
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
from gluekit.reasons import check_reasons
from gluekit.result import ScanResult, dump
from gluekit.run_result import check_entry, seam_entries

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


def _seam(
    side: str, y: float, wall_sign: float, rng: np.random.Generator, step_mm: float, trim: float
):
    """Support points, a degree-1 Curve and a scan-frame ToolPath for one corner (panel frame).

    The seam runs from x = trim to LENGTH_MM - trim (the stringer from 0 to LENGTH_MM).
    """
    x = np.arange(trim, LENGTH_MM - trim + 1e-9, 1.0)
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
        gaps_mm=[[200.0 - trim, 220.0 - trim]],
    )
    ctrl = np.array([[trim, y, 0.0], [LENGTH_MM / 2, y, 0.0], [LENGTH_MM - trim, y, 0.0]])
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
        gaps_mm=[[200.0 - trim, 220.0 - trim]],
    )
    s = np.arange(0.0, LENGTH_MM - 2 * trim + 1e-9, step_mm)
    z_axis = -(np.array([0, 0, 1.0]) + np.array([0, wall_sign, 0])) / np.sqrt(2)
    x_axis = np.array([1.0, 0, 0])
    rot = np.column_stack([x_axis, np.cross(z_axis, x_axis), z_axis])
    poses = np.array([make_transform(rot, [trim + si, y, 0.0]) for si in s])
    approach = poses[0].copy()
    approach[:3, 3] -= 50 * z_axis
    retract = poses[-1].copy()
    retract[:3, 3] -= 50 * z_axis
    poses = np.concatenate([[approach], poses, [retract]])
    s_all = np.concatenate([[0.0], s, [s[-1]]])
    roles = ("approach", "lead_in", *["bead"] * (len(s) - 2), "lead_out", "retract")
    speed = np.where(
        np.isin(roles, ["approach", "retract"]), 250.0, 80.0 + 20.0 * np.sin(s_all / 60.0)
    )
    flow = np.pi * 1.5**2 * speed / 1000.0
    flow[[0, -1]] = 0.0
    events = (
        GunEvent(0.0, True, 1, 0.005, 0.4),
        GunEvent(float(s[-1]), False, len(poses) - 2, 0.005, 0.4),
    )
    path = ToolPath(sid, poses, s_all, roles, "panel", speed, flow, 1.5, gun_events=events)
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
        gun_events=path.gun_events,
    )
    return seam2, curve2, path2


JOINT_LIMITS_DEG = [[-180, 180], [-75, 75], [-121.3, 90], [-360, 360], [-125, 125], [-360, 360]]
#: The held scan's failure: J2 past its +75° limit on s00-left-web, poses 30–45.
HELD_FAILURES = (
    CheckFailure(
        "reach",
        "joint_limit",
        "s00-left-web",
        38,
        185.0,
        78.4,
        75.0,
        quantity="J2",
        unit="deg",
        s_start_mm=145.0,
        s_end_mm=220.0,
        poses=16,
        seam_poses=83,
        role="bead",
        bound="upper",
    ),
)
#: Acceptance limits that make one criterion fail on the synthetic seams.
FAILING_LIMITS = {
    "coverage": {"min_coverage": 0.99},
    "unsupported": {"max_unsupported_mm": 10.0},
    "end_shortfall": {"max_end_shortfall_mm": 1.0},
    "fit_residual": {"max_fit_residual_mm": 0.05},
    "wall_height": {"min_wall_height_mm": 30.0},
}


def joint_series(s_mm: np.ndarray, failures: tuple[CheckFailure, ...]) -> dict:
    """A reach-check ``series`` as the reach plugin writes it: per seam joints (deg)."""
    t = s_mm / LENGTH_MM
    q = np.column_stack([10 + 20 * t, -20 + 5 * t, 30 - 10 * t, 150 * t, -60 + 10 * t, 90 * t])
    seams = {}
    for sid in ("s00-left-web", "s00-right-web"):
        qs = q.copy()
        for f in failures:
            if f.seam_id == sid and f.quantity == "J2":
                bump = (s_mm >= f.s_start_mm) & (s_mm <= f.s_end_mm)
                qs[bump, 1] = f.value - 2.0 * np.abs(s_mm[bump] - f.s_mm) / 40.0
        seams[sid] = {"source": "readback", "joints_deg": qs.tolist()}
    return {
        "robot": "fanuc_m900ia_260l",
        "joint_names": ["J1", "J2", "J3", "J4", "J5", "J6"],
        "joint_limits_deg": JOINT_LIMITS_DEG,
        "seams": seams,
    }


def make_state(
    status: str = "released",
    n_points: int = 6000,
    seed: int = 0,
    scan_path: str = "panel_a.ply",
    *,
    failures: tuple[CheckFailure, ...] | None = None,
    failing: str | None = None,
    seam_trim_mm: float = 0.0,
) -> tuple[ScanState, dict]:
    """(ScanState, calibration) of a synthetic scan and its result (``state.result``).

    status : ``held`` adds ``HELD_FAILURES`` (unless ``failures`` are given);
        ``failed`` only marks the result so.
    failures : the reach check's failures (the check fails when there are any).
    failing : an acceptance criterion to fail (``FAILING_LIMITS``); ``end_shortfall``
        also trims the seams short of the stringer.
    seam_trim_mm : the seams stop this far short of the stringer's ends.
    """
    rng = np.random.default_rng(seed)
    t = SCAN_FROM_PANEL
    cloud = Cloud(apply_transform(t, panel_cloud(n_points, rng)))
    trim = 10.0 if failing == "end_shortfall" else seam_trim_mm
    seams, curves, paths_scan, paths_robot = [], [], [], []
    for side, y, sign in (("left", WEB_Y_MM[0], 1.0), ("right", WEB_Y_MM[1], -1.0)):
        seam, curve, path = _move(t, *_seam(side, y, sign, rng, 5.0, trim), "scan")
        seams.append(seam)
        curves.append(curve)
        paths_scan.append(path)
        paths_robot.append(_robot_path(path))
    if failures is None:
        failures = HELD_FAILURES if status == "held" else ()
    series = joint_series(paths_robot[0].s_mm, failures)
    margin = -3.4 if failures else 12.5
    metrics = {"reachable_pct": 100.0, "worst_joint_margin_deg": margin, "min_clearance_mm": 6.2}
    checks = [CheckReport("reach", not failures, failures, metrics, series)]
    state = ScanState(
        Path(scan_path), cloud, n_points, seams, curves, paths_scan, paths_robot, [], checks
    )
    limits = SeamAcceptance(**FAILING_LIMITS.get(failing or "", {}))
    state.acceptance = judge_seams(curves, seams, cloud, limits)
    state.result = make_result(state, status, limits)
    return state, {
        "robot_from_tracker": ROBOT_FROM_TRACKER,
        "flange_from_tcp": np.eye(4),
        "meta": {"rms_mm": 0.012},
    }


def _robot_path(path: ToolPath) -> ToolPath:
    return ToolPath(
        path.seam_id,
        ROBOT_FROM_TRACKER @ path.poses,
        path.s_mm,
        path.roles,
        "robot",
        path.speed_mm_s,
        path.flow_ml_s,
        path.bead_radius_mm,
        gun_events=path.gun_events,
    )


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def make_result(state: ScanState, status: str, limits: SeamAcceptance | None = None) -> dict:
    """The result.json dict the orchestrator would write for ``state`` (validated)."""
    limits = limits or SeamAcceptance()
    reasons = [why for v in state.acceptance for why in v.reasons()]
    for c in state.checks:
        reasons += check_reasons(c)
    if status == "released" and reasons:
        status = "held"
    if status == "held" and not reasons:
        reasons = ["held for a reason outside the scan"]
    released = status == "released"
    msgs = [{"level": "info", "stage": "load", "text": "read 6000 points"}]
    msgs += [{"level": "warning", "stage": "acceptance", "text": r} for r in reasons[:1]]
    params = {
        "load": {"plugin": "ply"},
        "check": [{"plugin": "reach", "joint_margin_deg": 2.0, "min_clearance_mm": 5.0}],
        "report": [{"plugin": "qa_html"}],
        "acceptance": limits.model_dump(mode="json"),
    }
    name = state.scan_path.stem.upper()
    result = {
        "schema": "gluekit.result/1",
        "scan_id": state.scan_path.stem,
        "status": status,
        "reasons": [] if released else reasons,
        "run": {
            "started_utc": "2026-12-16T07:41:05Z",
            "finished_utc": "2026-12-16T07:41:09Z",
            "host": "cell-pc-3",
            "gluekit_version": "0.1.0",
            "git_commit": "0123456789abcdef0123456789abcdef01234567",
        },
        "messages": msgs,
        "scan": {
            "path": str(state.scan_path),
            "sha256": "ab" * 32,
            "points": len(state.cloud) if state.cloud else 0,
            "points_filtered": len(state.cloud) if state.cloud else 0,
            "units": "mm",
        },
        "recipe": {
            "name": "hat_panel",
            "path": "recipes/hat_panel.yaml",
            "sha256": "cd" * 32,
            "overrides": [],
            "params": params,
        },
        "cell": {
            "name": "fanuc-m900ia",
            "path": "recipes/cells/fanuc-m900ia.yaml",
            "sha256": "ef" * 32,
            "post": "fanuc_ls",
            "robot": "fanuc_m900ia_260l",
            "robot_description": "FANUC M-900iA/260L",
        },
        "calibration": {
            "robot_from_tracker": {
                "path": "calibration/robot_from_tracker.yaml",
                "sha256": "12" * 32,
                "rms_mm": 0.012,
                "max_residual_mm": 0.015,
                "date": "2026-12-13T04:04:57Z",
                "age_days": 3.1,
            },
        },
        "versions": {"gluekit": "0.1.0", "numpy": np.__version__},
        "naming": {
            "datum": "robot base",
            "rule": "Datum: the robot's base frame. Stringers are numbered s00, s01, … along +Y.",
            "renamed": {"s01-left-web": "s00-left-web", "s00-left-web": "s01-left-web"},
        },
        "seams": [e.model_dump(mode="json") for e in seam_entries(state)],
        "programs": [
            {
                "path": f"programs/{name}.LS",
                "name": name,
                "post": "fanuc_ls",
                "lines": 120,
                "sha256": _sha(name),
                "released": released,
            }
        ],
        "upload": {
            "enabled": True,
            "sent": released,
            "reason": "sent" if released else f"not sent: the scan is {status}",
            "targets": [],
        },
        "checks": [e.model_dump(mode="json") for e in map(check_entry, state.checks)],
        "stages": [
            {"stage": "load", "plugin": "ply", "status": "ok", "seconds": 0.2, "points_out": 6000},
            {"stage": "extract", "plugin": "corner", "status": "ok", "seconds": 0.5},
        ],
        "timings_s": {"load": 0.2, "extract": 0.5, "total": 0.9},
        "outputs": ["log.txt", f"programs/{name}.LS", "report.html", "result.json"],
        "retry": False,
    }
    return dump(ScanResult.model_validate(result))


#: The design seam that the synthetic panel lacks (on the skin at this y, panel frame).
MISSING_Y_MM = 60.0


def design_layout(
    state: ScanState, offset_mm: float = 0.8, max_deviation_mm: float | None = 2.0
) -> dict:
    """A ``nominal`` section for ``state`` as the run would place it (scan frame): the two
    found seams' design places ``offset_mm`` beside them, the left one covered only on
    its first 300 mm (partly found), and a third design seam, ``N-missing``, at y =
    ``MISSING_Y_MM`` that the scan lacks. Deviations grow linearly along the right one
    to 1.5 × ``offset_mm`` (a known truth for the plots)."""
    s = np.arange(0.0, LENGTH_MM + 1e-9, 5.0)
    side = np.array([0.0, 1.0, 0.0])
    seams = []
    for sid, y, dev, cover in (
        ("N-left", WEB_Y_MM[0], np.full(s.size, offset_mm), s <= 300.0),
        ("N-right", WEB_Y_MM[1], offset_mm * (1.0 + 0.5 * s / LENGTH_MM), np.ones(s.size, bool)),
        ("N-missing", MISSING_Y_MM, np.full(s.size, np.nan), np.zeros(s.size, bool)),
    ):
        pts = np.stack([s, np.full(s.size, y), np.zeros(s.size)], axis=1) + offset_mm * side
        dev = np.where(cover, dev, np.nan)
        found = np.isfinite(dev)
        verdict = "missing" if not found.any() else ("partial" if not found.all() else "found")
        seams.append(
            {
                "id": sid,
                "found_ids": [] if verdict == "missing" else [f"s00-{sid[2:]}-web"],
                "length_mm": LENGTH_MM,
                "coverage": float(found.mean()),
                "deviation_mean_mm": float(np.nanmean(dev)) if found.any() else None,
                "deviation_max_mm": float(np.nanmax(dev)) if found.any() else None,
                "second_look": False,
                "verdict": verdict,
                "s_mm": s.tolist(),
                "points": apply_transform(SCAN_FROM_PANEL, pts).tolist(),
                "deviation_along_mm": [None if not np.isfinite(v) else float(v) for v in dev],
            }
        )
    return {
        "file": "/plant/designs/hat.nominal.csv",
        "sha256": "ee" * 32,
        "frame": "part",
        "placed_frame": "scan",
        "tracker_from_part": SCAN_FROM_PANEL.tolist(),
        "registration": "given",
        "registration_rms_mm": offset_mm,
        "match_mm": 15.0,
        "min_coverage": 0.98,
        "max_deviation_mm": max_deviation_mm,
        "unexpected_policy": "warn",
        "seams": seams,
        "missing": ["N-left", "N-missing"],
        "unexpected": [],
        "reasons": [
            "nominal seam N-left partly found: coverage 0.75 < 0.98",
            "nominal seam N-missing missing: coverage 0.00 < 0.98",
        ],
    }
