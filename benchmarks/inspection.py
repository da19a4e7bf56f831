"""Bead inspection benchmark: simulated before/after pairs nobody tuned on, and a 5 M-point one.

Accuracy (``--pairs N``, default 8): random panels (``random_pair``: profile z/l/t/j/hat,
with and without heel or foot flanges, flat or cylindrical skin, bow, sag, twist; beads
of random legs and bulge; 1–3 random defects per seam of random kind, length 5–25 mm,
scale and offset), the sample cell's tracker frame, the default scanner (0.75 mm lines,
0.25 mm points, σ 25 µm, outliers, stray points) without dropped stretches (a dropout
over a seam is reported as unseen, a rescan, not as a defect). Each pair is planned with
its profile's recipe (reports and checks off; the process stage's bead radius set so
that πr² is the beads' planned section, as a process engineer would), then inspected
with ``bead_profile``; the area tolerances are 0.75 × the smallest and 1.35 × the
largest seam's planned section. Scored against the simulator's bead truth:

* defects ≥ 5 mm on a planned seam: found when one of the same kind has both ends
  within 2 mm; defects on a corner the plan has no seam for (the extractor did not
  find it) are counted apart;
* false: reported defects no true defect of their kind overlaps;
* on clean stretches (≥ 3 mm from every defect end and seam end): skin and wall leg
  error RMS (mm), area error RMS (%); offset: worst error inside offset stretches.

Speed (``--speed``): a 1 m panel of five mixed stringers (10 seams, ~5.2 M points per
scan, two defects), planned once, then inspected end to end by
``gluekit.inspection.inspect_scan`` in a fresh process, as ``gluekit inspect`` would:
the stage table (each stage's wall and CPU time, user + sys of all its threads, and
their ratio: the cores it kept busy), the time outside the stages, inspect_scan's
total, and the whole process's (interpreter start and imports included, from
``getrusage``). The machine is shared: ``uptime`` is printed before and after; the
wall time says as much about the others' load as about gluekit, the CPU time less so.

Usage: ``python benchmarks/inspection.py [--pairs N] [--seed S] [--speed] [--keep DIR]``.
(Run as a script, this file's folder would shadow the standard library's ``inspect``;
it takes that folder off ``sys.path`` before importing anything else.)
"""

# ruff: noqa: E402, PTH100, PTH120
from __future__ import annotations

import os
import sys

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

import argparse
import json
import os
import resource
import shutil
import subprocess
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml
from gluekit_plugins.inspect.bead_profile import BeadProfileParams, run
from gluekit_plugins.loaders import ply
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.geometry import build_panel
from gluekit_plugins.sim.spec import BeadDefect, SealSpec
from gluekit_plugins.sim.writers import write_ply
from scipy.spatial import cKDTree

from gluekit.api import InspectionJob, RunContext
from gluekit.inspection.inputs import plan_curves, planned, read_plan
from gluekit.orchestrator import run_scan
from gluekit.recipe import load_cell, load_recipe

REPO = Path(__file__).resolve().parents[1]
CELL = REPO / "recipes" / "cells" / "fanuc-m900ia.yaml"
TRACKER = yaml.safe_load((REPO / "samples" / "panels" / "z-flat.yaml").read_text())["tracker"]
END_MM = 3.0
PLUGIN = "gluekit_plugins.inspect.bead_profile"


def random_pair(rng: np.random.Generator, seed: int) -> PanelSpec:
    """A random sealed panel (see the module docstring)."""
    profile = str(rng.choice(["z", "l", "t", "j", "hat"]))
    kw: dict = {"profile": profile, "bow_mm": float(rng.uniform(-2, 2))}
    if profile in ("z", "l") and rng.random() < 0.4:
        kw["heel_mm"] = 0.0
    if profile == "hat" and rng.random() < 0.4:
        kw["foot_width_mm"] = 0.0
    n = int(rng.integers(1, 3))
    skin = {"length_mm": float(rng.uniform(150, 240)), "sag_mm": float(rng.uniform(0, 1.5))}
    if rng.random() < 0.4:
        skin |= {"shape": "cylinder", "hoop_radius_mm": float(rng.uniform(1500, 3000))}
    spec = PanelSpec(
        name=f"pair{seed}",
        seed=seed,
        skin=SkinSpec(**skin, twist_rad=float(rng.uniform(0, 0.003))),
        stringers=tuple(StringerSpec(**kw) for _ in range(n)),
        scanner=ScannerSpec(gaps_per_pass=0.0),
        tracker=TRACKER,
    )
    _, mesh = build_panel(spec)
    defects = []
    for corner in mesh.seams:
        length = float(np.sum(np.linalg.norm(np.diff(corner.points, axis=0), axis=1)))
        at = 8.0
        for _ in range(int(rng.integers(1, 4))):
            size = float(rng.uniform(5, 25))
            start = at + float(rng.uniform(10, 40))
            if start + size > length - 8.0:
                break
            defects.append(_defect(rng, corner.id, start, start + size))
            at = start + size
    seal = SealSpec(
        skin_leg_mm=float(rng.uniform(3.5, 5.5)),
        wall_leg_mm=float(rng.uniform(2.0, 3.0)),
        bulge=float(rng.uniform(0.05, 0.3)),
        defects=tuple(defects),
    )
    return spec.model_copy(update={"seal": seal})


def _defect(rng: np.random.Generator, seam: str, s0: float, s1: float) -> BeadDefect:
    kind = str(rng.choice(["gap", "thin", "excess", "offset"]))
    extra: dict = {}
    if kind == "thin":
        extra["scale"] = float(rng.uniform(0.4, 0.62))
    elif kind == "excess":
        extra["scale"] = float(rng.uniform(1.6, 2.0))
    elif kind == "offset":
        extra["offset_mm"] = float(rng.uniform(1.0, 3.0))
    return BeadDefect(kind=kind, seam=seam, s0_mm=s0, s1_mm=s1, **extra)  # type: ignore[arg-type]


def plan_pair(spec: PanelSpec, folder: Path) -> tuple[Path, Path, Path, dict]:
    """Simulate before/after, plan the before-scan: (before, after, result.json, truth)."""
    before, after = simulate_panel(spec), simulate_panel(spec, sealed=True)
    b = write_ply(folder / f"{spec.name}.ply", before.points, None, None, "float32")
    a = write_ply(folder / f"{spec.name}-after.ply", after.points, None, None, "float32")
    truth = after.bead_truth
    areas = [t["planned"]["area_mm2"] for t in truth["seams"]]
    radius = float(np.sqrt(np.mean(areas) / np.pi))
    profile = spec.stringers[0].profile
    recipe = load_recipe(
        REPO / "recipes" / f"{profile}-stringer.yaml", [f"process.bead_radius_mm={radius:.4f}"]
    )
    recipe = replace(recipe, checks=(), reports=(), nominal=None)  # not the sample's design
    run_scan(b, recipe, load_cell(CELL), folder / "out")
    return b, a, folder / "out" / spec.name / "result.json", truth


def score(ins, plan_curve_pts: dict, truth: dict) -> dict:
    """Counts and errors of one inspection against its bead truth (module docstring)."""
    out = {"found": {}, "total": {}, "no_seam": {}, "false": 0, "unseen": 0}
    err = {"skin": [], "wall": [], "area": [], "offset": []}
    matched_truth = set()
    for seam in ins.seams:
        st = seam.stations
        t = min(
            truth["seams"],
            key=lambda ts: float(
                np.median(cKDTree(np.array(ts["stations"]["xyz"])).query(st.xyz)[0])
            ),
        )
        if float(np.median(cKDTree(np.array(t["stations"]["xyz"])).query(st.xyz)[0])) > 1.0:
            continue
        matched_truth.add(t["id"])
        out["unseen"] += len(seam.unseen_mm)
        _score_seam(seam, t, truth, out, err)
    for d in truth["defects"]:
        if d["seam"] not in matched_truth and d["length_mm"] >= 5.0:
            out["no_seam"][d["kind"]] = out["no_seam"].get(d["kind"], 0) + 1
    return out | {"err": err}


def _score_seam(seam, t: dict, truth: dict, out: dict, err: dict) -> None:
    st = seam.stations
    txyz = np.array(t["stations"]["xyz"])
    ts = np.array(t["stations"]["s_mm"])
    _, idx = cKDTree(txyz).query(st.xyz)
    true = [d for d in truth["defects"] if d["seam"] == t["id"]]
    used = set()
    for d in true:
        if d["length_mm"] < 5.0:
            continue
        ends = np.sort(st.s_mm[cKDTree(st.xyz).query(np.array([d["start_xyz"], d["end_xyz"]]))[1]])
        out["total"][d["kind"]] = out["total"].get(d["kind"], 0) + 1
        for k, f in enumerate(seam.defects):
            if f.kind == d["kind"] and max(abs(f.s0_mm - ends[0]), abs(f.s1_mm - ends[1])) <= 2.0:
                out["found"][d["kind"]] = out["found"].get(d["kind"], 0) + 1
                used.add(k)
                break
    for k, f in enumerate(seam.defects):
        if k in used:
            continue
        overl = [d for d in true if d["kind"] == f.kind and _overlaps(st, f, d)]
        if not overl:
            out["false"] += 1
    clean = st.present & st.observed & (st.s_mm > END_MM) & (st.s_mm < st.s_mm[-1] - END_MM)
    for d in true:
        clean &= ~((ts[idx] > d["s0_mm"] - END_MM) & (ts[idx] < d["s1_mm"] + END_MM))
        if d["kind"] == "offset":
            inner = (ts[idx] > d["s0_mm"] + END_MM) & (ts[idx] < d["s1_mm"] - END_MM) & st.present
            truth_off = np.array(t["stations"]["offset_mm"])[idx]
            err["offset"].append(st.offset_mm[inner] - truth_off[inner])
    tv = {k: np.array(t["stations"][k])[idx] for k in ("skin_leg_mm", "wall_leg_mm", "area_mm2")}
    err["skin"].append(st.skin_leg_mm[clean] - tv["skin_leg_mm"][clean])
    err["wall"].append(st.wall_leg_mm[clean] - tv["wall_leg_mm"][clean])
    err["area"].append((st.area_mm2[clean] - tv["area_mm2"][clean]) / tv["area_mm2"][clean])


def _overlaps(st, f, d: dict) -> bool:
    ends = np.sort(st.s_mm[cKDTree(st.xyz).query(np.array([d["start_xyz"], d["end_xyz"]]))[1]])
    return f.s0_mm < ends[1] and f.s1_mm > ends[0]


def inspect_pair(before: Path, after: Path, plan: Path, truth: dict) -> tuple[object, float]:
    """Run ``bead_profile`` on the pair with tolerances from the planned sections."""
    result, _ = read_plan(plan)
    area, volume = planned(result)
    ctx = RunContext(scan_path=after)
    a = ply.run(after, ply.plugin.params(), ctx)
    b = ply.run(before, ply.plugin.params(), ctx)
    seam_areas = [t["planned"]["area_mm2"] for t in truth["seams"]]
    params = BeadProfileParams(
        area_min_mm2=0.75 * min(seam_areas), area_max_mm2=1.35 * max(seam_areas)
    )
    job = InspectionJob(a, tuple(plan_curves(result)), b, area, volume)
    t0 = time.perf_counter()
    return run(job, params, ctx), time.perf_counter() - t0


def accuracy(pairs: int, seed: int, folder: Path) -> None:
    rng = np.random.default_rng(seed)
    tot = {"found": {}, "total": {}, "no_seam": {}, "false": 0, "unseen": 0}
    err: dict[str, list] = {"skin": [], "wall": [], "area": [], "offset": []}
    print(
        f"{'pair':>8} {'profile':>7} {'seams':>5} {'defects':>7} {'found':>5} {'false':>5} "
        f"{'skin RMS':>8} {'area RMS%':>9} {'s':>5}"
    )
    for k in range(pairs):
        spec = random_pair(rng, seed * 100 + k)
        b, a, plan, truth = plan_pair(spec, folder)
        ins, secs = inspect_pair(b, a, plan, truth)
        got = score(ins, {}, truth)
        for key in ("false", "unseen"):
            tot[key] += got[key]
        for key in ("found", "total", "no_seam"):
            for kind, n in got[key].items():
                tot[key][kind] = tot[key].get(kind, 0) + n
        for key, v in got["err"].items():
            err[key] += v
        skin = np.concatenate(got["err"]["skin"]) if got["err"]["skin"] else np.zeros(0)
        area = np.concatenate(got["err"]["area"]) if got["err"]["area"] else np.zeros(0)
        print(
            f"{spec.name:>8} {spec.stringers[0].profile:>7} {len(ins.seams):>5} "
            f"{sum(got['total'].values()):>7} {sum(got['found'].values()):>5} {got['false']:>5} "
            f"{_rms(skin):8.3f} {100 * _rms(area):9.2f} {secs:5.1f}"
        )
    _summary(tot, err)


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(v**2))) if v.size else float("nan")


def _summary(tot: dict, err: dict) -> None:
    cat = {k: np.concatenate(v) if v else np.zeros(0) for k, v in err.items()}
    print()
    print("| measure | target | got |")
    print("|---|---|---|")
    for kind in ("gap", "thin", "excess", "offset"):
        n, f = tot["total"].get(kind, 0), tot["found"].get(kind, 0)
        print(
            f"| {kind} defects ≥ 5 mm on planned seams found, both ends ≤ 2 mm | all | {f} / {n} |"
        )
    lost = ", ".join(f"{k} {n}" for k, n in sorted(tot["no_seam"].items())) or "none"
    print(f"| defects on corners the plan has no seam for (extractor) | — | {lost} |")
    print(f"| false defects | 0 | {tot['false']} |")
    print(f"| unseen stretches (rescan) | — | {tot['unseen']} |")
    print(f"| skin leg error RMS, clean stretches | ≤ 0.1 mm | {_rms(cat['skin']):.3f} mm |")
    print(f"| wall leg error RMS, clean stretches | — | {_rms(cat['wall']):.3f} mm |")
    print(f"| area error RMS, clean stretches | ≤ 5 % | {100 * _rms(cat['area']):.2f} % |")
    worst = float(np.abs(cat["offset"]).max()) if cat["offset"].size else float("nan")
    print(f"| offset error, worst inside offset stretches | ≤ 0.2 mm | {worst:.3f} mm |")
    print(f"| offset error RMS inside offset stretches | — | {_rms(cat['offset']):.3f} mm |")
    print(f"| clean stations scored | — | {cat['skin'].size} |")


BIG = """
gluekit: 1
name: big
seed: 4242
skin: {shape: flat, length_mm: 1000, sag_mm: 2.0, twist_rad: 0.002}
stringer_pitch_mm: 150
stringers:
  - {profile: z, bow_mm: 1.5}
  - {profile: l, bow_mm: -1.0}
  - {profile: t, bow_mm: 0.8}
  - {profile: j, bow_mm: -2.0}
  - {profile: hat, bow_mm: 1.2}
scanner: {gaps_per_pass: 0.0, chunk_lines: 400}
outputs: {formats: [ply], stream: true}
seal:
  skin_leg_mm: 4.6
  wall_leg_mm: 3.0
  defects:
    - {kind: gap, seam: s00-left-step, s0_mm: 300, s1_mm: 320}
    - {kind: thin, seam: s02-right-step, s0_mm: 500, s1_mm: 530}
"""


#: The speed run's stages: (label, module, attribute) of the function that is the stage.
STAGES = (
    ("resolve: plan, recipe, cell (plugin imports)", "gluekit.inspection.run", "resolve"),
    ("load: both scans read and hashed", "gluekit.inspection.run", "_load"),
    ("register: check on the plan's scan (ICP if moved)", PLUGIN, "_register_after"),
    ("crop: both scans to the seams' bands", PLUGIN, "_crop"),
    ("measure: sections, profiles, toes per seam", PLUGIN, "_measure_seams"),
    ("judge: defects, verdicts", PLUGIN, "_judge"),
    ("rework: touch-up programs, parsed, checked", "gluekit.inspection.run", "_rework"),
    ("reports: inspection page", "gluekit.inspection.run", "_reports"),
    ("write: inspection.json (model, file)", "gluekit.inspection.run", "_model"),
    ("write: inspection.json (model, file)", "gluekit.inspection.run", "write_inspection"),
)


def _clock(stages: dict[str, list[float]]) -> None:
    """Wrap every ``STAGES`` function to add its wall and CPU time (all threads) to
    ``stages[label]``; the stages do not overlap, so the CPU time is theirs."""
    import importlib

    for label, module, name in STAGES:
        mod = importlib.import_module(module)
        fn = getattr(mod, name)

        def timed(*args, _fn=fn, _label=label, **kwargs):
            w, c = time.perf_counter(), time.process_time()
            try:
                return _fn(*args, **kwargs)
            finally:
                got = stages.setdefault(_label, [0.0, 0.0])
                got[0] += time.perf_counter() - w
                got[1] += time.process_time() - c

        setattr(mod, name, timed)


def speed_child(folder: Path) -> None:
    """In a fresh process: inspect the big pair with the stage clocks; JSON on stdout."""
    from gluekit.api import usable_cores

    stages: dict[str, list[float]] = {}
    _clock(stages)
    from gluekit.inspection.run import inspect_scan

    w, c = time.perf_counter(), time.process_time()
    result = inspect_scan(folder / "big-after.ply", folder / "out" / "big" / "result.json",
                          out_root=folder / "speed-out")  # fmt: skip
    wall, cpu = time.perf_counter() - w, time.process_time() - c
    after = result["after_scan"]["points"]
    before = (result.get("before_scan") or {}).get("points", 0)
    print(json.dumps({"stages": stages, "wall": wall, "cpu": cpu, "status": result["status"],
                      "seams": len(result["seams"]), "after": after, "before": before,
                      "cores": usable_cores()}))  # fmt: skip


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def speed(folder: Path) -> None:
    """The 5 M-point inspection in a fresh process: its stage table (module docstring)."""
    from gluekit_plugins.sim.cli import main as simulate

    spec = folder / "big.yaml"
    spec.write_text(BIG, encoding="utf-8")
    if not (folder / "big-after.ply").is_file():
        assert simulate([str(spec), "-o", str(folder)]) == 0
    plan = folder / "out" / "big" / "result.json"
    if not plan.is_file():
        recipe = replace(
            load_recipe(REPO / "recipes" / "stringer-panel.yaml"), checks=(), reports=()
        )
        run_scan(folder / "big.ply", recipe, load_cell(CELL), folder / "out")
    load0 = _uptime()
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    child = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--speed-child", str(folder)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    process_wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if child.returncode != 0:
        raise SystemExit(f"the speed run failed:\n{child.stderr[-3000:]}")
    got = json.loads(child.stdout.strip().splitlines()[-1])
    process_cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    print()
    print(
        f"5 M-point inspection: {got['after']} after-scan and {got['before']} before-scan "
        f"points, {got['seams']} seams, status {got['status']}; {got['cores']} cores used "
        f"(of {os.cpu_count()})"
    )
    print(f"before: {load0}")
    print(f"after:  {_uptime()}")
    print()
    print("| stage | wall s | CPU s | cores busy (CPU / wall) |")
    print("|---|---|---|---|")
    for label, (wall, cpu) in got["stages"].items():
        print(f"| {label} | {wall:.2f} | {cpu:.2f} | {cpu / max(wall, 1e-9):.2f} |")
    rest_w = got["wall"] - sum(w for w, _ in got["stages"].values())
    rest_c = got["cpu"] - sum(c for _, c in got["stages"].values())
    print(f"| other (outside the stages) | {rest_w:.2f} | {rest_c:.2f} | |")
    print(
        f"| **inspect_scan** (target ≤ 10 s wall) | **{got['wall']:.2f}** | **{got['cpu']:.2f}** "
        f"| {got['cpu'] / max(got['wall'], 1e-9):.2f} |"
    )
    print(
        f"| the whole process (start, imports, inspect_scan) | {process_wall:.2f} | "
        f"{process_cpu:.2f} | {process_cpu / max(process_wall, 1e-9):.2f} |"
    )
    (folder / "speed.json").write_text(json.dumps(got), encoding="utf-8")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--pairs", type=int, default=8)
    p.add_argument("--seed", type=int, default=2027)
    p.add_argument("--speed", action="store_true", help="also the 5 M-point inspection")
    p.add_argument("--keep", type=Path, help="keep the simulated scans in this folder")
    p.add_argument("--speed-child", type=Path, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.speed_child:
        speed_child(args.speed_child)
        return
    folder = args.keep or Path(tempfile.mkdtemp(prefix="gluekit-inspect-bench-"))
    folder.mkdir(parents=True, exist_ok=True)
    try:
        if args.pairs:
            accuracy(args.pairs, args.seed, folder)
        if args.speed:
            speed(folder)
    finally:
        if args.keep is None:
            shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
