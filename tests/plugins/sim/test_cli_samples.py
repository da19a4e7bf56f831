"""CLI, writers, spec files and the committed samples (they must match their specs)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.loaders import bag, ply
from gluekit_plugins.sim import PanelSpec, ScannerSpec, simulate_panel
from gluekit_plugins.sim.cli import main
from gluekit_plugins.sim.writers import write_ply
from pydantic import ValidationError

from gluekit.api import RunContext

REPO = Path(__file__).resolve().parents[3]
SAMPLES = sorted(p for p in (REPO / "samples" / "panels").glob("*.yaml") if p.name != "batch.yaml")


def _tiny_spec_file(tmp_path: Path) -> Path:
    spec = PanelSpec.example(profile="l", stringers=1, length_mm=60)
    spec = spec.model_copy(update={"scanner": ScannerSpec(line_pitch_mm=2.0, tilts_deg=(0.0,))})
    path = tmp_path / "tiny.yaml"
    path.write_text(spec.to_yaml(), encoding="utf-8")
    return path


def test_cli_writes_every_format_and_the_truth(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    spec_path = _tiny_spec_file(tmp_path)
    out = tmp_path / "out"
    assert (
        main([str(spec_path), "-o", str(out), "--format", "ply,bag1,bag2,e57", "--seed", "9"]) == 0
    )
    name = "l-flat-1x60"
    assert (out / f"{name}.ply").is_file() and (out / f"{name}.bag").is_file()
    assert (out / f"{name}.bag2" / "metadata.yaml").is_file() and (out / f"{name}.e57").is_file()
    truth = json.loads((out / f"{name}.truth.json").read_text())
    assert truth["schema"] == "gluekit.truth/1" and truth["frame"] == "scan"
    assert truth["spec"]["seed"] == 9
    assert {s["id"] for s in truth["seams"]} == {"s00-left-step", "s00-right-step"}
    for key in ("robot_from_tracker", "tracker_from_panel"):
        assert np.asarray(truth[key]).shape == (4, 4)
    assert truth["noise_sigma_mm"] == 0.025
    assert "points" in capsys.readouterr().out


def test_cli_rejects_bad_specs_and_formats(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nskin: {shape: flat, lenght_mm: 100}\n", encoding="utf-8")
    assert main([str(bad), "-o", str(tmp_path)]) == 2
    assert "lenght_mm" in capsys.readouterr().err
    good = _tiny_spec_file(tmp_path)
    assert main([str(good), "-o", str(tmp_path), "--format", "ply,xyz"]) == 2
    assert "xyz" in capsys.readouterr().err


def test_spec_forbids_unknown_keys_and_round_trips() -> None:
    with pytest.raises(ValidationError):
        PanelSpec.model_validate({"stringers": [{"profile": "z", "web_hieght_mm": 20}]})
    spec = PanelSpec.example(profile="hat", skin="double", stringers=4)
    assert PanelSpec.model_validate(spec.model_dump(mode="json")) == spec


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_ply_writer_round_trip(tmp_path: Path, dtype: str) -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform(-3000, 3000, (200, 3))
    nrm = rng.normal(size=(200, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    inten = rng.random(200)
    path = write_ply(tmp_path / "a.ply", pts, nrm, inten, dtype)
    cloud = ply.run(path, ply.plugin.params(), RunContext())
    tol = 1e-9 if dtype == "float64" else 3e-4
    assert np.abs(cloud.points - pts).max() < tol
    assert np.allclose(cloud.normals, nrm, atol=1e-6)
    assert np.allclose(cloud.intensity, inten, atol=1e-6)


@pytest.mark.parametrize("spec_path", SAMPLES, ids=[p.stem for p in SAMPLES])
def test_samples_match_their_specs(spec_path: Path) -> None:
    spec = PanelSpec.from_yaml(spec_path)
    folder = spec_path.parent
    truth = json.loads((folder / f"{spec.name}.truth.json").read_text())
    fmt = spec.outputs.formats[0]
    if fmt == "ply":
        cloud = ply.run(folder / f"{spec.name}.ply", ply.plugin.params(), RunContext())
    else:
        path = folder / (f"{spec.name}.bag" if fmt == "bag1" else f"{spec.name}.bag2")
        cloud = bag.run(path, bag.BagParams(), RunContext())
    scan = simulate_panel(spec)
    assert len(cloud) == len(scan.points)
    assert np.abs(cloud.points - scan.points).max() < 1e-3  # float32 files
    if fmt == "ply":  # bit for bit: new simulator options, off, change nothing
        assert np.array_equal(cloud.points, scan.points.astype(np.float32))
    assert [s["id"] for s in truth["seams"]] == [s["id"] for s in scan.truth["seams"]]
    a = np.array(truth["seams"][0]["points"])
    assert np.allclose(a, scan.truth["seams"][0]["points"], atol=1e-4)
