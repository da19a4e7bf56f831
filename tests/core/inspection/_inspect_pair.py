"""Helpers of the inspection tests: a small sealed pair (simulated before- and after-scan
with known beads) and its plan, a loopback FTP controller, comparisons with the truth.
(A package module, imported relatively: tests/inspection is a package so that its conftest
is not the rootless ``conftest`` other tests import from; not named ``inspect``, which
would shadow the standard library.)

One L stringer on a flat 90 mm skin: its right seam is a web (no heel), its left one
the foot flange's step; a defect of every kind on the two seams. Built once per session.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.spec import BeadDefect, SealSpec
from gluekit_plugins.sim.writers import write_ply
from scipy.spatial import cKDTree

REPO = Path(__file__).resolve().parents[3]
RECIPE = Path(__file__).with_name("l-panel.yaml")  # no nominal: these panels are not its design
CELL = REPO / "recipes" / "cells" / "fanuc-m900ia.yaml"
SAMPLE_TRACKER = yaml.safe_load((REPO / "samples" / "panels" / "z-flat.yaml").read_text())[
    "tracker"
]
DEFECTS = (
    BeadDefect(kind="gap", seam="s00-right-web", s0_mm=15.0, s1_mm=25.0),
    BeadDefect(kind="thin", seam="s00-right-web", s0_mm=45.0, s1_mm=60.0, scale=0.55),
    BeadDefect(kind="offset", seam="s00-left-step", s0_mm=15.0, s1_mm=30.0, offset_mm=2.0),
    BeadDefect(kind="excess", seam="s00-left-step", s0_mm=50.0, s1_mm=65.0, scale=1.8),
)


def pair_spec(defects: tuple[BeadDefect, ...] = DEFECTS, **seal: float) -> PanelSpec:
    """The test panel with beads of 4.6 / 3.0 mm legs (the planned πr² is 7.07 mm²)."""
    return PanelSpec(
        name="pair",
        seed=7,
        skin=SkinSpec(length_mm=90.0, sag_mm=0.3),
        stringers=(StringerSpec(profile="l", heel_mm=0.0, bow_mm=0.5),),
        scanner=ScannerSpec(gaps_per_pass=0.0),
        tracker=SAMPLE_TRACKER,
        seal=SealSpec(
            skin_leg_mm=seal.get("skin_leg_mm", 4.6),
            wall_leg_mm=seal.get("wall_leg_mm", 3.0),
            defects=defects,
        ),
    )


@dataclass(frozen=True)
class Pair:
    """Files of one simulated pair and its plan."""

    folder: Path
    before: Path
    after: Path
    truth: dict
    plan: Path


def write_scan(path: Path, points: np.ndarray) -> Path:
    """The points as a float32 PLY (as the simulator writes)."""
    return write_ply(path, points, None, None, "float32")


def make_pair(folder: Path, spec: PanelSpec) -> Pair:
    """Simulate, write and plan one pair into ``folder``."""
    from gluekit.orchestrator import run_scan
    from gluekit.recipe import load_cell, load_recipe

    folder.mkdir(parents=True, exist_ok=True)
    before = simulate_panel(spec)
    after = simulate_panel(spec, sealed=True)
    b = write_scan(folder / "pair.ply", before.points)
    a = write_scan(folder / "pair-after.ply", after.points)
    result = run_scan(b, load_recipe(RECIPE), load_cell(CELL), folder / "out")
    assert result["status"] == "released", result["reasons"]
    return Pair(folder, b, a, after.bead_truth, folder / "out" / "pair" / "result.json")


def copy_plan(pair: Pair, folder: Path) -> Path:
    """A copy of the plan's output folder under ``folder``; the copy's result.json."""
    dst = folder / "out" / "pair"
    shutil.copytree(pair.plan.parent, dst)
    for extra in ("inspection.json", "inspection.html", "rework"):
        p = dst / extra
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()
    return dst / "result.json"


def truth_seam(truth: dict, xyz: np.ndarray) -> dict:
    """The truth seam the plan's seam (its station corners ``xyz``) lies on."""
    return min(
        truth["seams"],
        key=lambda t: float(np.median(cKDTree(np.array(t["stations"]["xyz"])).query(xyz)[0])),
    )


def plan_s(stations_xyz: np.ndarray, s_mm: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Arc length along the plan's stations of the nearest station to each of ``points``."""
    _, idx = cKDTree(stations_xyz).query(points)
    return s_mm[idx]


def ftp_cell(folder: Path, port: int) -> Path:
    """The FANUC sample cell, uploading to the loopback controller."""
    data = yaml.safe_load(CELL.read_text())
    for key in ("robot_from_tracker", "flange_from_tcp"):
        data["calibration"][key] = str((CELL.parent / data["calibration"][key]).resolve())
    data["upload"] = {
        "plugin": "ftp",
        "host": "127.0.0.1",
        "port": port,
        "enabled": True,
        "remote_dir": "/",
    }
    path = folder / "ftp-cell.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def load(path: Path) -> dict:
    return json.loads(Path(path).read_text(encoding="utf-8"))
