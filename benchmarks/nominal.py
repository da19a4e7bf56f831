"""Nominal benchmark: design seams accounted for on simulated panels nobody tuned on.

Each panel is drawn at random (``random_spec``): 2–7 stringers of random profiles (one
profile and size for the whole panel, or each stringer its own), evenly or unevenly
spaced, flat, cylindrical or doubly curved skin, deformation up to 5 mm (bow per
stringer, sag, twist at the corners), a random tracker frame (any rotation, up to 3 m
away); some panels lack a designed stringer (``present: false``), have one not in
the design (``in_nominal: false``) or one built 2–6 mm off (``shift_mm``). The scan is
simulated, filtered, extracted and fitted with the sample recipe's settings
(``recipes/stringer-panel.yaml``: voxel, radius outlier, corner, bspline), then
``nominal.layout`` compares the found seams with ``<stem>.nominal.csv``:

* auto placement with normals, seam kinds and the panel's evidence (the CSV also with
  the simulator's seam cross-sections and skin outline, ``design_sections`` and
  ``design_outline``, and the cloud's evidence measured from the simulated, filtered
  scan, ``cloud_evidence``: what ``nominal.layout`` reads from ``ctx.cloud`` in a
  run), with normals and seam kinds (the CSV plus skin/wall normal columns computed
  here from the design, see ``design_normals``, and the ``kind`` column), with
  normals only, and from positions only: % of panels where every found seam is named
  right (extra stringers' seams unexpected), refused (the design maps onto itself, or
  another placement fits nearly as well, or placement failed) and wrong (must be 0);
* which panels no method could place (``whole_panel_symmetric``: the built panel, skin
  extent and every stringer's cross-section, is explained as well by the design
  turned 180° — evenly spaced T or hat stringers, a missing end stringer among them):
  there refusing IS the right answer, and "right%" is counted on the others
  ("decidable"); and which the found seams alone cannot (the plugin's ``symmetry``
  extra on the file with normals and kinds: positions, normals and kinds map onto
  themselves, e.g. Z or L stringers with a heel, J stringers — their profile or the
  skin edges tell, which only the evidence mode reads);
* given placement (the truth's ``tracker_from_part``): each fully covered seam's
  reported deviation mean/max against the simulator's true deviation;
* missing and extra stringers reported (every truly missing seam in ``missing``, every
  found seam of an extra stringer in ``unexpected``).

A found seam's true id is the truth seam within 0.5 mm of its median sample (else it is
an extractor false positive, ignored). Simulations and fits are cached in ``--cache``,
the cloud's evidence next to them (the scan simulated and filtered again: ~5 s a panel
the first time); the evidence mode's CPU time is the placement's, without measuring
the evidence (``_evidence.summarize``, ~0.3-1 s a panel, paid by ``run``).

Measured 2026-12-25, mode "+ outline + sections (cloud)" (whole-panel-symmetric panels
must be refused: refusing them is the right answer), wrong 0 on every set:

=======================  ===========  ================  ==========================
seeds                    decidable    right             whole panel symmetric
=======================  ===========  ================  ==========================
5000-5119 (tuned on)     106          106 (100 %)       14, all refused
6000-6059 (tuned on)     53           53 (100 %)        7, all refused
6100-6159 (held out)     49           48 (98.0 %)       11, all refused
7000-7119 (held out)     106          103 (97.2 %)      14, all refused
=======================  ===========  ================  ==========================

The held-out misses are refusals (a 180° turn the outline and sections did not
contradict enough), never wrong names: 151 of 155 held-out decidable panels (97.4 %)
right, short of the 99 % target. Seams-only modes on 7000-7119: 72.6 % (normals + kinds).

Usage: ``python benchmarks/nominal.py [--panels 120] [--seed-from 5000] [--jobs 2]
[--cache out/bench-nominal]``.
"""

from __future__ import annotations

import argparse
import pickle
import statistics
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import yaml
from gluekit_plugins.nominal._evidence import Evidence, summarize
from gluekit_plugins.nominal._geometry import Polylines
from gluekit_plugins.nominal.layout import NominalParams, compare
from gluekit_plugins.nominal.layout import plugin as nominal
from gluekit_plugins.nominal.layout import symmetry as seams_symmetry
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.geometry import PanelShape, outline_of, stringer_centres
from gluekit_plugins.sim.nominal import (
    design_outline,
    design_sections,
    design_spec,
    nominal_seams,
)
from scipy.spatial import cKDTree

from gluekit.api import RunContext, apply_transform
from gluekit.registry import get_registry

REPO = Path(__file__).resolve().parents[1]
RECIPE = REPO / "recipes" / "stringer-panel.yaml"
PROFILES = ("z", "l", "t", "j", "hat")
CACHE_VERSION = 2
EVIDENCE_VERSION = 1
#: auto-placement modes: name → (normal columns, kind column) in the design CSV
MODES = {
    "evidence": (True, True),
    "kinds": (True, True),
    "normals": (True, False),
    "positions": (False, False),
}
#: the mode whose file also has the simulator's skin outline and seam sections, and
#: whose run gets the cloud's evidence (``cloud_evidence``)
EVIDENCE_MODE = "evidence"
SAME_MM = 0.5


def _stringer(rng: np.random.Generator, prof: str) -> dict:
    return {
        "profile": prof,
        "thickness_mm": float(rng.uniform(1.6, 4.0)),
        "web_height_mm": float(rng.uniform(15.0, 45.0)),
        "foot_width_mm": float(rng.uniform(12.0, 35.0))
        if prof != "hat" or rng.random() > 0.2
        else 0.0,  # hat walls standing on the skin
        "top_flange_mm": float(rng.uniform(8.0, 25.0)),
        "heel_mm": float(rng.choice([0.0, rng.uniform(2.0, 8.0)])),
        "crown_width_mm": float(rng.uniform(15.0, 40.0)),
        "wall_angle_deg": float(rng.uniform(60.0, 90.0)),
        "mirror": bool(rng.random() < 0.5),
    }


def random_spec(seed: int) -> PanelSpec:
    """One random panel (see the module docstring); its own generator per seed.

    Draws again (same generator) while the stringers would overlap.
    """
    rng = np.random.default_rng(90_000 + seed)
    for _ in range(50):
        spec = _draw(rng, seed)
        try:
            PanelShape(spec)
        except ValueError:
            continue
        return spec
    raise RuntimeError(f"seed {seed}: no valid panel in 50 draws")


def _draw(rng: np.random.Generator, seed: int) -> PanelSpec:
    n = int(rng.integers(2, 8))
    uniform = rng.random() < 0.5
    first = _stringer(rng, str(rng.choice(PROFILES)))
    dims = [first if uniform else _stringer(rng, str(rng.choice(PROFILES))) for _ in range(n)]
    pitch = float(rng.uniform(120.0, 220.0))
    even = (np.arange(n) - (n - 1) / 2.0) * pitch
    offsets = even + (rng.uniform(-15.0, 15.0, n) if rng.random() < 0.4 else 0.0)
    length = float(rng.uniform(300.0, 800.0))
    width = pitch * (n - 1) + pitch + 80.0
    strs = [
        {**d, "offset_mm": float(o), "bow_mm": float(rng.uniform(-5.0, 5.0))}
        for d, o in zip(dims, offsets, strict=True)
    ]
    event = rng.random()
    pick = int(rng.integers(n))
    if event < 0.25:
        strs[pick]["present"] = False  # designed, not built
    elif event < 0.45:
        strs[pick]["in_nominal"] = False  # built, not designed
    if rng.random() < 0.3:
        k = int(rng.integers(n))
        strs[k]["shift_mm"] = float(rng.choice([-1.0, 1.0]) * rng.uniform(2.0, 6.0))
    skin = SkinSpec(
        shape=str(rng.choice(["flat", "cylinder", "double"])),  # type: ignore[arg-type]
        length_mm=length,
        margin_mm=0.5 * pitch + 40.0,
        hoop_radius_mm=float(rng.uniform(1500.0, 4000.0)),
        axial_radius_mm=float(rng.uniform(3000.0, 10000.0)),
        sag_mm=float(rng.uniform(-5.0, 5.0)),
        twist_rad=float(rng.uniform(-1.0, 1.0) * min(0.2, 20.0 / width)),  # ≤ 5 mm at corners
    )
    tilt = float(rng.uniform(25.0, 45.0))
    scanner = ScannerSpec(
        range_sigma_mm=float(rng.uniform(0.010, 0.040)),
        line_pitch_mm=float(rng.uniform(0.8, 1.5)),
        point_pitch_mm=float(rng.uniform(0.3, 0.5)),
        outlier_fraction=float(rng.uniform(0.0, 1e-3)),
        stray_points=int(rng.integers(0, 50)),
        gaps_per_pass=float(rng.uniform(0.0, 1.0)),
        tilts_deg=(-tilt, tilt),
        stripe_width_mm=180.0,
    )
    return PanelSpec(
        name=f"nominal{seed}",
        skin=skin,
        stringers=tuple(StringerSpec(**s) for s in strs),
        stringer_pitch_mm=pitch,
        scanner=scanner,
        seed=seed,
    )


def design_normals(spec: PanelSpec) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per design seam id: (skin, wall) unit normals into the air, part frame, at its points.

    Skin: the design skin's normal. Wall: normal to the face rising from the skin at
    that end of the (unfilleted) outline, pointing away from the stringer.
    """
    design = design_spec(spec)
    shape = PanelShape(design)
    centres = stringer_centres(design)
    out = {}
    for c in nominal_seams(spec):
        i = int(c.stringer[1:])
        s = design.stringers[i]
        o = outline_of(s, fillets=False)
        face = o.vw[1] - o.vw[0] if c.side == "left" else o.vw[-2] - o.vw[-1]
        nv = np.array([face[1], -face[0]]) / np.linalg.norm(face)
        nv = nv if (nv[0] > 0) == (c.side == "left") else -nv
        y = float(centres[i] + o.ends[0 if c.side == "left" else 1, 0])
        _, _, ty, nrm = shape.frame_at(c.points[:, 0], y)
        out[c.id] = (nrm, nv[0] * ty + nv[1] * nrm)
    return out


def nominal_csv_with_normals(
    spec: PanelSpec, normals: bool, kinds: bool = False, evidence: bool = False
) -> str:
    """The simulator's ``<stem>.nominal.csv`` (part frame), optionally with normal columns,
    the design seam kinds (``kind``: web or step, as the simulator's profiles make) and
    (``evidence``, needs ``kinds``) the seams' cross-sections and the skin outline rows
    (``design_sections``, ``design_outline``)."""
    shift = np.array([spec.skin.length_mm / 2.0, 0.0, 0.0])
    extra = design_normals(spec) if normals else {}
    head = "seam,x,y,z" + (",skin_nx,skin_ny,skin_nz,wall_nx,wall_ny,wall_nz" if normals else "")
    rows = [
        head + (",kind" if kinds else "") + (",wall_mm,flange_mm,height_mm" if evidence else "")
    ]
    sections = design_sections(spec) if evidence else {}
    for c in nominal_seams(spec):
        cols = [c.points + shift]
        if normals:
            cols += list(extra[c.id])
        tail = f",{c.kind}" if kinds else ""
        if evidence:
            tail += "," + ",".join("" if not np.isfinite(v) else f"{v:.3f}" for v in sections[c.id])
        for v in np.hstack(cols):
            rows.append(c.id + "," + ",".join(f"{x:.6f}" for x in v) + tail)
    if evidence:
        blank = ",,,,,," if normals else ""
        for x, y, z in design_outline(spec):
            rows.append(f"skin-edge,{x:.6f},{y:.6f},{z:.6f}{blank},edge,,,")
    return "\n".join(rows) + "\n"


def whole_panel_symmetric(spec: PanelSpec) -> bool:
    """True when the design turned 180° about the skin normal explains the whole built
    panel as well as the true placement: no scan, of seams, profiles or skin, can tell.

    The turn that keeps the skin's extent across the stringers (y → y_lo + y_hi − y;
    along the stringers the design is symmetric: every stringer runs the full length)
    must carry as many built stringers onto designed ones of the same cross-section
    (mirrored outline within ``SAME_MM``, centre within ``SAME_MM``) as the truth does.
    Bow, sag, twist and shifts are deformation and ignored; so is the skin curvature
    (a cylinder maps onto itself turned about any of its normals, up to a rotation about
    its axis).
    """
    centres = stringer_centres(spec)
    c = float(centres.min() + centres.max())  # skin margins are alike on both sides
    designed = [i for i, s in enumerate(spec.stringers) if s.in_nominal]
    built = [i for i, s in enumerate(spec.stringers) if s.present]

    def outline(s: StringerSpec, mirror: bool) -> np.ndarray:
        o = outline_of(s, mirror=mirror, fillets=False)
        return o.vw

    def same(a: np.ndarray, b: np.ndarray) -> bool:
        return a.shape == b.shape and bool(np.abs(a - b).max() <= SAME_MM)

    truth = len(set(built) & set(designed))
    turned = 0
    for i in built:
        s = spec.stringers[i]
        mine = outline(s, not s.mirror)
        turned += any(
            abs(centres[j] - (c - centres[i])) <= SAME_MM
            and same(outline(spec.stringers[j], spec.stringers[j].mirror), mine)
            for j in designed
        )
    return truth > 0 and turned == truth


def _recipe_plugins() -> list:
    """(plugin, params) of the sample recipe's filters, extractor and fitter."""
    recipe = yaml.safe_load(RECIPE.read_text())
    reg = get_registry()
    out = []
    for kind, entry in [("filter", f) for f in recipe["filters"]] + [
        ("extractor", recipe["extract"]),
        ("fitter", recipe["fit"]),
    ]:
        plug = reg.get(kind, entry["plugin"])
        out.append(
            (
                kind,
                plug,
                plug.params.model_validate({k: v for k, v in entry.items() if k != "plugin"}),
            )
        )
    return out


def simulate_and_fit(seed: int, cache: Path) -> dict:
    """Simulate one panel and fit its seams with the recipe (cached by seed)."""
    path = cache / f"v{CACHE_VERSION}-{seed}.pkl"
    if path.exists():
        return pickle.loads(path.read_bytes())
    spec = random_spec(seed)
    t0 = time.perf_counter()
    scan = simulate_panel(spec)
    cloud, seams, curves = scan.to_cloud(), [], []
    ctx = RunContext()
    for kind, plug, params in _recipe_plugins():
        if kind == "filter":
            cloud = plug.run(cloud, params, ctx)
        elif kind == "extractor":
            seams = plug.run(cloud, params, ctx)
        else:
            curves = [plug.run(s, params, ctx) for s in seams]
    out = {
        "seed": seed,
        "spec": spec,
        "truth": scan.truth,
        "curves": curves,
        "time_s": time.perf_counter() - t0,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(pickle.dumps(out))
    tmp.replace(path)
    return out


def cloud_evidence(seed: int, cache: Path) -> Evidence | None:
    """The nominal plugin's cloud evidence (``_evidence.summarize``) of one panel: the
    scan simulated and filtered again (same seed, same cloud as ``simulate_and_fit``),
    summarised for the cached curves; cached by seed next to them."""
    path = cache / f"v{CACHE_VERSION}-{seed}.evidence-v{EVIDENCE_VERSION}.pkl"
    if path.exists():
        return pickle.loads(path.read_bytes())
    panel = simulate_and_fit(seed, cache)
    cloud = simulate_panel(panel["spec"]).to_cloud()
    ctx = RunContext()
    for kind, plug, params in _recipe_plugins():
        if kind == "filter":
            cloud = plug.run(cloud, params, ctx)
    out = summarize(cloud, panel["curves"])
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(pickle.dumps(out))
    tmp.replace(path)
    return out


def true_ids(curves: list, truth: dict) -> dict[str, str | None]:
    """Found curve id → the truth seam within 0.5 mm of its median sample (None: false seam)."""
    seams = [(t["id"], np.asarray(t["points"])) for t in truth["seams"]]
    trees = [(sid, cKDTree(p)) for sid, p in seams]
    out = {}
    for c in curves:
        pts = c.sample(2.0)[2]
        best = min(
            ((float(np.median(t.query(pts)[0])), sid) for sid, t in trees), default=(np.inf, None)
        )
        out[c.seam_id] = best[1] if best[0] < 0.5 else None
    return out


def covered_deviation(
    true_scan: np.ndarray, design_part: np.ndarray, part_from_scan: np.ndarray, covered: np.ndarray
) -> tuple[float, float]:
    """The true seam's distance from its placed design seam (the simulator's deviation),
    mean and max over the stretches the found seams cover."""
    pr = Polylines([(design_part, None, None)], 1.0).project(
        apply_transform(part_from_scan, true_scan)
    )
    inside = np.zeros(len(true_scan), dtype=bool)
    for a, b in covered:
        inside |= (pr.s >= a) & (pr.s <= b)
    return float(pr.dist[inside].mean()), float(pr.dist[inside].max())


def fitted_error(curves: list, seam, true_scan: np.ndarray) -> float:
    """How far (max, mm) the found curves assigned to ``seam`` lie from the true seam:
    the extractor's and fitter's own error, which no comparison can remove."""
    line = Polylines([(true_scan, None, None)], 1.0)
    mine = [c for c in curves if c.seam_id in seam.found]
    return max((float(line.project(c.sample(1.0)[2]).dist.max()) for c in mine), default=0.0)


def judge(report, ids: dict[str, str | None], designed: set[str]) -> str:
    """right / wrong / refused-symmetric / -ambiguous / -failed / -doubt (a found seam
    left unnamed because two design seams fit it nearly as well: the scan is held)."""
    if report.tracker_from_part is None:
        text = " ".join(report.reasons)
        if "design is symmetric" in text:
            return "refused-symmetric"
        return "refused-ambiguous" if "ambiguous" in text else "refused-failed"
    doubt = {
        r.split()[2] for r in report.reasons if r.startswith("found seam ") and "not assigned" in r
    }
    verdict = "right"
    for fid, tid in ids.items():
        if tid is None:
            continue
        if fid in doubt and fid not in report.assignment:
            verdict = "refused-doubt"
            continue
        named_right = report.assignment.get(fid) == tid if tid in designed else False
        if not (named_right or (tid not in designed and fid in report.unexpected)):
            return "wrong"
    return verdict


def evaluate(panel: dict, folder: Path, cache: Path) -> dict:
    """Run nominal.layout four ways on one fitted panel; what the table needs."""
    spec, truth, curves = panel["spec"], panel["truth"], panel["curves"]
    ids = true_ids(curves, truth)
    designed = set(truth["nominal"]["seams"])
    row: dict = {"seed": panel["seed"], "n_seams": len(designed), "found": len(curves)}
    row["panel_symmetric"] = whole_panel_symmetric(spec)
    for mode, (normals, kinds) in MODES.items():
        path = folder / f"{spec.name}-{mode}.csv"
        with_evidence = mode == EVIDENCE_MODE
        path.write_text(nominal_csv_with_normals(spec, normals, kinds, with_evidence))
        params = NominalParams.model_validate({"seams": str(path)})
        if mode == "kinds":
            row["seams_symmetric"] = bool(seams_symmetry(params))
        if with_evidence:
            row["design_symmetric"] = bool(seams_symmetry(params))
        evidence = cloud_evidence(panel["seed"], cache) if with_evidence else None
        t0 = time.process_time()  # CPU: the machine may be shared
        if with_evidence:  # the cloud's evidence as ``run`` would measure it from ctx.cloud
            rep = compare(curves, params, RunContext(), evidence)
        else:
            rep = nominal.run(curves, params, RunContext())
        row[mode] = judge(rep, ids, designed)
        row[f"{mode}_s"] = time.process_time() - t0
        row[f"{mode}_reason"] = rep.reasons[0] if rep.tracker_from_part is None else ""
    fixture = folder / f"{spec.name}-fixture.yaml"
    fixture.write_text(
        yaml.safe_dump(
            {
                "gluekit": 1,
                "kind": "tracker_from_part",
                "tracker_from_part": truth["tracker_from_part"],
            }
        )
    )
    params = NominalParams.model_validate(
        {"seams": str(folder / f"{spec.name}-normals.csv"), "tracker_from_part": str(fixture)}
    )
    rep = nominal.run(curves, params, RunContext())
    true_dev = {d["id"]: d for d in truth["nominal"]["deviation"]}
    true_pts = {t["id"]: np.asarray(t["points"]) for t in truth["seams"]}
    design = {s.id: s.points for s in params.layout.seams}
    part_from_scan = np.linalg.inv(np.asarray(truth["tracker_from_part"]))
    row["dev"], row["dev_full"] = [], []
    for s in rep.seams:
        if s.id not in true_dev or s.coverage < 0.98:
            continue
        mean, worst = covered_deviation(
            true_pts[s.id], design[s.id], part_from_scan, s.covered_s_mm
        )
        fit_err = fitted_error(curves, s, true_pts[s.id])
        row["dev"].append((s.deviation_mean_mm - mean, s.deviation_max_mm - worst, fit_err))
        full = true_dev[s.id]
        row["dev_full"].append(
            (s.deviation_mean_mm - full["mean_mm"], s.deviation_max_mm - full["max_mm"])
        )
    found_true = {t for t in ids.values() if t}
    missing = set(truth["nominal"]["missing"])
    extra = {f for f, t in ids.items() if t in set(truth["nominal"]["unexpected"])}
    row["missing"] = (len(missing), len(missing & set(rep.missing)))
    row["extra"] = (len(extra), len(extra & set(rep.unexpected)))
    row["extractor_missed"] = len((designed - missing) - found_true)
    return row


def _pct(n: int, total: int) -> str:
    return f"{100.0 * n / total:6.1f}" if total else "     -"


COLS = ("right%", "refused%", "(symm.", "ambig.", "doubt", "failed)", "wrong%", "cpu_mean")


def _auto_row(label: str, rows: list[dict], mode: str, width: int = 26) -> str:
    n = len(rows)
    c = Counter(r[mode] for r in rows)
    refused = sum(v for k, v in c.items() if k.startswith("refused"))
    times = [r[f"{mode}_s"] for r in rows]
    cells = [_pct(c["right"], n), _pct(refused, n), _pct(c["refused-symmetric"], n)]
    cells += [_pct(c["refused-ambiguous"], n), _pct(c["refused-doubt"], n)]
    cells += [_pct(c["refused-failed"], n), _pct(c["wrong"], n)]
    cells += [f"{statistics.mean(times):.2f}"] if times else ["-"]
    return f"{label:{width}s} " + " ".join(f"{v.strip():>8s}" for v in cells) + f"  ({n} panels)"


def _deviation_rows(rows: list[dict]) -> None:
    """Given placement: |reported - true deviation| per seam covered >= 0.98."""
    dev = np.abs(np.array([d for r in rows for d in r["dev"]]).reshape(-1, 3))
    full = np.abs(np.array([d for r in rows for d in r["dev_full"]]).reshape(-1, 2))
    if not len(dev):
        return
    print(f"\ngiven placement: {len(dev)} seams covered >= 0.98; |reported - true deviation|, mm")
    print(f"{'':34s} {'n':>5s} {'<=0.05':>7s} {'p95':>7s} {'max':>7s}")
    for label, col, sel in (
        ("mean, covered stretches", dev[:, 0], slice(None)),
        ("max, covered stretches", dev[:, 1], slice(None)),
        ("mean, whole seam (truth file)", full[:, 0], slice(None)),
        ("max, whole seam (truth file)", full[:, 1], slice(None)),
    ):
        v = col[sel]
        ok = 100.0 * np.mean(v <= 0.05)
        print(f"{label:34s} {len(v):5d} {ok:6.1f}% {np.percentile(v, 95):7.4f} {v.max():7.4f}")
    bad = (dev[:, 0] > 0.05) | (dev[:, 1] > 0.05)
    fit_bad = dev[:, 2] > 0.05
    print(
        f"beyond 0.05 (covered stretches): {int(bad.sum())} seams, of which the found curve "
        f"itself lies > 0.05 mm from the true seam: {int((bad & fit_bad).sum())}; seams whose "
        f"found curve is within 0.05 of the truth: {int((~fit_bad).sum())}, their max "
        f"|error| {np.max(dev[~fit_bad, :2], initial=0.0):.4f} mm"
    )


def print_table(rows: list[dict]) -> None:
    n = len(rows)
    print(f"\n{n} panels ({sum(r['n_seams'] for r in rows)} design seams)")
    head = f"{'auto placement':34s} " + " ".join(f"{c:>8s}" for c in COLS)
    print(head)
    print("-" * len(head))
    ambiguous = [r for r in rows if r["panel_symmetric"]]
    decidable = [r for r in rows if not r["panel_symmetric"]]
    labels = {
        "evidence": "+ outline + sections (cloud)",
        "kinds": "normals + kinds",
        "normals": "normals",
        "positions": "positions only",
    }
    for mode, label in labels.items():
        print(_auto_row(label, rows, mode, 34))
        print(_auto_row("  whole panel symmetric: refuse=ok", ambiguous, mode, 34))
        print(_auto_row("  decidable", decidable, mode, 34))
        if mode in ("kinds", "evidence"):
            seams = [r for r in decidable if r["seams_symmetric"]]
            other = [r for r in decidable if not r["seams_symmetric"]]
            print(_auto_row("    seams symmetric (profile/skin)", seams, mode, 34))
            print(_auto_row("    seams not symmetric", other, mode, 34))
    print(
        "whole panel symmetric: no scan can tell (the design turned 180° explains the built "
        "panel as well), so refusing is the right answer there; right% counts on decidable ones"
    )
    for mode, label in labels.items():
        ok = sum(r[mode] == "right" for r in decidable)
        ok += sum(r[mode].startswith("refused") for r in ambiguous)
        print(
            f"{label:34s} correct (right where decidable, refused where symmetric): "
            f"{ok}/{n} = {_pct(ok, n).strip()}%"
        )
    _deviation_rows(rows)
    ms, mr = (sum(r["missing"][k] for r in rows) for k in (0, 1))
    es, er = (sum(r["extra"][k] for r in rows) for k in (0, 1))
    pm = sum(1 for r in rows if r["missing"][0])
    pe = sum(1 for r in rows if r["extra"][0])
    print(
        f"missing stringers' seams reported missing: {mr}/{ms} ({pm} panels); extra stringers' "
        f"found seams reported unexpected: {er}/{es} ({pe} panels); design seams the extractor "
        f"missed (reported missing too): {sum(r['extractor_missed'] for r in rows)}"
    )
    for mode in ("kinds", EVIDENCE_MODE):
        print(f"\n{labels[mode]}, decidable panels that were not right:")
        for r in decidable:
            if r[mode] != "right":
                what = "seams symmetric" if r["seams_symmetric"] else "seams not symmetric"
                print(f"  #{r['seed']} ({what}): {r[mode]}: {r[f'{mode}_reason'][:220]}")
    for mode in MODES:
        wrong = [r["seed"] for r in rows if r[mode] == "wrong"]
        print(f"{mode}: wrong on panels {wrong}" if wrong else f"{mode}: wrong on no panel")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--panels", type=int, default=120, help="number of random panels")
    ap.add_argument("--seed-from", type=int, default=5000, help="first panel seed")
    ap.add_argument("--jobs", type=int, default=2, help="processes for simulation and fitting")
    ap.add_argument(
        "--cache", type=Path, default=REPO / "out" / "bench-nominal", help="cache folder"
    )
    args = ap.parse_args()
    seeds = list(range(args.seed_from, args.seed_from + args.panels))
    t0 = time.perf_counter()
    folder = args.cache / "files"
    folder.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(args.jobs, mp_context=get_context("spawn")) as pool:
        panels = list(pool.map(simulate_and_fit, seeds, [args.cache] * len(seeds)))
        print(
            f"simulated and fitted {len(panels)} panels in {time.perf_counter() - t0:.0f} s",
            file=sys.stderr,
        )
        t1 = time.perf_counter()
        n = len(panels)
        rows = list(pool.map(evaluate, panels, [folder] * n, [args.cache] * n))
    print_table(rows)
    cpu = sum(r[f"{m}_s"] for r in rows for m in MODES)
    print(
        f"evaluated in {time.perf_counter() - t1:.0f} s wall; auto placement CPU "
        f"{cpu:.0f} s in all ({len(MODES)} modes)"
    )


if __name__ == "__main__":
    main()
