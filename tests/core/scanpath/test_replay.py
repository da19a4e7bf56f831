"""Scan program → simulated scan along it → ``gluekit run`` → every design seam found."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.sim import PanelSpec
from gluekit_plugins.sim.geometry import PanelShape
from gluekit_plugins.sim.nominal import design_spec
from gluekit_plugins.sim.replay import line_poses, line_rays
from gluekit_plugins.sim.scanner import pass_rays
from gluekit_plugins.sim.spec import ScannerSpec

from gluekit.cli import main as gluekit_main
from gluekit.orchestrator import run_scan
from gluekit.recipe import load_cell, load_recipe
from gluekit.result import validate_result
from gluekit.scanpath_model import ScanPathFile

REPO = Path(__file__).resolve().parents[3]
SPEC = REPO / "samples" / "panels" / "z-flat.yaml"
RECIPE = REPO / "recipes" / "z-stringer.yaml"
CELL = REPO / "recipes" / "cells" / "fanuc-m900ia.yaml"


def test_replayed_lines_are_the_simulators_lines_for_the_same_poses() -> None:
    """A pass aimed like the simulator's raster casts the raster's rays (flat design)."""
    spec = PanelSpec.from_yaml(SPEC)
    shape = PanelShape(design_spec(spec))
    sc = ScannerSpec(line_pitch_mm=2.0)
    xs = np.arange(-50.0, 50.0 + 1e-9, 10.0)
    origins, _, view, travel = pass_rays(shape, xs, -75.0, np.radians(30.0), sc)
    poses = np.tile(np.eye(4), (len(xs), 1, 1))
    poses[:, :3, 0], poses[:, :3, 2] = travel, view
    poses[:, :3, 1] = np.cross(view, travel)
    poses[:, :3, 3] = origins + sc.standoff_mm * view
    s, lines = line_poses(poses, sc.line_pitch_mm)
    np.testing.assert_allclose(s, np.arange(0.0, 100.0 + 1e-9, 2.0))
    got = line_rays(lines[::5], sc)
    want = pass_rays(shape, xs, -75.0, np.radians(30.0), sc)
    np.testing.assert_allclose(got[0], want[0], atol=1e-9)
    # the same rays; the TCP's y (z × x) runs against the raster's lateral, so reversed
    np.testing.assert_allclose(got[1], want[1][:, ::-1], atol=1e-12)
    np.testing.assert_allclose(got[2], want[2], atol=1e-12)


@pytest.mark.slow
def test_scan_program_replayed_and_run_finds_every_design_seam(tmp_path: Path) -> None:
    assert (
        gluekit_main(["scanpath", str(RECIPE), "--cell", str(CELL), "-o", str(tmp_path / "sp")])
        == 0
    )
    sp_file = tmp_path / "sp" / "scanpath.json"
    sim = tmp_path / "sim"
    assert gluekit_main(["simulate", str(SPEC), "--scanpath", str(sp_file), "-o", str(sim)]) == 0
    truth = json.loads((sim / "z-flat.truth.json").read_text(encoding="utf-8"))
    sp = ScanPathFile.read(sp_file)
    assert [p["id"] for p in truth["scanpath"]["passes"]] == [p.id for p in sp.passes]
    assert truth["spec"]["scanner"]["standoff_mm"] == sp.scanner["stand_off_mm"]
    result = run_scan(sim / "z-flat.ply", load_recipe(RECIPE), load_cell(CELL), tmp_path / "run")
    assert validate_result(result) == []
    nominal = result["nominal"]
    assert nominal["missing"] == [] and nominal["reasons"] == []
    assert {s["id"]: s["verdict"] for s in nominal["seams"]} == dict.fromkeys(sp.seams, "found")
    assert result["status"] == "released", result["reasons"]


def test_a_replay_needs_a_valid_scanpath(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "scanpath.json"
    bad.write_text('{"schema": "gluekit.scanpath/1"}', encoding="utf-8")
    code = gluekit_main(["simulate", str(SPEC), "--scanpath", str(bad), "-o", str(tmp_path / "o")])
    assert code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"{bad}: not a valid scanpath.json")
