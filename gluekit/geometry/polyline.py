"""Polylines (N, 3), mm: cumulative arc length and even resampling.

One home for the two steps that seams, design seams, scan paths and simulated corners all
take; the frame is whatever the points are in (the functions do not care).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: not ``gluekit.types.FloatArray``: ``types`` imports this module (``Curve.arc_length_table``)
_Floats = NDArray[np.float64]


def arc_length_mm(points: _Floats) -> _Floats:
    """(N,) cumulative arc length of the polyline ``points`` (N, 3), mm; the first is 0."""
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]


def resample_even(points: _Floats, step_mm: float) -> _Floats:
    """Points (M, 3) equally spaced at most ``step_mm`` apart along ``points``, ends kept, M ≥ 2.

    The polyline's own vertices between the stations are dropped (a chord error of about
    step²/8R on a curve of radius R): for searches and paths, not for distances.
    """
    s = arc_length_mm(points)
    t = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / step_mm)) + 1))
    return np.column_stack([np.interp(t, s, points[:, k]) for k in range(points.shape[1])])
