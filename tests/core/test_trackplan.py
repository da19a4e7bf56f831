"""The coordinated-track plan on synthetic ratings: the taut string through the bands is
the least-travel curve (checked against a bounded least-squares solve), monotone, as flat
as the bands allow, and refused when the track would be too fast."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear
from scipy.sparse import diags

from gluekit.trackplan import _taut, plan_continuous
from gluekit.types import TrackSpec

TRACK = TrackSpec(axis=np.array([1.0, 0, 0]), range_mm=(0.0, 1200.0), max_speed_mm_s=1000.0)
READINGS = np.arange(0.0, 1200.1, 100.0)


def _ratings(x: np.ndarray, reach_mm: float = 600.0):
    """A pose at x is reached with the track at e when |x − (e − 500)| < reach_mm; the joint
    margin shrinks with that distance."""
    off = np.abs(x[None, :] - (READINGS[:, None] - 500.0))
    return off < reach_mm, 60.0 - off / 20.0


def test_a_seam_longer_than_the_reach_gets_a_monotone_least_slope_curve() -> None:
    x = np.linspace(-800.0, 800.0, 321)
    pos = np.c_[x, np.zeros_like(x), np.zeros_like(x)]
    ok, margin = _ratings(x)
    assert not ok.all(axis=1).any()  # no single reading reaches the whole seam
    plan = plan_continuous(READINGS, ok, margin, pos, np.full(len(x), 100.0), TRACK, 10.0)
    e = plan.track_mm
    assert e is not None, plan.why
    assert np.all(np.diff(e) >= -1e-9)
    r = READINGS[np.argmax(ok, axis=0)], READINGS[len(READINGS) - 1 - np.argmax(ok[::-1], axis=0)]
    assert np.all(e >= r[0] - 1e-9) and np.all(e <= r[1] + 1e-9)  # each pose reached
    # bands of allowed readings (shrunk 50 mm each side) run along the seam with slope 1:
    # the least top slope of any curve inside them is the straight line's
    slope = np.diff(e) / np.diff(x)
    assert slope.max() == pytest.approx(slope.mean(), rel=1e-6) and slope.max() < 1.0
    assert plan.max_speed_mm_s == pytest.approx(100.0 * slope.max(), rel=1e-6)


def _cost(y: np.ndarray, x: np.ndarray) -> float:
    return float(np.sum(np.diff(y) ** 2 / np.diff(x)))


def test_the_taut_string_is_the_least_squares_slope_curve_in_the_bands() -> None:
    rng = np.random.default_rng(7)
    for m in (40, 200, 600):
        x = np.cumsum(rng.uniform(0.3, 4.0, m))
        pos = np.c_[x, np.zeros(m), np.zeros(m)]
        centre = np.cumsum(rng.normal(0.0, 2.0, m)) + 0.4 * x
        half = rng.uniform(5.0, 60.0, m)
        lo, hi = centre - half, centre + half
        e = _taut(lo, hi, pos)
        assert np.all(e >= lo - 1e-9) and np.all(e <= hi + 1e-9)
        w = 1.0 / np.sqrt(np.diff(x))
        a = diags([-w, w], [0, 1], shape=(m - 1, m), format="csr")
        ref = lsq_linear(a, np.zeros(m - 1), bounds=(lo, hi), tol=1e-12).x
        assert _cost(e, x) == pytest.approx(_cost(ref, x), rel=1e-6, abs=1e-9)
        np.testing.assert_allclose(e, ref, atol=1e-3)


def test_a_track_too_slow_for_the_process_speed_is_refused() -> None:
    x = np.linspace(-800.0, 800.0, 321)
    pos = np.c_[x, np.zeros_like(x), np.zeros_like(x)]
    ok, margin = _ratings(x)
    plan = plan_continuous(READINGS, ok, margin, pos, np.full(len(x), 3000.0), TRACK, 10.0)
    assert plan.track_mm is None and "top speed is 1000 mm/s" in plan.why
    hole = ok.copy()
    hole[:, 100] = False
    plan = plan_continuous(READINGS, hole, margin, pos, np.full(len(x), 100.0), TRACK, 10.0)
    assert plan.track_mm is None and plan.why == "pose 100 passes at no track position"
