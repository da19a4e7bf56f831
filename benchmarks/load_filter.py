"""Load and filter times on a 5-million-point binary PLY (the core issue's figure).

Usage: .venv/bin/python benchmarks/load_filter.py [--points 5000000]
Prints a table: stage, points in, points out, seconds.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from gluekit_testkit.scans import write_ply

from gluekit.api import RunContext
from gluekit.registry import get_plugin


def panel_points(n: int, seed: int = 0) -> np.ndarray:
    """A 1000 × 250 mm skin with two 25 mm walls, 25 µm noise, 0.1 % outliers (mm)."""
    rng = np.random.default_rng(seed)
    p = np.column_stack([rng.uniform(0, 1000, n), rng.uniform(0, 250, n), np.zeros(n)])
    wall = rng.random(n) < 0.2
    p[wall, 1] = np.where(rng.random(wall.sum()) < 0.5, 80.0, 170.0)
    p[wall, 2] = rng.uniform(0, 25, wall.sum())
    p += rng.normal(0, 0.025, p.shape)
    out = rng.random(n) < 0.001
    p[out] += rng.uniform(-20, 20, (out.sum(), 3))
    return p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--points", type=int, default=5_000_000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = write_ply(Path(tmp) / "big.ply", panel_points(args.points))
        ctx = RunContext()
        rows = []
        ply = get_plugin("loader", "ply")
        t0 = time.perf_counter()
        cloud = ply.run(path, ply.params(), ctx)
        rows.append(("load ply (binary f4)", args.points, len(cloud), time.perf_counter() - t0))
        # the recipes' chain (recipes/*-stringer.yaml): voxel first, then outliers
        for name, params in (
            ("voxel_grid", {"size_mm": 0.35}),
            ("radius_outlier", {"radius_mm": 2.0, "min_neighbors": 5}),
        ):
            f = get_plugin("filter", name)
            n_in = len(cloud)
            t0 = time.perf_counter()
            cloud = f.run(cloud, f.params(**params), ctx)
            rows.append((f"{name} {params}", n_in, len(cloud), time.perf_counter() - t0))
        f = get_plugin("filter", "radius_outlier")
        full = ply.run(path, ply.params(), ctx)
        for radius in (1.0, 2.0):  # the paper's 1 mm, and the recipes' 2 mm, unfiltered input
            t0 = time.perf_counter()
            kept = f.run(full, f.params(radius_mm=radius, min_neighbors=5), ctx)
            rows.append(
                (
                    f"radius_outlier {radius} mm / 5 on all points",
                    len(full),
                    len(kept),
                    time.perf_counter() - t0,
                )
            )
    print(f"{'stage':58} {'in':>10} {'out':>10} {'s':>7}")
    for name, n_in, n_out, sec in rows:
        print(f"{name:58} {n_in:>10} {n_out:>10} {sec:>7.2f}")


if __name__ == "__main__":
    main()
