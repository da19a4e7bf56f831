"""The principal-curve fitter orders an unordered, shuffled point band."""

from __future__ import annotations

import numpy as np
from gluekit_plugins.fitters.principal_curve import plugin
from scipy.spatial import cKDTree

from gluekit.api import RunContext, SeamPoints


def _band(seed: int, sigma: float):
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 1, 500)  # shuffled: no order in the input

    def curve(s):
        return np.c_[250 * s, 12 * np.sin(2 * s), 2 * s**2]

    x = curve(t) + rng.normal(0, sigma, (len(t), 3))
    n = np.tile([0.0, 0.0, 1.0], (len(t), 1))
    w = np.tile([-1.0, 0.0, 0.0], (len(t), 1))
    return SeamPoints("s00-left-step", "step", x, n, w, ordered=False), curve(
        np.linspace(0, 1, 5000)
    )


def test_orders_a_shuffled_band():
    seam, truth = _band(0, 0.15)
    c = plugin.run(seam, plugin.params(), RunContext())
    assert c.degree == 1
    _, _, pts = c.sample(1.0)
    dist, idx = cKDTree(truth).query(pts)
    assert np.all(np.diff(idx) >= 0) or np.all(np.diff(idx) <= 0)  # ordered along the band
    assert dist.max() < 0.35 and np.sqrt(np.mean(dist**2)) < 0.12
    assert abs(c.length_mm - 250.8) < 8.0  # spans the band (ends lose ~σ-scale)
    assert 0.15 < c.fit.rms_mm < 0.35


def test_then_bspline_gives_smooth_curve():
    seam, truth = _band(1, 0.15)
    c = plugin.run(seam, plugin.params(then_bspline=True), RunContext())
    assert c.degree == 3
    _, _, pts = c.sample(1.0)
    dist, idx = cKDTree(truth).query(pts)
    assert np.all(np.diff(idx) >= 0) or np.all(np.diff(idx) <= 0)
    assert dist.max() < 0.25
