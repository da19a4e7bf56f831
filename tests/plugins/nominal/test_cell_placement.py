"""The fixture placement from the cell (``calibration: tracker_from_part: FILE``, issue 15.1):
the cell loader reads it rigid or refuses it (file:line), the nominal stage uses it by the
documented precedence (recipe file > ``auto`` > ``cell`` / left out), ``gluekit check``
and ``gluekit scanpath`` agree."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from gluekit_plugins.nominal.layout import NominalParams, plugin

from gluekit.api import RunContext
from gluekit.calibration import fixture_placement
from gluekit.cli import main as cli_main
from gluekit.errors import RecipeError
from gluekit.recipe import load_cell, load_recipe
from gluekit.scanpath import placement
from tests.plugins.nominal._synth import (
    Deform,
    Design,
    found_curves,
    layout,
    random_rigid,
    write_csv,
)

REPO = Path(__file__).resolve().parents[3]
CELLS = REPO / "recipes" / "cells"
ASYM = Design(
    centres=(-320.0, -160.0, 10.0, 150.0, 330.0),
    offsets=((3.0, 24.0), (12.0, 12.0), (3.0, 24.0), (20.0, 20.0), (6.0, 30.0)),
    length_mm=900.0,
)  # flat skin, uneven centres and profiles: no rigid motion maps it onto itself


def _fixture(path: Path, matrix: np.ndarray) -> Path:
    doc = {"gluekit": 1, "kind": "tracker_from_part", "tracker_from_part": matrix.tolist()}
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


def _cell(tmp_path: Path, placement_file: Path | None, name: str = "cell.yaml") -> Path:
    """The sample FANUC cell (paths made absolute) with the given fixture placement."""
    data = yaml.safe_load((CELLS / "fanuc-m900ia.yaml").read_text())
    for key, rel in list(data["calibration"].items()):
        data["calibration"][key] = str((CELLS / rel).resolve())
    mount = data["scanner"]["flange_from_scanner"]
    if isinstance(mount, str):
        data["scanner"]["flange_from_scanner"] = str((CELLS / mount).resolve())
    if placement_file is not None:
        data["calibration"]["tracker_from_part"] = str(placement_file)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def test_cell_reads_a_rigid_placement_and_records_its_file(tmp_path: Path) -> None:
    truth = random_rigid(np.random.default_rng(3))
    fixture = _fixture(tmp_path / "fixture.yaml", truth)
    cell = load_cell(_cell(tmp_path, fixture))
    np.testing.assert_allclose(cell.calibration["tracker_from_part"], truth, atol=1e-12)
    meta = cell.calibration["meta"]["tracker_from_part"]
    assert meta["path"] == str(fixture) and len(meta["sha256"]) == 64
    assert cell.missing_calibration() == []  # a placement is never required of a cell


def test_cell_refuses_a_placement_that_is_not_rigid_naming_both_files(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    scaled = np.eye(4)
    scaled[:3, :3] *= 1.001  # 0.1 % scale: a tracker measures better than that
    fixture = _fixture(tmp_path / "fixture.yaml", scaled)
    cell_path = _cell(tmp_path, fixture)
    with pytest.raises(RecipeError) as info:
        load_cell(cell_path)
    (problem,) = info.value.problems
    line = next(
        i for i, t in enumerate(cell_path.read_text().splitlines(), 1) if "tracker_from_part" in t
    )
    assert (problem.file, problem.line) == (str(cell_path), line)
    assert problem.key_path == "calibration.tracker_from_part"
    assert f"{fixture}:4: tracker_from_part: the 3x3 part is not a rotation" in problem.text
    recipe = str(REPO / "recipes" / "z-stringer.yaml")
    assert cli_main(["check", recipe, "--cell", str(cell_path)]) == 2
    err = capsys.readouterr().err
    assert f"{cell_path}:{line}:" in err and "not a rotation" in err
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text(fixture.read_text().replace("kind: tracker_from_part", "kind: other"))
    with pytest.raises(RecipeError, match=r"wrong.yaml:\d+: kind is 'other'"):
        load_cell(_cell(tmp_path, wrong))
    with pytest.raises(RecipeError, match=r"placement file .*absent.yaml' not found"):
        load_cell(_cell(tmp_path, tmp_path / "absent.yaml"))


def test_precedence_table() -> None:
    """recipe file > auto > cell (or left out) > auto; `cell` without one says why."""
    a, b = np.eye(4), random_rigid(np.random.default_rng(1))
    assert fixture_placement("f.yaml", a, b)[:2] == (a, "recipe")
    assert fixture_placement("auto", None, b)[:2] == (None, "auto")
    for word in ("cell", None):
        mat, source, why = fixture_placement(word, None, b)
        assert source == "cell" and why == "" and np.allclose(mat, b)
    assert fixture_placement(None, None, None) == (None, "auto", "")
    mat, source, why = fixture_placement("cell", None, None)
    assert mat is None and source == "cell" and "calibration.tracker_from_part" in why


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """Found seams of a deformed panel placed by ``truth``; a design file; a wrong placement."""
    folder = tmp_path_factory.mktemp("cell-placement")
    rng = np.random.default_rng(11)
    truth = random_rigid(rng)
    curves, assignment = found_curves(ASYM, Deform(bow_mm=(2.0,), shift_mm=(0.0, 1.5)), truth)
    design = write_csv(folder / "design.csv", layout(ASYM, True, step_mm=2.0))
    wrong = truth.copy()
    wrong[:3, 3] += [40.0, -25.0, 10.0]  # a fixture moved 48 mm: every seam off its place
    return {
        "folder": folder,
        "truth": truth,
        "wrong": wrong,
        "curves": curves,
        "assignment": assignment,
        "design": design,
    }


def _report(scene: dict, word: str | None, cell_matrix: np.ndarray | None):
    values: dict = {"seams": str(scene["design"])}
    if word is not None:
        values["tracker_from_part"] = word
    params = NominalParams.model_validate(values, context={"base_dir": scene["folder"]})
    cal = {} if cell_matrix is None else {"tracker_from_part": cell_matrix}
    return plugin.run(scene["curves"], params, RunContext(calibration=cal))


@pytest.mark.parametrize("word", ["cell", None])
def test_the_run_uses_the_cells_placement_for_cell_or_left_out(scene: dict, word) -> None:
    report = _report(scene, word, scene["truth"])
    assert (report.registration, report.placement) == ("given", "cell")
    np.testing.assert_allclose(report.tracker_from_part, scene["truth"], atol=1e-9)
    assert report.assignment == scene["assignment"] and not report.reasons
    shifted = {s.id: s.deviation_mean_mm for s in report.seams}
    assert shifted["s01-left"] == pytest.approx(1.5, abs=1e-6)  # the known displacement


def test_the_recipes_file_wins_over_the_cells(scene: dict) -> None:
    _fixture(scene["folder"] / "fixture.yaml", scene["truth"])
    report = _report(scene, "fixture.yaml", scene["wrong"])
    assert report.placement == "recipe" and not report.reasons
    np.testing.assert_allclose(report.tracker_from_part, scene["truth"], atol=1e-9)


def test_auto_registers_even_when_the_cell_gives_a_placement(scene: dict) -> None:
    report = _report(scene, "auto", scene["wrong"])
    assert (report.registration, report.placement) == ("auto", "auto")
    assert report.assignment == scene["assignment"] and not report.reasons
    off = np.linalg.norm(report.tracker_from_part[:3, 3] - scene["truth"][:3, 3])
    assert off < 5.0  # registered near the truth, not the cell's 48 mm-off placement


def test_cell_without_a_cell_placement_holds_the_scan(scene: dict) -> None:
    report = _report(scene, "cell", None)
    assert report.tracker_from_part is None and report.placement == "cell"
    assert any("calibration.tracker_from_part" in r for r in report.reasons), report.reasons
    left_out = _report(scene, None, None)  # left out, no cell placement: auto
    assert left_out.placement == "auto" and not left_out.reasons


def _recipe(tmp_path: Path, word: str | None) -> Path:
    data = yaml.safe_load((REPO / "recipes" / "z-stringer.yaml").read_text())
    data["nominal"]["seams"] = str(REPO / "samples" / "panels" / "z-flat.nominal.csv")
    if word is None:
        data["nominal"].pop("tracker_from_part")
    else:
        data["nominal"]["tracker_from_part"] = word
    data.pop("reports")
    path = tmp_path / f"r-{word}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def test_check_and_scanpath_follow_the_same_precedence(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    fixture_file = REPO / "samples" / "calibration" / "tracker_from_part.yaml"
    sample = yaml.safe_load(fixture_file.read_text())["tracker_from_part"]
    with_placement = load_cell(_cell(tmp_path, fixture_file, "with.yaml"))
    without = load_cell(_cell(tmp_path, None, "without.yaml"))
    for word in ("cell", None):
        mat, source = placement(load_recipe(_recipe(tmp_path, word)), with_placement)
        assert source == "cell" and np.allclose(mat, sample)
    recipe_cell = _recipe(tmp_path, "cell")
    with pytest.raises(RecipeError) as info:
        placement(load_recipe(recipe_cell), without)
    (problem,) = info.value.problems
    assert problem.file == str(recipe_cell) and problem.key_path == "nominal.tracker_from_part"
    assert "gives no calibration.tracker_from_part" in problem.text
    with pytest.raises(RecipeError, match="the cell gives one: say `cell`"):
        placement(load_recipe(_recipe(tmp_path, "auto")), with_placement)
    argv = ["check", str(recipe_cell), "--cell", str(without.path)]
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert f"{recipe_cell}:" in err and "nominal.tracker_from_part" in err
    assert cli_main(["check", str(recipe_cell), "--cell", str(with_placement.path)]) == 0
    out = capsys.readouterr().out
    assert "placement the cell's calibration.tracker_from_part" in out
    assert "tracker_from_part: the fixture's placement, rigid (tracker_from_part.yaml)" in out


def test_result_records_where_the_placement_came_from(scene: dict) -> None:
    from gluekit.recipe import StageSpec
    from gluekit.run_result import nominal_entry

    params = NominalParams.model_validate(
        {"seams": str(scene["design"]), "tracker_from_part": "cell"}
    )
    report = plugin.run(
        scene["curves"], params, RunContext(calibration={"tracker_from_part": scene["truth"]})
    )
    info = nominal_entry(report, StageSpec("nominal", "layout", params))
    assert (info.registration, info.placement) == ("given", "cell")
    np.testing.assert_allclose(info.tracker_from_part, scene["truth"], atol=1e-9)
