"""Sample panels → frames → bead → solve → FANUC/KUKA/ABB programs → reach check.

For every sample panel: load, extract seams (``extractor.corner``), fit a plain
least-squares cubic B-spline per seam (``fitter.bspline`` when installed),
plan frames and the bead with the truth's ``robot_from_tracker``; then per
sample cell (its post options and TCP): the reach check's ``solve`` step, the
post, the clean-room parse of the programs (``gluekit_testkit.parsers``) and the
reach check on what was written. Prints, per panel and post: seams, poses,
program lines, worst read-back error against the plan (mm, deg), the bead
poses' distance to the simulator truth (mm), the worst difference between
the joints the written configurations give and the solved ones (deg), whether
the check passed, and the time of solve, post and check (s).

Run: ``.venv/bin/python benchmarks/posts_samples.py``
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from gluekit_testkit.parsers import parse_krl, parse_ls, parse_rapid
from scipy.interpolate import make_lsq_spline
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from gluekit.api import Curve, FitStats, PluginError, RunContext, SeamPoints
from gluekit.recipe import load_cell
from gluekit.registry import Registry, get_registry

ROOT = Path(__file__).resolve().parents[1]


def _fit(seam: SeamPoints) -> Curve:
    pts = seam.points
    d = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    u = d / d[-1]
    n_int = int(np.clip(d[-1] // 40, 1, max(1, len(pts) // 4)))
    knots = np.r_[[0.0] * 4, np.linspace(0, 1, n_int + 1)[1:-1], [1.0] * 4]
    spl = make_lsq_spline(u, pts, knots, 3)
    return Curve(
        seam.id,
        seam.kind,
        3,
        knots,
        spl.c,
        u,
        seam.skin_normals,
        seam.wall_normals,
        FitStats(0.0, 0.0),
        stringer=seam.stringer,
        side=seam.side,
    )


def _fitter(reg: Registry):
    try:
        plug = reg.get("fitter", "bspline")
        return lambda s, ctx: plug.run(s, plug.params(), ctx)
    except PluginError:  # not there yet: use the plain fit
        return lambda s, ctx: _fit(s)


def _poses_by_seam(post: str, prog) -> list[np.ndarray]:
    if post == "fanuc_ls":
        lst = parse_ls(prog.files[f"{prog.name}.LS"])
        refs = [
            ("!SEAM" in v[0], v[0]) for k, v in lst.statements if k in ("comment", "jmove", "lmove")
        ]
    elif post == "kuka_krl":
        lst = parse_krl(prog.files[f"{prog.name}.src"], prog.files[f"{prog.name}.dat"])
        refs = [
            (k == "comment" and "SEAM" in v[0], v[0])
            for k, v in lst.statements
            if (k == "comment" and "SEAM" in v[0]) or (k in ("ptp", "lin") and v[0] != "$AXIS_ACT")
        ]
    else:
        lst = parse_rapid(prog.files[f"{prog.name}.mod"])
        refs = [
            (k == "comment", v[0])
            for k, v in lst.statements
            if k in ("comment", "movej", "movel", "triggl")
        ]
    seams: list[list[np.ndarray]] = []
    for marker, ref in refs:
        if marker:
            seams.append([])
        else:
            seams[-1].append(lst.positions[ref])
    return [np.array(s) for s in seams]


def _errors(got: np.ndarray, want: np.ndarray) -> tuple[float, float]:
    dpos = np.linalg.norm(got[:, :3, 3] - want[:, :3, 3], axis=1).max()
    rel = np.einsum("mji,mjk->mik", got[:, :3, :3], want[:, :3, :3])
    return float(dpos), float(np.degrees(Rotation.from_matrix(rel).magnitude()).max())


CELLS = {"fanuc_ls": "fanuc-m900ia", "kuka_krl": "kuka-kr240", "abb_rapid": "abb-irb6700"}


def _through_cell(reg: Registry, post: str, ply: Path, scan_paths: list, t_rt: np.ndarray):
    """(robot paths with joints, program, check report, (solve, post, check) seconds)."""
    cell = load_cell(ROOT / "recipes" / "cells" / f"{CELLS[post]}.yaml", reg)
    cal = {**cell.calibration, "robot_from_tracker": t_rt}
    ctx = RunContext(scan_path=ply, cell=cell, calibration=cal)
    ctx.logger.disabled = True  # the check's warnings are in ctx.messages
    bead, reach = reg.get("process", "bead"), reg.get("check", "reach")
    paths = bead.run(scan_paths, bead.params(), ctx)
    t0 = time.perf_counter()
    paths = reach.extras["solve"](paths, reach.params(), ctx)
    t1 = time.perf_counter()
    prog = reg.get("post", post).run(paths, cell.post.params, ctx)
    t2 = time.perf_counter()
    report = reach.run(paths, [prog], reach.params(), ctx)
    return paths, prog, report, (t1 - t0, t2 - t1, time.perf_counter() - t2)


def main() -> None:
    reg = get_registry()
    fit = _fitter(reg)
    print(
        f"{'panel':16} {'post':10} {'seams':>5} {'poses':>6} {'lines':>6} "
        f"{'pos_mm':>8} {'ang_deg':>8} {'truth_mm':>8} {'cfg_deg':>8} {'check':>6} "
        f"{'solve_s':>7} {'post_s':>7} {'check_s':>7}"
    )
    for ply in sorted((ROOT / "samples" / "panels").glob("*.ply")):
        truth = json.loads(ply.with_suffix(".truth.json").read_text())
        t_rt = np.asarray(truth["robot_from_tracker"])
        ctx = RunContext(scan_path=ply, calibration={"robot_from_tracker": t_rt})
        loader = reg.get("loader", "ply")
        extractor = reg.get("extractor", "corner")
        cloud = loader.run(ply, loader.params(), ctx)
        seams = extractor.run(cloud, extractor.params(), ctx)
        curves = [fit(s, ctx) for s in seams if len(s.points) >= 6]
        if not curves:
            print(f"{ply.stem:16} (the extractor found no seam)")
            continue
        scan_paths = reg.get("frames", "bisector").run(
            curves, reg.get("frames", "bisector").params(), ctx
        )
        tree = cKDTree(np.vstack([np.asarray(s["points"]) for s in truth["seams"]]))
        for post in ("fanuc_ls", "kuka_krl", "abb_rapid"):
            paths, prog, report, dt = _through_cell(reg, post, ply, scan_paths, t_rt)
            bead_pts = np.vstack([p.poses[[r == "bead" for r in p.roles], :3, 3] for p in paths])
            truth_mm = tree.query((bead_pts - t_rt[:3, 3]) @ t_rt[:3, :3])[0].max()
            back = _poses_by_seam(post, prog)
            errs = [_errors(b, p.poses) for b, p in zip(back, paths, strict=True)]
            cfg = max(
                float(
                    np.abs(
                        np.asarray(report.series["seams"][p.seam_id]["joints_deg"]) - p.joints_deg
                    ).max()
                )
                for p in paths
            )
            print(
                f"{ply.stem:16} {post:10} {len(paths):5d} {sum(len(p.roles) for p in paths):6d} "
                f"{sum(prog.line_counts.values()):6d} {max(e[0] for e in errs):8.5f} "
                f"{max(e[1] for e in errs):8.5f} {truth_mm:8.3f} {cfg:8.5f} "
                f"{'pass' if report.passed else 'FAIL':>6} {dt[0]:7.3f} {dt[1]:7.3f} {dt[2]:7.3f}"
            )


if __name__ == "__main__":
    main()
