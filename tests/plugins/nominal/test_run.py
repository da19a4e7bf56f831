"""The recipe's ``nominal:`` in a whole run: a scan lacking a design stringer is held for
it, a complete one released; result.json's ``nominal`` section; a bad design file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.writers import write_outputs
from scipy.spatial import cKDTree

from gluekit.errors import RecipeError
from gluekit.orchestrator import run_scan
from gluekit.recipe import load_cell, load_recipe
from gluekit.result import validate_result

REPO = Path(__file__).resolve().parents[3]
SAMPLE = REPO / "samples" / "panels" / "z-flat.yaml"


def _dense(line: np.ndarray, step_mm: float = 0.05) -> np.ndarray:
    """Points every ``step_mm`` along a polyline."""
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))]
    t = np.arange(0.0, s[-1], step_mm)
    return np.column_stack([np.interp(t, s, line[:, k]) for k in range(3)])


def _recipe(folder: Path, name: str) -> Path:
    """The sample z recipe with this panel's design and fixture (paths relative to it)."""
    data = yaml.safe_load((REPO / "recipes" / "z-stringer.yaml").read_text())
    data["nominal"].update(seams=f"{name}.nominal.csv", tracker_from_part="fixture.yaml")
    data.pop("reports")
    path = folder / f"{name}.recipe.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The z-flat sample as simulated (complete) and with a third, design-only stringer."""
    folder = tmp_path_factory.mktemp("nominal-run")
    spec = PanelSpec.from_yaml(SAMPLE)
    lacking = spec.model_copy(
        update={
            "name": "z-lacking",
            "stringers": (*spec.stringers, StringerSpec(profile="z", present=False)),
        }
    )
    cell = load_cell(REPO / "recipes" / "cells" / "fanuc-m900ia.yaml")
    out: dict = {"folder": folder}
    for s in (spec.model_copy(update={"name": "z-full"}), lacking):
        scan = simulate_panel(s)
        write_outputs(scan, folder, ("ply",))
        fixture = {"gluekit": 1, "kind": "tracker_from_part"}
        fixture["tracker_from_part"] = scan.truth["tracker_from_part"]
        (folder / "fixture.yaml").write_text(yaml.safe_dump(fixture), encoding="utf-8")
        recipe = load_recipe(_recipe(folder, s.name))
        result = run_scan(folder / f"{s.name}.ply", recipe, cell, folder / "out")
        out[s.name] = (result, scan.truth)
    return out


@pytest.mark.slow
def test_a_scan_lacking_a_design_stringer_is_held_naming_its_seams(runs) -> None:
    result, truth = runs["z-lacking"]
    lacking = truth["nominal"]["missing"]  # the simulator's: the design-only stringer's
    assert sorted(lacking) == ["s02-left-step", "s02-right-step"]
    assert result["status"] == "held"
    for sid in lacking:
        assert f"nominal seam {sid} missing: coverage 0.00 < 0.98" in result["reasons"]
    assert validate_result(result) == []
    nominal = result["nominal"]
    assert set(lacking) <= set(nominal["missing"]) and nominal["unexpected"] == []
    verdicts = {s["id"]: s["verdict"] for s in nominal["seams"]}
    assert all(verdicts[sid] == "missing" for sid in lacking)
    found = np.vstack([np.asarray(s["points"]) for s in result["seams"]])
    for sid in set(nominal["missing"]) - set(lacking):  # built, but not all of it found
        true = next(np.asarray(t["points"]) for t in truth["seams"] if t["id"] == sid)
        recall = np.mean(cKDTree(found).query(_dense(true))[0] < 0.5)
        assert verdicts[sid] == "partial" and recall < 0.98, (sid, recall)
    assert all(not p["released"] for p in result["programs"])  # marked, never uploaded


@pytest.mark.slow
def test_a_complete_scan_is_released_with_design_ids_and_true_deviations(runs) -> None:
    result, truth = runs["z-full"]
    assert result["status"] == "released", result["reasons"]
    assert validate_result(result) == []
    nominal = result["nominal"]
    assert nominal["missing"] == [] and nominal["registration"] == "given"
    assert np.allclose(nominal["tracker_from_part"], truth["tracker_from_part"], atol=1e-6)
    assert result["naming"]["datum"] == "nominal"
    true = {d["id"]: d for d in truth["nominal"]["deviation"]}
    assert sorted(s["id"] for s in result["seams"]) == sorted(true)
    for s in nominal["seams"]:
        assert s["verdict"] == "found" and s["found_ids"] == [s["id"]]
        # the found seam's distance from its design place is the panel's deformation
        assert abs(s["deviation_max_mm"] - true[s["id"]]["max_mm"]) < 0.05, s["id"]
        assert abs(s["deviation_mean_mm"] - true[s["id"]]["mean_mm"]) < 0.05, s["id"]
    on_disk = json.loads((runs["folder"] / "out" / "z-full" / "result.json").read_text())
    assert on_disk["nominal"] == nominal


def test_a_bad_design_file_is_one_line_naming_file_and_line(tmp_path: Path) -> None:
    (tmp_path / "d.csv").write_text("seam,x,y,z\na,0,0,0\na,100,0,nan\n", encoding="utf-8")
    recipe = tmp_path / "r.yaml"
    recipe.write_text("gluekit: 1\nname: r\nnominal:\n  seams: d.csv\n", encoding="utf-8")
    with pytest.raises(RecipeError) as err:
        load_recipe(recipe)
    lines = str(err.value).strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0] == (
        f"{recipe}:4:10: nominal.seams: {tmp_path / 'd.csv'}:3: z is 'nan': every value "
        "must be finite"
    )


def test_nominal_section_defaults_to_the_layout_plugin(tmp_path: Path) -> None:
    (tmp_path / "d.csv").write_text("seam,x,y,z\na,0,0,0\na,100,0,0\n", encoding="utf-8")
    recipe = tmp_path / "r.yaml"
    recipe.write_text(
        "gluekit: 1\nname: r\nnominal: {seams: d.csv, min_coverage: 0.9}\n", encoding="utf-8"
    )
    spec = load_recipe(recipe, overrides=["nominal.match_mm=8"]).nominal
    assert spec is not None and (spec.kind, spec.plugin) == ("nominal", "layout")
    assert spec.params.min_coverage == 0.9 and spec.params.match_mm == 8.0
    assert spec.params.layout.file == str(tmp_path / "d.csv")


@pytest.mark.slow
def test_the_second_look_finds_a_short_stringer_the_first_look_drops(tmp_path: Path) -> None:
    """A Z only 24 mm long beside an L: the first look drops its seams (a stretch needs
    20 mm of data), the design says where they are, the second look finds them."""
    spec = PanelSpec(
        name="short-z",
        skin=SkinSpec(shape="flat", length_mm=200.0, margin_mm=80.0, sag_mm=1.0),
        stringers=(
            StringerSpec(profile="l", bow_mm=1.5),
            StringerSpec(profile="z", x_start_mm=80.0, x_end_mm=104.0),
        ),
        stringer_pitch_mm=150.0,
        scanner=ScannerSpec(stripe_width_mm=150.0, gaps_per_pass=0.0),
        seed=3,
    )
    scan = simulate_panel(spec)
    write_outputs(scan, tmp_path, ("ply",))
    fixture = {"gluekit": 1, "kind": "tracker_from_part"}
    fixture["tracker_from_part"] = scan.truth["tracker_from_part"]
    (tmp_path / "fixture.yaml").write_text(yaml.safe_dump(fixture), encoding="utf-8")
    data = yaml.safe_load((REPO / "recipes" / "stringer-panel.yaml").read_text())
    data = {k: v for k, v in data.items() if k in ("gluekit", "name", "filters", "extract", "fit")}
    data["nominal"] = {"seams": "short-z.nominal.csv", "tracker_from_part": "fixture.yaml"}
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")
    result = run_scan(tmp_path / "short-z.ply", load_recipe(tmp_path / "r.yaml"), None, tmp_path)
    assert validate_result(result) == []
    seams = {s["id"]: s for s in result["nominal"]["seams"]}
    for sid in ("s01-left-step", "s01-right-step"):  # the short Z's
        assert seams[sid]["second_look"] and seams[sid]["found_ids"], seams[sid]
        assert seams[sid]["coverage"] > 0.5
    assert not seams["s00-left-step"]["second_look"]
    assert {"second_look", "fit[second_look]", "nominal[rematch]"} <= set(result["timings_s"])
    ids = {s["id"] for s in result["seams"]}
    assert all(f in ids for s in seams.values() for f in s["found_ids"])
