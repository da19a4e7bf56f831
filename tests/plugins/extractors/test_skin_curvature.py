"""The skin model's normal curvature (``SkinModel.curvature_along``) on known surfaces."""

from __future__ import annotations

import numpy as np
from gluekit_plugins.extractors._skin import SkinModel


def cylinder_model(radius_mm: float, tilt_rad: float) -> SkinModel:
    """A cylinder of hoop radius ``radius_mm`` along u, bulging into the air (n), on a
    2 mm grid over a principal plane tilted by ``tilt_rad`` about u (the model's axes)."""
    c, s = np.cos(tilt_rad), np.sin(tilt_rad)
    axes = np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])
    gu, gv = np.arange(-200.0, 201.0, 2.0), np.arange(-300.0, 301.0, 2.0)
    height = np.sqrt(radius_mm**2 - (gv + 400.0) ** 2) - radius_mm  # off the crown: slope
    return SkinModel(np.zeros(3), axes, gu, gv, np.broadcast_to(height, (len(gu), len(gv))).copy())


def test_curvature_across_and_along_a_cylinder() -> None:
    radius = 1200.0
    model = cylinder_model(radius, 0.3)
    rng = np.random.default_rng(5)
    uv = np.column_stack([rng.uniform(-150, 150, 40), rng.uniform(-250, 250, 40)])
    v = uv[:, 1] + 400.0
    # the unit tangent across (in the u = const plane, along the surface), scan frame
    slope = -v / np.sqrt(radius**2 - v**2)
    across = np.outer(np.ones(40), model.axes[1]) + slope[:, None] * model.axes[2]
    across /= np.linalg.norm(across, axis=1, keepdims=True)
    along = np.outer(np.ones(40), model.axes[0])
    # bending away from the air (a bulge seen from outside): κ = -1/R across, 0 along
    assert np.allclose(model.curvature_along(uv, across), -1.0 / radius, rtol=2e-3)
    assert np.allclose(model.curvature_along(uv, -across), -1.0 / radius, rtol=2e-3)
    assert np.allclose(model.curvature_along(uv, along), 0.0, atol=1e-9)
