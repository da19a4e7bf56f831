"""Test-only local plugins: a known-answer pipeline from a stepped plane to a text program.

The scans are planes with a step along y at x = ``step_x_mm`` (see
tests/conftest.py ``plane_with_step``); the concave corner is the line
x = 50, z = 0. ``t_step_line`` finds it from the cloud, so every result
depends on the scan; the rest is the simplest honest stage of each kind.
"""

from __future__ import annotations

import fnmatch
import itertools
import os
import re
import time
from pathlib import Path

import numpy as np
from pydantic import Field

from gluekit.api import (
    CheckFailure,
    CheckReport,
    Cloud,
    Curve,
    FitStats,
    NoParams,
    Params,
    Plugin,
    Program,
    RunContext,
    ScanState,
    SeamPoints,
    StageError,
    ToolPath,
    apply_transform,
    write_text,
)


class StepParams(Params):
    """Where to look for the step."""

    min_step_mm: float = Field(1.0, gt=0.0, le=100.0, description="Smallest step height.")
    bin_mm: float = Field(5.0, gt=0.0, le=50.0, description="Bin length along y.")


def step_line(cloud: Cloud, params: StepParams, ctx: RunContext) -> list[SeamPoints]:
    """The foot of the step: per y bin, the x where z rises by ``min_step_mm``; (N, 3) mm."""
    p = cloud.points
    lo = np.percentile(p[:, 2], 5)
    hi = np.percentile(p[:, 2], 95)
    if hi - lo < params.min_step_mm:
        return []
    mid = 0.5 * (lo + hi)
    out = []
    edges = np.arange(p[:, 1].min(), p[:, 1].max() + params.bin_mm, params.bin_mm)
    for y0, y1 in itertools.pairwise(edges):
        sel = p[(p[:, 1] >= y0) & (p[:, 1] < y1)]
        low, high = sel[sel[:, 2] < mid], sel[sel[:, 2] >= mid]
        if len(low) < 5 or len(high) < 5:
            continue
        x = 0.5 * (np.percentile(low[:, 0], 99) + np.percentile(high[:, 0], 1))
        out.append([x, 0.5 * (y0 + y1), np.median(low[:, 2])])
    if len(out) < 2:
        return []
    pts = np.array(out)
    n = len(pts)
    return [
        SeamPoints(
            id="s00-step",
            kind="step",
            points=pts,
            skin_normals=np.tile([0.0, 0.0, 1.0], (n, 1)),
            wall_normals=np.tile([-1.0, 0.0, 0.0], (n, 1)),
            stringer="s00",
            side="left",
        )
    ]


def line_fit(seam: SeamPoints, params: NoParams, ctx: RunContext) -> Curve:
    """Least-squares straight line through the support points (degree-1 B-spline)."""
    p = seam.points
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c)
    d = vt[0]
    t = (p - c) @ d
    ends = np.array([c + t.min() * d, c + t.max() * d])
    resid = np.linalg.norm((p - c) - np.outer(t, d), axis=1)
    return Curve(
        seam_id=seam.id,
        kind=seam.kind,
        degree=1,
        knots=np.array([0.0, 0.0, 1.0, 1.0]),
        control_points=ends,
        normal_u=np.array([0.0, 1.0]),
        skin_normals=seam.skin_normals[[0, -1]],
        wall_normals=seam.wall_normals[[0, -1]],
        fit=FitStats(rms_mm=float(np.sqrt(np.mean(resid**2))), max_mm=float(resid.max())),
        stringer=seam.stringer,
        side=seam.side,
    )


class FramesParams(Params):
    """Pose spacing."""

    step_mm: float = Field(5.0, gt=0.0, le=100.0, description="Pose spacing along the seam.")


def simple_frames(curves: list[Curve], params: FramesParams, ctx: RunContext) -> list[ToolPath]:
    """Tool z into the corner (against the normals' bisector), x along the curve."""
    paths = []
    for c in curves:
        u, s, pts = c.sample(params.step_mm)
        skin, wall = c.normals_at(u)
        z = -(skin + wall)
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        x = np.gradient(pts, axis=0)
        x -= (x * z).sum(axis=1, keepdims=True) * z
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        poses = np.tile(np.eye(4), (len(u), 1, 1))
        poses[:, :3, 0], poses[:, :3, 1], poses[:, :3, 2] = x, np.cross(z, x), z
        poses[:, :3, 3] = pts
        paths.append(ToolPath(c.seam_id, poses, s, ("bead",) * len(u), kind=c.kind))
    return paths


def robot_speed(paths: list[ToolPath], params: NoParams, ctx: RunContext) -> list[ToolPath]:
    """Map poses to the robot frame (``robot_from_tracker``) at 50 mm/s."""
    robot_from_tracker = ctx.calibration.get("robot_from_tracker", np.eye(4))
    out = []
    for p in paths:
        poses = np.einsum("ij,njk->nik", robot_from_tracker, p.poses)
        speed = np.full(len(p.s_mm), 50.0)
        out.append(
            ToolPath(
                p.seam_id,
                poses,
                p.s_mm,
                p.roles,
                frame="robot",
                speed_mm_s=speed,
                kind=p.kind,
            )
        )
    return out


def text_program_name(scan_id: str, params: NoParams) -> str:
    """The program name of a scan: its id in capitals, other characters as ``_``."""
    return re.sub(r"[^A-Z0-9]", "_", scan_id.upper())


def text_post(paths: list[ToolPath], params: NoParams, ctx: RunContext) -> Program:
    """One text file ``<NAME>.txt`` with a ``MOVE x y z`` line per pose (mm)."""
    name = text_program_name(ctx.scan_id or Path(str(ctx.out_dir)).name, params)
    lines = [f"PROGRAM {name}"]
    for p in paths:
        lines += [
            f"MOVE {x:.3f} {y:.3f} {z:.3f}" for x, y, z in apply_transform(np.eye(4), p.positions)
        ]
    lines.append("END")
    text = "\r\n".join(lines) + "\r\n"
    return Program(
        name=name,
        post="t_text",
        files={f"{name}.txt": text},
        readback={p.seam_id: p.poses for p in paths},
    )


class MinPosesParams(Params):
    """How many poses a seam needs."""

    min_poses: int = Field(3, ge=1, le=100000, description="Fewest poses per seam.")


def min_poses(
    paths: list[ToolPath], programs: list[Program], params: MinPosesParams, ctx: RunContext
) -> CheckReport:
    """Fails for every seam with fewer than ``min_poses`` poses."""
    bad = tuple(
        CheckFailure(
            "t_min_poses",
            "too few poses",
            seam_id=p.seam_id,
            value=float(len(p.s_mm)),
            limit=float(params.min_poses),
        )
        for p in paths
        if len(p.s_mm) < params.min_poses
    )
    return CheckReport(
        "t_min_poses",
        passed=not bad,
        failures=bad,
        metrics={"poses": float(sum(len(p.s_mm) for p in paths))},
    )


def boom(cloud: Cloud, params: NoParams, ctx: RunContext) -> list[SeamPoints]:
    """An extractor with a bug."""
    raise ZeroDivisionError("t_boom divided by zero on purpose <b>bold</b>")


def refuses(cloud: Cloud, params: NoParams, ctx: RunContext) -> list[SeamPoints]:
    """An extractor that gives up cleanly."""
    raise StageError("t_refuses: the scan has no stringer")


class ReportParams(Params):
    """Size of the page."""

    size_kb: int = Field(4, ge=1, le=100000, description="Size of report.html, KiB.")


def report(state: ScanState, params: ReportParams, ctx: RunContext) -> list[str]:
    """A ``report.html`` of ``size_kb`` KiB naming the scan and its status (atomic write)."""
    body = f"<p>{state.scan_path.name}: {state.result.get('status')}</p>\n"
    pad = "<!--" + "x" * max(0, params.size_kb * 1024 - len(body) - 8) + "-->\n"
    write_text(Path(str(ctx.out_dir)) / "report.html", body + pad)
    return ["report.html"]


def warns(cloud: Cloud, params: StepParams, ctx: RunContext) -> list[SeamPoints]:
    """The step line, after a 0/0 (numpy's RuntimeWarning: invalid value encountered)."""
    _ = np.array([0.0]) / np.array([0.0])
    return step_line(cloud, params, ctx)


class WaitParams(StepParams):
    """Where to say "started", how long to wait, and for which scans."""

    marker: str = Field("", description="Folder where a file <pid> is written at the start.")
    seconds: float = Field(60.0, ge=0, le=600, description="Time to wait.")
    only: str = Field("*", description="Wait only for scans whose file name matches this glob.")


def waits(cloud: Cloud, params: WaitParams, ctx: RunContext) -> list[SeamPoints]:
    """Writes ``marker/<pid>``, then sleeps: a long scan to interrupt."""
    if fnmatch.fnmatch(Path(str(ctx.scan_path)).name, params.only):
        if params.marker:
            (Path(params.marker) / str(os.getpid())).write_text(str(ctx.scan_path))
        time.sleep(params.seconds)
    return step_line(cloud, params, ctx)


plugins = [
    Plugin("report", "t_report", "test: report.html of a given size", ReportParams, report),
    Plugin("extractor", "t_warns", "test: warns, then the step line", StepParams, warns),
    Plugin("extractor", "t_waits", "test: waits, then the step line", WaitParams, waits),
    Plugin("extractor", "t_step_line", "test: foot of a step", StepParams, step_line),
    Plugin("fitter", "t_line_fit", "test: straight line", NoParams, line_fit),
    Plugin("frames", "t_frames", "test: simple frames", FramesParams, simple_frames),
    Plugin("process", "t_speed", "test: robot frame, 50 mm/s", NoParams, robot_speed),
    Plugin(
        "post",
        "t_text",
        "test: text program",
        NoParams,
        text_post,
        extras={"program_name": text_program_name},
    ),
    Plugin(
        "check",
        "t_min_poses",
        "test: pose count",
        MinPosesParams,
        min_poses,
        extras={"robot_models": lambda: {"test_robot": "the test cell's arm (poses only)"}},
    ),
    Plugin("extractor", "t_boom", "test: raises", NoParams, boom),
    Plugin("extractor", "t_refuses", "test: StageError", NoParams, refuses),
]
