"""The cell's ``scanner:`` block: the sample loads; bad blocks get one file:line each."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from gluekit.errors import RecipeError
from gluekit.recipe import load_cell

REPO = Path(__file__).resolve().parents[3]
CELL = REPO / "recipes" / "cells" / "fanuc-m900ia.yaml"


def _cell(tmp_path: Path, scanner: object) -> Path:
    """The sample FANUC cell with ``scanner`` as its block (calibration paths made absolute)."""
    data = yaml.safe_load(CELL.read_text(encoding="utf-8"))
    for key, rel in data["calibration"].items():
        data["calibration"][key] = str((CELL.parent / rel).resolve())
    data["scanner"] = scanner
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def _problems(path: Path) -> list[str]:
    with pytest.raises(RecipeError) as err:
        load_cell(path)
    return [str(p) for p in err.value.problems]


def test_sample_block_gives_the_stripe_centre_tcp_and_the_scanner_tool() -> None:
    cell = load_cell(CELL)
    sc = cell.scanner
    assert sc is not None and sc.block.tilt_deg == (-30.0, 30.0)
    # flange_from_tcp = flange_from_scanner @ scanner_from_stripe (stand-off along z)
    expect = sc.flange_from_scanner.copy()
    expect[:3, 3] += sc.flange_from_scanner[:3, 2] * sc.block.stand_off_mm
    np.testing.assert_allclose(sc.flange_from_tcp(), expect, atol=1e-12)
    assert sc.post.plugin == "fanuc_ls" and sc.post.params.utool == 2
    assert sc.post.params.uframe == cell.post.params.uframe  # the rest is the cell's post


def _mount() -> list[list[float]]:
    return np.eye(4).tolist()


@pytest.mark.parametrize(
    ("scanner", "key", "text"),
    [
        ({"flange_from_scanner": _mount(), "stand_off": 150}, "scanner.stand_off", "unknown"),
        ({"flange_from_scanner": _mount(), "tilt_deg": [-30, 95]}, "scanner.tilt_deg", "-75..75"),
        ({"flange_from_scanner": _mount(), "speed_mm_s": -1}, "scanner.speed_mm_s", "greater"),
        ({"tilt_deg": [30]}, "scanner", "flange_from_scanner"),
        (
            {"flange_from_scanner": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},
            "scanner.flange_from_scanner",
            "not a rotation",
        ),
        ({"flange_from_scanner": "missing.yaml"}, "scanner.flange_from_scanner", "missing.yaml"),
        ({"flange_from_scanner": _mount(), "post": {"utool": 99}}, "scanner.post.utool", "9"),
        (
            {"flange_from_scanner": _mount(), "post": {"plugin": "kuka_krl"}},
            "scanner.post",
            "plugin",
        ),
        ("fast", "scanner", "expected a mapping"),
    ],
)
def test_bad_block_is_one_line_naming_the_key(
    tmp_path: Path, scanner: object, key: str, text: str
) -> None:
    path = _cell(tmp_path, scanner)
    problems = _problems(path)
    assert len(problems) == 1, problems
    line = problems[0]
    assert line.startswith(f"{path}:") and f" {key}" in line and text in line, line
    assert line.split(":")[1].isdigit() and int(line.split(":")[1]) > 1


def test_mount_from_a_file(tmp_path: Path) -> None:
    mount = np.eye(4)
    mount[:3, 3] = [0.0, 30.0, 100.0]
    (tmp_path / "scanner.yaml").write_text(
        yaml.safe_dump(
            {"gluekit": 1, "kind": "flange_from_scanner", "flange_from_scanner": mount.tolist()}
        ),
        encoding="utf-8",
    )
    cell = load_cell(_cell(tmp_path, {"flange_from_scanner": "scanner.yaml"}))
    assert cell.scanner is not None
    np.testing.assert_allclose(cell.scanner.flange_from_scanner, mount)


def test_wrong_kind_of_mount_file_is_refused(tmp_path: Path) -> None:
    (tmp_path / "m.yaml").write_text(
        yaml.safe_dump({"gluekit": 1, "kind": "flange_from_tcp", "flange_from_scanner": _mount()}),
        encoding="utf-8",
    )
    (line,) = _problems(_cell(tmp_path, {"flange_from_scanner": "m.yaml"}))
    assert "flange_from_tcp" in line and "scanner.flange_from_scanner" in line
