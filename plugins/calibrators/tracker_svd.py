"""``robot_from_tracker`` from corresponding points by SVD (paper §2.2, Eq. 6–12).

Inputs::

    points_in_tracker   (N, 3) e.g. nozzle end-face centres fitted in the scans, mm
    points_in_robot     (N, 3) the same points in the robot frame (TCP positions), mm

Outputs::

    robot_from_tracker  4×4, mm
    residuals_mm        (N,) |robot_from_tracker·q_i − p_i| for every input point
    rms_mm              rms of residuals_mm over the points used
    used                (N,) bool, the points the final solution rests on
    outliers            list of indices flagged (and, with drop_outliers, left out)
    loo_residuals_mm    (N,) residual of each point against the fit without it
    spread_mm           rms distance of the tracker points from their best-fit line
    warnings            list of text

Method: centroids, cross-covariance H, SVD, R = V diag(1, 1, det(VUᵀ)) Uᵀ (the
determinant fix against a reflection), T = μ_robot − R μ_tracker. Outliers: each
point is predicted by the fit of the others (leave-one-out); the worst is flagged
when its residual exceeds both ``outlier_mm`` and ``outlier_factor`` × the median
residual of the others (fitted without it), then the test repeats on the rest while
at least 4 points remain.

Refused (``StageError``): fewer than 3 points, or points (nearly) on one line —
the rotation about that line is then undetermined.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from gluekit.api import Params, Plugin, RunContext, StageError, apply_transform

from ._geometry import line_spread_mm, rigid_from_correspondences


class TrackerSvdParams(Params):
    """Parameters of the tracker→robot SVD fit."""

    min_spread_mm: float = Field(
        5.0, gt=0, description="Refuse points closer than this (rms) to one straight line."
    )
    warn_spread_mm: float = Field(
        100.0, gt=0, description="Warn when the points span less than this off their line."
    )
    outlier_mm: float = Field(
        0.2, gt=0, description="A point is an outlier only if its residual is above this."
    )
    outlier_factor: float = Field(
        5.0, gt=1, description="...and above this many times the others' median residual."
    )
    drop_outliers: bool = Field(True, description="Solve again without the flagged points.")


def _as_points(value: Any, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise StageError(f"tracker_svd: {name} must be (N, 3), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise StageError(f"tracker_svd: {name} has non-finite values")
    return arr


def _check_geometry(q: np.ndarray, p: np.ndarray, params: TrackerSvdParams) -> float:
    if len(q) != len(p):
        raise StageError(
            f"tracker_svd: {len(q)} tracker points but {len(p)} robot points; they must pair up"
        )
    if len(q) < 3:
        raise StageError(f"tracker_svd: {len(q)} point pairs given, at least 3 are needed")
    spread = min(line_spread_mm(q), line_spread_mm(p))
    if spread < params.min_spread_mm:
        raise StageError(
            f"tracker_svd: the points are collinear (rms {spread:.3f} mm off one line, need "
            f"≥ {params.min_spread_mm} mm); the rotation about that line is undetermined — "
            "add poses off the line"
        )
    return spread


def _loo(q: np.ndarray, p: np.ndarray, used: np.ndarray, min_spread: float) -> np.ndarray:
    """Leave-one-out residual of each used point (nan where the rest is degenerate)."""
    out = np.full(len(q), np.nan)
    idx = np.flatnonzero(used)
    for i in idx:
        rest = idx[idx != i]
        if len(rest) < 3 or line_spread_mm(q[rest]) < min_spread:
            continue
        t = rigid_from_correspondences(q[rest], p[rest])
        out[i] = np.linalg.norm(apply_transform(t, q[i : i + 1])[0] - p[i])
    return out


def _worst(q: np.ndarray, p: np.ndarray, used: np.ndarray, params: TrackerSvdParams) -> int | None:
    """The used point that is an outlier (largest leave-one-out residual), or None.

    The scale it is judged by is the median residual of the other points under the
    fit without it, so that the outlier does not inflate its own yardstick.
    """
    cur = _loo(q, p, used, params.min_spread_mm)
    if np.all(np.isnan(cur)):
        return None
    worst = int(np.nanargmax(cur))
    rest = used.copy()
    rest[worst] = False
    fit = rigid_from_correspondences(q[rest], p[rest])
    scale = float(np.median(np.linalg.norm(apply_transform(fit, q[rest]) - p[rest], axis=1)))
    return worst if cur[worst] > max(params.outlier_mm, params.outlier_factor * scale) else None


def run(inputs: dict[str, Any], params: TrackerSvdParams, ctx: RunContext) -> dict[str, Any]:
    """Fit ``robot_from_tracker``; see the module docstring for keys."""
    q = _as_points(inputs.get("points_in_tracker"), "points_in_tracker")
    p = _as_points(inputs.get("points_in_robot"), "points_in_robot")
    spread = _check_geometry(q, p, params)
    used = np.ones(len(q), bool)
    outliers: list[int] = []
    loo = _loo(q, p, used, params.min_spread_mm)
    while used.sum() >= 4:
        worst = _worst(q, p, used, params)
        if worst is None:
            break
        outliers.append(worst)
        if not params.drop_outliers:
            break
        used[worst] = False
    robot_from_tracker = rigid_from_correspondences(q[used], p[used])
    res = np.linalg.norm(apply_transform(robot_from_tracker, q) - p, axis=1)
    warnings = [
        f"tracker_svd: point {i} is an outlier ({res[i]:.3f} mm off; leave-one-out "
        f"{loo[i]:.3f} mm){', left out' if params.drop_outliers else ''}"
        for i in outliers
    ]
    if spread < params.warn_spread_mm:
        warnings.append(
            f"tracker_svd: points span only {spread:.1f} mm off a line; the rotation is weak"
        )
    for w in warnings:
        ctx.warn(w)
    return {
        "robot_from_tracker": robot_from_tracker,
        "residuals_mm": res,
        "rms_mm": float(np.sqrt(np.mean(res[used] ** 2))),
        "used": used,
        "outliers": outliers,
        "loo_residuals_mm": loo,
        "spread_mm": spread,
        "warnings": warnings,
    }


plugin = Plugin(
    kind="calibrator",
    name="tracker_svd",
    summary="robot_from_tracker from point pairs by SVD with determinant fix (paper Eq. 6-12).",
    params=TrackerSvdParams,
    run=run,
    example={"outlier_mm": 0.2, "drop_outliers": True},
)
