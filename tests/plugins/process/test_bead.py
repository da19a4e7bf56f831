"""Process plugin: robot frame, speeds, flow F = πr²V/1000, gun events, totals."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.frames.bisector import plugin as bisector
from gluekit_plugins.process.bead import plugin as bead
from gluekit_testkit.curves import ROBOT_FROM_TRACKER, line_seam, make_ctx

from gluekit.api import RunContext, StageError


def _scan_paths(**frames):
    return bisector.run([line_seam("a", bow=0.0)], bisector.params(**frames), RunContext())


def test_robot_frame_speeds_and_flow():
    ctx = make_ctx()
    scan = _scan_paths()
    out = bead.run(scan, bead.params(speed_mm_s=150.0, bead_radius_mm=2.0), ctx)[0]
    assert out.frame == "robot"
    assert np.abs(out.poses - ROBOT_FROM_TRACKER @ scan[0].poses).max() < 1e-9
    roles = np.array(out.roles)
    air = np.isin(roles, ["approach", "retract"])
    assert np.all(out.speed_mm_s[air] == 500.0) and np.all(out.speed_mm_s[~air] == 150.0)
    f = np.pi * 2.0**2 * 150.0 / 1000.0  # 1.885 ml/s
    bead_idx = np.flatnonzero(roles == "bead")
    assert out.flow_ml_s[bead_idx[1:]] == pytest.approx(np.full(len(bead_idx) - 1, f))
    assert out.flow_ml_s[: bead_idx[0] + 1].max() == 0.0
    assert out.flow_ml_s[bead_idx[-1] + 1 :].max() == 0.0
    # 300 mm of bead of radius 2: 3.770 ml, and volume = flow × bead time
    assert out.process.volume_ml == pytest.approx(np.pi * 4.0 * 300.0 / 1000.0, rel=1e-4)
    assert out.process.volume_ml == pytest.approx(f * 300.0 / 150.0, rel=1e-4)
    # time: descent (50 mm) + 10 + 300 + 10 mm at the seam speed, retract 50 mm at air speed
    assert out.process.time_s == pytest.approx(370.0 / 150.0 + 50.0 / 500.0, rel=1e-3)


def test_gun_events_time_and_distance():
    scan = _scan_paths(lead_in_mm=20.0, step_mm=4.0)
    t = bead.run(
        scan, bead.params(speed_mm_s=100.0, gun_on_lead_s=0.07, gun_off_lead_s=0.02), make_ctx()
    )[0]
    on, off = t.gun_events
    assert on.on and not off.on
    assert on.s_mm == pytest.approx(0.0) and off.s_mm == pytest.approx(300.0, abs=1e-3)
    assert on.lead_mm == pytest.approx(7.0) and on.lead_s == pytest.approx(0.07)
    assert off.lead_mm == pytest.approx(2.0)
    for ev in (on, off):  # the attached pose's arriving segment holds the trigger point
        s_trig = ev.s_mm - ev.lead_mm
        assert t.s_mm[ev.pose_index - 1] <= s_trig < t.s_mm[ev.pose_index]
        assert t.roles[ev.pose_index] in ("lead_in", "bead")
    d = bead.run(scan, bead.params(anticipation="distance", gun_on_lead_mm=9.0), make_ctx())[0]
    assert d.gun_events[0].lead_mm == pytest.approx(9.0)
    assert d.gun_events[0].lead_s == pytest.approx(0.09)


def test_short_lead_in_warns_and_clamps():
    ctx = make_ctx()
    scan = _scan_paths(lead_in_mm=3.0)
    t = bead.run(scan, bead.params(gun_on_lead_s=0.1), ctx)[0]  # 10 mm at 100 mm/s
    assert any("longer than the lead-in" in m.text for m in ctx.messages)
    assert t.gun_events[0].lead_mm == pytest.approx(3.0)
    assert t.gun_events[0].pose_index >= 2  # never on the approach move


def test_errors():
    scan = _scan_paths()
    with pytest.raises(StageError, match="robot_from_tracker: the 3x3 part is not a rotation"):
        bead.run(
            scan, bead.params(), RunContext(calibration={"robot_from_tracker": np.ones((4, 4))})
        )
    robot = bead.run(scan, bead.params(), make_ctx())
    with pytest.raises(StageError, match="expected 'scan'"):
        bead.run(robot, bead.params(), make_ctx())
    ctx = RunContext()
    bead.run(scan, bead.params(), ctx)
    assert any("no robot_from_tracker in the calibration" in m.text for m in ctx.messages)
