"""The recipe's ``inspect:`` stage: its plugin and tolerances are the inspection's, and a
bad tolerance is one ``file:line`` line (exit 2) before anything is read."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from gluekit.inspection.cli import main

from ._inspect_pair import RECIPE, Pair, copy_plan, load


def _recipe_with(tmp_path: Path, stage: str) -> Path:
    path = tmp_path / "l-inspected.yaml"
    path.write_text(RECIPE.read_text() + "\n" + stage)
    return path


def test_a_bad_tolerance_names_the_recipe_line(
    pair: Pair, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    plan = copy_plan(pair, tmp_path)
    recipe = _recipe_with(
        tmp_path, "inspect:\n  plugin: bead_profile\n  max_offset_mm: -0.5\n  skin_leg_min: 3\n"
    )
    n = len(RECIPE.read_text().splitlines()) + 2  # the stage's first line (after a blank)
    assert main([str(pair.after), "--plan", str(plan), "--recipe", str(recipe)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2, lines
    assert re.match(rf"{re.escape(str(recipe))}:{n + 2}:\d+: inspect.max_offset_mm", lines[0])
    assert f"{recipe}:{n + 3}:" in lines[1] and "did you mean `skin_leg_min_mm`" in lines[1]
    assert not (plan.parent / "inspection.json").exists()


def test_an_unknown_inspect_plugin_is_named(
    pair: Pair, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    plan = copy_plan(pair, tmp_path)
    recipe = _recipe_with(tmp_path, "inspect:\n  plugin: bead_profil\n")
    assert main([str(pair.after), "--plan", str(plan), "--recipe", str(recipe)]) == 2
    err = capsys.readouterr().err
    assert f"{recipe}:" in err and "bead_profil" in err and "bead_profile" in err


def test_the_stage_tolerances_judge_the_beads(pair: Pair, tmp_path: Path) -> None:
    """Loose tolerances in the recipe pass the pair the defaults send to rework."""
    plan = copy_plan(pair, tmp_path)
    loose = (
        "inspect:\n  plugin: bead_profile\n  max_gap_mm: 1000\n  area_min_ratio: 0.01\n"
        "  area_max_ratio: 10\n  max_offset_mm: 50\n"
    )
    recipe = _recipe_with(tmp_path, loose)
    assert main([str(pair.after), "--plan", str(plan), "--recipe", str(recipe)]) == 0
    result = load(plan.parent / "inspection.json")
    params = result["inspect"]["params"]
    assert result["inspect"]["plugin"] == "bead_profile"
    assert (params["max_gap_mm"], params["max_offset_mm"], params["area_min_ratio"]) == (
        1000.0,
        50.0,
        0.01,
    )
    assert result["status"] == "pass" and all(s["defects"] == [] for s in result["seams"])
