"""Recall the second look gains on the seams benchmark's hardest sweeps (issue 15.4).

Each panel is scanned by the simulator, filtered as the recipes do (voxel 0.5 mm, radius
outlier 2 mm / 3) and its seams extracted (corner) and fitted (bspline) — the first
look, no design. Then the same curves go through the run's nominal stage
(``gluekit.nominal_stage.run_nominal``, the code ``gluekit run`` uses) with the panel's
true design: the ``*.nominal.csv`` ``gluekit simulate`` writes (the spec without its
deformation) placed by the simulator's true ``tracker_from_part`` (a fixture placement
file); where a design seam is missing or partly covered, the corner extractor looks
again (``second_look``), its pieces are trimmed, fitted and matched again.

Printed per panel and per set: recall of the true seam length the scan observed within
0.5 mm of a found curve (``seams.score``; ``recall_all`` over all true length, shadowed
included), first look and with the second look; design seams under ``min_coverage``
(0.98) before and after; the second look's pieces (count, length) and their distance
from the true seams (RMS, max over samples every 0.5 mm; ``false`` = length farther than
1.5 mm from every true seam).

Sets (the hardest of ``benchmarks/seams.py``): ``sweep`` random panels (``random_spec``:
any profile mix, pitch, tilt, noise, fillets; 400 mm), ``ghosts`` (Z + hat + T on R 2 m,
15 % ghosts near corners and mixed points on half the occluding edges), ``tight`` (Z +
hat + L on R 1.2 m with 0.5 mm fillets).

Usage: ``python benchmarks/second_look.py [--panels N] [--sets sweep,ghosts,tight]
[--sweep-from SEED]`` (N panels per set, default 3).

Measured 2026-12-25 (load 20-26 on 2 cores): sweep seeds 0-5, recall (observed length)
0.9977 → 0.9984, design seams under coverage 2 → 1; ghosts 0.15 / mixed 0.5, 6
panels, 0.9961 → 0.9972, 1 → 0; sweep seeds 200-207, 0.9945 → 0.9947, 6 → 5 (the
rest unseen: shadowed, no data to find); R 1.2 m + fillets, 1 panel, 0.9992 both. The
second look added 5 pieces (45.6 mm) where it helped, none off a true seam, but they lie
0.08-0.16 mm RMS (max 0.27 mm) from the truth against ~0.005 mm for the first look:
located from a step's edge where its face was not seen (the extractor says so).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import seam_sets  # beside this script
import seams  # beside this script
import yaml
from gluekit_plugins.nominal.layout import NominalParams
from gluekit_plugins.sim import PanelSpec
from gluekit_plugins.sim.nominal import nominal_csv

from gluekit.api import RunContext, ScanState
from gluekit.nominal_stage import LOOK_PREFIX, run_nominal
from gluekit.recipe import Recipe, StageSpec
from gluekit.registry import get_registry


class _Run:
    """What ``run_nominal`` needs of ``orchestrator._Run``: recipe, state, context, stage."""

    def __init__(self, recipe: Recipe, state: ScanState) -> None:
        self.recipe, self.state, self.ctx = recipe, state, RunContext()
        self.registry = get_registry()

    def stage(self, name: str, spec: StageSpec | None, call, points_in: int | None = None):
        if spec is None:
            return None
        self.ctx.stage = name
        return call(self.registry.get(spec.kind, spec.plugin).run, spec.params)


def _recipe(folder: Path, spec: PanelSpec, truth: dict) -> Recipe:
    """The corner + bspline recipe of ``seams.run_corner`` with the panel's true design."""
    design = folder / f"{spec.name}.nominal.csv"
    design.write_text(nominal_csv(spec), encoding="utf-8")
    fixture = folder / "fixture.yaml"
    doc = {
        "gluekit": 1,
        "kind": "tracker_from_part",
        "tracker_from_part": truth["tracker_from_part"],
    }
    fixture.write_text(yaml.safe_dump(doc), encoding="utf-8")
    reg = get_registry()
    params = NominalParams.model_validate({"seams": str(design), "tracker_from_part": str(fixture)})
    return Recipe(
        name="second-look-bench",
        path=folder / "recipe.yaml",
        sha256="",
        extract=StageSpec(
            "extractor", "corner", reg.get("extractor", "corner").params(min_wall_mm=1.5)
        ),
        fit=StageSpec("fitter", "bspline", reg.get("fitter", "bspline").params(tolerance_mm=0.02)),
        nominal=StageSpec("nominal", "layout", params, key="nominal"),
    )


def _runs(sets: list[str], n: int, sweep_from: int) -> list[seam_sets.Run]:
    out: list[seam_sets.Run] = []
    if "sweep" in sets:
        for k in range(sweep_from, sweep_from + n):
            spec = seams.random_spec(k, 400.0)
            profiles = "+".join(sorted({s.profile for s in spec.stringers}))
            out.append(
                seam_sets.Run(
                    f"sweep #{k} {profiles}-{spec.skin.shape}", "sweep", seam_sets.in_memory(spec)
                )
            )
    if "ghosts" in sets:
        runs = [r for r in seam_sets.ghosts(n, (0.5,)) if r.label.startswith("ghosts 0.15")]
        out += [seam_sets.Run(r.label, "ghosts 0.15 mixed 0.5", r.scan) for r in runs]
    if "tight" in sets:
        runs = [r for r in seam_sets.curvature(n) if r.group.strip() == "R1200 fillet 0.5"]
        out += [seam_sets.Run(r.label.strip(), "R1200 fillet 0.5", r.scan) for r in runs]
    return out


def _recall(acc: dict) -> tuple[float, float]:
    kinds = [k for k in acc if k != "any"]
    true = sum(acc[k]["true_len"] for k in kinds)
    hit = sum(acc[k]["hit_len"] for k in kinds)
    every = sum(acc[k]["all_len"] for k in kinds)
    hit_all = sum(acc[k]["hit_all"] for k in kinds)
    return hit / true if true else float("nan"), hit_all / every if every else float("nan")


def _look_errors(looked, truth: dict) -> tuple[np.ndarray, float, float]:
    """The look pieces' distances (mm) from the true seams, their length, their false length."""
    lines = [np.array(t["points"]) for t in truth["seams"]]
    dist, length, false = [], 0.0, 0.0
    for c in looked:
        pts = c.sample(0.5)[2]
        d = np.min([seams.polyline_dist(pts, line) for line in lines], axis=0)
        step = np.r_[np.linalg.norm(np.diff(pts, axis=0), axis=1), 0.0]
        length += float(step.sum())
        false += float(step[d > 1.5].sum())
        dist.append(d[d <= 1.5])
    return (np.concatenate(dist) if dist else np.zeros(0)), length, false


def _missing(curves, recipe: Recipe) -> int:
    """Design seams under min_coverage for these curves (the plugin alone, no second look)."""
    plugin = get_registry().get("nominal", "layout")
    return len(plugin.run(curves, recipe.nominal.params, RunContext()).missing)  # type: ignore[union-attr]


def one(run: seam_sets.Run, folder: Path) -> dict:
    points, truth = run.scan()
    spec = PanelSpec.model_validate(truth["spec"])
    recipe = _recipe(folder, spec, truth)
    extract, fit = recipe.extract, recipe.fit
    reg, ctx = get_registry(), RunContext()
    t0 = time.process_time()
    cloud = seams.filtered(points, 0.5)
    found = reg.get("extractor", "corner").run(cloud, extract.params, ctx)  # type: ignore[union-attr]
    first = [reg.get("fitter", "bspline").run(s, fit.params, ctx) for s in found]  # type: ignore[union-attr]
    t1 = time.process_time()
    state = ScanState(scan_path=folder / "scan.ply", cloud=cloud, seams=list(found))
    shim = _Run(recipe, state)
    missing_before = _missing(first, recipe)
    curves, compared = run_nominal(shim, list(first))
    t2 = time.process_time()
    looked = [c for c in curves if c.seam_id.startswith(LOOK_PREFIX)]
    d, look_len, false = _look_errors(looked, truth)
    return {
        "label": run.label,
        "group": run.group,
        "seams": len(truth["seams"]),
        "first": _recall(seams.score(first, truth, cloud)),
        "second": _recall(seams.score(curves, truth, cloud)),
        "missing": (missing_before, len(compared.report.missing) if compared else -1),
        "looks": len(looked),
        "look_len": look_len,
        "d": d,
        "false": false,
        "cpu": (t1 - t0, t2 - t1),
    }


def _line(name: str, rows: list[dict]) -> str:
    def total(key: str, i: int) -> float:
        return float(np.mean([r[key][i] for r in rows]))

    d = np.concatenate([r["d"] for r in rows]) if rows else np.zeros(0)
    rms = f"{np.sqrt(np.mean(d**2)):8.4f} {d.max():8.4f}" if len(d) else f"{'-':>8s} {'-':>8s}"
    return (
        f"{name:44s} {sum(r['seams'] for r in rows):5d} {total('first', 0):7.4f} "
        f"{total('second', 0):7.4f} {total('first', 1):7.4f} {total('second', 1):7.4f} "
        f"{sum(r['missing'][0] for r in rows):5d} {sum(r['missing'][1] for r in rows):5d} "
        f"{sum(r['looks'] for r in rows):5d} {sum(r['look_len'] for r in rows):8.1f} {rms} "
        f"{sum(r['false'] for r in rows):7.1f} {sum(r['cpu'][0] for r in rows):6.1f} "
        f"{sum(r['cpu'][1] for r in rows):6.1f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--panels", type=int, default=3, help="panels per set")
    ap.add_argument("--sets", default="sweep,ghosts,tight", help="comma-separated sets")
    ap.add_argument("--sweep-from", type=int, default=0, help="first random panel's seed")
    args = ap.parse_args()
    header = (
        f"{'panel':44s} {'seams':>5s} {'rec1':>7s} {'rec2':>7s} {'all1':>7s} {'all2':>7s} "
        f"{'miss1':>5s} {'miss2':>5s} {'looks':>5s} {'look_mm':>8s} {'rms_mm':>8s} "
        f"{'max_mm':>8s} {'false':>7s} {'cpu1_s':>6s} {'cpu2_s':>6s}"
    )
    print(header)
    print("-" * len(header))
    rows = []
    with tempfile.TemporaryDirectory(prefix="second-look-") as tmp:
        for k, run in enumerate(_runs(args.sets.split(","), args.panels, args.sweep_from)):
            folder = Path(tmp) / f"p{k}"
            folder.mkdir()
            row = one(run, folder)
            rows.append(row)
            print(_line(row["label"], [row]), flush=True)
    print()
    print("Per set")
    print(header)
    print("-" * len(header))
    for group in dict.fromkeys(r["group"] for r in rows):
        print(_line(group, [r for r in rows if r["group"] == group]))
    print(_line("all", rows))
    print(
        "rec1/rec2: recall of the observed true seam length, first look / with the nominal "
        "stage's second look (all1/all2: of all true length); miss1/miss2: design seams under "
        "min_coverage before / after; looks, look_mm: second-look pieces used and their "
        "length; rms/max: their distance from the true seams; cpu1: filter+extract+fit, "
        "cpu2: nominal stage with second look (process CPU s); per set: recall means over its "
        "panels, counts and lengths summed"
    )


if __name__ == "__main__":
    main()
