"""Frames plugin: convention, spacing, angles, lead-in/out, stand-off, order."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.frames.bisector import plugin as bisector
from gluekit_testkit.curves import line_seam, ring_seam

from gluekit.api import RunContext

BISECTOR = -np.array([0.0, 1.0, 1.0]) / np.sqrt(2.0)


def _angle(a, b) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1)))


def test_convention_on_a_straight_seam():
    path = bisector.run([line_seam("a", bow=0.0)], bisector.params(), RunContext())[0]
    bead = np.array([r == "bead" for r in path.roles])
    rot = path.poses[bead, :3, :3]
    # z = tool axis into the corner, x = travel (+x here), y = z × x, proper rotations.
    assert _angle(rot[:, :, 2], BISECTOR).max() < 1e-6
    assert _angle(rot[:, :, 0], [1.0, 0, 0]).max() < 1e-6
    assert np.abs(np.cross(rot[:, :, 2], rot[:, :, 0]) - rot[:, :, 1]).max() < 1e-9
    assert np.linalg.det(rot) == pytest.approx(np.ones(len(rot)))
    # positions on the seam, s from 0 to its length, spacing ≤ step
    assert np.abs(path.poses[bead, 1, 3]).max() < 1e-6
    assert path.s_mm[bead][[0, -1]] == pytest.approx([0.0, 300.0], abs=1e-3)
    assert np.diff(path.s_mm[bead]).max() <= 5.0 + 1e-6


def test_work_and_travel_angles():
    prm = bisector.params(work_angle_deg=15.0, travel_angle_deg=10.0)
    path = bisector.run([line_seam("a", bow=0.0)], prm, RunContext())[0]
    z = path.poses[5, :3, 2]
    # push: the nozzle leans ahead by 10°, i.e. z has a +x (travel) component
    assert np.degrees(np.arcsin(z[0])) == pytest.approx(10.0, abs=1e-6)
    # work angle: 15° from the bisector towards the skin normal (−z gets larger)
    zp = z - z[0] * np.array([1.0, 0, 0])
    zp /= np.linalg.norm(zp)
    assert _angle(zp, BISECTOR) == pytest.approx(15.0, abs=1e-6)
    assert _angle(zp, [0, 0, -1.0]) == pytest.approx(30.0, abs=1e-6)
    drag = bisector.run(
        [line_seam("a", bow=0.0)], bisector.params(travel_angle_deg=-10.0), RunContext()
    )
    assert drag[0].poses[5, 0, 2] == pytest.approx(-np.sin(np.radians(10.0)))


def test_lead_in_out_and_standoff():
    prm = bisector.params(lead_in_mm=12.0, lead_out_mm=7.0, standoff_mm=40.0)
    path = bisector.run([line_seam("a", bow=0.0)], prm, RunContext())[0]
    roles = np.array(path.roles)
    assert roles[0] == "approach" and roles[-1] == "retract"
    assert set(roles[1:-1]) == {"lead_in", "bead", "lead_out"}
    lead_in = path.poses[roles == "lead_in"]
    assert lead_in[0, 0, 3] == pytest.approx(-12.0, abs=1e-6)  # on the extension before x = 0
    assert path.poses[roles == "lead_out"][-1, 0, 3] == pytest.approx(307.0, abs=1e-3)
    d = path.poses[1, :3, 3] - path.poses[0, :3, 3]
    assert d == pytest.approx(40.0 * path.poses[1, :3, 2])  # approach 40 mm back along −z
    assert path.s_mm[0] == path.s_mm[1] and path.s_mm[-1] == path.s_mm[-2]


def test_denser_on_curves_and_smooth():
    straight = bisector.run([line_seam("a", bow=0.0)], bisector.params(), RunContext())[0]
    ring = bisector.run([ring_seam("r", radius=30.0)], bisector.params(), RunContext())[0]
    bead = np.array([r == "bead" for r in ring.roles])
    ds = np.diff(ring.s_mm[bead])
    # radius 30: 2° per pose is ≈ 1.05 mm, chord 0.05 mm needs ≤ 3.5 mm
    assert ds.max() <= 1.02 * 30.0 * np.radians(2.0)
    assert np.diff(straight.s_mm[1:-1]).min() > 4.0
    rel = np.einsum("mji,mjk->mik", ring.poses[1:-2, :3, :3], ring.poses[2:-1, :3, :3])
    step = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert step.max() < 2.0 + 1e-3


def test_closed_seam_overlaps_start():
    prm = bisector.params(overlap_mm=15.0)
    path = bisector.run([ring_seam("r", radius=50.0)], prm, RunContext())[0]
    bead = [k for k, r in enumerate(path.roles) if r == "bead"]
    circ = 2 * np.pi * 50.0
    assert path.s_mm[bead[-1]] == pytest.approx(circ + 15.0, rel=1e-3)
    # the bead end lies 15 mm past the start, on the ring
    start, end = path.poses[bead[0], :3, 3], path.poses[bead[-1], :3, 3]
    assert np.linalg.norm(end - start) == pytest.approx(2 * 50 * np.sin(15.0 / 100.0), abs=0.05)
    centre = np.array([600.0, 0, 0])
    radii = np.linalg.norm(path.poses[1:-1, :3, 3] - centre, axis=1)
    assert np.abs(radii - 50.0).max() < 0.05  # lead-in and lead-out follow the closed seam


def test_shortest_order_reverses_to_cut_air_moves():
    seams = [line_seam("a", bow=0.0), line_seam("b", bow=0.0, offset=(0, 80, 0))]
    found = bisector.run(seams, bisector.params(order="as_found"), RunContext())
    short = bisector.run(seams, bisector.params(order="shortest"), RunContext())
    air_found = sum(p.meta["air_from_previous_mm"] for p in found)
    air_short = sum(p.meta["air_from_previous_mm"] for p in short)
    assert air_found == pytest.approx(np.hypot(300.0, 80.0), abs=0.1)
    assert air_short == pytest.approx(80.0, abs=0.1)
    assert [p.meta["reversed"] for p in short].count(True) == 1
    rev = next(p for p in short if p.meta["reversed"])
    assert rev.poses[5, 0, 0] == pytest.approx(-1.0, abs=1e-6)  # x follows the travel


def test_opposite_normals_are_an_error():
    from gluekit_testkit.curves import spline_curve

    from gluekit.api import StageError

    x = np.linspace(0, 100, 50)
    pts = np.stack([x, 0 * x, 0 * x], 1)
    bad = spline_curve("bad", pts, np.tile([0, 0, 1.0], (50, 1)), np.tile([0, 0, -1.0], (50, 1)))
    with pytest.raises(StageError, match="nearly opposite"):
        bisector.run([bad], bisector.params(), RunContext())
