"""Seam order and travel direction that keep the air moves short."""

from __future__ import annotations

import numpy as np


def _greedy(
    ends: list[tuple[np.ndarray, np.ndarray]], first: int, first_rev: bool
) -> tuple[list[tuple[int, bool]], float]:
    """Nearest-end tour starting with seam ``first``; returns (plan, total air mm)."""
    plan = [(first, first_rev)]
    here = ends[first][0 if first_rev else 1]
    left = set(range(len(ends))) - {first}
    total = 0.0
    while left:
        best = None
        for k in sorted(left):
            for rev in (False, True):
                start = ends[k][1 if rev else 0]
                d = float(np.linalg.norm(start - here))
                if best is None or d < best[0] - 1e-9:
                    best = (d, k, rev)
        d, k, rev = best  # type: ignore[misc]
        total += d
        plan.append((k, rev))
        here = ends[k][0 if rev else 1]
        left.discard(k)
    return plan, total


def plan_order(
    ends: list[tuple[np.ndarray, np.ndarray]], order: str
) -> list[tuple[int, bool, float]]:
    """Order the seams: (index, reversed, air distance from the previous seam's end, mm).

    ends : per seam, (start point, end point), (3,) mm each, in the scan frame.
    order : ``as_found`` keeps order and direction; ``shortest`` tries every
        seam and direction as the first one, completes each tour greedily by
        the nearest free seam end, and keeps the tour with the least air travel.
    """
    if order == "as_found":
        plan = [(k, False) for k in range(len(ends))]
    else:
        best: tuple[float, list[tuple[int, bool]]] | None = None
        for first in range(len(ends)):
            for rev in (False, True):
                cand, total = _greedy(ends, first, rev)
                if best is None or total < best[0] - 1e-9:
                    best = (total, cand)
        plan = best[1]  # type: ignore[index]
    out: list[tuple[int, bool, float]] = []
    prev_end = None
    for k, rev in plan:
        start = ends[k][1 if rev else 0]
        air = 0.0 if prev_end is None else float(np.linalg.norm(start - prev_end))
        out.append((k, rev, air))
        prev_end = ends[k][0 if rev else 1]
    return out
