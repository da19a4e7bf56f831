"""The corner extractor's second look (``extras["second_look"]``) around expected seams."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from gluekit_plugins.extractors.corner import plugin as corner
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.nominal import distance_to_polyline, nominal_seams

from gluekit.api import Cloud, RunContext, apply_transform


@dataclass(frozen=True)
class Expected:
    """A stand-in for ``gluekit.types.ExpectedSeam`` (only its attributes matter)."""

    id: str
    points: np.ndarray
    s_mm: np.ndarray
    uncovered_s_mm: np.ndarray
    skin_normals: np.ndarray | None = None
    wall_normals: np.ndarray | None = None


@pytest.fixture(scope="module")
def short_z():
    """An L and, beside it, a Z only 24 mm long: the first look drops its seams (a
    stretch needs 20 mm of data); the design (``nominal_seams``, undeformed: the L's
    bow is not in it) says where all four are."""
    spec = PanelSpec(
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
    scan_from_panel = np.array(scan.truth["tracker_from_panel"])
    design = {}
    for c in nominal_seams(spec):
        p = apply_transform(scan_from_panel, c.points)
        design[c.id] = (p, np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    truth = {t["id"]: np.array(t["points"]) for t in scan.truth["seams"]}
    return Cloud(scan.points), design, truth


def _expect(design, seam_id: str, uncovered=None, shift=None) -> Expected:
    p, s = design[seam_id]
    p = p if shift is None else p + shift
    gaps = np.array([[0.0, s[-1]]]) if uncovered is None else np.array([uncovered])
    return Expected(seam_id, p, s, gaps)


def _look(cloud, expected):
    ctx = RunContext()
    return corner.extras["second_look"](cloud, corner.params(), ctx, expected), ctx


def test_second_look_finds_seams_the_first_look_drops(short_z):
    cloud, design, truth = short_z
    first = corner.run(cloud, corner.params(), RunContext())
    assert {s.id for s in first} == {"s00-right-step", "s00-left-step"}
    found, ctx = _look(cloud, [_expect(design, "s01-right-step"), _expect(design, "s01-left-step")])
    assert [s.id for s in found] == ["s01-right-step", "s01-left-step"]
    for s in found:
        t = truth[s.id]
        d = distance_to_polyline(s.points, t)
        assert np.sqrt(np.mean(d**2)) < 0.03 and d.max() < 0.15
        covered = np.mean(distance_to_polyline(t, s.points) < 0.5)
        assert covered > 0.7, covered  # the last mm at each end hold no wall points
        assert s.kind == "step" and abs(s.wall_height_mm - 2.0) < 0.15
        assert (s.stringer, s.side) == ("s01", s.id.split("-")[1])
    assert any("second look" in m.text for m in ctx.messages)


def test_second_look_follows_the_real_seam_off_its_design_place(short_z):
    # the design is 1.5 mm off the bowed L at mid-length; shifted 3 mm more across it
    cloud, design, truth = short_z
    p, _ = design["s00-left-step"]
    across = np.cross(p[-1] - p[0], truth["s00-left-step"][0] - truth["s00-right-step"][0])
    across = np.cross(across, p[-1] - p[0])
    shift = 3.0 * across / np.linalg.norm(across)
    (found,), _ = _look(cloud, [_expect(design, "s00-left-step", (60.0, 140.0), shift)])
    d = distance_to_polyline(found.points, truth["s00-left-step"])
    assert np.sqrt(np.mean(d**2)) < 0.03
    along = (found.points - p[0]) @ (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
    # only the uncovered stretch (and the stations' margin beyond it) is searched
    assert along.min() > 45.0 and along.max() < 155.0
    assert along.max() - along.min() > 70.0


def test_second_look_finds_nothing_where_no_seam_is(short_z):
    # the Z's design seam moved 40 mm along the skin, beyond the Z's end: bare skin
    cloud, design, _ = short_z
    p, _ = design["s01-right-step"]
    step = 40.0 * (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
    found, _ = _look(cloud, [_expect(design, "s01-right-step", shift=step)])
    assert found == []
