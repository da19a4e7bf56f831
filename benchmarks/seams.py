"""Seam accuracy benchmark: corner + bspline (and the seed paper's recipe) on simulated panels.

For every profile (Z, L, T, J, hat) on flat, cylindrical (hoop radius 1.5 m) and doubly
curved skins, bowed, sagging and twisted, with range noise σ 20–30 µm, outliers, stray
points, dropped stretches, sealant fillets (0.3/0.6 mm on curved skins), a random
tracker frame, plus web variants (Z/L webs and hat walls on the skin, ±45° passes),
the scan is filtered as the
recipes do (voxel ``--voxel`` mm, radius outlier 2 mm / 3), seams are extracted and fitted,
and the fitted curves (sampled every 0.5 mm) are compared with the simulator's truth:

* recall: fraction of true seam length within 0.5 mm of an output curve;
* RMS, p95, max: distance of output samples from the nearest true seam (samples
  within 1.5 mm of one, grouped by that seam's kind);
* false: output length farther than 1.5 mm from every true seam;
* seen: fraction of true seam length the scan observed (>= 5 points within
  1.5 mm); recall counts only that length, since a shadowed corner cannot be located;
  recall_all counts all of it.

Usage: ``python benchmarks/seams.py [--quick] [--paper N] [--paper-voxel MM] [--voxel MM]
[--sweep N [--sweep-from SEED]] [--full-size NAMES [--line-pitch MM] [--cache DIR]]
[--curvature] [--ghosts] [--seeds N] [--second-look truth|design]``; ``--sweep`` scores N
random panels (``random_spec``) instead of the fixed cases; ``--full-size``,
``--curvature`` and ``--ghosts`` the sets of ``seam_sets`` (full-size presets with
run-outs, a hoop-radius sweep, a ghost-rate sweep); ``--second-look`` adds rows with the
corner plugin's second look around what the first left uncovered (expecting the true
seams, or the design seams placed by the true tracker frame), for the recall gained;
``benchmarks/second_look.py`` measures it through the run's own nominal stage instead.
Seams under 0.99 recall are named under each run.
Measured 2026-12-16 (load 9-13 on 2 cores): ``--full-size fullsize-2400x8`` (39.9 M
points) recall 1.000, RMS 0.0038, max 0.030 mm, no false length. 2026-12-25 (load 5-18):
``--full-size fullsize-6000x12 --cache DIR`` (57 M points, 0.91 GB PLY, 24 step seams) at
the preset's density: recall 0.869, RMS 0.0060, p95 0.0118, max 0.033 mm, no false length,
seen 0.998 — three seams lost whole (s04-left, s05-left, s06-right: 0.00) and s05-right
at 0.85, so the 6 m row misses the recall target; 464 s user + 42 s sys CPU, 62 min wall
(36 of them streaming the scan at nice 10), 7.4 GB peak RSS; ``--curvature
--paper 0`` RMS 0.0044-0.0061 mm on R 1.2-3 m without fillets (flat 0.0068) after the
skin-curvature correction (0.0049-0.0064 before); ``--ghosts --paper 0`` recall ≥ 0.995
up to 15 % ghosts, RMS ≤ 0.006 mm without mixed points, ≤ 0.017 mm with.
The neighbour test measured across the chain (``_screen.reject_jumps``, was per scan
coordinate), 2026-12-25, before → after: ``--full-size fullsize-2400x8 --cache DIR``
recall 1.000 → 1.000, RMS 0.0038 → 0.0038, max 0.0301 → 0.0302 mm (the support's largest
fit residual 0.73 → 0.125 mm); ``--quick`` hat-cylinder RMS 0.0117 → 0.0067, max 0.127 →
0.060 mm, the other rows within 0.0002 mm; ``--sweep 8`` #0 max 0.180 → 0.163, #1 web
0.027 → 0.017, #5 (l+t+z-double, most step faces unseen: located from the flange's edge)
max 0.44 → 1.49 mm and 3.5 mm false: pass 1 places the stations at one seam's end
differently, the edge bracket puts them 0.3 mm off, and the spline bulges in the 26.8 mm
gap they leave (over the 25 mm ``max_unsupported_mm`` acceptance allows); ``--sweep 8
--sweep-from 8`` within 0.008 mm.
The paper's recipe (iss3d + principal_curve) runs on the first N cases (default 4).
ISS3D in open3d is very slow on dense scans (~100 s per 10⁶ points on 2 cores), so
its filter uses a ``--paper-voxel`` grid (default 0.5 mm) instead of the paper's 0.01.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import seam_sets  # beside this script
from gluekit_plugins.extractors.corner import plugin as corner
from gluekit_plugins.extractors.iss3d import plugin as iss3d
from gluekit_plugins.filters.radius_outlier import plugin as radius_outlier
from gluekit_plugins.filters.voxel_grid import plugin as voxel_grid
from gluekit_plugins.fitters.bspline import plugin as bspline
from gluekit_plugins.fitters.principal_curve import plugin as principal_curve
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec
from scipy.spatial import cKDTree

from gluekit.api import Cloud, RunContext


@dataclass(frozen=True)
class Case:
    profile: str
    skin: str
    variant: str = ""
    seed: int = 0


def cases(quick: bool) -> list[Case]:
    out = [
        Case(p, s, seed=i)
        for i, (p, s) in enumerate(
            (p, s) for s in ("flat", "cylinder", "double") for p in ("z", "l", "t", "j", "hat")
        )
    ]
    out += [
        Case("z", "cylinder", "web", 20),
        Case("l", "flat", "web", 21),
        Case("hat", "double", "web", 22),
    ]
    return out[::3] if quick else out


def random_spec(seed: int, length_mm: float) -> PanelSpec:
    """A random panel beyond the fixed cases: any profile mix and dimensions, skin
    shape and deformation, noise σ 10–60 µm, scanner pitch and pass tilts, fillets."""
    rng = np.random.default_rng(1000 + seed)
    profiles = ("z", "l", "t", "j", "hat")
    mixed = rng.random() < 0.3
    first = str(rng.choice(profiles))
    strs = []
    for _ in range(int(rng.integers(2, 5))):
        prof = str(rng.choice(profiles)) if mixed else first
        strs.append(
            StringerSpec(
                profile=prof,  # type: ignore[arg-type]
                thickness_mm=float(rng.uniform(1.6, 4.0)),
                web_height_mm=float(rng.uniform(15.0, 45.0)),
                foot_width_mm=float(rng.uniform(12.0, 35.0))
                if prof != "hat" or rng.random() > 0.2
                else 0.0,  # hat walls standing on the skin
                top_flange_mm=float(rng.uniform(8.0, 25.0)),
                heel_mm=float(rng.choice([0.0, rng.uniform(2.0, 8.0)])),
                crown_width_mm=float(rng.uniform(15.0, 40.0)),
                wall_angle_deg=float(rng.uniform(60.0, 90.0)),
                bow_mm=float(rng.uniform(-4.0, 4.0)),
                mirror=bool(rng.random() < 0.5),
                fillet_radius_mm=float(rng.choice([0.0, rng.uniform(0.2, 1.0)])),
            )
        )
    shape = str(rng.choice(["flat", "cylinder", "double"]))
    pitch = float(rng.uniform(110.0, 220.0))
    skin = SkinSpec(
        margin_mm=0.5 * pitch + 40.0,  # the skin runs on past the outer stringers' feet
        shape=shape,  # type: ignore[arg-type]
        length_mm=length_mm,
        hoop_radius_mm=float(rng.uniform(1500.0, 4000.0)),
        axial_radius_mm=float(rng.uniform(3000.0, 10000.0)),
        sag_mm=float(rng.uniform(-4.0, 4.0)),
        twist_rad=float(rng.uniform(-0.005, 0.005)),
    )
    tilt = float(rng.uniform(20.0, 45.0))
    scanner = ScannerSpec(
        range_sigma_mm=float(rng.uniform(0.010, 0.060)),
        line_pitch_mm=float(rng.uniform(0.4, 1.2)),
        point_pitch_mm=float(rng.uniform(0.15, 0.4)),
        outlier_fraction=float(rng.uniform(0.0, 2e-3)),
        stray_points=int(rng.integers(0, 100)),
        gaps_per_pass=float(rng.uniform(0.0, 2.0)),
        tilts_deg=(-tilt, tilt),
        stripe_width_mm=180.0,  # the operator scans the whole stringer, feet included
    )
    return PanelSpec(
        name=f"sweep{seed}",
        skin=skin,
        stringers=tuple(strs),
        stringer_pitch_mm=pitch,
        scanner=scanner,
        seed=seed,
    )


def spec_for(case: Case, length_mm: float) -> PanelSpec:
    spec = PanelSpec.example(
        profile=case.profile, skin=case.skin, stringers=3, length_mm=length_mm, seed=case.seed
    )
    sigma = (0.020, 0.025, 0.030)[case.seed % 3]
    skin = spec.skin.model_copy(
        update={"hoop_radius_mm": 1500.0, "sag_mm": 3.0, "twist_rad": 0.004}
    )
    strs = spec.stringers
    fillet = {"flat": 0.0, "cylinder": 0.3, "double": 0.6}[case.skin]  # sealant squeeze-out
    strs = tuple(StringerSpec(**{**s.model_dump(), "fillet_radius_mm": fillet}) for s in strs)
    tilts = (-30.0, 30.0)
    if case.variant == "web":  # webs or hat walls standing directly on the skin
        key = {"z": "heel_mm", "l": "heel_mm", "hat": "foot_width_mm"}[case.profile]
        strs = tuple(StringerSpec(**{**s.model_dump(), key: 0.0}) for s in strs)
        tilts = (-45.0, 45.0)  # a Z web under its top flange is hidden from ±30° passes
    scanner = ScannerSpec(
        range_sigma_mm=sigma,
        outlier_fraction=1e-3,
        stray_points=50,
        gaps_per_pass=1.5,
        tilts_deg=tilts,
    )
    return spec.model_copy(update={"skin": skin, "stringers": strs, "scanner": scanner})


def filtered(points: np.ndarray, voxel_mm: float, radius_mm: float = 2.0) -> Cloud:
    """The recipes' filters: voxel grid, then radius outlier (2 mm / 3)."""
    ctx = RunContext()
    cloud = voxel_grid.run(Cloud(points), voxel_grid.params(size_mm=voxel_mm), ctx)
    return radius_outlier.run(
        cloud, radius_outlier.params(radius_mm=radius_mm, min_neighbors=3), ctx
    )


def polyline_dist(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Exact distance (N,) from points to a polyline (M, 3)."""
    _, k = cKDTree(line).query(points)
    best = np.full(len(points), np.inf)
    for lo in (k - 1, k):
        lo = np.clip(lo, 0, len(line) - 2)
        a, ab = line[lo], line[lo + 1] - line[lo]
        t = np.clip(np.sum((points - a) * ab, 1) / np.sum(ab * ab, 1), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - a - t[:, None] * ab, axis=1))
    return best


def _tally() -> dict:
    """Running sums of one kind's scores (lengths in mm, distances as arrays)."""
    return {"true_len": 0.0, "hit_len": 0.0, "d": [], "false": 0.0, "all_len": 0.0, "hit_all": 0.0}


def observed(line: np.ndarray, tree: cKDTree, radius_mm: float = 1.5) -> np.ndarray:
    """(M,) bool: the scan holds at least 5 points within ``radius_mm`` of the true corner
    point (stretches the scanner never saw, e.g. shadowed by a top flange, cannot count)."""
    return np.asarray(tree.query_ball_point(line, radius_mm, return_length=True)) >= 5


def score(curves, truth: dict, cloud: Cloud | None = None) -> dict:
    """Per kind: recall parts, distances of matched samples, false length (mm).

    With ``cloud``, recall counts only the true seam length the scan observed
    (``observed``); ``seen`` is that length, against ``all_len``."""
    seams = [(t["kind"], np.array(t["points"])) for t in truth["seams"]]
    samples = [c.sample(0.5)[2] for c in curves]
    tree = cKDTree(np.asarray(cloud.points)) if cloud is not None else None
    out: dict = defaultdict(_tally)
    for kind, line in seams:
        seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
        w = np.r_[seg, 0.0] / 2 + np.r_[0.0, seg] / 2
        out[kind]["all_len"] += float(w.sum())
        near = np.min([polyline_dist(line, s) for s in samples], axis=0) if samples else np.inf
        out[kind]["hit_all"] += float(w[near < 0.5].sum())
        if tree is not None:
            w = w * observed(line, tree)
        out[kind]["true_len"] += float(w.sum())
        out[kind]["hit_len"] += float(w[near < 0.5].sum())
    for s in samples:
        d = np.array([polyline_dist(s, line) for _, line in seams])
        best, which = d.min(0), d.argmin(0)
        step = np.r_[np.linalg.norm(np.diff(s, axis=0), axis=1), 0.0]
        for k, (kind, _) in enumerate(seams):
            sel = (which == k) & (best <= 1.5)
            out[kind]["d"].append(best[sel])
        out["any"]["false"] += float(step[best > 1.5].sum())
    return out


def run_corner(cloud: Cloud):
    ctx = RunContext()
    seams = corner.run(cloud, corner.params(min_wall_mm=1.5), ctx)
    return [bspline.run(s, bspline.params(tolerance_mm=0.02), ctx) for s in seams]


def second_look(cloud: Cloud, curves, truth: dict, source: str):
    """The first look's curves plus the second look's around what they left uncovered
    (``seam_sets.expectations``)."""
    ctx = RunContext()
    samples = [c.sample(0.5)[2] for c in curves]
    expected = seam_sets.expectations(truth, samples, source)
    if not expected:
        return list(curves)
    more = corner.extras["second_look"](cloud, corner.params(min_wall_mm=1.5), ctx, expected)
    return list(curves) + [bspline.run(s, bspline.params(tolerance_mm=0.02), ctx) for s in more]


def run_paper(cloud: Cloud):
    ctx = RunContext()
    seams = iss3d.run(cloud, iss3d.params(), ctx)
    return [
        principal_curve.run(s, principal_curve.params(), ctx) for s in seams if len(s.points) >= 3
    ]


def _row(name: str, acc: dict, kind: str) -> str:
    a = acc[kind]
    d = np.concatenate(a["d"]) if a["d"] else np.zeros(0)
    rec = a["hit_len"] / a["true_len"] if a["true_len"] else float("nan")
    seen = (
        f" {a['true_len'] / a['all_len']:8.3f} {a['hit_all'] / a['all_len']:10.3f}"
        if a.get("all_len")
        else ""
    )
    if len(d) == 0:
        dash = f"{'-':>8s} " * 3
        return f"{name:34s} {kind:5s} {rec:7.3f} {dash}{acc['any']['false']:9.1f}{seen}"
    return (
        f"{name:34s} {kind:5s} {rec:7.3f} {np.sqrt(np.mean(d**2)):8.4f} "
        f"{np.percentile(d, 95):8.4f} {d.max():8.4f} {acc['any']['false']:9.1f}{seen}"
    )


def _runs(args: argparse.Namespace, length: float) -> tuple[list[seam_sets.Run], str]:
    """The panels the options ask for, and what the summary groups them by."""
    if args.full_size:
        names = seam_sets.FULL_SIZE if args.full_size == "all" else args.full_size.split(",")
        return seam_sets.full_size(list(names), args.line_pitch, args.cache), "preset"
    if args.curvature:
        return seam_sets.curvature(args.seeds), "hoop radius and fillet"
    if args.ghosts:
        return seam_sets.ghosts(args.seeds), "ghost rate and mixed points"
    runs = []
    if args.sweep:
        for k in range(args.sweep):
            spec = random_spec(args.sweep_from + k, length)
            profiles = "+".join(sorted({s.profile for s in spec.stringers}))
            label = f"#{args.sweep_from + k} {profiles}-{spec.skin.shape}"
            runs.append(seam_sets.Run(label, "mixed", seam_sets.in_memory(spec)))
        return runs, "sweep"
    for case in cases(args.quick):
        label = f"{case.profile}-{case.skin}{'-' + case.variant if case.variant else ''}"
        runs.append(seam_sets.Run(label, case.profile, seam_sets.in_memory(spec_for(case, length))))
    return runs, "profile (all skins)"


def _add(groups: dict, key: tuple, acc: dict) -> None:
    """Add one run's scores (``score``) to a summary group."""
    for kind in (k for k in acc if k != "any"):
        tgt, a = groups[(*key, kind)][kind], acc[kind]
        for name in ("true_len", "hit_len", "all_len", "hit_all"):
            tgt[name] += a[name]
        tgt["d"] += a["d"]
    groups[(*key, "any")]["any"]["false"] += acc["any"]["false"]


def _missed(curves, truth: dict, below: float = 0.99) -> str:
    """The true seams less than ``below`` of whose length an output curve covers."""
    samples = [c.sample(0.5)[2] for c in curves]
    out = []
    for t in truth["seams"]:
        line = np.array(t["points"])
        near = np.min([polyline_dist(line, s) for s in samples], axis=0) if samples else np.inf
        rec = float(np.mean(near < 0.5))
        if rec < below:
            out.append(f"{t['id']} {rec:.2f}")
    return ", ".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="every third case, 250 mm panels")
    ap.add_argument("--paper", type=int, default=4, help="cases that also run the paper recipe")
    ap.add_argument("--paper-voxel", type=float, default=0.5, help="voxel grid for iss3d, mm")
    ap.add_argument("--voxel", type=float, default=0.5, help="voxel grid for corner, mm")
    ap.add_argument("--sweep", type=int, default=0, help="N random panels instead of the cases")
    ap.add_argument("--sweep-from", type=int, default=0, help="first random panel's seed")
    ap.add_argument("--full-size", default="", help="presets (comma-separated, or 'all')")
    ap.add_argument("--line-pitch", type=float, default=None, help="full size: line pitch, mm")
    ap.add_argument("--cache", type=Path, default=None, help="full size: keep the scans here")
    ap.add_argument("--curvature", action="store_true", help="the hoop-radius sweep")
    ap.add_argument("--ghosts", action="store_true", help="the ghost-rate sweep")
    ap.add_argument("--seeds", type=int, default=1, help="curvature/ghosts: panels per setting")
    ap.add_argument(
        "--second-look",
        choices=("truth", "design"),
        default=None,
        help="also score the second look, expecting the true or the placed design seams",
    )
    args = ap.parse_args()
    length = 250.0 if args.quick else 400.0
    groups: dict = defaultdict(lambda: defaultdict(_tally))
    cols = ("recall", "rms_mm", "p95_mm", "max_mm", "false_mm", "seen", "recall_all")
    header = f"{'case / method':34s} {'kind':5s} " + " ".join(f"{c:>8s}" for c in cols)
    print(header)
    print("-" * len(header))
    runs, grouped_by = _runs(args, length)
    for i, run in enumerate(runs):
        points, truth = run.scan()
        methods = [("corner+bspline", args.voxel, run_corner)]
        if i < args.paper and not args.full_size:
            methods.append(("paper(iss3d+pcurve)", args.paper_voxel, run_paper))
        for name, voxel, fn in methods:
            t0 = time.perf_counter()
            cloud = filtered(points, voxel)
            curves = fn(cloud)
            dt = time.perf_counter() - t0
            acc = score(curves, truth, cloud)
            for kind in sorted(k for k in acc if k != "any"):
                print(_row(f"{run.label} {name} ({dt:.1f}s)", acc, kind))
            missed = _missed(curves, truth)
            if missed:
                print(f"    seams under 0.99 recall: {missed}")
            _add(groups, (run.group, name), acc)
            if args.second_look and name == "corner+bspline":
                t0 = time.perf_counter()
                both = second_look(cloud, curves, truth, args.second_look)
                dt2 = time.perf_counter() - t0
                name2 = f"+2nd look ({args.second_look})"
                acc2 = score(both, truth, cloud)
                for kind in sorted(k for k in acc2 if k != "any"):
                    print(_row(f"{run.label} {name2} (+{dt2:.1f}s)", acc2, kind))
                _add(groups, (run.group, name2), acc2)
    print()
    print(f"Per {grouped_by} and corner kind")
    print(header)
    print("-" * len(header))
    for (group, name, kind), acc in sorted(groups.items()):
        if kind == "any":
            continue
        acc["any"]["false"] = groups[(group, name, "any")]["any"]["false"]
        print(_row(f"{group} {name}", acc, kind))
    print("targets corner+bspline: recall >= 0.99, rms <= 0.05, max <= 0.25, false = 0")


if __name__ == "__main__":
    main()
