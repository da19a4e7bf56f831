"""Sealed panels: bead geometry against its truth, defects, the after-scan and its files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.cli import main
from gluekit_plugins.sim.geometry import build_panel
from gluekit_plugins.sim.scanner import make_scene
from gluekit_plugins.sim.seal import sealed_mesh
from gluekit_plugins.sim.spec import BeadDefect, SealSpec
from gluekit_plugins.sim.stream import stream_panel
from pydantic import ValidationError

from gluekit.api import apply_transform, invert_transform

EXACT = {"range_sigma_mm": 0.0, "outlier_fraction": 0.0, "stray_points": 0, "gaps_per_pass": 0.0}
RAY_STEP_MM = 0.005


def _spec(stringer: StringerSpec, skin: SkinSpec | None = None, **seal: object) -> PanelSpec:
    sc = ScannerSpec(line_pitch_mm=1.0, tilts_deg=(-30.0, 30.0), **EXACT)
    return PanelSpec(
        name="sealed",
        skin=skin or SkinSpec(length_mm=60),
        stringers=(stringer,),
        scanner=sc,
        seal=SealSpec(**seal),  # type: ignore[arg-type]
    )


def _scenes(spec: PanelSpec) -> tuple[object, object, object, object]:
    """The panel shape and scenes of the bare panel, the sealed panel and the beads alone."""
    shape, bare = build_panel(spec)
    sealed, _ = sealed_mesh(spec, shape, bare)
    beads = sealed.triangles[len(bare.triangles) :]
    return (
        shape,
        make_scene(bare.vertices, bare.triangles),
        make_scene(sealed.vertices, sealed.triangles),
        make_scene(sealed.vertices, beads),
    )


def _ray_area(
    scenes: tuple, corner: np.ndarray, along: np.ndarray, up: np.ndarray
) -> tuple[float, float]:
    """Bead section area (mm²) by rays towards the wall, parallel to the skin at heights
    above the corner: each ray's path inside the bead (from entering its free surface to
    the bare surface or out through the free surface again) times the ray spacing.
    (Rays from above would miss beads under a Z's top flange.) Also the skin leg (mm)."""
    _, bare, after, beads = scenes
    w = np.arange(RAY_STEP_MM / 2, 6.0, RAY_STEP_MM)
    start = corner + 12.0 * along + w[:, None] * up
    d = np.broadcast_to(-along, start.shape)
    t_in = _cast(after, start, d)
    t_bare = _cast(bare, start, d)
    entered = np.isfinite(t_in) & (t_in < t_bare - 1e-6)
    t_out = t_in + 1e-4 + _cast(beads, start + (t_in + 1e-4)[:, None] * d, d)
    inside = np.minimum(t_bare, t_out) - t_in
    skin_leg = 12.0 - t_in[0]  # the lowest ray enters the bead at its toe on the skin
    return float(np.sum(inside[entered]) * RAY_STEP_MM), float(skin_leg)


def _cast(scene: object, start: np.ndarray, d: np.ndarray) -> np.ndarray:
    rays = np.hstack([start, d]).astype(np.float32)
    return scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(float)


@pytest.mark.parametrize(
    ("stringer", "skin"),
    [
        (StringerSpec(profile="z"), None),
        (StringerSpec(profile="z", heel_mm=0.0), None),  # right seam: a web
        (StringerSpec(profile="l", mirror=True), None),
        (StringerSpec(profile="t", fillet_radius_mm=0.6), None),
        (StringerSpec(profile="j"), None),
        (StringerSpec(profile="hat"), None),
        (StringerSpec(profile="hat", foot_width_mm=0.0, wall_angle_deg=70.0), None),  # slanted webs
        (
            StringerSpec(profile="hat", offset_mm=250.0),
            SkinSpec(shape="cylinder", length_mm=60, hoop_radius_mm=1200),
        ),
        (
            StringerSpec(profile="z", offset_mm=-200.0),
            SkinSpec(shape="double", length_mm=60, hoop_radius_mm=1500, axial_radius_mm=3000),
        ),
    ],
)
def test_bead_area_from_the_geometry_matches_the_truth(
    stringer: StringerSpec, skin: SkinSpec | None
) -> None:
    spec = _spec(stringer, skin, skin_leg_mm=4.5, wall_leg_mm=3.5, bulge=0.2)
    truth = simulate_panel(spec, seed=1, sealed=True).bead_truth
    scenes = _scenes(spec)
    shape = scenes[0]
    panel_from_tracker = invert_transform(np.array(truth["tracker_from_panel"]))
    for seam in truth["seams"]:
        st = seam["stations"]
        k = len(st["s_mm"]) // 2
        corner = apply_transform(panel_from_tracker, np.array(st["xyz"][k : k + 1]))[0]
        side = 1.0 if "-left-" in seam["id"] else -1.0
        _, up = shape.surface(corner[0], corner[1])
        along = np.cross(up, [1.0, 0.0, 0.0]) * side  # across the seam, away from the stringer
        along /= np.linalg.norm(along)
        area, skin_leg = _ray_area(scenes, corner, along, up)
        assert area == pytest.approx(st["area_mm2"][k], rel=0.01), seam["id"]
        assert skin_leg == pytest.approx(st["skin_leg_mm"][k], abs=0.02), seam["id"]
        assert st["skin_leg_mm"][k] == pytest.approx(4.5, rel=0.05)  # curved skins stretch it
        wall = seam["planned"]["wall_leg_mm"]
        assert wall == pytest.approx(2.0 if "step" in seam["id"] else 3.5)  # steps cap the leg
        assert st["wall_leg_mm"][k] == pytest.approx(wall, rel=0.005)
        assert all(st["present"]) and st["offset_mm"][k] == 0.0
        length = seam["length_mm"]
        assert seam["volume_ml"] * 1000 == pytest.approx(np.mean(st["area_mm2"]) * length, rel=0.02)


def _defect_spec() -> PanelSpec:
    defects = (
        BeadDefect(kind="gap", seam="s00-left-step", s0_mm=10.0, s1_mm=22.0),
        BeadDefect(kind="thin", seam="s00-left-step", s0_mm=30.0, s1_mm=40.0, scale=0.5),
        BeadDefect(kind="offset", seam="s00-right-step", s0_mm=15.0, s1_mm=35.0, offset_mm=2.5),
        BeadDefect(kind="excess", seam="s00-right-step", s0_mm=40.0, s1_mm=70.0),  # clipped at 60
    )
    return _spec(StringerSpec(profile="t"), wall_leg_mm=2.0, defects=defects)  # = the step


def test_defect_stretches_in_the_truth() -> None:
    truth = simulate_panel(_defect_spec(), seed=2, sealed=True).bead_truth
    seams = {s["id"]: s for s in truth["seams"]}
    left, right = seams["s00-left-step"]["stations"], seams["s00-right-step"]["stations"]
    s = np.array(left["s_mm"])
    assert np.diff(s).max() <= 1.0
    gap = (s >= 10.0) & (s < 22.0)
    assert not np.array(left["present"])[gap].any() and np.array(left["present"])[~gap].all()
    area = np.array(left["area_mm2"])
    planned = seams["s00-left-step"]["planned"]["area_mm2"]
    thin = (s >= 30.0) & (s < 40.0)
    assert np.allclose(area[thin], 0.25 * planned, rtol=1e-6)  # legs x 0.5 on a flat skin
    assert np.allclose(area[~gap & ~thin], planned, rtol=1e-6) and np.all(area[gap] == 0)
    sr = np.array(right["s_mm"])
    off = (sr >= 15.0) & (sr < 35.0)
    assert np.allclose(np.array(right["offset_mm"])[off], 2.5, atol=1e-6)
    assert np.all(np.array(right["wall_leg_mm"])[off] == 0)
    assert np.allclose(np.array(right["area_mm2"])[off], planned, rtol=1e-6)  # same material
    kinds = {(d["kind"], d["seam"]): d for d in truth["defects"]}
    assert kinds[("gap", "s00-left-step")]["worst"] == pytest.approx(12.0)
    assert kinds[("thin", "s00-left-step")]["worst"] == pytest.approx(0.25 * planned, rel=1e-6)
    assert kinds[("offset", "s00-right-step")]["worst"] == pytest.approx(2.5)
    excess = kinds[("excess", "s00-right-step")]
    assert excess["s1_mm"] == pytest.approx(60.0)
    big = np.array(right["area_mm2"])[sr >= 40.0]
    assert excess["worst"] == pytest.approx(big.max()) and big.min() > 1.4 * planned  # wall capped
    start = np.array(kinds[("gap", "s00-left-step")]["start_xyz"])
    k = int(np.argmin(np.abs(s - 10.0)))
    assert np.linalg.norm(start - np.array(left["xyz"][k])) == pytest.approx(
        abs(s[k] - 10.0), abs=1e-3
    )


def test_after_scan_shows_the_beads_and_the_gaps() -> None:
    spec = _defect_spec()
    before = simulate_panel(spec, seed=2)
    after = simulate_panel(spec, seed=2, sealed=True)
    assert np.array_equal(before.tracker_from_panel, after.tracker_from_panel)
    bare = _scenes(spec)[1]
    pts = apply_transform(invert_transform(after.tracker_from_panel), after.points)
    off = bare.compute_distance(o3d.core.Tensor(pts.astype(np.float32))).numpy()
    seam = next(s for s in after.bead_truth["seams"] if s["id"] == "s00-left-step")
    corner = apply_transform(
        invert_transform(after.tracker_from_panel), np.array(seam["stations"]["xyz"])
    )
    x0 = corner[0, 0]
    near = np.hypot(pts[:, 1] - corner[0, 1], pts[:, 2]) < 6.0  # the left corner: straight, flat
    in_gap = near & (pts[:, 0] > x0 + 11.0) & (pts[:, 0] < x0 + 21.0)
    planned = near & (pts[:, 0] > x0 + 42.0) & (pts[:, 0] < x0 + 58.0)
    assert in_gap.sum() > 200 and planned.sum() > 200
    assert off[in_gap].max() < 1e-3  # a gap: only bare surface
    assert (off[planned] > 0.1).sum() > 100  # the bead is seen
    hidden = planned & (np.hypot(pts[:, 1] - corner[0, 1], pts[:, 2]) < 0.5)
    assert hidden.sum() == 0  # the bead covers the corner
    # fresh noise: the same panel surfaces, other points
    assert len(before.points) != len(after.points) or not np.array_equal(
        before.points, after.points
    )


def test_bad_seal_specs_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown seam"):
        simulate_panel(
            _spec(
                StringerSpec(),
                defects=(BeadDefect(kind="gap", seam="s09-left-step", s0_mm=1, s1_mm=2),),
            ),
            sealed=True,
        )
    overlap = (
        BeadDefect(kind="gap", seam="s00-left-step", s0_mm=1, s1_mm=10),
        BeadDefect(kind="thin", seam="s00-left-step", s0_mm=5, s1_mm=12),
    )
    with pytest.raises(ValueError, match="overlap"):
        simulate_panel(_spec(StringerSpec(), defects=overlap), sealed=True)
    with pytest.raises(ValidationError, match="scale < 1"):
        BeadDefect(kind="thin", seam="x", s0_mm=1, s1_mm=2, scale=1.2)
    with pytest.raises(ValidationError, match="offset_mm is for offset"):
        BeadDefect(kind="gap", seam="x", s0_mm=1, s1_mm=2, offset_mm=1.0)
    with pytest.raises(ValueError, match="do not cover the corner fillet"):
        simulate_panel(_spec(StringerSpec(fillet_radius_mm=1.0), skin_leg_mm=0.5), sealed=True)


def test_cli_writes_before_and_after_scans(tmp_path: Path) -> None:
    spec = _defect_spec()
    path = tmp_path / "sealed.yaml"
    path.write_text(spec.to_yaml(), encoding="utf-8")
    assert main([str(path), "-o", str(tmp_path / "out")]) == 0
    out = tmp_path / "out"
    assert {p.name for p in out.iterdir()} == {
        "sealed.ply",
        "sealed.truth.json",
        "sealed.nominal.csv",
        "sealed-after.ply",
        "sealed.bead-truth.json",
    }
    truth = json.loads((out / "sealed.bead-truth.json").read_text(encoding="utf-8"))
    assert truth["schema"] == "gluekit.bead-truth/1" and truth["frame"] == "scan"
    assert truth["after_scan"] == "sealed-after" and len(truth["defects"]) == 4
    # streaming the after-scan writes the same truth and points
    chunked = spec.model_copy(
        update={"scanner": spec.scanner.model_copy(update={"chunk_lines": 7})}
    )
    stream_panel(chunked, tmp_path / "s", sealed=True)
    scan = simulate_panel(chunked, sealed=True)
    streamed = json.loads((tmp_path / "s" / "sealed.bead-truth.json").read_text(encoding="utf-8"))
    assert streamed == json.loads(json.dumps(scan.bead_truth))
    raw = (tmp_path / "s" / "sealed-after.ply").read_bytes()
    body = np.frombuffer(raw[raw.index(b"end_header\n") + 11 :], dtype="<f4").reshape(-1, 4)
    assert np.array_equal(body[:, :3], scan.points.astype(np.float32))
    # --sealed seals a spec without a seal: section with the default beads
    plain = tmp_path / "plain.yaml"
    plain.write_text(
        PanelSpec(name="plain", skin=SkinSpec(length_mm=40), scanner=spec.scanner).to_yaml(),
        encoding="utf-8",
    )
    assert main([str(plain), "-o", str(tmp_path / "p"), "--sealed"]) == 0
    assert (tmp_path / "p" / "plain-after.ply").is_file()
    assert (
        json.loads((tmp_path / "p" / "plain.bead-truth.json").read_text(encoding="utf-8"))["seal"][
            "skin_leg_mm"
        ]
        == 4.0
    )
