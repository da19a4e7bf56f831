"""Coordinated motion on a linear track: the track reading as a function of arc length.

With ``motion: continuous`` (a coordinated track) the controller moves track and
arm as one chain, so a seam need not be cut into stretches: the track follows
the gun. ``plan_continuous`` chooses the reading e (mm, as the controller reads
the axis) at every pose of one path from the reach check's ratings of each pose
with the track standing at each of K candidate readings (``TrackSpec.plan_step_mm``
apart):

1. the allowed readings of each pose: those where the reach passes with every
   joint ``roomy_deg`` inside its limits, where such a reading exists at every
   pose, else those where the reach passes;
2. a single refused reading between two allowed ones counts as allowed (a rating
   artefact: each rating tracks the whole path at one reading, and may stay lost);
   one connected band of them per pose, chosen by dynamic programming for the
   least track travel (where a pose's allowed readings split in two, the plan
   keeps to one side), shrunk by up to half a step on each side away from where
   the ratings stop;
3. the track curve: the shortest curve e(s) through the bands (the "taut
   string", s the TCP's path length) — continuous, piecewise linear, monotone
   where the bands are, flat where the track may stand. It minimises every
   convex function of the slope de/ds at once: the least track travel, the least
   Σ (Δe)²/Δs, and the least top slope of any curve within the bands;
4. the track's speed, |de/ds| × the programmed TCP speed, must stay within
   ``max_speed_mm_s``: else no curve in the bands is fast enough and the plan
   says so (``ContinuousPlan.why``).

The reach check then verifies every pose with the reading it gets here
(``gluekit_plugins.checks._rail``): the ratings are on a grid, the check is not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gluekit.types import FloatArray, TrackSpec

#: Shortest TCP move (mm) counted between two poses; shorter moves tie the readings.
_MIN_STEP_MM = 0.01


@dataclass(frozen=True)
class ContinuousPlan:
    """The track readings of one path, or why there are none.

    track_mm : (M,) reading at each pose (mm), None when no plan exists.
    max_speed_mm_s : the track's fastest move along the path at the programmed speed.
    why : the reason there is no plan ("" with one).
    """

    track_mm: FloatArray | None
    max_speed_mm_s: float = 0.0
    why: str = ""


def track_speed_mm_s(
    positions_mm: FloatArray, track_mm: FloatArray, speed_mm_s: FloatArray | None
) -> FloatArray:
    """(M,) the track's speed (mm/s) on the move arriving at each pose (0 at pose 0).

    The move arriving at pose i takes ``|Δp| / speed_mm_s[i]`` seconds (the
    programmed TCP speed, world frame, as the joint-speed test counts it); a
    move without TCP travel (< 0.01 mm) or speed during which the track moves
    counts as infinitely fast.
    """
    out = np.zeros(len(track_mm))
    if len(track_mm) < 2:
        return out
    de = np.abs(np.diff(np.asarray(track_mm, dtype=float)))
    dist = np.linalg.norm(np.diff(np.asarray(positions_mm, dtype=float), axis=0), axis=1)
    v = np.zeros(len(dist)) if speed_mm_s is None else np.asarray(speed_mm_s, dtype=float)[1:]
    moving = (dist > _MIN_STEP_MM) & (v > 0)
    rate = np.where(moving, de * v / np.where(moving, dist, 1.0), np.where(de > 1e-9, np.inf, 0.0))
    out[1:] = rate
    return out


def plan_continuous(
    readings_mm: FloatArray,
    passes: NDArray[np.bool_],
    margin_deg: FloatArray,
    positions_mm: FloatArray,
    speed_mm_s: FloatArray | None,
    track: TrackSpec,
    roomy_deg: float,
) -> ContinuousPlan:
    """The track reading at each of the M poses of one path (see the module).

    ``readings_mm`` (K,) the candidate readings, ascending; ``passes`` (K, M) and
    ``margin_deg`` (K, M) the reach's verdict and smallest joint margin (deg) at
    each pose with the track at each reading; ``positions_mm`` (M, 3) the TCP
    positions (world), ``speed_mm_s`` (M,) the programmed TCP speed.
    """
    r = np.asarray(readings_mm, dtype=float)
    ok = np.asarray(passes, dtype=bool)
    roomy = ok & (np.asarray(margin_deg, dtype=float) >= roomy_deg)
    allowed = _bridged(roomy if roomy.any(axis=0).all() else ok)
    if not allowed.any(axis=0).all():
        bad = int(np.argmin(allowed.any(axis=0)))
        return ContinuousPlan(None, why=f"pose {bad} passes at no track position")
    lo, hi = _bands(r, allowed, _least_travel(r, allowed), track.plan_step_mm)
    e = _taut(lo, hi, positions_mm)
    speed = track_speed_mm_s(positions_mm, e, speed_mm_s)
    top = float(speed.max()) if len(speed) else 0.0
    if top > track.max_speed_mm_s * (1.0 + 1e-6):
        why = (
            f"the track would move at {top:.0f} mm/s (its top speed is "
            f"{track.max_speed_mm_s:g} mm/s) at the programmed TCP speed"
        )
        return ContinuousPlan(None, top, why)
    return ContinuousPlan(e, top)


def _bridged(allowed: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``allowed`` (K, M) with a single refused reading between two allowed ones allowed.

    The ratings track the whole path with the track standing at each reading; a
    tracking that starts where the path is out of reach may stay lost where it is not
    (one bad row among good neighbours). The gap is bridged here; the check verifies.
    """
    out = allowed.copy()
    out[1:-1] |= allowed[:-2] & allowed[2:]
    return out


def _least_travel(r: FloatArray, allowed: NDArray[np.bool_]) -> NDArray[np.int64]:
    """(M,) one allowed reading index per pose with the least total travel Σ|Δe| (Viterbi)."""
    k, m = allowed.shape
    jump = np.abs(r[:, None] - r[None, :])  # [from, to]
    cost = np.where(allowed[:, 0], 0.0, np.inf)
    back = np.zeros((m, k), dtype=np.int64)
    for i in range(1, m):
        total = cost[:, None] + jump
        back[i] = np.argmin(total, axis=0)
        cost = np.where(allowed[:, i], total[back[i], np.arange(k)], np.inf)
    out = np.zeros(m, dtype=np.int64)
    out[-1] = int(np.argmin(cost))
    for i in range(m - 1, 0, -1):
        out[i - 1] = back[i, out[i]]
    return out


def _bands(
    r: FloatArray, allowed: NDArray[np.bool_], pick: NDArray[np.int64], step_mm: float
) -> tuple[FloatArray, FloatArray]:
    """(M,) lower and upper reading (mm) of the run of allowed readings around each pick,
    shrunk by min(half a step, a quarter of the run) on each side."""
    m = allowed.shape[1]
    lo, hi = np.empty(m), np.empty(m)
    for i in range(m):
        col, a = allowed[:, i], int(pick[i])
        b = a
        while a > 0 and col[a - 1]:
            a -= 1
        while b < len(col) - 1 and col[b + 1]:
            b += 1
        lo[i], hi[i] = r[a], r[b]
    shrink = np.minimum(0.5 * step_mm, 0.25 * (hi - lo))
    return lo + shrink, hi - shrink


def _taut(lo: FloatArray, hi: FloatArray, positions_mm: FloatArray) -> FloatArray:
    """The shortest curve e (M,) within [lo, hi] over the TCP's path length (the taut string).

    String pulling through the bands (``_pull``) between end readings that are free
    within the first and last band: each end is moved to where the string's next
    bend (or the other end) is, within its band, until it stays put.
    """
    ds = np.linalg.norm(np.diff(np.asarray(positions_mm, dtype=float), axis=0), axis=1)
    x = np.r_[0.0, np.cumsum(np.maximum(ds, _MIN_STEP_MM))]
    if len(x) == 1:
        return 0.5 * (lo + hi)
    y0, yn = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[-1] + hi[-1])
    for _ in range(50):
        y0_new = float(np.clip(_pull(x, lo, hi, y0, yn)[1][1], lo[0], hi[0]))
        yn_new = float(np.clip(_pull(x, lo, hi, y0_new, yn)[1][-2], lo[-1], hi[-1]))
        done = abs(y0_new - y0) < 1e-9 and abs(yn_new - yn) < 1e-9
        y0, yn = y0_new, yn_new
        if done:
            break
    at, y = _pull(x, lo, hi, y0, yn)
    return np.clip(np.interp(x, x[at], y), lo, hi)


def _pull(
    x: FloatArray, lo: FloatArray, hi: FloatArray, y0: float, yn: float
) -> tuple[NDArray[np.int64], FloatArray]:
    """The shortest polyline from (x[0], y0) to (x[-1], yn) within lo ≤ y ≤ hi at every x:
    its bends (indices into x, values). From each bend, the slopes to the later bands'
    limits narrow a window; where it closes the string bends at the limit that closed it."""
    n, at, ys = len(x), [0], [y0]
    a, ya = 0, y0
    while a < n - 1:
        j = np.arange(a + 1, n)
        dx = x[j] - x[a]
        low, up = (lo[j] - ya) / dx, (hi[j] - ya) / dx
        low[-1] = up[-1] = (yn - ya) / dx[-1]
        most_low, least_up = np.maximum.accumulate(low), np.minimum.accumulate(up)
        cross = np.flatnonzero(most_low > least_up + 1e-12)
        if cross.size == 0:
            at.append(n - 1)
            ys.append(yn)
            break
        k = int(cross[0])  # >= 1: a band's own limits never cross
        if low[k] > least_up[k - 1] + 1e-12:  # bend under the tightest upper limit so far
            b = k - 1 - int(np.argmin(up[:k][::-1]))
            a, ya = int(j[b]), float(hi[j[b]])
        else:  # bend over the tightest lower limit so far
            b = k - 1 - int(np.argmax(low[:k][::-1]))
            a, ya = int(j[b]), float(lo[j[b]])
        at.append(a)
        ys.append(ya)
    return np.asarray(at, dtype=np.int64), np.asarray(ys)
