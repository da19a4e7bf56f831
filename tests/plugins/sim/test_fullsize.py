"""Full-size support: run-outs, presets, per-pass scenes and streaming to disk."""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
import yaml
from gluekit_plugins.loaders import ply
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.cli import main
from gluekit_plugins.sim.geometry import build_panel
from gluekit_plugins.sim.presets import PRESETS, preset
from gluekit_plugins.sim.scanner import make_scene
from gluekit_plugins.sim.simulate import iter_chunks, prepare
from gluekit_plugins.sim.stream import stream_panel
from gluekit_plugins.sim.writers import write_outputs
from pydantic import ValidationError

from gluekit.api import RunContext, apply_transform, invert_transform


def _run_out_spec(**scanner: object) -> PanelSpec:
    strs = (
        StringerSpec(profile="z", x_end_mm=90.0, bow_mm=1.0),
        StringerSpec(profile="hat", x_start_mm=25.0, fillet_radius_mm=0.5),
        StringerSpec(profile="j", mirror=True),
    )
    sc = ScannerSpec(line_pitch_mm=1.5, point_pitch_mm=0.4, chunk_lines=13, **scanner)  # type: ignore[arg-type]
    return PanelSpec(
        name="ro", skin=SkinSpec(shape="cylinder", length_mm=120), stringers=strs, scanner=sc
    )


def _body(path: Path) -> tuple[bytes, bytes]:
    raw = path.read_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    return raw[:end], raw[end:]


@pytest.mark.parametrize(
    ("normals", "dtype", "shiny"), [(False, "float32", 0.0), (True, "float64", 0.1)]
)
def test_streaming_writes_what_the_in_memory_path_writes(
    tmp_path: Path, normals: bool, dtype: str, shiny: float
) -> None:
    spec = _run_out_spec(normals=normals, ghost_fraction=shiny, mixed_edge_fraction=shiny)
    spec = spec.model_copy(update={"outputs": spec.outputs.model_copy(update={"ply_dtype": dtype})})
    streamed, summary = stream_panel(spec, tmp_path / "s", seed=5)
    scan = simulate_panel(spec, seed=5)
    write_outputs(scan, tmp_path / "m", ("ply",))
    assert summary["points"] == len(scan.points) and summary["chunks"] > 6 * 4
    head_s, body_s = _body(tmp_path / "s" / "ro.ply")
    head_m, body_m = _body(tmp_path / "m" / "ro.ply")
    assert body_s == body_m
    assert (
        head_s.replace(
            b"element vertex " + b"0" * (15 - len(str(len(scan.points)))), b"element vertex "
        )
        == head_m
    )
    for name in ("ro.truth.json", "ro.nominal.csv"):
        assert (tmp_path / "s" / name).read_bytes() == (tmp_path / "m" / name).read_bytes()
    if shiny:
        assert np.array_equal(np.load(tmp_path / "s" / "ro.artefacts.npy"), scan.labels)
    assert streamed[0].name == "ro.ply"
    # the zero-padded vertex count reads back in gluekit's loader and in open3d
    cloud = ply.run(tmp_path / "s" / "ro.ply", ply.plugin.params(), RunContext())
    assert np.array_equal(cloud.points, scan.points.astype(dtype).astype(float))
    assert len(o3d.io.read_point_cloud(str(tmp_path / "s" / "ro.ply")).points) == len(scan.points)


def test_per_pass_scenes_give_the_points_of_the_whole_scene() -> None:
    spec = _run_out_spec(ghost_fraction=0.1, mixed_edge_fraction=0.5)
    local = prepare(spec)
    whole = prepare(spec)
    whole = dataclasses.replace(whole, scene=make_scene(whole.mesh.vertices, whole.mesh.triangles))
    a = np.concatenate([c.points for _, c in iter_chunks(local)])
    b = np.concatenate([c.points for _, c in iter_chunks(whole)])
    assert a.shape == b.shape and np.array_equal(a, b)


def test_run_outs_end_the_stringer_its_seams_and_its_nominal() -> None:
    spec = _run_out_spec()
    scan = simulate_panel(spec, seed=1)
    part_from_tracker = invert_transform(np.array(scan.truth["tracker_from_part"]))
    spans = {"s00": (0.0, 90.0), "s01": (25.0, 120.0), "s02": (0.0, 120.0)}
    for seam in scan.truth["seams"]:
        x = apply_transform(part_from_tracker, np.array(seam["points"]))[:, 0]
        lo, hi = spans[seam["stringer"]]
        assert x[0] == pytest.approx(lo, abs=2e-5) and x[-1] == pytest.approx(hi, abs=2e-5)
        assert np.diff(x).max() <= spec.skin.mesh_step_mm + 1e-9
    # the run-out end is closed: rays along the stringer from 5 mm beyond s00's end hit it
    shape, mesh = build_panel(spec)
    scene = make_scene(mesh.vertices, mesh.triangles)
    o = shape.outlines[0]
    vv, ww = np.meshgrid(np.linspace(-30, 30, 120), np.linspace(0.05, 30, 60))
    q = np.stack([vv.ravel(), ww.ravel()], 1)
    inside = np.ones(len(q), bool)
    for dv, dw in ((0, 0), (0.3, 0), (-0.3, 0), (0, 0.3), (0, -0.3)):
        inside &= _inside_outline(o.vw, q + np.array([dv, dw]))
    q = q[inside]
    end_x = 90.0 - 60.0  # panel frame
    flat = np.stack([np.full(len(q), end_x), shape.centres[0] + q[:, 0], q[:, 1]], 1)
    on_end = shape.map(flat)
    start = shape.map(flat + np.array([5.0, 0.0, 0.0]))
    d = on_end - start
    dist = np.linalg.norm(d, axis=1)
    rays = np.hstack([start, d / dist[:, None]]).astype(np.float32)
    t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    assert len(q) > 100
    assert np.allclose(t, dist, atol=2e-3)


def _inside_outline(vw: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Even-odd test of points ``q`` against the outline closed along the skin."""
    poly = np.vstack([vw, vw[:1]])
    inside = np.zeros(len(q), bool)
    for a, b in itertools.pairwise(poly):
        cross = (a[1] > q[:, 1]) != (b[1] > q[:, 1])
        x = a[0] + (q[:, 1] - a[1]) * (b[0] - a[0]) / np.where(b[1] == a[1], 1, b[1] - a[1])
        inside ^= cross & (q[:, 0] < x)
    return inside


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_are_full_size_mixed_and_run_out(name: str) -> None:
    spec = preset(name)
    assert spec.outputs.stream and spec.scanner.chunk_lines > 0
    assert spec.skin.length_mm >= 2400 and len(spec.stringers) >= 8
    assert {s.profile for s in spec.stringers} == {"z", "j", "hat", "l", "t"}
    assert sum(s.x_start_mm > 0 or s.x_end_mm is not None for s in spec.stringers) >= 2
    _, mesh = build_panel(spec)
    assert len(mesh.seams) == 2 * len(spec.stringers)
    assert np.isfinite(mesh.vertices).all()


def test_print_spec_of_a_preset_round_trips(capsys: pytest.CaptureFixture) -> None:
    assert main(["--preset", "fullsize-6000x12", "--print-spec"]) == 0
    text = capsys.readouterr().out
    assert PanelSpec.model_validate(yaml.safe_load(text)) == preset("fullsize-6000x12")


def test_bad_run_outs_lengths_and_stream_formats(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    with pytest.raises(ValidationError, match="x_start_mm"):
        PanelSpec(skin=SkinSpec(length_mm=100), stringers=(StringerSpec(x_end_mm=150),))
    with pytest.raises(ValidationError, match="x_start_mm"):
        PanelSpec(skin=SkinSpec(length_mm=100), stringers=(StringerSpec(x_start_mm=90),))
    PanelSpec(skin=SkinSpec(length_mm=10000))  # full-size lengths are allowed
    path = tmp_path / "long.yaml"
    spec = PanelSpec(skin=SkinSpec(shape="double", length_mm=3000, axial_radius_mm=1200))
    path.write_text(spec.to_yaml(), encoding="utf-8")
    assert main([str(path), "-o", str(tmp_path)]) == 2
    assert "axial" in capsys.readouterr().err
    small = _run_out_spec()
    path.write_text(small.to_yaml(), encoding="utf-8")
    assert main([str(path), "-o", str(tmp_path), "--stream", "--format", "ply,bag1"]) == 2
    assert "only ply" in capsys.readouterr().err
    assert main([str(path), "-o", str(tmp_path / "ok"), "--stream"]) == 0
    truth = json.loads((tmp_path / "ok" / "ro.truth.json").read_text(encoding="utf-8"))
    assert len(truth["seams"]) == 6
