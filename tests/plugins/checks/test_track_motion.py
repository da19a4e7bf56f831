"""The reach check with the track moving during a seam (coordinated motion).

A 6 m seam along the track in front of the FANUC M-900iA: no single track position
reaches all of it, the plan's track curve (``gluekit.trackplan``) does, and the check —
solving every pose with the reading it gets — passes it; the same curve with a track
too slow for it fails on the track's speed, and an uncoordinated track may not move.
"""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from gluekit_plugins.checks.reach import ReachParams, plugin
from pydantic import ValidationError

from gluekit.api import StageError, TrackSpec
from gluekit.layout import TrackModel
from gluekit.trackplan import plan_continuous
from tests.plugins.checks.test_reach_check import ctx_for, seam, whats

NAME = "fanuc_m900ia_260l"
TRACK = TrackSpec(
    axis=np.array([0.0, 1.0, 0.0]),
    range_mm=(0.0, 5000.0),
    max_speed_mm_s=500.0,
    zero_mm=2500.0,
    coordinated=True,
    motion="continuous",
    plan_step_mm=250.0,
)
READINGS = np.arange(0.0, 5000.1, TRACK.plan_step_mm)


def _ctx(track: TrackSpec):
    ctx = ctx_for(NAME)
    ctx.cell = SimpleNamespace(robot=SimpleNamespace(track=track, world_from_base=None))
    return ctx


@pytest.fixture(scope="module")
def rated():
    """The seam, and (passes, margin) (K, M) with the track standing at each reading."""
    path = seam(length=6000.0, step=25.0, speed=200.0)
    ctx, params = _ctx(TRACK), ReachParams(model=NAME)
    at = [replace(path, track_mm=np.full(len(path.s_mm), e)) for e in READINGS]
    out = [plugin.extras["margins"]([p], params, ctx)[0] for p in at]
    return path, np.stack([o[0] for o in out]), np.stack([o[1] for o in out])


def test_no_single_track_position_reaches_the_whole_seam(rated) -> None:
    _, ok, _ = rated
    assert not ok.all(axis=1).any()
    assert ok.any(axis=0).all()  # but every pose has some position


def test_the_planned_track_curve_passes_the_check_pose_by_pose(rated) -> None:
    path, ok, margin = rated
    plan = plan_continuous(READINGS, ok, margin, path.positions, path.speed_mm_s, TRACK, 10.0)
    assert plan.track_mm is not None, plan.why
    e = plan.track_mm
    assert np.all(np.diff(e) >= -1e-9) and np.ptp(e) > 1000.0  # monotone, really moving
    assert TRACK.range_mm[0] <= e.min() and e.max() <= TRACK.range_mm[1]
    dt = np.diff(path.s_mm) / 200.0
    assert plan.max_speed_mm_s == pytest.approx(np.max(np.diff(e) / dt), rel=1e-6)
    assert plan.max_speed_mm_s <= TRACK.max_speed_mm_s
    moving = replace(path, track_mm=e)
    rep = plugin.run([moving], [], ReachParams(model=NAME), _ctx(TRACK))
    assert rep.passed, rep.failures
    assert rep.metrics["reachable_pct"] == 100.0 and rep.metrics["worst_joint_margin_deg"] > 2.0
    # the same seam with the track standing at its middle reading is not reachable
    still = replace(path, track_mm=np.full(len(e), float(np.median(e))))
    assert "unreachable" in whats(plugin.run([still], [], ReachParams(model=NAME), _ctx(TRACK)))


def test_a_track_too_slow_for_the_curve_fails_on_its_speed(rated) -> None:
    path, ok, margin = rated
    plan = plan_continuous(READINGS, ok, margin, path.positions, path.speed_mm_s, TRACK, 10.0)
    slow = replace(TRACK, max_speed_mm_s=0.5 * plan.max_speed_mm_s)
    again = plan_continuous(READINGS, ok, margin, path.positions, path.speed_mm_s, slow, 10.0)
    assert again.track_mm is None and "top speed" in again.why
    rep = plugin.run(
        [replace(path, track_mm=plan.track_mm)], [], ReachParams(model=NAME), _ctx(slow)
    )
    assert whats(rep) == {"track_speed"}
    worst = max(f.value for f in rep.failures)
    assert worst == pytest.approx(plan.max_speed_mm_s, rel=1e-6)


def test_an_uncoordinated_track_may_not_move_during_a_seam(rated) -> None:
    path = rated[0]
    loose = replace(TRACK, coordinated=False, motion="stops")
    moving = replace(path, track_mm=np.linspace(1000.0, 2000.0, len(path.s_mm)))
    with pytest.raises(StageError, match="not coordinated"):
        plugin.run([moving], [], ReachParams(model=NAME), _ctx(loose))


@pytest.mark.parametrize(
    ("written", "motion"),
    [
        ({}, "continuous"),
        ({"coordinated": False}, "stops"),
        ({"coordinated": True, "motion": "stops"}, "stops"),
    ],
)
def test_stop_and_seal_is_the_default_unless_the_track_is_coordinated(written, motion) -> None:
    base = {"axis": [1, 0, 0], "range_mm": [0, 1000], "max_speed_mm_s": 500}
    assert TrackModel.model_validate({**base, **written}).spec().motion == motion


def test_continuous_motion_on_an_uncoordinated_track_is_refused() -> None:
    base = {"axis": [1, 0, 0], "range_mm": [0, 1000], "max_speed_mm_s": 500}
    with pytest.raises(ValidationError, match="needs a coordinated track"):
        TrackModel.model_validate({**base, "coordinated": False, "motion": "continuous"})
