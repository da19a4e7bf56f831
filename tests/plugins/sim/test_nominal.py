"""Design seams (``<stem>.nominal.csv``, part frame) and the truth's ``tracker_from_part``."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.cli import main
from gluekit_plugins.sim.geometry import PanelShape
from gluekit_plugins.sim.nominal import (
    design_outline,
    design_sections,
    design_spec,
    nominal_csv,
)
from pydantic import ValidationError

from gluekit.api import apply_transform, invert_transform

FAST = ScannerSpec(line_pitch_mm=3.0, point_pitch_mm=0.5, tilts_deg=(0.0,))


def _read_csv(text: str) -> dict[str, np.ndarray]:
    """Seam id → points; the outline (``edge`` rows) under ``"<edge>"``."""
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == ["seam", "x", "y", "z", "kind", "wall_mm", "flange_mm", "height_mm"]
    out: dict[str, list] = {}
    for sid, *xyz, kind, _, _, _ in rows[1:]:
        if kind == "edge":
            out.setdefault("<edge>", []).append([float(v) for v in xyz])
            continue
        assert sid.endswith(f"-{kind}")  # the id's kind (s<i>-<side>-<kind>) is the column's
        out.setdefault(sid, []).append([float(v) for v in xyz])
    return {k: np.array(v) for k, v in out.items()}


def _seams(text: str) -> dict[str, np.ndarray]:
    return {k: v for k, v in _read_csv(text).items() if k != "<edge>"}


def _spec(shape: str, *, deformed: bool, **skin: float) -> PanelSpec:
    bows = (2.5, -3.0, 1.0) if deformed else (0.0, 0.0, 0.0)
    strs = tuple(
        StringerSpec(profile=p, bow_mm=b)  # type: ignore[arg-type]
        for p, b in zip(("z", "hat", "j"), bows, strict=True)
    )
    sk = SkinSpec(
        shape=shape,  # type: ignore[arg-type]
        length_mm=160,
        hoop_radius_mm=1500,
        axial_radius_mm=3000,
        sag_mm=4.0 if deformed else 0.0,
        twist_rad=0.01 if deformed else 0.0,
        **skin,
    )
    return PanelSpec(name="nom", skin=sk, stringers=strs, scanner=FAST)


@pytest.mark.parametrize("shape", ["flat", "cylinder", "double"])
def test_undeformed_nominal_placed_by_tracker_from_part_is_the_truth(shape: str) -> None:
    spec = _spec(shape, deformed=False)
    scan = simulate_panel(spec, seed=4)
    nominal = _seams(nominal_csv(spec))
    tracker_from_part = np.array(scan.truth["tracker_from_part"])
    rot = tracker_from_part[:3, :3]
    assert np.allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    assert list(nominal) == [s["id"] for s in scan.truth["seams"]]
    for seam in scan.truth["seams"]:
        placed = apply_transform(tracker_from_part, nominal[seam["id"]])
        assert np.abs(placed - np.array(seam["points"])).max() < 2e-4, seam["id"]  # 5-decimal files
    assert all(d["max_mm"] < 1e-9 for d in scan.truth["nominal"]["deviation"])


def test_part_frame_starts_at_the_panel_edge_and_design_skin_touches_z0() -> None:
    spec = _spec("cylinder", deformed=False)
    nominal = _seams(nominal_csv(spec))
    for pts in nominal.values():
        assert pts[0, 0] == pytest.approx(0.0) and pts[-1, 0] == pytest.approx(160.0)
        # sealed corners lie on the design skin: z = sqrt(R^2 - y^2) - R
        assert np.allclose(pts[:, 2], np.sqrt(1500.0**2 - pts[:, 1] ** 2) - 1500.0, atol=2e-5)


def test_deformation_is_the_distance_between_truth_and_nominal() -> None:
    spec = _spec("flat", deformed=True).model_copy(
        update={"skin": SkinSpec(length_mm=160, sag_mm=0.0)}
    )
    scan = simulate_panel(spec, seed=2)
    nominal = _seams(nominal_csv(spec))
    part_from_tracker = invert_transform(np.array(scan.truth["tracker_from_part"]))
    dev = {d["id"]: d for d in scan.truth["nominal"]["deviation"]}
    for seam in scan.truth["seams"]:
        truth = apply_transform(part_from_tracker, np.array(seam["points"]))
        nom = nominal[seam["id"]]
        bow = spec.stringers[int(seam["stringer"][1:])].bow_mm
        # flat skin, bow only: same x stations, the truth moved by bow cos(pi x/L) along y
        expect = nom + np.outer(bow * np.cos(np.pi * (nom[:, 0] - 80.0) / 160.0), [0, 1, 0])
        assert np.abs(truth - expect).max() < 2e-4, seam["id"]
        assert dev[seam["id"]]["max_mm"] == pytest.approx(abs(bow), abs=1e-3)


def test_five_mm_of_sag_and_twist_are_expressible() -> None:
    spec = _spec("cylinder", deformed=True).model_copy(
        update={"skin": SkinSpec(shape="cylinder", length_mm=160, sag_mm=5.0, twist_rad=0.05)}
    )
    scan = simulate_panel(spec, seed=1)
    worst = max(d["max_mm"] for d in scan.truth["nominal"]["deviation"])
    assert 3.0 < worst < 8.0


def test_missing_and_extra_stringers() -> None:
    strs = (
        StringerSpec(profile="t"),
        StringerSpec(profile="z", present=False),  # designed, not built
        StringerSpec(profile="l", in_nominal=False),  # built, not designed
    )
    spec = PanelSpec(name="mx", skin=SkinSpec(length_mm=80), stringers=strs, scanner=FAST)
    scan = simulate_panel(spec, seed=0)
    truth_ids = [s["id"] for s in scan.truth["seams"]]
    nominal = _seams(nominal_csv(spec))
    assert truth_ids == ["s00-right-step", "s00-left-step", "s02-right-step", "s02-left-step"]
    assert list(nominal) == ["s00-right-step", "s00-left-step", "s01-right-step", "s01-left-step"]
    summary = scan.truth["nominal"]
    assert summary["missing"] == ["s01-right-step", "s01-left-step"]
    assert summary["unexpected"] == ["s02-right-step", "s02-left-step"]
    assert {d["id"] for d in summary["deviation"]} == {"s00-right-step", "s00-left-step"}
    # the absent stringer's place is bare skin: nothing stands above it, but it was scanned
    pts = apply_transform(invert_transform(scan.tracker_from_panel), scan.points)
    near = np.abs(pts[:, 1]) < 30.0  # s01 is the middle stringer, y = 0
    assert near.sum() > 1000 and np.percentile(np.abs(pts[near, 2]), 99) < 0.2


def test_a_stringer_must_be_somewhere() -> None:
    with pytest.raises(ValidationError, match="present, in_nominal or both"):
        StringerSpec(present=False, in_nominal=False)


def test_nominal_points_are_at_most_1_mm_apart_on_a_strongly_curved_skin() -> None:
    spec = _spec("double", deformed=False, mesh_step_mm=1.0)
    spec = spec.model_copy(
        update={"skin": spec.skin.model_copy(update={"axial_radius_mm": 1000.0, "length_mm": 900})}
    )
    nominal = _seams(nominal_csv(spec))
    for pts in nominal.values():
        steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        assert steps.max() <= 1.0 + 1e-9 and steps.min() > 0.3


def test_cli_writes_the_nominal_beside_the_truth(tmp_path: Path) -> None:
    spec = _spec("flat", deformed=True)
    path = tmp_path / "nom.yaml"
    path.write_text(spec.to_yaml(), encoding="utf-8")
    assert main([str(path), "-o", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "nom.nominal.csv").read_text(encoding="utf-8")
    assert text == nominal_csv(spec)
    truth = json.loads((tmp_path / "out" / "nom.truth.json").read_text(encoding="utf-8"))
    assert truth["nominal"]["file"] == "nom.nominal.csv" and truth["nominal"]["frame"] == "part"
    panel_from_part = invert_transform(np.array(truth["tracker_from_panel"])) @ np.array(
        truth["tracker_from_part"]
    )
    assert np.allclose(panel_from_part[:3, :3], np.eye(3), atol=1e-12)
    assert np.allclose(panel_from_part[:3, 3], [-80.0, 0.0, 0.0], atol=1e-9)


def test_design_sections_are_the_profiles_seen_from_each_seam() -> None:
    strs = (
        StringerSpec(profile="l", thickness_mm=2.0, web_height_mm=28, foot_width_mm=20, heel_mm=5),
        StringerSpec(profile="z", thickness_mm=3.0, web_height_mm=30, heel_mm=4, top_flange_mm=15),
        StringerSpec(
            profile="hat", thickness_mm=2.0, web_height_mm=25, foot_width_mm=0.0, wall_angle_deg=90
        ),
    )
    spec = PanelSpec(
        name="sec", skin=SkinSpec(shape="flat", length_mm=100), stringers=strs, scanner=FAST
    )
    got = design_sections(spec)
    # L: the foot (20 mm) on the left, the heel (5 mm) on the right, both 2 mm thick
    assert np.allclose(got["s00-left-step"], (2.0, 20.0, 28.0))
    assert np.allclose(got["s00-right-step"], (2.0, 5.0, 28.0))
    # Z: the top flange (15 mm) overhangs the heel (4 mm): seen from above, the web's top
    right = np.array(got["s01-right-step"])
    assert np.allclose(right[[0, 2]], (30.0, 30.0)) and np.isnan(right[1])
    # upright hat walls on the skin: webs as high as the hat, which never rises beyond
    left = np.array(got["s02-left-web"])
    assert np.allclose(left[[0, 2]], (25.0, 25.0)) and np.isnan(left[1])
    text = nominal_csv(spec)
    first = text.splitlines()[1].split(",")
    assert first[0] == "s00-right-step" and [float(v) for v in first[5:]] == [2.0, 5.0, 28.0]
    assert text.splitlines()[2].endswith("step,,,")


@pytest.mark.parametrize("shape", ["flat", "cylinder"])
def test_design_outline_is_the_undeformed_skin_edge(shape: str) -> None:
    spec = _spec(shape, deformed=True)
    edge = design_outline(spec)
    assert np.allclose(_read_csv(nominal_csv(spec))["<edge>"], edge, atol=1e-5)
    shape_ = PanelShape(design_spec(spec))
    assert np.isclose(edge[:, 0].min(), 0.0) and np.isclose(edge[:, 0].max(), spec.skin.length_mm)
    assert np.isclose(edge[:, 1].min(), shape_.y_lo) and np.isclose(edge[:, 1].max(), shape_.y_hi)
    steps = np.linalg.norm(np.diff(np.vstack([edge, edge[:1]]), axis=0), axis=1)
    assert steps.max() <= 50.0 + 1e-9 and steps.min() > 1.0
    # on the design skin: z of the undeformed surface at (x, y)
    panel_x = edge[:, 0] - spec.skin.length_mm / 2.0
    z = shape_.surface(panel_x, edge[:, 1])[0][:, 2]
    assert np.allclose(edge[:, 2], z, atol=1e-9)
