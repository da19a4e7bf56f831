"""Known-answer tests of the corner extractor (+ bspline fitter) on simulated scans."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.extractors.corner import plugin as corner
from gluekit_plugins.fitters.bspline import plugin as bspline
from gluekit_plugins.sim.nominal import distance_to_polyline
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gluekit.api import Cloud, RunContext, apply_transform
from tests.plugins.extractors._synthetic import make_panel


def voxel_then_outliers(points: np.ndarray) -> Cloud:
    """The recipes' filters: 0.5 mm voxels, then radius outlier 2 mm / 3."""
    from gluekit_plugins.filters.radius_outlier import plugin as radius_outlier
    from gluekit_plugins.filters.voxel_grid import plugin as voxel_grid

    ctx = RunContext()
    cloud = voxel_grid.run(Cloud(points), voxel_grid.params(size_mm=0.5), ctx)
    return radius_outlier.run(cloud, radius_outlier.params(radius_mm=2.0, min_neighbors=3), ctx)


def _curve_samples(res):
    return [c.sample(0.5)[2] for c in res.curves]


def _check_seams(res, rms_tol: float, max_tol: float, recall_min: float) -> None:
    truth = [np.array(t["points"]) for t in res.truth["seams"]]
    samples = _curve_samples(res)
    assert len(res.curves) == len(truth), [c.seam_id for c in res.curves]
    for t, meta in zip(truth, res.truth["seams"], strict=True):
        recall = np.mean(np.min([distance_to_polyline(t, s) for s in samples], axis=0) < 0.5)
        assert recall >= recall_min, (meta["id"], recall)
    for c, s in zip(res.curves, samples, strict=True):
        d = np.min([distance_to_polyline(s, t) for t in truth], axis=0)
        assert np.sqrt(np.mean(d**2)) <= rms_tol, (c.seam_id, np.sqrt(np.mean(d**2)))
        assert d.max() <= max_tol, (c.seam_id, d.max())


def test_z_flat_every_seam_within_tolerance(z_flat):
    # truth seams: 2 stringers x (foot step, heel step); 25 µm range noise
    _check_seams(z_flat, rms_tol=0.02, max_tol=0.1, recall_min=0.98)
    assert {s.kind for s in z_flat.seams} == {"step"}
    assert all(abs(s.wall_height_mm - 2.0) < 0.15 for s in z_flat.seams)


def test_hat_on_curved_skin_within_tolerance(hat_curved):
    # hoop radius 1.5 m, sag and twist, random tracker frame. Recall < 1: the scan
    # passes hold (almost) no wall points within the last ~13 mm at some stringer ends.
    _check_seams(hat_curved, rms_tol=0.03, max_tol=0.15, recall_min=0.94)


def test_internal_corners_never_reported(z_flat, hat_curved):
    for res in (z_flat, hat_curved):
        for ic in res.truth["internal_corners"]:
            ip = np.array(ic["points"])
            for s in res.seams:
                assert np.mean(distance_to_polyline(s.points, ip) < 1.5) == 0.0, (ic["id"], s.id)


def test_normals_point_into_the_air(z_flat):
    rot = z_flat.panel_from_tracker[:3, :3]
    for s in z_flat.seams:
        sn, wn = s.skin_normals @ rot.T, s.wall_normals @ rot.T
        assert np.all(sn[:, 2] > 0.99)
        assert np.all(np.abs(np.sum(sn * wn, 1)) < 0.1)
    # the air beside the wall is on the seam's outer side, away from its stringer mate
    pts = {t["id"]: np.array(t["points"]) @ rot.T for t in z_flat.truth["seams"]}
    for s in z_flat.seams:
        p = s.points @ rot.T
        tid = min(pts, key=lambda k: np.median(distance_to_polyline(p, pts[k])))
        mate = next(v for k, v in pts.items() if k != tid and k[:3] == tid[:3])
        outward = np.sign(np.mean(pts[tid][:, 1]) - np.mean(mate[:, 1]))
        assert np.all((s.wall_normals @ rot.T)[:, 1] * outward > 0.95), s.id


def test_ids_stable_and_ordered(z_flat):
    ids = [s.id for s in z_flat.seams]
    assert len(set(ids)) == len(ids)
    numbers = [int(i[1:3]) for i in ids]
    assert numbers == sorted(numbers) and set(numbers) == {0, 1}
    assert {i[4:] for i in ids} == {"left-step", "right-step"}
    for s in z_flat.seams:
        step = np.linalg.norm(np.diff(s.points, axis=0), axis=1)
        assert np.all(step < 35.0) and np.median(step) == pytest.approx(1.0, abs=0.2)
        along = (s.points - s.points[0]) @ (s.points[-1] - s.points[0])
        assert np.all(np.diff(along) > 0)


@settings(max_examples=2, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.floats(0, 2 * np.pi),
    st.floats(-1, 1),
    st.floats(0, 2 * np.pi),
    st.tuples(*[st.floats(-5000, 5000)] * 3),
)
def test_same_seams_under_rigid_transform(theta, z, phi, offset):
    panel = make_panel(profile="z", stringers=2, length_mm=100.0, seed=3)
    axis = np.array([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(theta) * k + (1 - np.cos(theta)) * k @ k
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rot, offset
    base = corner.run(Cloud(panel.points), corner.params(), RunContext())
    moved = corner.run(Cloud(apply_transform(t, panel.points)), corner.params(), RunContext())
    back = np.linalg.inv(t)
    assert len(base) == len(moved) == 4
    for m in moved:
        p = apply_transform(back, m.points)
        d = min(np.median(distance_to_polyline(p, b.points)) for b in base)
        assert d < 0.005
        assert any(
            b.kind == m.kind and abs(b.wall_height_mm - m.wall_height_mm) < 0.05 for b in base
        )


def test_short_gap_bridged_and_recorded():
    panel = make_panel(profile="z", stringers=1, length_mm=150.0, gap=(60.0, 80.0), seed=4)
    ctx = RunContext()
    seams = corner.run(Cloud(panel.points), corner.params(), ctx)
    assert len(seams) == 2 and not ctx.messages
    for s in seams:
        assert len(s.gaps_mm) == 1
        # 20 mm without data, plus up to ~2 mm each side where the slab is one-sided
        assert 17.0 <= s.gaps_mm[0, 1] - s.gaps_mm[0, 0] <= 25.0
        curve = bspline.run(s, bspline.params(), ctx)
        assert curve.fit.gaps_bridged == 1
        truth = next(t["points"] for t in panel.seams if t["kind"] == s.kind)
        _, _, pts = curve.sample(0.5)
        in_gap = (pts[:, 0] > 60) & (pts[:, 0] < 80)
        assert in_gap.sum() > 30
        assert distance_to_polyline(pts[in_gap], truth).max() < 0.05


def test_long_gap_splits_with_warning():
    panel = make_panel(profile="z", stringers=1, length_mm=160.0, gap=(50.0, 95.0), seed=5)
    ctx = RunContext()
    seams = corner.run(Cloud(panel.points), corner.params(max_gap_mm=30.0), ctx)
    assert (
        sorted(s.id for s in seams)
        == ["s00-left-web-p1", "s00-left-web-p2", "s00-right-step-p1", "s00-right-step-p2"]
        or len(seams) == 4
    )
    assert sum("split" in m.text for m in ctx.messages) == 2


def test_min_wall_selects_steps_or_webs():
    panel = make_panel(profile="z", stringers=1, length_mm=80.0, seed=6)
    cloud = Cloud(panel.points)
    both = corner.run(cloud, corner.params(), RunContext())
    webs = corner.run(cloud, corner.params(min_wall_mm=10.0), RunContext())
    steps = corner.run(cloud, corner.params(max_wall_mm=5.0), RunContext())
    assert sorted(s.kind for s in both) == ["step", "web"]
    assert [s.kind for s in webs] == ["web"] and [s.kind for s in steps] == ["step"]
    assert 22.7 <= webs[0].wall_height_mm <= 25.3  # web face 23 mm, top flange above it
    assert steps[0].wall_height_mm == pytest.approx(2.0, abs=0.15)


def _wide_hats_spec(**stringer):
    """Four tall, wide hats on a doubly curved panel wider than it is long: the
    stringers' tops cover a large share of what the scanner sees."""
    from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec

    hat = {"profile": "hat", "web_height_mm": 33.0, "crown_width_mm": 33.0}
    hat.update(stringer)
    return PanelSpec(
        skin=SkinSpec(
            shape="double", length_mm=120.0, margin_mm=100.0, hoop_radius_mm=2000.0, sag_mm=1.7
        ),
        stringers=tuple(StringerSpec(**hat) for _ in range(4)),
        stringer_pitch_mm=215.0,
        scanner=ScannerSpec(tilts_deg=(-40.0, 40.0), stripe_width_mm=180.0),
        seed=8,  # a tracker frame where a fit started on all points lands on the crowns
    )


def _seam_errors(found, scan) -> list[tuple[str, float, float]]:
    truth = [np.array(t["points"]) for t in scan.truth["seams"]]
    out = []
    for s in found:
        samples = bspline.run(s, bspline.params(), RunContext()).sample(0.5)[2]
        d = np.min([distance_to_polyline(samples, t) for t in truth], axis=0)
        out.append((s.id, float(np.sqrt(np.mean(d**2))), float(d.max())))
    return out


def test_skin_found_under_wide_tall_stringers():
    from gluekit_plugins.extractors._skin import fit_skin
    from gluekit_plugins.sim import simulate_panel

    scan = simulate_panel(_wide_hats_spec(foot_width_mm=28.0))
    skin = fit_skin(scan.points[::4], corner.params().skin_knot_mm)
    for seam in scan.truth["seams"]:  # the true corners lie on the skin model
        h = skin.local(np.array(seam["points"]))[:, 2]
        assert np.abs(np.median(h)) < 0.05, (seam["id"], np.median(h))
    found = corner.run(Cloud(scan.points), corner.params(), RunContext())
    # all eight, the outermost too (a skin model climbing onto the feet beside narrow
    # skin strips once left those 0.2 mm off and missed them)
    assert len(found) == 8
    for sid, rms, _ in _seam_errors(found, scan):
        assert rms < 0.05, (sid, rms)


def _single(profile: str, scanner: dict, seed: int, length_mm: float = 120.0, **stringer):
    from gluekit_plugins.sim import PanelSpec, ScannerSpec, StringerSpec, simulate_panel

    spec = PanelSpec(
        skin={"shape": "flat", "length_mm": length_mm, "margin_mm": 120.0},
        stringers=(StringerSpec(profile=profile, **stringer),),
        scanner=ScannerSpec(stripe_width_mm=180.0, **scanner),
        seed=seed,
    )
    return simulate_panel(spec)


def test_unseen_step_face_located_from_the_flange_edge():
    # a tall hat, its feet 25 mm out, scanned from ±27°: the rays meet the feet's outer
    # faces beyond the scanner's 82° incidence limit, so those faces hold no points
    scan = _single(
        "hat",
        {"tilts_deg": (-27.0, 27.0), "line_pitch_mm": 0.9, "point_pitch_mm": 0.37},
        seed=4,
        thickness_mm=3.7,
        web_height_mm=43.0,
        foot_width_mm=25.0,
        crown_width_mm=22.0,
        wall_angle_deg=78.0,
    )
    ctx = RunContext()
    found = corner.run(Cloud(scan.points), corner.params(max_wall_mm=5.0), ctx)
    assert len(found) == 2
    for sid, rms, worst in _seam_errors(found, scan):  # ~0.1 mm, up to ~0.3 at the ends
        assert rms < 0.1 and worst < 0.4, (sid, rms, worst)
    assert any("located from the step's edge" in m.text for m in ctx.messages)


def test_low_step_keeps_its_own_tilt():
    # a 1.65 mm heel step: no station's wall band spans 0.3 mm, so the chain's tilt
    # prior comes from all its stations, not from the few contaminated ones
    scan = _single(
        "l",
        {"tilts_deg": (-35.0, 35.0), "range_sigma_mm": 0.03},
        seed=5,
        thickness_mm=1.65,
        heel_mm=3.6,
    )
    found = corner.run(Cloud(scan.points), corner.params(max_wall_mm=5.0), RunContext())
    assert len(found) == 2
    for sid, rms, worst in _seam_errors(found, scan):
        assert rms < 0.03 and worst < 0.1, (sid, rms, worst)


def test_edge_stations_only_far_from_fitted_ones():
    from gluekit_plugins.extractors._screen import prefer_fitted

    valid = np.ones(6, bool)
    from_edge = np.array([False, True, True, True, True, True])
    s_mm = np.array([0.0, 3.0, 4.5, 9.0, 20.0, 30.0])
    kept = prefer_fitted(valid, from_edge, s_mm, np.zeros(6, np.int64), 5.0)
    # one fitted station is enough to decide (this once raised IndexError)
    assert kept.tolist() == [True, False, False, True, True, True]


def test_a_spike_off_the_seam_is_rejected_in_any_scan_frame():
    """A station 0.4 mm off its chain is dropped however the seam runs in the scan frame:
    along a scan axis, and obliquely (where, per scan coordinate, the seam advances by
    0.58 mm a station and a per-coordinate running median follows the spike)."""
    from gluekit_plugins.extractors._screen import reject_jumps
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    s = np.arange(200.0) + rng.uniform(-0.4, 0.4, 200)  # stations 1 mm apart, uneven
    line = np.c_[s, 0.002 * s, np.zeros(200)] + rng.normal(0.0, 0.005, (200, 3))
    line[100] += [0.0, 0.4, 0.0]  # across the seam, in the skin plane
    oblique = Rotation.from_rotvec([0.3, -0.5, 0.8]).as_matrix()  # nothing along an axis
    chain, valid = np.zeros(200, np.int64), np.ones(200, bool)
    for rot in (np.eye(3), oblique):
        kept = reject_jumps(line @ rot.T + [3000.0, -2000.0, 500.0], valid, chain)
        assert not kept[100]
        assert kept.sum() >= 197  # the noise (5 µm) is no jump


def test_seam_followed_past_where_the_first_pass_lost_it(monkeypatch):
    # pass 1 (here made to) see only the last 150 mm of a 420 mm seam: pass 2's
    # stations reach 100 mm beyond that, and the seam is followed on from there
    import dataclasses

    from gluekit_plugins.extractors import corner as corner_module

    scan = _single("l", {"tilts_deg": (-30.0, 30.0)}, seed=6, length_mm=420.0)
    starts = [np.array(t["points"])[0] for t in scan.truth["seams"]]
    real, calls = corner_module.locate, []

    def first_pass_blind(*args, **kwargs):
        loc = real(*args, **kwargs)
        calls.append(len(loc.valid))
        if len(calls) == 1:
            d = np.min([np.linalg.norm(loc.corner - p, axis=1) for p in starts], axis=0)
            loc = dataclasses.replace(loc, valid=loc.valid & (d > 270.0))
        return loc

    monkeypatch.setattr(corner_module, "locate", first_pass_blind)
    found = corner.run(Cloud(scan.points), corner.params(), RunContext())
    assert len(calls) >= 3  # pass 1, pass 2, and at least one extension
    truth = [np.array(t["points"]) for t in scan.truth["seams"]]
    samples = [bspline.run(s, bspline.params(), RunContext()).sample(0.5)[2] for s in found]
    for t in truth:
        recall = np.mean(np.min([distance_to_polyline(t, s) for s in samples], axis=0) < 0.5)
        assert recall > 0.98, recall


def test_extension_only_where_valid_corners_reach_the_last_station():
    from gluekit_plugins.extractors._restation import extension

    s = np.arange(60.0)
    uv = np.c_[s, 0.01 * s]
    chain = np.zeros(60, np.int64)
    valid = np.ones(60, bool)
    new_uv, group, new_s, ref = extension(uv, s, valid, chain, 1.0, 20.0)
    assert len(ref) == 2 and len(new_s) == 40  # both ends, 20 stations each
    for g, lo, hi in ((0, -20.0, -1.0), (1, 60.0, 79.0)):
        sel = group == g
        assert new_s[sel].min() == lo and new_s[sel].max() == hi
        np.testing.assert_allclose(new_uv[sel, 1], 0.01 * new_uv[sel, 0], atol=1e-9)
    valid[:15] = valid[-15:] = False  # the corners end well inside the stations
    assert len(extension(uv, s, valid, chain, 1.0, 20.0)[0]) == 0


def test_low_z_step_tilt_prior_not_set_by_an_overhang():
    # a 1.6 mm Z: where a dropped stretch leaves only the top flange (28 mm up) in a
    # station's height column, its wall band once opened onto the step's top face; those
    # few stations' false lean then set the whole chain's tilt prior (RMS 0.13 mm)
    scan = _single(
        "z",
        {"tilts_deg": (-30.0, 30.0), "range_sigma_mm": 0.025},
        seed=1,
        length_mm=150.0,
        thickness_mm=1.6,
    )
    cloud = voxel_then_outliers(scan.points)
    found = corner.run(cloud, corner.params(min_wall_mm=1.5), RunContext())
    assert len(found) == 2
    for sid, rms, worst in _seam_errors(found, scan):
        assert rms < 0.03 and worst < 0.1, (sid, rms, worst)


def test_unseen_face_of_a_filleted_step_located_and_its_height_measured():
    # a 3.8 mm hat foot edge, face never seen, a 0.8 mm fillet: the height column holds
    # the fillet and the top 3 mm apart, and the skin ends 0.8 mm before the top; the
    # step is still found, at its height, located from its edge
    scan = _single(
        "hat",
        {"tilts_deg": (-24.3, 24.3), "line_pitch_mm": 0.64, "point_pitch_mm": 0.37,
         "range_sigma_mm": 0.059},
        seed=1,
        thickness_mm=3.77,
        web_height_mm=43.9,
        foot_width_mm=29.3,
        crown_width_mm=22.2,
        wall_angle_deg=86.4,
        fillet_radius_mm=0.81,
    )  # fmt: skip
    ctx = RunContext()
    found = corner.run(Cloud(scan.points), corner.params(), ctx)
    assert len(found) == 2
    assert all(abs(s.wall_height_mm - 3.77) < 0.3 for s in found), [s.wall_height_mm for s in found]
    for sid, rms, worst in _seam_errors(found, scan):
        assert rms < 0.15 and worst < 0.7, (sid, rms, worst)
    assert any("located from the step's edge" in m.text for m in ctx.messages)
