"""Speed benchmark: a simulated 5-million-point panel with 6 seams through ``gluekit run``.

Writes the scan as PLY (float32; ``--scan PLY`` runs a given one instead), runs the
whole pipeline (load → report) in a fresh process with ``recipes/stringer-panel.yaml``
and the sample FANUC cell, and prints the stage table: per stage its wall and CPU time
(user + sys of all its threads and forked children, from the run's log), the rest of
the process (start-up, imports, hashing, writing), the whole process (``/usr/bin/time
-v``), the cores used ((user + sys) / wall), the file-read floor and peak memory; with
``--one-core`` the run again pinned to one core (``taskset``) and the speed-up of the
free run over it; then the extractor's own phases in-process; then, unless
``--no-paper``, the seed paper's recipe (``recipes/paper.yaml``) on the same scan for
the ratio (with ``--paper-timeout`` seconds; open3d's ISS3D is the slow part).

``--full-size``: the 2.4 m × 8 mixed-stringer preset (``gluekit simulate --preset
fullsize-2400x8``, ~40 M points) and shorter cuts of it (same density, run-outs scaled)
of ~5, 10 and 20 M points, streamed to PLY (``--cache DIR`` keeps them), each through
``gluekit run`` in a fresh process: the stage table as above, one column per size, the
file-read floor being the PLY's bytes read once into memory (warm cache), and peak
memory per million points (the growth curve); ``--one-core`` adds the pinned runs.
CPU times are what to compare on a shared machine: wall times count the other work.

Measured 2026-12-16 (``--full-size --cache DIR``, commit b247db3 for the 40 M row,
d9aa2e2 for the others; load average 9-13 on the 2 cores, the process got 13-21 % of
one core): peak memory 519 / 925 / 1730 / 3354 MB at 4.9 / 9.9 / 19.9 / 39.9 M points
(linear, 84-106 MB per M points); CPU time (user + sys) of the 40 M run 137 s, so the
60 s target needs both cores fully and less work; wall times on that load say little.

Measured 2026-12-25 (``--full-size --sizes 5,40 --cache DIR``, commit cd3312c, load
average 11-18 on the 2 cores: the process got about 20 % of one core, so the wall times
and the cores used say nothing about an idle machine): CPU s (user + sys) per stage at
4.9 / 39.9 M points: load 0.27 / 3.0, voxel 0.93 / 11.3, outliers 1.54 / 14.7, extract
3.99 / 30.0, fit 0.38 / 1.6, acceptance 0.75 / 2.9, solve 0.72 / 5.1, post 0.16 / 1.2,
reach check 2.08 / 17.6, report 0.50 / 0.8, the rest (imports, hashing, writing)
2.7 / 8.3; whole process 14.1 / 96.7 CPU s, peak memory 461 / 2895 MB (94 / 73 MB per
M points); all 16 seams found, held (the fixed FANUC cell cannot reach a 2.4 m panel).
Before/after on the same scans, one process at a time beside other work (commit 30a1257
→ f95ec8f, same seams, verdicts and programs): 40 M points 113.7 → 83.7 CPU s, peak
3351 → 2895 MB (load 8.6-11); the 5 M-point speed panel 17.7-19.8 → 13.7-15.8 CPU s and
18.7-29.3 → 14.7-17.2 s wall (load 3.6-4.6, two runs each; at that load every stage used
one core, so the two-core parts — fits, KD-tree queries and builds, cube keys — were
not measured free). The 60 s target needs the 84 CPU s halved even with both cores.

The track cell (``--cell recipes/cells/fanuc-m900ia-track.yaml``), 2026-12-25, load
average 4.6-5.4 on the 2 cores, commit b4d9797: the 5 M-point speed panel (1.67 m, 3 Z
stringers) is **released**, 6 seams each sealed in one stretch (rail at 200 or 400 mm),
22.2 CPU s / 29.0 s wall, of which the plan's 7 rail-position ratings 6.7 CPU s;
``--full-size --sizes 40 --cache DIR`` (fullsize-2400x8, 39.9 M points) is **released**,
all 16 seams in 31 stretches (each seam in two but s02-right), 94.2 CPU s / 139 s wall,
peak 2892 MB, ratings 34.7 CPU s (2.9-8.6 s per position), check 6.0 CPU s, largest
support residual 0.092 mm. Before
(commit 2328cc7) the 40 M run was held: the preset's random tracker pose put the panel
up to 4.4 m out of the rail's reach (the full-size scans are now made from the sample
cells' tracker, ``in_the_sample_cell``, as ``make_scan`` always was: the panel on the fixture,
its stringers along the rail), and two step seams failed ``fit_residual`` (a support
point 0.73 and 0.375 mm off the fit, mid-panel at panel x −122 and −9 mm, not at the
edges or run-outs): single stations the neighbour test passed because it took the
running median per scan coordinate, which follows a spike on a seam running obliquely
in the scan frame (``_screen.reject_jumps`` now measures across the chain). On that
random-frame scan the largest support residual is now 0.125 mm (all 16 seams).

Measured 2026-12-25, the 5 M-point speed panel (``--no-paper --scan PLY``, 4.99 M
points, 2.77 M after the filters), commit 2328cc7 → d8eefee, alternating runs (same
seams, verdicts, reasons, programs and report scene, also with the track and stations
cells; result.json differs only in 508 skin/wall normal components and one fit RMS, by
≤ 2.3e-16: the one-OpenBLAS-thread change). This environment sets
PYTHONDONTWRITEBYTECODE=1, so every run recompiled gluekit's own sources (~0.3 s; with
``python -m compileall gluekit plugins`` run once the rest is that much less). Three
runs each at load 1.7-2.1 (median; CPU s per stage, base → new): load 0.41 → 0.20,
voxel 0.48 → 0.50, outliers 1.52 → 1.14, extract 4.57 → 4.02, fit 0.28 → 0.28,
acceptance 0.15 → 0.14, solve 0.40 → 0.37, post 0.26 → 0.25, reach check 1.21 → 1.08
(0.94 → 0.62 s wall), report 0.48 → 0.24, the rest (start-up, imports, writing)
2.05 → 1.72; whole process 11.6 → 10.1 CPU s (11.4-12.3 → 9.8-10.9), 9.8 → 9.3 s wall
(9.4-10.0 → 8.2-9.9), peak 481 → 459 MB. At load 3.9-5.9 (four runs each, d320d34):
14.3 → 11.9 CPU s, 21.9 → 17.9 s wall; the forked parts' CPU time varies most there
(extract 3.9-5.8 CPU s), so compare medians. No run was on an idle machine (before:
10.6 s wall, 13.6 CPU s at load 0.7, the day's only quiet minute). The 5 s target is
not met: ~10 CPU s are left, about 1 s of them imports (scipy alone 0.4 s) and 4 s the
extractor, of which the fits use both cores.

Measured 2026-12-25 on an idle machine (load average 1.0-1.4: the benchmark's own run;
nothing else running), main after the speed5, trackfull and placecloud merges (0e798fb
and its test fixes, before 95e2591 forked the track's ratings):
the 5 M-point speed panel (``--no-paper --scan PLY``, 4.99 M points), three runs: 10.3 /
10.5 / 11.4 s wall, 13.1 / 13.5 / 14.4 CPU s (extract 3.3-4.3 s wall, 4.7-5.9 CPU s;
radius outlier 0.85-1.02 s; reach check 0.65-0.96 s; start-up, imports and writing
2.4-2.7 s), 451 MB, held (a 1.67 m panel beyond one arm's reach) — the 5 s target is
not met; with the track cell: released, 15.5 s wall (the 7 rail positions rated before
the ratings were forked). 40 M points (``--full-size --sizes 40 --cache DIR``, the scan
made in the cell): fixed FANUC cell 45.2 s wall, 61.4 CPU s, 2875 MB (72 MB per M
points), held (out of one arm's reach), 16 seams; the track cell 70.3 s wall, 83.0 CPU s,
2875 MB, **released**, 16 seams — of that, 26 s were the 7 rail positions rated one
after the other on one core; with the ratings per path over both cores (95e2591, load
1.3): 62.7 s wall, 91.8 CPU s, released, the ratings 18.2 s wall (34.9 CPU s: the
forked children's IK costs more CPU than one process's).

Usage: ``python benchmarks/speed.py [--points 5e6 | --scan PLY] [--no-paper]
[--paper-timeout 1800] [--one-core] [--full-size [--sizes 5,10,20,40] [--cache DIR]]
[--cell CELL]``.
"""

from __future__ import annotations

import gluekit  # noqa: F401 - first, before numpy: one OpenBLAS thread, as `gluekit run` has

# isort: split
import argparse
import hashlib
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml
from gluekit_plugins.extractors import corner
from gluekit_plugins.sim import PanelSpec, simulate_panel
from gluekit_plugins.sim.presets import preset
from gluekit_plugins.sim.stream import stream_panel
from gluekit_plugins.sim.writers import write_ply
from gluekit_testkit.scans import in_the_sample_cell

from gluekit.api import Cloud, RunContext

REPO = Path(__file__).resolve().parents[1]
CELL = REPO / "recipes" / "cells" / "fanuc-m900ia.yaml"
_cell = CELL  # --cell (e.g. the track cell, which can seal a full-size panel)


def make_scan(points: float, folder: Path) -> tuple[Path, int]:
    """Simulate 3 Z stringers (6 step seams), long enough for ~``points`` points."""
    length = float(np.clip(600.0 * points / 1.8e6, 100.0, 5000.0))
    spec = PanelSpec.example(profile="z", skin="cylinder", stringers=3, length_mm=length)
    scan = simulate_panel(in_the_sample_cell(spec), seed=11)
    path = write_ply(folder / "panel.ply", scan.points)
    (folder / "panel.truth.json").write_text(json.dumps(scan.truth))
    return path, len(scan.points)


def fullsize_spec(points_m: float) -> PanelSpec:
    """The ``fullsize-2400x8`` preset (~40 M points) cut to ~``points_m`` million points:
    length and run-outs scaled by ``points_m / 40``, same line pitch (same density);
    scanned from the sample cells' tracker (``in_the_sample_cell``), not the preset's random one."""
    spec = in_the_sample_cell(preset("fullsize-2400x8"))
    if points_m >= 40.0:
        return spec
    scale = points_m / 40.0
    data = spec.model_dump()
    data["name"] = f"fullsize-2400x8-{points_m:g}M"
    data["skin"]["length_mm"] *= scale
    for s in data["stringers"]:
        s["x_start_mm"] *= scale
        s["x_end_mm"] = None if s["x_end_mm"] is None else s["x_end_mm"] * scale
    return PanelSpec.model_validate(data)


def streamed_scan(spec: PanelSpec, cache: Path) -> tuple[Path, float]:
    """``spec`` streamed to ``cache/<name>-<hash>/<name>.ply`` (the layout of
    ``benchmarks/seam_sets.py``, so their caches are shared), reused when it exists;
    returns the PLY and the seconds spent simulating (0 when reused)."""
    key = hashlib.sha256(spec.model_dump_json().encode()).hexdigest()[:12]
    folder = cache / f"{spec.name}-{key}"
    ply = folder / f"{spec.name}.ply"
    if ply.exists():
        return ply, 0.0
    t0 = time.perf_counter()
    stream_panel(spec, folder)
    return ply, time.perf_counter() - t0


def read_floor_s(path: Path) -> float:
    """Seconds to read ``path``'s bytes into memory once (warm page cache: a first read
    loads it, the second is timed): what any loader must spend at least."""
    size = path.stat().st_size
    with path.open("rb", buffering=0) as f:
        f.readinto(bytearray(size))
    t0 = time.perf_counter()
    with path.open("rb", buffering=0) as f:
        f.readinto(bytearray(size))
    return time.perf_counter() - t0


#: A stage's line in a run's log.txt: name, wall s, CPU s (user + sys, its threads and
#: forked children; gluekit.orchestrator._Run.stage).
STAGE_LINE = re.compile(r"INFO \[(.+)\] done in ([\d.]+) s \(cpu ([\d.]+) s\)")


def stage_times(log: Path) -> dict[str, tuple[float, float]]:
    """Stage → (wall s, CPU s) from a run's log.txt, in run order."""
    out: dict[str, tuple[float, float]] = {}
    for m in STAGE_LINE.finditer(log.read_text(encoding="utf-8")):
        out[m.group(1)] = (float(m.group(2)), float(m.group(3)))
    return out


def load_average() -> str:
    """The machine's 1/5/15-minute load average (2 cores shared by other work)."""
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def timed_run(scan: Path, recipe: Path, out: Path, timeout: float, one_core: bool = False) -> dict:
    """``gluekit run`` under /usr/bin/time -v: wall s, CPU s, peak MB, stage times
    (wall, CPU) from its log, result.json's status."""
    pin = ["taskset", "-c", str(min(os.sched_getaffinity(0)))] if one_core else []
    cmd = [
        *pin,
        "/usr/bin/time",
        "-v",
        str(REPO / ".venv" / "bin" / "gluekit"),
        "run",
        str(scan),
        "--recipe",
        str(recipe),
        "--cell",
        str(_cell),
        "-o",
        str(out),
    ]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        nan = float("nan")
        return {
            "wall_s": float("inf"),
            "cpu_s": nan,
            "cores": nan,
            "peak_mb": nan,
            "timings": {},
            "stages": {},
            "status": "timeout",
            "seams": 0,
            "points": 0,
        }
    wall = time.perf_counter() - t0
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr)
    cpu = [float(m) for m in re.findall(r"(?:User|System) time \(seconds\): ([\d.]+)", proc.stderr)]
    result = json.loads(next(out.glob("*/result.json")).read_text())
    cpu_s = sum(cpu) if len(cpu) == 2 else float("nan")
    return {
        "wall_s": wall,
        "cpu_s": cpu_s,
        "cores": cpu_s / wall,
        "peak_mb": int(rss.group(1)) / 1024 if rss else float("nan"),
        "timings": result.get("timings_s", {}),
        "stages": stage_times(next(out.glob("*/log.txt"))),
        "status": result.get("status"),
        "seams": len(result.get("seams", [])),
        "points": result.get("scan", {}).get("points", 0),
    }


def extractor_phases(points: np.ndarray, params: dict) -> list[tuple[str, float]]:
    """Wall time of the corner extractor's phases, in-process, on the recipe's filtered
    cloud: its own steps timed as ``corner.run`` calls them (wrapped, not re-created)."""
    spent: dict[str, float] = defaultdict(float)
    fit_calls = ["pass 1 fits (thinned cloud)", "pass 2 fits (all points)"]

    def timed(name, fn):
        def wrapper(*args, **kwargs):
            label = name
            if name == "fits":  # corner.run fits pass 1, pass 2, then any extensions
                label = fit_calls.pop(0) if fit_calls else "seams followed past their stations"
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[label] += time.perf_counter() - t0

        return wrapper

    patched = {
        "_coarse": "skin cloud (2 mm voxel centroids)",
        "fit_skin": "skin model (RANSAC quadratic + spline)",
        "_stations": "foot raster, fragments, chains",
        "locate": "fits",
    }
    originals = {name: getattr(corner, name) for name in patched}
    for name, label in patched.items():
        setattr(corner, name, timed(label, originals[name]))
    try:
        t0 = time.perf_counter()
        corner.run(Cloud(points), corner.CornerParams(**params), RunContext())
        whole = time.perf_counter() - t0
    finally:
        for name, fn in originals.items():
            setattr(corner, name, fn)
    out = list(spent.items())
    out.append(("the rest (panel coordinates, joins, labels)", whole - sum(spent.values())))
    out.append(("corner extractor, whole", whole))
    return out


def recipe_filtered(scan: Path, recipe: Path) -> tuple[np.ndarray, dict]:
    """The scan through the recipe's filters, and its extractor parameters."""
    from gluekit.registry import get_registry

    get = get_registry().get
    spec = yaml.safe_load(recipe.read_text())
    ctx = RunContext()
    ply = get("loader", "ply")
    cloud = ply.run(scan, ply.params(), ctx)
    for f in spec["filters"]:
        args = {k: v for k, v in f.items() if k != "plugin"}
        plugin = get("filter", f["plugin"])
        cloud = plugin.run(cloud, plugin.params(**args), ctx)
    extract = {k: v for k, v in spec["extract"].items() if k != "plugin"}
    return np.asarray(cloud.points), extract


def full_size(sizes_m: list[float], cache: Path, out: Path, one_core: bool) -> None:
    """Simulate (or reuse) and run each size; print the stage table and the growth curve
    (and with ``one_core`` the same runs pinned to one core, and the speed-up)."""
    rows: list[tuple[float, Path, float, dict]] = []
    recipe = REPO / "recipes" / "stringer-panel.yaml"
    for m in sizes_m:
        scan, sim_s = streamed_scan(fullsize_spec(m), cache)
        how = f"simulated in {sim_s:.0f} s" if sim_s else "reused"
        print(f"{m:g} M: {scan} ({scan.stat().st_size / 1e6:.0f} MB, {how})", flush=True)
        run = timed_run(scan, recipe, out / f"{m:g}M", 3600)
        rows.append((m, scan, read_floor_s(scan), run))
    print(f"\n{load_average()} (2 cores; other work on the machine counts in the wall times)")
    print_stage_table([r for *_, r in rows], [fl for _, _, fl, _ in rows])
    if one_core:
        print_speedup(
            [r for *_, r in rows],
            [timed_run(scan, recipe, out / f"{m:g}M-1", 3600, True) for m, scan, *_ in rows],
        )
    print("targets: 40 M points <= 60 s and <= 8 GB; memory linear in points")


def print_speedup(both: list[dict], one: list[dict]) -> None:
    """The runs pinned to one core beside the free ones: wall s, and the speed-up."""
    width = 24
    print(f"\n{load_average()}")
    print(
        f"{'one core (taskset): wall s, CPU s':34s}"
        + "".join(f"{r['wall_s']:9.2f} {r['cpu_s']:7.2f}      ".rjust(width) for r in one)
    )
    print(
        f"{'speed-up (one core / free wall)':34s}"
        + "".join(f"{a['wall_s'] / b['wall_s']:{width}.2f}" for a, b in zip(one, both, strict=True))
    )


def print_stage_table(runs: list[dict], floors: list[float]) -> None:
    """Per stage and run: wall s / CPU s; then the whole process, the rest (start-up,
    imports, hashing, result writing), cores used, the file-read floor, peak memory."""
    width = 24
    stages = list(dict.fromkeys(k for r in runs for k in r["stages"]))
    print(f"{'points':34s}" + "".join(f"{r['points']:>{width},}" for r in runs))
    print(f"{'stage':34s}" + f"{'wall s  CPU s  cores':>{width}s}" * len(runs))

    def pair(wall: float, cpu: float) -> str:
        cores = cpu / wall if wall > 0 else float("nan")
        return f"{wall:9.2f} {cpu:7.2f} {cores:5.2f}".rjust(width)

    for stage in stages:
        cells = [r["stages"].get(stage, (float("nan"),) * 2) for r in runs]
        print(f"{stage:34s}" + "".join(pair(*c) for c in cells))
    rest = [
        (
            r["wall_s"] - sum(w for w, _ in r["stages"].values()),
            r["cpu_s"] - sum(c for _, c in r["stages"].values()),
        )
        for r in runs
    ]
    print(f"{'rest (start-up, imports, writing)':34s}" + "".join(pair(*c) for c in rest))
    print(f"{'whole process':34s}" + "".join(pair(r["wall_s"], r["cpu_s"]) for r in runs))
    table = [
        ("cores used ((user+sys)/wall)", lambda fl, r: f"{r['cores']:{width}.2f}"),
        ("file-read floor (s)", lambda fl, r: f"{fl:{width}.2f}"),
        ("peak memory (MB)", lambda fl, r: f"{r['peak_mb']:{width}.0f}"),
        (
            "peak memory per M points (MB)",
            lambda fl, r: f"{r['peak_mb'] / max(r['points'], 1) * 1e6:{width}.1f}",
        ),
        ("status / seams", lambda fl, r: f"{r['status']} {r['seams']}".rjust(width)),
    ]
    for label, cell in table:
        print(f"{label:34s}" + "".join(cell(fl, r) for fl, r in zip(floors, runs, strict=True)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=float, default=5e6, help="scan size (points)")
    ap.add_argument("--no-paper", action="store_true", help="skip the paper recipe")
    ap.add_argument("--paper-timeout", type=float, default=1800.0, help="seconds")
    ap.add_argument("--full-size", action="store_true", help="the 5-40 M point curve")
    ap.add_argument("--sizes", default="5,10,20,40", help="full size: million points")
    ap.add_argument("--cache", type=Path, default=None, help="full size: keep the scans here")
    ap.add_argument("--scan", type=Path, default=None, help="a PLY to run instead of simulating")
    ap.add_argument(
        "--one-core", action="store_true", help="also run pinned to one core: the speed-up"
    )
    ap.add_argument(
        "--cell",
        type=Path,
        default=CELL,
        help="the cell to plan for (default the fixed FANUC cell; "
        "recipes/cells/fanuc-m900ia-track.yaml seals a full-size panel)",
    )
    args = ap.parse_args()
    global _cell
    _cell = args.cell
    print(f"cell: {_cell.relative_to(REPO) if _cell.is_relative_to(REPO) else _cell}")
    if args.full_size:
        with tempfile.TemporaryDirectory() as tmp:
            sizes = [float(v) for v in args.sizes.split(",")]
            full_size(sizes, args.cache or Path(tmp) / "scans", Path(tmp) / "runs", args.one_core)
        return
    with tempfile.TemporaryDirectory() as tmp:
        tmp_dir = Path(tmp)
        t0 = time.perf_counter()
        if args.scan is None:
            scan, n = make_scan(args.points, tmp_dir)
            print(f"simulated {n:,} points in {time.perf_counter() - t0:.1f} s: {scan.name}")
        else:
            scan = args.scan
        recipe = REPO / "recipes" / "stringer-panel.yaml"
        ours = timed_run(scan, recipe, tmp_dir / "ours", 1800)
        print(
            f"\ngluekit run, recipes/stringer-panel.yaml: status {ours['status']}, "
            f"{ours.get('seams')} seams"
        )
        print(load_average())
        print_stage_table([ours], [read_floor_s(scan)])
        if args.one_core:
            print_speedup([ours], [timed_run(scan, recipe, tmp_dir / "one", 1800, True)])
        points, extract = recipe_filtered(scan, REPO / "recipes" / "stringer-panel.yaml")
        print(f"\ncorner extractor phases on the recipe's filtered cloud ({len(points):,} points)")
        for name, sec in extractor_phases(points, extract):
            print(f"{name:40s} {sec:9.2f}")
        if not args.no_paper:
            paper = timed_run(
                scan, REPO / "recipes" / "paper.yaml", tmp_dir / "paper", args.paper_timeout
            )
            print(f"\ngluekit run, recipes/paper.yaml: status {paper['status']}")
            for stage, sec in paper["timings"].items():
                print(f"{stage:40s} {sec:9.2f}")
            print(f"{'process wall time':40s} {paper['wall_s']:9.2f}")
            print(f"{'peak memory (MB)':40s} {paper['peak_mb']:9.0f}")
            print(f"ratio paper / ours (wall): {paper['wall_s'] / ours['wall_s']:.1f}x")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
