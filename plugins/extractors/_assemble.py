"""Turn valid stations of one chain into SeamPoints parts: bridge short gaps, split long ones."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Arr = NDArray[np.float64]


@dataclass(frozen=True)
class Part:
    """Consecutive stations of one chain. index : (M,) station indices; gaps : (G, 2)
    bridged arc-length intervals (mm from the part's first point)."""

    index: NDArray[np.int64]
    gaps: Arr
    gap_before_mm: float


def split_parts(
    points: Arr, index: NDArray[np.int64], min_gap: float, max_gap: float
) -> list[Part]:
    """Split ordered station points (M, 3) where consecutive spacing exceeds ``max_gap``.

    Spacings above ``min_gap`` but within ``max_gap`` are bridged and recorded.
    """
    if len(index) == 0:
        return []
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cuts = np.flatnonzero(step > max_gap)
    bounds = np.r_[0, cuts + 1, len(index)]
    parts = []
    for k in range(len(bounds) - 1):
        lo, hi = bounds[k], bounds[k + 1]
        seg = step[lo : hi - 1]
        s = np.r_[0.0, np.cumsum(seg)]
        g = np.flatnonzero(seg > min_gap)
        gaps = np.c_[s[g], s[g + 1]] if len(g) else np.zeros((0, 2))
        before = float(step[lo - 1]) if lo > 0 else 0.0
        parts.append(Part(index[lo:hi], gaps, before))
    return parts


def running_median(x: Arr, half: int, skip_nan: bool = False) -> Arr:
    """Median of x over a window of ±half samples. Edges use the end sample repeated,
    or with ``skip_nan`` only the samples there are, NaNs ignored (NaN where a window
    holds none)."""
    n = len(x)
    if n == 0:
        return x
    if not skip_nan:
        pad = np.pad(x, half, mode="edge")
        return np.median(np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1), axis=1)[:n]
    pad = np.pad(x.astype(float), half, constant_values=np.nan)
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1)
    ok = np.isfinite(win).any(1)
    out = np.full(n, np.nan)
    out[ok] = np.nanmedian(win[ok], axis=1)
    return out
