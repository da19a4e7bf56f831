"""Calibration accuracy on simulated nozzle data sets: prints a table.

For each scenario and seed: ``tcp4`` on the touch poses, ``nozzle_circle`` on every
scan, ``tracker_svd`` on the centres against the TCP positions, then ``refine``.
Errors against the simulator's truth:

- TCP: |t − t_true| of flange_from_tcp (mm); its rotation is the flange's in both
  (the paper's assumption), so its rotation error is 0 by construction.
- robot_from_tracker: rotation angle (deg); the error of mapping a tracker point at
  the panels, (1800, 0, 400) mm in the robot frame ("at panel", mm); and the raw
  translation of the matrix ("t", mm), which is the error at the tracker, ~3 m away,
  where rotation error is multiplied by the lever arm.

Targets (issue 6), 6 poses at σ 25 µm: translation ≤ 0.05 mm, rotation ≤ 0.005°.

Run: ``.venv/bin/python benchmarks/calibration.py [--seeds N]``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gluekit_plugins.calibrators import nozzle_circle, refine, tcp4, tracker_svd
from gluekit_plugins.sim.nozzle import simulate_nozzle_set
from scipy.spatial.transform import Rotation

from gluekit.api import RunContext, StageError, apply_transform, invert_transform

PANEL_IN_ROBOT = np.array([[1800.0, 0.0, 400.0]])


@dataclass
class Scenario:
    name: str
    sim: dict[str, Any] = field(default_factory=dict)
    outlier_pose: int | None = None


SCENARIOS = [
    Scenario("baseline: 6 poses, σ 25 µm"),
    Scenario("noise σ 50 µm", {"sigma_mm": 0.05}),
    Scenario("few: 3 poses, 4 touches", {"n_poses": 3, "n_touch": 4}),
    Scenario("12 poses", {"n_poses": 12}),
    Scenario("near-degenerate: touch tilt 3°", {"touch_tilt_deg": 3.0}),
    Scenario("near-degenerate: poses in 60 mm", {"spread_mm": 60.0}),
    Scenario("one outlier: pose 2 off 1.5 mm", {"n_poses": 7}, outlier_pose=2),
    Scenario("one oblique pass per scan", {"n_passes": 1}),
    Scenario("robot pose noise 0.02 mm", {"pose_sigma_mm": 0.02}),
]


def _rot_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude()))


def _one(sc: Scenario, seed: int) -> dict[str, float]:
    kw = {"n_poses": 6, **sc.sim}
    s = simulate_nozzle_set(seed=seed, **kw)
    poses = s.flange_poses.copy()
    if sc.outlier_pose is not None:
        poses[sc.outlier_pose, :3, 3] += [1.5, 0.0, 0.0]
    ctx = RunContext()
    tc = tcp4.run({"flange_poses": s.touch_poses}, tcp4.Tcp4Params(), ctx)
    fits = [
        nozzle_circle.run({"points": p}, nozzle_circle.NozzleCircleParams(), ctx) for p in s.scans
    ]
    cen = np.array([f["centre_in_tracker"] for f in fits])
    t = tc["flange_from_tcp"][:3, 3]
    svd = tracker_svd.run(
        {"points_in_tracker": cen, "points_in_robot": poses[:, :3, :3] @ t + poses[:, :3, 3]},
        tracker_svd.TrackerSvdParams(),
        ctx,
    )
    ref = refine.run(
        {
            "flange_poses": poses,
            "points_in_tracker": cen,
            "flange_from_tcp": tc["flange_from_tcp"],
            "used": svd["used"],
            "robot_from_tracker": svd["robot_from_tracker"],
            "touch_poses": s.touch_poses,
        },
        refine.RefineParams(),
        ctx,
    )
    panel = apply_transform(invert_transform(s.robot_from_tracker), PANEL_IN_ROBOT)
    true_t = s.flange_from_tcp[:3, 3]

    def at_panel(m: np.ndarray) -> float:
        return float(np.linalg.norm(apply_transform(m, panel) - PANEL_IN_ROBOT))

    flagged = sc.outlier_pose is None or svd["outliers"] == [sc.outlier_pose]
    return {
        "centre": float(np.max(np.linalg.norm(cen - s.centres_in_tracker, axis=1))),
        "cond": tc["condition_number"],
        "tcp": float(np.linalg.norm(t - true_t)),
        "tcp_ref": float(np.linalg.norm(ref["flange_from_tcp"][:3, 3] - true_t)),
        "rot": _rot_deg(svd["robot_from_tracker"], s.robot_from_tracker),
        "rot_ref": _rot_deg(ref["robot_from_tracker"], s.robot_from_tracker),
        "panel": at_panel(svd["robot_from_tracker"]),
        "panel_ref": at_panel(ref["robot_from_tracker"]),
        "t": float(np.linalg.norm(svd["robot_from_tracker"][:3, 3] - s.robot_from_tracker[:3, 3])),
        "rms": svd["rms_mm"],
        "flag_ok": float(flagged),
        "false_flags": float(sc.outlier_pose is None and bool(svd["outliers"])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="runs per scenario")
    seeds = ap.parse_args().seeds
    cols = ("centre", "tcp", "tcp_ref", "rot", "rot_ref", "panel", "panel_ref", "t", "rms")
    head = (
        f"{'scenario':34s} {'ok':>4s} {'cond':>5s} {'centre':>7s} {'tcp4':>7s} "
        f"{'tcp+ref':>7s} {'rot°':>8s} {'rot°+ref':>8s} {'panel':>7s} {'pnl+ref':>7s} "
        f"{'t':>7s} {'svd rms':>7s} {'outl.':>5s} {'s':>5s}"
    )
    print(f"max over {seeds} seeds; errors in mm unless marked °; ok = runs without error")
    print(head)
    print("-" * len(head))
    for sc in SCENARIOS:
        t0 = time.perf_counter()
        rows, failed = [], []
        for seed in range(seeds):
            try:
                rows.append(_one(sc, seed))
            except StageError as err:
                failed.append(str(err))
        secs = (time.perf_counter() - t0) / seeds
        if not rows:
            print(f"{sc.name:34s} {0:4d}  all failed: {failed[0][:80]}")
            continue
        mx = {k: max(r[k] for r in rows) for k in (*cols, "cond")}
        flags = f"{sum(r['flag_ok'] for r in rows):.0f}/{len(rows)}"
        if sc.outlier_pose is None:
            flags = f"{sum(r['false_flags'] for r in rows):.0f}fp"
        print(
            f"{sc.name:34s} {len(rows):4d} {mx['cond']:5.1f} {mx['centre']:7.4f} "
            f"{mx['tcp']:7.4f} {mx['tcp_ref']:7.4f} {mx['rot']:8.5f} {mx['rot_ref']:8.5f} "
            f"{mx['panel']:7.4f} {mx['panel_ref']:7.4f} {mx['t']:7.4f} {mx['rms']:7.4f} "
            f"{flags:>5s} {secs:5.1f}"
        )
        for msg in failed:
            print(f"    failed: {msg[:110]}")


if __name__ == "__main__":
    main()
