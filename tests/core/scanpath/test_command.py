"""``gluekit scanpath``: released sample program, the release gate, refusals in one line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from gluekit.cli import main as gluekit_main
from gluekit.scanpath_model import ScanPathFile

REPO = Path(__file__).resolve().parents[3]
RECIPE = REPO / "recipes" / "z-stringer.yaml"
FANUC = REPO / "recipes" / "cells" / "fanuc-m900ia.yaml"
KUKA = REPO / "recipes" / "cells" / "kuka-kr240.yaml"
FIXTURE = REPO / "samples" / "calibration" / "tracker_from_part.yaml"


def _copy_yaml(src: Path, dst: Path, **changes: object) -> Path:
    """``src`` with top-level ``changes``, its relative paths made absolute, written to ``dst``."""
    data = yaml.safe_load(src.read_text(encoding="utf-8"))
    for section in ("calibration", "nominal"):
        for key, value in (data.get(section) or {}).items():
            if isinstance(value, str) and value.endswith((".yaml", ".csv")):
                data[section][key] = str((src.parent / value).resolve())
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key].update(value)
        elif value is None:
            data.pop(key, None)
        else:
            data[key] = value
    dst.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return dst


def _run(recipe: Path, cell: Path, out: Path) -> int:
    return gluekit_main(["scanpath", str(recipe), "--cell", str(cell), "-o", str(out)])


@pytest.fixture(scope="module")
def released(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    out = tmp_path_factory.mktemp("scanpath") / "out"
    return _run(RECIPE, FANUC, out), out


def test_sample_program_is_released_and_scans_every_seam_from_both_sides(released) -> None:
    code, out = released
    assert code == 0
    sp = ScanPathFile.read(out / "scanpath.json")
    assert sp.status == "released" and sp.reasons == [] and sp.reach.passed
    tilts = sorted(sp.scanner["tilt_deg"])
    for seam in sp.seams:
        assert sorted(p.tilt_deg for p in sp.passes if seam in p.seams) == tilts
    rft = np.asarray(sp.robot_from_tracker)
    np.testing.assert_allclose(sp.robot_from_part, rft @ np.asarray(sp.tracker_from_part))
    for p in sp.passes:  # the robot-frame poses are the part-frame ones placed
        placed = np.einsum(
            "ij,mjk->mik", np.asarray(sp.robot_from_part), np.asarray(p.part_from_tcp)
        )
        np.testing.assert_allclose(placed, p.robot_from_tcp, atol=1e-4)
    assert sp.reach.metrics["reach.poses"] == sum(len(p.roles) for p in sp.passes)


def test_program_names_the_scanner_tool_and_commands_no_gun_or_flow(released) -> None:
    _, out = released
    sp = ScanPathFile.read(out / "scanpath.json")
    (entry,) = sp.programs
    text = (out / entry.path).read_text(encoding="utf-8")
    assert entry.released and "NOT FOR PRODUCTION" not in text
    assert "UTOOL_NUM=2" in text and "UT : 2" in text
    assert "AO[" not in text and "TB " not in text and "DO[1]=ON" not in text
    assert text.count("!SEAM") == len(sp.passes)


def test_kuka_cell_gets_its_program_without_the_flow_output(tmp_path: Path) -> None:
    fanuc = yaml.safe_load(FANUC.read_text(encoding="utf-8"))["scanner"]
    cell = _copy_yaml(KUKA, tmp_path / "kuka.yaml", scanner={**fanuc, "post": {"tool": 2}})
    assert _run(RECIPE, cell, tmp_path / "out") == 0
    sp = ScanPathFile.read(tmp_path / "out" / "scanpath.json")
    src = next(p for p in sp.programs if p.path.endswith(".src"))
    text = (tmp_path / "out" / src.path).read_text(encoding="utf-8")
    assert "TOOL_DATA[2]" in text and "ANOUT" not in text and "TRIGGER" not in text


def test_unreachable_placement_is_held_and_marked_not_for_production(tmp_path: Path) -> None:
    far = yaml.safe_load(FIXTURE.read_text(encoding="utf-8"))
    far["tracker_from_part"][0][3] += 6000.0  # the panel 6 m away: out of reach
    (tmp_path / "far.yaml").write_text(yaml.safe_dump(far), encoding="utf-8")
    recipe = _copy_yaml(
        RECIPE, tmp_path / "r.yaml", nominal={"tracker_from_part": str(tmp_path / "far.yaml")}
    )
    assert _run(recipe, FANUC, tmp_path / "out") == 1
    sp = ScanPathFile.read(tmp_path / "out" / "scanpath.json")
    assert sp.status == "held" and not sp.reach.passed and sp.reasons
    assert "out of reach" in " ".join(sp.reach.reasons)
    (entry,) = sp.programs
    head = (tmp_path / "out" / entry.path).read_text(encoding="utf-8").splitlines()
    assert not entry.released
    assert "NOT FOR PROD" in head[3]  # /ATTR COMMENT (16 characters)
    mn = head.index("/MN")
    assert "!NOT FOR PRODUCTION" in head[mn + 1]  # the first statement, then the reason
    assert "!held: scan01 out of" in head[mn + 2]


def test_scanner_post_without_the_tool_holds(tmp_path: Path) -> None:
    fanuc = yaml.safe_load(FANUC.read_text(encoding="utf-8"))["scanner"]
    cell = _copy_yaml(FANUC, tmp_path / "c.yaml", scanner={**fanuc, "post": {}})
    assert _run(RECIPE, cell, tmp_path / "out") == 1
    sp = json.loads((tmp_path / "out" / "scanpath.json").read_text(encoding="utf-8"))
    assert any("scanner.post" in r and "gun's tool" in r for r in sp["reasons"])


def test_auto_placement_is_refused_naming_the_key(tmp_path: Path, capsys) -> None:
    recipe = _copy_yaml(RECIPE, tmp_path / "r.yaml", nominal={"tracker_from_part": "auto"})
    assert _run(recipe, FANUC, tmp_path / "out") == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"{recipe}:") and "nominal.tracker_from_part" in line
    assert "before one exists" in line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("cell_changes", "recipe_changes", "key"),
    [
        ({"scanner": None}, {}, "scanner"),
        ({}, {"nominal": None}, "nominal"),
        ({}, {"checks": []}, "checks"),
    ],
)
def test_missing_pieces_are_one_line(
    tmp_path: Path, capsys, cell_changes: dict, recipe_changes: dict, key: str
) -> None:
    cell = _copy_yaml(FANUC, tmp_path / "c.yaml", **cell_changes)
    recipe = _copy_yaml(RECIPE, tmp_path / "r.yaml", **recipe_changes)
    assert _run(recipe, cell, tmp_path / "out") == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert f" {key}: " in line, line
