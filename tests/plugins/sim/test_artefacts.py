"""Shiny-part artefacts: inter-reflection ghosts behind corner faces, mixed points at edges."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.cli import main
from gluekit_plugins.sim.nominal import distance_to_polyline
from pydantic import ValidationError
from scipy.spatial import cKDTree

from gluekit.api import apply_transform, invert_transform

EXACT = {"range_sigma_mm": 0.0, "outlier_fraction": 0.0, "stray_points": 0, "gaps_per_pass": 0.0}


def _pair(tilts: tuple[float, ...], **artefacts: float) -> tuple:
    """The same panel scanned clean and with artefacts (same seed), noise-free."""
    strs = (StringerSpec(profile="z"), StringerSpec(profile="t"))
    sc = {"line_pitch_mm": 1.0, "tilts_deg": tilts, "normals": True, **EXACT}
    clean = PanelSpec(skin=SkinSpec(length_mm=100), stringers=strs, scanner=ScannerSpec(**sc))
    shiny = clean.model_copy(update={"scanner": ScannerSpec(**sc, **artefacts)})
    return simulate_panel(clean, seed=7), simulate_panel(shiny, seed=7)


def test_artefacts_leave_every_other_point_as_it_was() -> None:
    clean, shiny = _pair((-30.0, 30.0), ghost_fraction=0.1, mixed_edge_fraction=0.5)
    lab = shiny.labels
    assert (lab == 3).any() and (lab == 4).any()
    kept = lab != 4  # ghosts replace their point, mixed points are added
    assert np.array_equal(shiny.points[kept][lab[kept] != 3], clean.points[lab[kept] != 3])
    assert np.array_equal(shiny.pass_index[kept], clean.pass_index)
    assert "artefacts" not in clean.truth and np.all(clean.labels == 0)


@pytest.mark.parametrize("fraction", [0.05, 0.15])
def test_ghosts_lie_behind_their_face_in_dense_one_sided_clusters(fraction: float) -> None:
    clean, shiny = _pair((-30.0, 30.0), ghost_fraction=fraction, ghost_depth_mm=(0.3, 1.5))
    lab = shiny.labels
    ghost = lab == 3
    # depth behind the lit face (its true normal faces the scanner): within the range
    depth = -np.sum((shiny.points[ghost] - clean.points[ghost]) * clean.normals[ghost], axis=1)
    assert depth.min() > 0.3 - 1e-6 and depth.max() < 1.5 + 1e-6
    # only near concave corners (seams and internal corners), and at the asked rate
    corners = [
        np.array(c["points"]) for c in shiny.truth["seams"] + shiny.truth["internal_corners"]
    ]
    near = np.min([distance_to_polyline(clean.points, c) for c in corners], axis=0)
    assert near[ghost].max() < 2.0 + 0.15
    zone = int((near < 2.0).sum())
    counts = shiny.truth["artefacts"]
    assert counts["ghost_points"] == int(ghost.sum())
    assert counts["ghost_zone_points"] == pytest.approx(zone, rel=0.03)
    assert counts["ghost_points"] / counts["ghost_zone_points"] == pytest.approx(fraction, abs=0.03)
    # dense clusters: a ghost's nearest true neighbours are mostly ghosts too (random: ~fraction)
    _, idx = cKDTree(clean.points).query(clean.points[ghost], k=9)
    assert ghost[idx[:, 1:]].mean() > 0.6


def test_mixed_points_lie_between_the_two_surfaces_of_a_jump() -> None:
    clean, shiny = _pair((0.0,), mixed_edge_fraction=0.5, mixed_points_max=3)
    sc, spec = shiny.spec.scanner, shiny.spec
    counts = shiny.truth["artefacts"]
    jumps, mixed = counts["occluding_jumps"], counts["mixed_jumps"]
    assert jumps > 300
    assert abs(mixed - 0.5 * jumps) < 4 * np.sqrt(0.25 * jumps)
    assert mixed <= counts["mixed_points"] <= 3 * mixed
    pts = apply_transform(invert_transform(shiny.tracker_from_panel), shiny.points)
    base = apply_transform(invert_transform(clean.tracker_from_panel), clean.points)
    centres = (-75.0, 75.0)  # two stringers at the default 150 mm pitch
    checked = 0
    for k, (stringer, _) in enumerate(shiny.passes):
        # tilt 0 on a flat skin: every ray of line j lies in the plane x = x_j, from o_j
        o = np.array([0.0, centres[stringer], sc.aim_height_mm + sc.standoff_mm])
        for line in np.unique(shiny.line_index[(shiny.labels == 4) & (shiny.pass_index == k)]):
            x = -spec.skin.length_mm / 2 + line * sc.line_pitch_mm
            sel = (clean.pass_index == k) & (clean.line_index == line)
            ang_c, t_c = _polar(base[sel], o)
            order = np.argsort(ang_c)
            ang_c, t_c = ang_c[order], t_c[order]
            msel = (shiny.labels == 4) & (shiny.pass_index == k) & (shiny.line_index == line)
            assert np.allclose(pts[msel, 0], x, atol=1e-6)
            ang_m, t_m = _polar(pts[msel], o)
            i = np.searchsorted(ang_c, ang_m)
            lo, hi = np.minimum(t_c[i - 1], t_c[i]), np.maximum(t_c[i - 1], t_c[i])
            assert np.all(hi - lo > sc.mixed_jump_mm)
            assert np.all((t_m > lo + 0.1 * (hi - lo)) & (t_m < hi - 0.1 * (hi - lo)))
            checked += int(msel.sum())
    assert checked == counts["mixed_points"]


def _polar(p: np.ndarray, o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Angle in the line's plane and range of points ``p`` seen from origin ``o``."""
    d = p - o
    return np.arctan2(d[:, 1], -d[:, 2]), np.linalg.norm(d, axis=1)


def test_cli_writes_the_label_sidecar(tmp_path: Path) -> None:
    sc = ScannerSpec(line_pitch_mm=2.0, tilts_deg=(20.0,), ghost_fraction=0.1)
    spec = PanelSpec(name="shiny", skin=SkinSpec(length_mm=60), scanner=sc)
    path = tmp_path / "shiny.yaml"
    path.write_text(spec.to_yaml(), encoding="utf-8")
    assert main([str(path), "-o", str(tmp_path)]) == 0
    labels = np.load(tmp_path / "shiny.artefacts.npy")
    truth = json.loads((tmp_path / "shiny.truth.json").read_text(encoding="utf-8"))
    assert truth["artefacts"]["labels"] == "shiny.artefacts.npy"
    assert truth["artefacts"]["codes"]["3"] == "ghost"
    assert (
        labels.dtype == np.uint8 and int((labels == 3).sum()) == truth["artefacts"]["ghost_points"]
    )
    assert np.array_equal(labels, simulate_panel(spec).labels)


def test_ghost_depth_range_is_checked() -> None:
    with pytest.raises(ValidationError, match="ghost_depth_mm"):
        ScannerSpec(ghost_depth_mm=(1.5, 0.2))
