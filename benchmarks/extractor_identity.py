"""Extractor identity check: record the extractors' exact output, compare it after a change.

A refactoring of ``plugins/extractors`` must not change a single bit of what they
return. This records every field of every ``SeamPoints`` (arrays as raw bytes with
dtype and shape, scalars and strings exactly) and the warnings of each run, on:

* ``sample:*``: the scans in ``samples/panels``, loaded and filtered as ``gluekit run``
  does, with the recipe ``batch.yaml`` picks for them and its ``extract:`` stage;
* ``quick:*``: the seams benchmark's quick fixed panels (``benchmarks/seams.py
  --quick``: 250 mm, voxel 0.5 mm, radius outlier 2 mm / 3, ``min_wall_mm`` 1.5);
* ``sweep:*``: its random panels (``random_spec``) for a few seeds, 400 mm long;
* ``blind:*``: a 420 mm L panel whose first pass is made to miss all but the seams'
  last 150 mm (as ``tests/plugins/extractors/test_corner.py`` does), so the seams are followed
  past their stations several times (``corner._extend_ends``);
* ``iss3d:*``: the seed paper's extractor on the first quick panel (voxel 0.5 mm),
  with ``--iss3d`` only (open3d's ISS3D takes ~30 s there).

Usage::

    python benchmarks/extractor_identity.py --record DIR    # before the change
    python benchmarks/extractor_identity.py --compare DIR   # after it: exit 1 on a difference
    python benchmarks/extractor_identity.py                 # a table of sha256 digests

``--only SUBSTR`` restricts any of them to the cases whose name contains SUBSTR.
Recordings compare on one machine and environment: BLAS, numpy and scipy versions may
change the last bits, so none is committed.
"""

from __future__ import annotations

import argparse
import dataclasses
import fnmatch
import hashlib
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import seams  # the seams benchmark, beside this script
import yaml
from gluekit_plugins.extractors.corner import plugin as corner
from gluekit_plugins.sim import simulate_panel

from gluekit.api import Cloud, RunContext, SeamPoints
from gluekit.registry import get_registry

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "samples" / "panels"
SWEEP_SEEDS = (110, 201, 212, 302)
ARRAYS = ("points", "skin_normals", "wall_normals", "gaps_mm")
SCALARS = ("id", "kind", "frame", "stringer", "side", "ordered")

Case = Callable[[], tuple[list[SeamPoints], RunContext]]


def _stage(kind: str, stage: dict):
    """The plugin a recipe stage names."""
    return get_registry().get(kind, stage["plugin"])


def _params(kind: str, stage: dict):
    """The recipe stage's parameters, validated by its plugin."""
    return _stage(kind, stage).params(**{k: v for k, v in stage.items() if k != "plugin"})


def _sample_case(scan: Path) -> Case:
    """The scan loaded, filtered and extracted as ``gluekit run`` would with batch.yaml."""

    def run() -> tuple[list[SeamPoints], RunContext]:
        batch = yaml.safe_load((SAMPLES / "batch.yaml").read_text())
        rule = next(r for r in batch["recipes"] if fnmatch.fnmatch(scan.name, r["glob"]))
        recipe = yaml.safe_load((SAMPLES / rule["recipe"]).read_text())
        ctx = RunContext()
        loader = get_registry().get(
            "loader", "bag" if scan.is_dir() or scan.suffix == ".bag" else "ply"
        )
        cloud = loader.run(scan, loader.params(), ctx)
        if recipe.get("units", "mm") == "m":
            cloud = Cloud(cloud.points * 1000.0, frame=cloud.frame)
        for stage in recipe["filters"]:
            cloud = _stage("filter", stage).run(cloud, _params("filter", stage), ctx)
        extract = recipe["extract"]
        return _stage("extractor", extract).run(cloud, _params("extractor", extract), ctx), ctx

    return run


def _sim_case(spec, extractor=None, voxel_mm: float = 0.5) -> Case:
    """A simulated panel through the seams benchmark's filters and an extractor
    (default: corner with ``min_wall_mm`` 1.5, as the benchmark runs it)."""

    def run() -> tuple[list[SeamPoints], RunContext]:
        cloud = seams.filtered(simulate_panel(spec).points, voxel_mm)
        ctx = RunContext()
        if extractor is None:
            return corner.run(cloud, corner.params(min_wall_mm=1.5), ctx), ctx
        return extractor.run(cloud, extractor.params(), ctx), ctx

    return run


def _blind_case() -> Case:
    """Pass 1 sees only the last 150 mm of each seam of a 420 mm L panel."""
    from gluekit_plugins.extractors import corner as corner_module
    from gluekit_plugins.sim import PanelSpec, ScannerSpec, StringerSpec

    spec = PanelSpec(
        skin={"shape": "flat", "length_mm": 420.0, "margin_mm": 120.0},
        stringers=(StringerSpec(profile="l"),),
        scanner=ScannerSpec(stripe_width_mm=180.0, tilts_deg=(-30.0, 30.0)),
        seed=6,
    )

    def run() -> tuple[list[SeamPoints], RunContext]:
        scan = simulate_panel(spec)
        starts = [np.array(t["points"])[0] for t in scan.truth["seams"]]
        real, calls = corner_module.locate, []

        def first_pass_blind(*args, **kwargs):
            loc = real(*args, **kwargs)
            calls.append(1)
            if len(calls) == 1:
                d = np.min([np.linalg.norm(loc.corner - p, axis=1) for p in starts], axis=0)
                loc = dataclasses.replace(loc, valid=loc.valid & (d > 270.0))
            return loc

        corner_module.locate = first_pass_blind
        try:
            ctx = RunContext()
            return corner.run(Cloud(scan.points), corner.params(), ctx), ctx
        finally:
            corner_module.locate = real

    return run


def all_cases(iss3d: bool) -> dict[str, Case]:
    """Name → function running the extractor on that input."""
    out: dict[str, Case] = {}
    for scan in sorted(p for p in SAMPLES.iterdir() if p.suffix in (".ply", ".bag", ".bag2")):
        out[f"sample:{scan.stem}"] = _sample_case(scan)
    quick = seams.cases(quick=True)
    for case in quick:
        name = f"{case.profile}-{case.skin}{'-' + case.variant if case.variant else ''}"
        out[f"quick:{name}"] = _sim_case(seams.spec_for(case, 250.0))
    for seed in SWEEP_SEEDS:
        out[f"sweep:{seed}"] = _sim_case(seams.random_spec(seed, 400.0))
    out["blind:l-flat-420"] = _blind_case()
    if iss3d:
        from gluekit_plugins.extractors.iss3d import plugin as iss3d_plugin

        first = quick[0]
        out[f"iss3d:{first.profile}-{first.skin}"] = _sim_case(
            seams.spec_for(first, 250.0), iss3d_plugin
        )
    return out


def flatten(found: list[SeamPoints], ctx: RunContext) -> dict[str, np.ndarray]:
    """Every field of every seam, and the run's messages, as named arrays (scalars
    and strings in one JSON document, floats as hex: exact)."""
    arrays: dict[str, np.ndarray] = {}
    meta: dict = {"seams": [], "messages": [[m.level, m.text] for m in ctx.messages]}
    for i, s in enumerate(found):
        for name in ARRAYS:
            arrays[f"{i:03d}.{name}"] = np.asarray(getattr(s, name))
        fields = {name: getattr(s, name) for name in SCALARS}
        fields["wall_height_mm"] = float(s.wall_height_mm).hex()
        meta["seams"].append(fields)
    arrays["meta"] = np.array(json.dumps(meta, sort_keys=True))
    return arrays


def differences(old: dict[str, np.ndarray], new: dict[str, np.ndarray]) -> list[str]:
    """What differs, bit for bit (dtype, shape and bytes of every array)."""
    out = []
    if set(old) != set(new):
        out.append(f"fields differ: only before {sorted(set(old) - set(new))}, "
                   f"only now {sorted(set(new) - set(old))}")  # fmt: skip
    for key in sorted(set(old) & set(new)):
        a, b = old[key], new[key]
        if key == "meta":
            if str(a) != str(b):
                out.append(f"meta: {str(a)[:300]} != {str(b)[:300]}")
        elif a.dtype != b.dtype or a.shape != b.shape or a.tobytes() != b.tobytes():
            worst = float(np.nanmax(np.abs(a - b))) if a.shape == b.shape else float("nan")
            out.append(f"{key}: {a.dtype}{a.shape} vs {b.dtype}{b.shape}, max |diff| {worst:.3g}")
    return out


def digest(flat: dict[str, np.ndarray]) -> str:
    """sha256 over every field's name, dtype, shape and bytes."""
    h = hashlib.sha256()
    for key in sorted(flat):
        a = flat[key]
        h.update(f"{key}|{a.dtype}|{a.shape}|".encode())
        h.update(str(a).encode() if key == "meta" else a.tobytes())
    return h.hexdigest()


def _outcome(new: dict[str, np.ndarray], path: Path, args: argparse.Namespace) -> list[str]:
    """Record, compare or digest one case's output: the status and any differences."""
    if args.record:
        np.savez(path, **new)
        return ["recorded"]
    if not args.compare:
        return [f"sha256 {digest(new)[:16]}"]
    if not path.exists():
        return ["NOT RECORDED", "    (no recording of this case)"]
    with np.load(path) as f:
        diff = differences({k: f[k] for k in f.files}, new)
    return ["DIFFERENT", *(f"    {line}" for line in diff[:10])] if diff else ["identical"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--record", type=Path, metavar="DIR", help="write the outputs here")
    mode.add_argument("--compare", type=Path, metavar="DIR", help="compare with a recording")
    ap.add_argument("--only", default="", help="only cases whose name contains this")
    ap.add_argument("--iss3d", action="store_true", help="also the iss3d extractor (slow)")
    args = ap.parse_args()
    folder = args.record or args.compare or Path()
    folder.mkdir(parents=True, exist_ok=True)
    failed = 0
    for name, run in all_cases(args.iss3d).items():
        if args.only not in name:
            continue
        t0 = time.perf_counter()
        new = flatten(*run())
        dt = time.perf_counter() - t0
        n = len(json.loads(str(new["meta"]))["seams"])
        status, *detail = _outcome(new, folder / (name.replace(":", "_") + ".npz"), args)
        print(f"{name:28s} {n:3d} seams  {dt:6.1f} s  {status}", *detail, sep="\n")
        failed += len(detail) > 0
    if args.compare:
        print(f"{failed} case(s) differ" if failed else "all cases bit-identical")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
