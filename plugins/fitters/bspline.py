"""B-spline fitter: least squares with fixed end points, automatic control-point count.

The NURBS Book §9.4.1 (the seed paper's Eqs. 13–18): chord-length or centripetal
parameters, knots by the approximation rule (Eqs. 9.68–9.69), parameter correction by
point projection. The control-point count grows until the RMS distance of the support
points meets ``tolerance_mm`` or reaches the noise floor of the data (estimated from
second differences), so the curve never chases the scan noise. Outlying support
points (> 5 robust σ) get zero weight. With ``max_curvature_1_mm`` the control points
are re-solved with casadi/IPOPT under a curvature bound the robot can follow.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from gluekit_plugins.fitters._bspline_auto import AutoConfig, fit_auto
from gluekit_plugins.fitters._curve_out import build_curve, order_points
from pydantic import Field

from gluekit.api import Curve, Params, Plugin, RunContext, SeamPoints


class BsplineParams(Params):
    degree: int = Field(3, ge=1, le=5, description="Degree of the B-spline.")
    tolerance_mm: float = Field(
        0.02,
        gt=0.0,
        le=10.0,
        description="Target RMS distance of the support points from the curve.",
    )
    parametrisation: Literal["chord", "centripetal"] = Field(
        "chord", description="Data parameters: chord length (Eq. 9.5) or centripetal (Eq. 9.6)."
    )
    corrections: int = Field(
        2, ge=0, le=20, description="Parameter-correction passes (project the points, refit)."
    )
    min_span_mm: float = Field(
        10.0,
        gt=0.0,
        le=1000.0,
        description="Shortest knot span along the seam (limits the control-point count).",
    )
    max_control_points: int = Field(
        200, ge=2, le=5000, description="Upper bound on the control-point count."
    )
    end_fit_mm: float = Field(
        3.0,
        ge=0.0,
        le=50.0,
        description="Fixed end points from a line fitted over this length at each end (0: raw).",
    )
    outlier_sigma: float = Field(
        5.0,
        ge=2.0,
        le=100.0,
        description="Support points farther than this many robust sigmas get zero weight.",
    )
    max_curvature_1_mm: float | None = Field(
        None,
        gt=0.0,
        description="Optional curvature bound (1/mm), enforced with casadi at dense samples.",
    )


def config(params: BsplineParams) -> AutoConfig:
    """The fitter settings of a parameter set."""
    return AutoConfig(
        degree=params.degree,
        tolerance=params.tolerance_mm,
        centripetal=params.parametrisation == "centripetal",
        corrections=params.corrections,
        min_span=params.min_span_mm,
        max_ctrl=params.max_control_points,
        end_fit=params.end_fit_mm,
        outlier_sigma=params.outlier_sigma,
        max_curvature=params.max_curvature_1_mm,
    )


def run(seam: SeamPoints, params: BsplineParams, ctx: RunContext) -> Curve:
    """Fit one seam (scan frame, mm); unordered points are ordered by principal axis."""
    order = np.arange(len(seam.points))
    if not seam.ordered:
        ctx.warn(f"bspline: seam {seam.id} is unordered; ordering along its principal axis")
        order = order_points(seam)
    fit = fit_auto(seam.points[order], config(params), ctx)
    return build_curve(seam, fit.degree, fit.knots, fit.ctrl, fit.u, fit.dist, order)


plugin = Plugin(
    kind="fitter",
    name="bspline",
    summary="Least-squares B-spline, fixed ends, automatic control points (NURBS Book 9.4.1).",
    params=BsplineParams,
    run=run,
    example={"tolerance_mm": 0.02, "degree": 3},
)
