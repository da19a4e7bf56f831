"""Principal-curve fitter: the seed paper's polygonal principal curve (Kégl-style) for
unordered seam points; returns the ordered polyline (degree-1 Curve), or a least-squares
B-spline through the points ordered by their projection on it (``then_bspline``)."""

from __future__ import annotations

import numpy as np
from gluekit_plugins.fitters._bspline_auto import AutoConfig, fit_auto
from gluekit_plugins.fitters._curve_out import build_curve
from gluekit_plugins.fitters._polyline import PolyConfig, principal_curve, project
from pydantic import Field

from gluekit.api import (
    Curve,
    Params,
    Plugin,
    RunContext,
    SeamPoints,
    StageError,
    arc_length_mm,
)


class PrincipalCurveParams(Params):
    penalty: float = Field(0.13, ge=0.0, le=10.0, description="Kégl's angle-penalty factor λ'.")
    beta: float = Field(0.3, gt=0.0, le=10.0, description="Kégl's stopping-rule factor β.")
    max_vertices: int = Field(40, ge=2, le=1000, description="Vertex budget of the polygonal line.")
    min_segment_mm: float = Field(
        5.0, gt=0.0, le=1000.0, description="Segments shorter than twice this are not split."
    )
    inner_iterations: int = Field(
        2, ge=1, le=20, description="Projection/optimisation rounds per vertex count."
    )
    then_bspline: bool = Field(
        False, description="Refit the ordered points as a least-squares B-spline."
    )
    tolerance_mm: float = Field(
        0.05, gt=0.0, le=10.0, description="RMS target of the B-spline refit."
    )


def _knots_deg1(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Clamped degree-1 knots (k+2,) and vertex parameters (k,) by chord length."""
    s = arc_length_mm(v)
    u = s / s[-1]
    return np.r_[0.0, u, 1.0], u


def run(seam: SeamPoints, params: PrincipalCurveParams, ctx: RunContext) -> Curve:
    """Fit one (unordered) seam, scan frame, mm."""
    x = seam.points
    if len(x) < 3:
        raise StageError(f"principal_curve: seam {seam.id} has {len(x)} points; need 3")
    cfg = PolyConfig(
        params.penalty,
        params.beta,
        params.max_vertices,
        params.min_segment_mm,
        params.inner_iterations,
    )
    v = principal_curve(x, cfg)
    knots, uv = _knots_deg1(v)
    j, gam, dist = project(x, v)
    u = uv[j] + np.clip(gam, 0.0, 1.0) * (uv[j + 1] - uv[j])
    order = np.argsort(u, kind="stable")
    if not params.then_bspline:
        return build_curve(seam, 1, knots, v, u[order], dist[order], order)
    fit = fit_auto(x[order], AutoConfig(tolerance=params.tolerance_mm), ctx)
    return build_curve(seam, fit.degree, fit.knots, fit.ctrl, fit.u, fit.dist, order)


plugin = Plugin(
    kind="fitter",
    name="principal_curve",
    summary="Kégl polygonal principal curve for unordered points (the seed paper's method).",
    params=PrincipalCurveParams,
    run=run,
    example={"penalty": 0.13, "then_bspline": False},
    needs=("casadi",),
)
