"""nozzle_circle: centre and axis of the end face on simulated T-Scan views."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.calibrators import nozzle_circle
from gluekit_plugins.sim.nozzle import NozzleGeometry, NozzleSet, _views, scan_nozzle

from gluekit.api import Cloud, RunContext, StageError, apply_transform, make_transform


def _fit(points: np.ndarray, **kw: object) -> dict:
    params = nozzle_circle.NozzleCircleParams(**kw)
    return nozzle_circle.run({"cloud": Cloud(points), "name": "scan.ply"}, params, RunContext())


def test_centres_within_002_mm_at_25_um(nozzle_set: NozzleSet) -> None:
    errs, angs = [], []
    for scan, centre, axis in zip(
        nozzle_set.scans, nozzle_set.centres_in_tracker, nozzle_set.axes_in_tracker, strict=True
    ):
        out = _fit(scan)
        errs.append(np.linalg.norm(out["centre_in_tracker"] - centre))
        angs.append(np.degrees(np.arccos(min(1.0, out["axis_in_tracker"] @ axis))))
        assert out["diameter_mm"] == pytest.approx(4.0, abs=0.06)
        assert out["plane_rms_mm"] < 0.04
    assert max(errs) <= 0.02, errs
    assert max(angs) < 0.3, angs  # the axis points out of the nozzle, not into it


def _scan(geo: NozzleGeometry, seed: int, **kw: object) -> tuple[np.ndarray, np.ndarray]:
    """A scan in a rotated, shifted frame; returns (points, true centre)."""
    rng = np.random.default_rng(seed)
    pts = scan_nozzle(geo, _views(rng, 2, (15.0, 50.0)), rng, **kw)
    frame = make_transform(np.linalg.qr(rng.normal(size=(3, 3)))[0] * [1, 1, 1], [2500, -900, 40])
    if np.linalg.det(frame[:3, :3]) < 0:
        frame[:3, 0] *= -1
    return apply_transform(frame, pts), frame[:3, 3]


@pytest.mark.parametrize(
    ("geo", "crop"),
    [
        (NozzleGeometry(face_diameter_mm=3.0, bore_diameter_mm=1.0), 12.0),
        (NozzleGeometry(face_diameter_mm=6.0, base_diameter_mm=14.0, cone_length_mm=20.0), 12.0),
        (NozzleGeometry(), 32.0),  # the gun's shoulder in view: a bigger flat ring
    ],
)
def test_other_nozzles_and_the_shoulder_in_view(geo: NozzleGeometry, crop: float) -> None:
    pts, centre = _scan(geo, 5, crop_length_mm=crop)
    out = _fit(pts)
    assert np.linalg.norm(out["centre_in_tracker"] - centre) < 0.02
    assert out["diameter_mm"] == pytest.approx(geo.face_diameter_mm, abs=0.06)


def test_partial_view_is_fitted_and_warned() -> None:
    pts, centre = _scan(NozzleGeometry(), 8, cut_offset_mm=1.0)
    out = _fit(pts)
    assert out["arc_coverage_deg"] < 300
    assert any("partial view" in w for w in out["warnings"])
    assert np.linalg.norm(out["centre_in_tracker"] - centre) < 0.02
    assert out["n_side_points"] > 500


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_partial_views_within_002_mm_thanks_to_the_side_surface(seed: int) -> None:
    """Edge arcs of 180-280°: the edge alone trades centre for radius (errors up to
    0.035 mm on the benchmark); the side surface's axis pins the centre."""
    cut = 0.6 + 0.25 * (seed - 21)  # mm from the axis: 0.6, 0.85, 1.1
    pts, centre = _scan(NozzleGeometry(), seed, cut_offset_mm=cut)
    out = _fit(pts)
    assert out["arc_coverage_deg"] < 300
    assert np.linalg.norm(out["centre_in_tracker"] - centre) < 0.01
    edge_only = _fit(pts, side_depth_mm=0.0)
    assert np.isnan(edge_only["side_rms_mm"]) and edge_only["n_side_points"] == 0
    assert out["centre_sigma_mm"] < edge_only["centre_sigma_mm"]


def test_side_surface_too_short_falls_back_to_the_edge() -> None:
    """A scan cropped at the rim has no side surface: the edge centre, with a warning."""
    pts, centre = _scan(NozzleGeometry(), 8, crop_length_mm=0.1)
    ctx = RunContext()
    out = nozzle_circle.run(
        {"points": pts, "name": "rim.ply"}, nozzle_circle.NozzleCircleParams(), ctx
    )
    assert out["n_side_points"] < 200
    assert np.linalg.norm(out["centre_in_tracker"] - centre) < 0.02
    assert any("rim.ply: side surface has only" in w for w in out["warnings"])
    assert any("side surface has only" in m.text for m in ctx.messages)


def test_too_little_of_the_edge_refused() -> None:
    pts, _ = _scan(NozzleGeometry(), 8, cut_offset_mm=0.2)  # about 190° of the edge left
    with pytest.raises(StageError, match=r"scan.ply: only 1\d\d° of the end face's edge"):
        _fit(pts, min_arc_deg=250.0)


def test_nominal_diameter_mismatch_refused() -> None:
    pts, _ = _scan(NozzleGeometry(), 9)
    with pytest.raises(StageError, match=r"not the nominal 5\.5 mm"):
        _fit(pts, face_diameter_mm=5.5)


def test_no_flat_face_refused() -> None:
    rng = np.random.default_rng(0)
    v = rng.normal(size=(6000, 3))
    sphere = 3.0 * v / np.linalg.norm(v, axis=1, keepdims=True)
    with pytest.raises(StageError, match=r"scan\.ply: no flat end face found"):
        _fit(sphere)


def test_too_few_points_refused() -> None:
    with pytest.raises(StageError, match="too few"):
        _fit(np.zeros((20, 3)))


def test_noisier_scanner_still_finds_the_face() -> None:
    """σ 50 µm: the rim blurs into the cone; the supporting-plane fallback finds it."""
    pts, centre = _scan(NozzleGeometry(), 12, sigma_mm=0.05)
    out = _fit(pts)
    assert np.linalg.norm(out["centre_in_tracker"] - centre) < 0.04
    assert out["plane_rms_mm"] > 0.03  # the noise is really there
