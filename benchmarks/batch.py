"""Batch throughput: 20 scans with ``--jobs 1``, ``--jobs 2`` and a Dask LocalCluster.

    .venv/bin/python benchmarks/batch.py [--scans 20] [--synthetic] [--workers 2]

Scans: simulated Z-stringer panels (``gluekit_plugins.sim``, the spec
``samples/panels/z-flat.yaml`` with seeds 0..N-1) through the built-in
pipeline (voxel grid, radius outlier, corner, bspline, bisector, bead, the
FANUC cell), or with ``--synthetic`` (or without the simulator) stepped
planes through the known-answer test plugins of ``gluekit_testkit.batch``.
Prints one row per executor: wall time, scans per hour, peak resident memory
per worker (the batch process itself for ``--jobs 1``), and the statuses, so
a table made of failed scans is seen as such. The three runs must agree on
every result (timings and paths aside); the script says whether they do.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from gluekit.batch import run_batch
from gluekit.batch.executors import DaskExecutor, InlineExecutor, ProcessExecutor
from gluekit.errors import RecipeError
from gluekit.recipe import load_cell

REPO = Path(__file__).resolve().parents[1]


SIM_RECIPE = """gluekit: 1
name: z-stringer-bench
filters:
  - {plugin: voxel_grid, size_mm: 0.5}
  - {plugin: radius_outlier}
extract: {plugin: corner}
fit: {plugin: bspline}
frames: {plugin: bisector}
process: {plugin: bead}
"""


def _simulated(folder: Path, n: int) -> bool:
    try:
        from gluekit_plugins.sim.simulate import simulate_panel
        from gluekit_plugins.sim.spec import PanelSpec
    except ImportError:
        return False
    from gluekit_testkit.scans import write_ply

    spec = PanelSpec.from_yaml(REPO / "samples" / "panels" / "z-flat.yaml")
    for seed in range(n):
        scan = simulate_panel(spec, seed=seed)
        write_ply(folder / f"z-flat-{seed:02d}.ply", np.asarray(scan.points))
    return True


def make_batch(root: Path, n: int, synthetic: bool) -> tuple[Path, Path, Path, str]:
    """Scans, recipe and cell for the benchmark; returns (scans, recipe, cell, kind)."""
    scans = root / "scans"
    scans.mkdir(parents=True)
    cell = REPO / "recipes" / "cells" / "fanuc-m900ia.yaml"
    if not synthetic:
        try:
            load_cell(cell)
        except (RecipeError, OSError) as err:
            print(f"the sample cell does not validate, using synthetic scans: {err}")
            synthetic = True
    if not synthetic and _simulated(scans, n):
        recipe = root / "z.yaml"
        recipe.write_text(SIM_RECIPE)
        return scans, recipe, cell, "simulated"
    from gluekit_testkit.batch import stepped_scan, write_cell, write_recipe

    for i in range(n):
        stepped_scan(scans / f"step-{i:02d}.ply", seed=i, n=1_000_000)
    recipe = write_recipe(root / "step.yaml")
    return scans, recipe, write_cell(root / "cell.yaml"), "synthetic"


def _peak_mb(who: int) -> float:
    return resource.getrusage(who).ru_maxrss / 1024.0


def _comparable(out: Path, rows: list[dict[str, Any]]) -> dict[str, Any]:
    got = {}
    drop = {"timings_s", "stages", "scan", "recipe", "cell", "calibration", "messages", "run"}
    for r in rows:
        path = out / str(r["scan_id"]) / "result.json"
        res = json.loads(path.read_text()) if path.is_file() else {}
        got[r["rel"]] = {k: v for k, v in res.items() if k not in drop}
    return got


def run_one(name: str, executor: Any, scans: Path, recipe: Path, cell: Path, out: Path) -> dict:
    """One timed batch; returns a table row."""
    t0 = time.perf_counter()
    summary = run_batch(scans, out, recipe, cell, executor=executor, progress=False)
    wall = time.perf_counter() - t0
    n = len(summary.rows)
    return {
        "executor": name,
        "workers": executor.workers,
        "wall_s": wall,
        "scans_per_h": 3600.0 * n / wall if wall > 0 else float("nan"),
        "counts": summary.counts,
        "rows": summary.rows,
        "out": out,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--synthetic", action="store_true", help="stepped planes, test plugins")
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="gluekit-bench-batch-"))
    scans, recipe, cell, kind = make_batch(root, args.scans, args.synthetic)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"{args.scans} {kind} scans in {scans}; {os.cpu_count()} CPUs, load average {load}")
    rows = []
    inline = run_one("inline (--jobs 1)", InlineExecutor(), scans, recipe, cell, root / "o1")
    inline["peak_mb"] = _peak_mb(resource.RUSAGE_SELF)
    rows.append(inline)
    pool = ProcessExecutor(args.workers)
    local = run_one(f"processes (--jobs {args.workers})", pool, scans, recipe, cell, root / "o2")
    pool.close()
    local["peak_mb"] = _peak_mb(resource.RUSAGE_CHILDREN)  # largest reaped worker
    rows.append(local)
    if not args.no_dask:
        rows.append(_dask(args.workers, scans, recipe, cell, root / "o3"))
    _table(rows)
    ref = _comparable(rows[0]["out"], rows[0]["rows"])
    same = all(_comparable(r["out"], r["rows"]) == ref for r in rows[1:])
    print(f"identical results across executors: {'yes' if same else 'NO'}")


def _dask(workers: int, scans: Path, recipe: Path, cell: Path, out: Path) -> dict:
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        row = run_one(
            f"dask LocalCluster ({workers} procs)",
            DaskExecutor(client=client),
            scans,
            recipe,
            cell,
            out,
        )
        peaks = client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
        row["peak_mb"] = max(peaks.values())
    return row


def _table(rows: list[dict]) -> None:
    head = (
        f"{'executor':28} {'workers':>7} {'wall s':>8} {'scans/h':>9} "
        f"{'peak MB/worker':>15}  status"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        counts = ", ".join(f"{v} {k}" for k, v in sorted(r["counts"].items()))
        print(
            f"{r['executor']:28} {r['workers']:>7} {r['wall_s']:>8.2f} {r['scans_per_h']:>9.0f} "
            f"{r['peak_mb']:>15.0f}  {counts}"
        )


if __name__ == "__main__":
    main()
