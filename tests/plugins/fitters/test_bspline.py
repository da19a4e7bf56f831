"""The B-spline fitter against geomdl (oracle) and known answers."""

from __future__ import annotations

import numpy as np
import pytest
from geomdl import fitting
from gluekit_plugins.fitters import _bspline_core as core
from gluekit_plugins.fitters._bspline_auto import AutoConfig, fit_auto
from gluekit_plugins.fitters._curvature import curvature
from gluekit_plugins.fitters.bspline import plugin

from gluekit.api import RunContext, SeamPoints


def _curve(n: int, noise: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 1, n))
    t[0], t[-1] = 0.0, 1.0
    q = np.c_[400 * t, 15 * np.sin(2.5 * t), 4 * t**2 - 3 * t**3]
    return q + rng.normal(0, noise, q.shape)


@pytest.mark.parametrize("centripetal", [False, True])
@pytest.mark.parametrize("n_ctrl", [4, 7, 12])
@pytest.mark.parametrize("degree", [2, 3])
def test_matches_geomdl_approximate_curve(centripetal, n_ctrl, degree):
    q = _curve(80, 0.02)
    ref = fitting.approximate_curve(
        q.tolist(), degree, ctrlpts_size=n_ctrl, centripetal=centripetal
    )
    u = core.chord_params(q, centripetal)
    knots = core.approx_knots(u, n_ctrl, degree)
    ctrl = core.lsq_fixed_ends(q, u, knots, degree)
    np.testing.assert_allclose(knots, ref.knotvector, atol=1e-12)
    np.testing.assert_allclose(ctrl, np.array(ref.ctrlpts), atol=1e-7)


def test_end_points_fixed_and_tolerance_met():
    q = _curve(300, 0.0)
    fit = fit_auto(q, AutoConfig(tolerance=0.005, end_fit=0.0, min_span=5.0))
    np.testing.assert_allclose(fit.ctrl[0], q[0], atol=1e-12)
    np.testing.assert_allclose(fit.ctrl[-1], q[-1], atol=1e-12)
    assert np.sqrt(np.mean(fit.dist**2)) <= 0.005
    coarse = fit_auto(q, AutoConfig(tolerance=0.5, end_fit=0.0, min_span=5.0))
    assert len(coarse.ctrl) < len(fit.ctrl)


def test_noise_floor_stops_growth_and_averages_noise():
    clean = _curve(400, 0.0, seed=1)
    noisy = clean + np.random.default_rng(2).normal(0, 0.02, clean.shape)
    fit = fit_auto(noisy, AutoConfig(tolerance=0.001))
    assert len(fit.ctrl) <= 12  # does not chase the noise down to 1 µm
    dense = core.BSpline(fit.knots, fit.ctrl, fit.degree)(np.linspace(0, 1, 100_000))
    from scipy.spatial import cKDTree

    err, _ = cKDTree(dense).query(clean)
    assert np.sqrt(np.mean(err**2)) < 0.012  # well below the 0.035 mm noise RMS


def test_outlier_is_ignored():
    q = _curve(200, 0.005)
    q[100] += [0.0, 0.0, 1.5]
    fit = fit_auto(q, AutoConfig(tolerance=0.01))
    assert fit.weights[100] == 0.0
    assert np.sort(fit.dist)[-2] < 0.05


def test_curvature_bound_enforced():
    th = np.linspace(0, np.pi / 2, 150)
    q = np.c_[40 * np.cos(th), 40 * np.sin(th), np.zeros_like(th)]
    fit = fit_auto(q, AutoConfig(tolerance=0.01, max_curvature=0.02))
    k = curvature(fit.knots, fit.ctrl, fit.degree, np.linspace(0, 1, 400))
    assert k.max() <= 0.02 * 1.02
    free = fit_auto(q, AutoConfig(tolerance=0.01))
    assert curvature(free.knots, free.ctrl, 3, np.linspace(0.1, 0.9, 200)).min() > 0.0245


def test_plugin_fills_stats_and_carries_labels():
    q = _curve(300, 0.01)
    n = np.tile([0.0, 0.0, 1.0], (len(q), 1))
    w = np.tile([0.0, -1.0, 0.0], (len(q), 1))
    seam = SeamPoints(
        "s03-left-step", "step", q, n, w, stringer="s03", side="left", gaps_mm=[[100.0, 120.0]]
    )
    c = plugin.run(seam, plugin.params(), RunContext())
    assert (c.seam_id, c.kind, c.stringer, c.side) == ("s03-left-step", "step", "s03", "left")
    assert c.fit.gaps_bridged == 1 and 0.9 < c.fit.coverage < 1.0
    assert 0.005 < c.fit.rms_mm < 0.03 and c.fit.max_mm < 0.08
    sn, wn = c.normals_at(np.linspace(0, 1, 20))
    np.testing.assert_allclose(sn, np.tile([0, 0, 1.0], (20, 1)), atol=1e-9)
    np.testing.assert_allclose(wn, np.tile([0, -1.0, 0], (20, 1)), atol=1e-9)


def test_no_swing_across_gaps_between_a_dense_stretch_and_lone_points():
    # one seam part as the corner extractor left it (edge-located, ~0.04 mm noise; mm,
    # along its line): one point 23 mm before a dense 18 mm run, two 18 mm after it.
    # Its B-spline once swung 7 mm off the line across the gaps.
    pts = np.array(
        [
            [-33.396, 0.038, 0.001], [-10.031, 0.064, 0.024], [-9.498, -0.011, -0.08],
            [-8.964, 0.004, -0.055], [-8.538, 0.072, 0.051], [-7.364, 0.035, 0.009],
            [-5.231, 0.023, 0.015], [-3.513, 0.002, 0.004], [-2.328, -0.011, -0.003],
            [-1.142, -0.029, -0.017], [-0.565, -0.021, 0.0], [1.702, -0.039, -0.002],
            [3.683, -0.035, 0.025], [6.502, -0.052, 0.029], [7.391, -0.08, -0.002],
            [7.746, -0.075, 0.01], [8.315, -0.069, 0.024], [26.615, 0.108, 0.003],
            [28.615, 0.076, -0.036],
        ]
    )  # fmt: skip
    up, side = np.tile([0.0, 0.0, 1.0], (len(pts), 1)), np.tile([0.0, -1.0, 0.0], (len(pts), 1))
    seam = SeamPoints("s", "step", pts, up, side, ordered=True)
    s = plugin.run(seam, plugin.params(), RunContext()).sample(0.5)[2]
    assert np.abs(s[:, 1:]).max() < 0.15


def test_gap_fillers_bounded_when_points_repeat():
    # repeated support points (zero steps) must not set the gap spacing: with them a
    # 10 mm gap once asked for 20 million filler points
    from gluekit_plugins.fitters._bspline_auto import MAX_FILLERS, _bridged

    x = np.r_[np.zeros(10), np.arange(1.0, 21.0), 30.0]
    q = np.c_[x, np.zeros_like(x), np.zeros_like(x)]
    bridged, real = _bridged(q)
    assert real.sum() == len(q)
    assert len(bridged) - len(q) == 9  # the 10 mm gap at 1 mm spacing
    assert len(_bridged(np.r_[q, [[1e4, 0.0, 0.0]]])[0]) <= len(q) + 1 + 9 + MAX_FILLERS
