"""Automatic least-squares B-spline fit (shared by the bspline and principal_curve fitters).

The control-point count grows (~1.5× per step) from degree + 1 until the weighted RMS
distance meets the tolerance or the data's noise floor, within a shortest knot span;
support points beyond ``outlier_sigma`` robust sigmas get zero weight.

Gaps (spacings over ``GAP_FACTOR`` × the median) are filled with points on their
chord before fitting: the approximation rule places knots by parameter quantiles, so
a few support points far apart beyond a dense stretch would leave control points
barely tied down, and the curve could swing millimetres off across the gap. A chord
is within 0.04 mm of a seam sagging to 2.6 m radius over a 30 mm gap, and the fillers
weigh ``FILLER_WEIGHT`` of a real point each: they tie down what the data leaves
loose and barely move a curve the data holds. They count in the fit only: tolerance,
outliers and the reported distances use the real points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gluekit_plugins.fitters import _bspline_core as core
from scipy.interpolate import BSpline

from gluekit.api import RunContext, StageError, arc_length_mm


@dataclass(frozen=True)
class AutoConfig:
    """Fit settings (mm): see ``BsplineParams`` for their meaning."""

    degree: int = 3
    tolerance: float = 0.02
    centripetal: bool = False
    corrections: int = 2
    min_span: float = 10.0
    max_ctrl: int = 200
    end_fit: float = 3.0
    outlier_sigma: float = 5.0
    max_curvature: float | None = None


GAP_FACTOR = 3.0
FILLER_WEIGHT = 0.05
MAX_FILLERS = 100  # per gap


def _bridged(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q (M, 3) with points on the chord of every gap, and the mask of the real ones."""
    step = np.linalg.norm(np.diff(q, axis=0), axis=1)
    moved = step[step > 1e-9]  # repeated points do not set the spacing
    if len(moved) < 3:
        return q, np.ones(len(q), bool)
    spacing = float(np.median(moved))
    fill = np.where(
        step > GAP_FACTOR * spacing, np.minimum(np.ceil(step / spacing) - 1, MAX_FILLERS), 0
    ).astype(int)
    if not fill.any():
        return q, np.ones(len(q), bool)
    parts, real = [q[:1]], [np.ones(1, bool)]
    for i in range(len(step)):
        if fill[i]:
            t = np.arange(1, fill[i] + 1)[:, None] / (fill[i] + 1)
            parts.append(q[i] + t * (q[i + 1] - q[i]))
            real.append(np.zeros(fill[i], bool))
        parts.append(q[i + 1 : i + 2])
        real.append(np.ones(1, bool))
    return np.concatenate(parts), np.concatenate(real)


def _end_point(q: np.ndarray, span: float) -> np.ndarray:
    """The first point of q moved onto a line fitted to the first ``span`` mm of q."""
    s = arc_length_mm(q)
    sel = q[: max(3, int(np.searchsorted(s, span, side="right")))]
    c = sel.mean(0)
    _, _, vt = np.linalg.svd(sel - c, full_matrices=False)
    return c + ((q[0] - c) @ vt[0]) * vt[0]


def _search(
    q: np.ndarray, cfg: AutoConfig, w: np.ndarray, target: float, real: np.ndarray
) -> core.Fit:
    """Fewest control points meeting ``target`` (RMS over the ``real`` points, mm),
    growing by ~1.5×; growth also stops when it no longer pays (RMS down by < 5 %: the
    rest is noise or outliers)."""
    length = float(np.sum(np.linalg.norm(np.diff(q, axis=0), axis=1)))
    p = cfg.degree
    n_real = int(np.count_nonzero(real))  # the fillers add no control points' worth
    n_max = int(min(cfg.max_ctrl, max(p + 1, n_real - 1)))
    n_max = max(min(n_max, p + 1 + int(length / cfg.min_span)), min(p + 1, n_real))
    n = min(p + 1, n_max)
    cent = cfg.centripetal
    prev: tuple[core.Fit, float] | None = None
    while True:
        fit = core.fit_fixed(q, p, n, cent, cfg.corrections, w)
        wr = w * real
        rms = float(np.sqrt(np.sum(wr * fit.dist**2) / max(np.sum(wr), 1e-12)))
        if prev is not None and rms > 0.95 * prev[1]:
            return prev[0]
        if rms <= target or n >= n_max:
            return fit
        prev = (fit, rms)
        n = min(n_max, max(n + 1, int(1.5 * n)))


def fit_auto(q: np.ndarray, cfg: AutoConfig, ctx: RunContext | None = None) -> core.Fit:
    """Fit ordered points q (M, 3) mm; returns the fit with distances of the raw points."""
    if len(q) < 2:
        raise StageError(f"bspline: need at least 2 support points, got {len(q)}")
    qf = q.copy()
    if cfg.end_fit > 0 and len(q) >= 6:
        qf[0] = _end_point(q, cfg.end_fit)
        qf[-1] = _end_point(q[::-1], cfg.end_fit)
    target = max(cfg.tolerance, 1.1 * core.noise_rms(q))
    qf, real = _bridged(qf)
    # each filler's gap: the real points before and after it
    k = np.arange(len(qf))
    before = np.maximum.accumulate(np.where(real, k, 0))
    after = np.minimum.accumulate(np.where(real, k, len(qf) - 1)[::-1])[::-1]
    w = np.where(real, 1.0, FILLER_WEIGHT)
    for _ in range(2):
        fit = _search(qf, cfg, w, target, real)
        sigma = 1.4826 * float(np.median(fit.dist[(w > 0) & real])) + 1e-6
        w = (fit.dist <= max(cfg.outlier_sigma * sigma, 3.0 * cfg.tolerance)).astype(float)
        w[0] = w[-1] = 1.0
        # a gap's fillers weigh nothing where either of its ends is an outlier
        w[~real] = (FILLER_WEIGHT * np.minimum(w[before], w[after]))[~real]
    fit = _search(qf, cfg, w, target, real)
    if cfg.max_curvature is not None:
        from gluekit_plugins.fitters._curvature import constrain_curvature

        fit = constrain_curvature(qf, fit, w, cfg.max_curvature, ctx)
    spl = BSpline(fit.knots, fit.ctrl, fit.degree)
    u = core.project(spl, q, fit.u[real])
    dist = np.linalg.norm(spl(u) - q, axis=1)
    w = w[real]
    if ctx is not None and np.any(w == 0):
        ctx.info(f"bspline: {int(np.sum(w == 0))} outlying support points ignored")
    return core.Fit(fit.knots, fit.ctrl, fit.degree, u, dist, w)
