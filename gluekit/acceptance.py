"""Per-seam acceptance: the recipe's tolerances every seam must meet before release.

A seam is accepted when it meets every criterion of the recipe's ``acceptance:``
section (``SeamAcceptance``); a scan is released only when every seam is accepted
and every check passed. Each criterion is measured on the fitted curve (scan frame,
mm), its support and the filtered cloud:

coverage
    Fraction of the seam's length backed by scan points (``Curve.fit.coverage``).
unsupported
    The longest stretch the fit bridged without data: bridged gaps closer than
    ``GAP_MERGE_MM`` count as one stretch (a run of short gaps is one long hole).
end shortfall
    How far the stringer's wall goes on in the scan beyond each end of the seam:
    cloud points on the wall face (``END_WALL_BAND_MM`` of it, between
    ``END_HEIGHT_MM`` above the skin), continuous from the seam's end along its
    tangent. A seam that stops where its wall stops has none; one that stops 10 mm
    short of its stringer's end leaves 10 mm unsealed.
fit residual
    The largest distance of a support point from the curve (``Curve.fit.max_mm``).
wall height
    The extractor's wall height at the corner (``SeamPoints.wall_height_mm``).

Why here and not in a check plugin: the criteria read the curves, the support and
the cloud, which checks (tool paths and programs in, robot frame) never see; they
are the recipe's promise about seams, the same for every cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from gluekit.geometry.grid import cell_keys, column_max, column_min
from gluekit.types import Cloud, Curve, SeamPoints

#: Bridged gaps closer than this are one unsupported stretch, mm.
GAP_MERGE_MM = 2.0
#: Half-width of the slab about the wall face whose points count as the wall, mm.
END_WALL_BAND_MM = 0.75
#: Heights above the skin (mm) at which a point is on the wall, not the skin or a fillet.
END_HEIGHT_MM = (0.6, 3.0)
#: A step's flange top: points within this of the step's height (mm) ...
STEP_TOP_BAND_MM = 0.6
#: ... over the flange, between these distances behind the step's face (mm); a low step's
#: face is often never seen by the scanner, its top always is.
STEP_TOP_OVER_MM = (0.3, 4.0)
#: Walls lower than this (mm) are steps whose top marks the stringer too.
STEP_MAX_HEIGHT_MM = 6.0
#: How far beyond a seam's end the wall is followed, mm.
END_REACH_MM = 60.0
#: A break in the wall points longer than this ends the wall, mm (≈ 2 scan lines).
END_BREAK_MM = 4.0


class SeamAcceptance(BaseModel):
    """The recipe's ``acceptance:`` section: tolerances every seam must meet."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    min_coverage: float = Field(
        0.5, ge=0, le=1, description="Least fraction of the seam's length backed by scan points."
    )
    max_unsupported_mm: float = Field(
        25.0, gt=0, le=1000, description="Longest stretch bridged without data (merged gaps)."
    )
    max_end_shortfall_mm: float = Field(
        5.0,
        gt=0,
        le=1000,
        description="Longest stretch of the stringer's wall the scan shows beyond a seam end.",
    )
    max_fit_residual_mm: float = Field(
        0.25, gt=0, le=10, description="Largest distance of a support point from the curve."
    )
    min_wall_height_mm: float = Field(
        1.0, ge=0, le=500, description="Lowest wall the seam may stand at."
    )
    max_wall_height_mm: float = Field(
        150.0, gt=0, le=1000, description="Highest wall the seam may stand at."
    )


@dataclass(frozen=True)
class Criterion:
    """One criterion of one seam: the measured value against its limit, and the verdict."""

    name: str
    value: float
    limit: float | tuple[float, float]
    unit: str
    passed: bool
    text: str


@dataclass(frozen=True)
class SeamVerdict:
    """A seam's acceptance: every criterion, and whether all passed."""

    seam_id: str
    criteria: tuple[Criterion, ...]

    @property
    def passed(self) -> bool:
        """True when every criterion passed."""
        return all(c.passed for c in self.criteria)

    def reasons(self) -> list[str]:
        """One plain sentence per failed criterion."""
        return [c.text for c in self.criteria if not c.passed]


def longest_unsupported_mm(gaps_mm: NDArray[np.float64]) -> float:
    """Length of the longest bridged stretch, gaps closer than ``GAP_MERGE_MM`` merged."""
    gaps = np.asarray(gaps_mm, dtype=float).reshape(-1, 2)
    if len(gaps) == 0:
        return 0.0
    gaps = gaps[np.argsort(gaps[:, 0])]
    best, start, end = 0.0, gaps[0, 0], gaps[0, 1]
    for a, b in gaps[1:]:
        if a - end <= GAP_MERGE_MM:
            end = max(end, b)
            continue
        best, start, end = max(best, end - start), a, b
    return float(max(best, end - start))


def probe_radius_mm(
    out: NDArray[np.float64], skin: NDArray[np.float64], wall: NDArray[np.float64], height: float
) -> float:
    """Radius (mm) about a seam end holding every point ``EndProbe.shortfall_mm`` may
    count there: its tests bound the point's components along ``out``, ``skin`` and
    ``wall`` (unit, not necessarily orthogonal), so its distance is at most their norm
    over the least singular value of the three vectors; inf when they are degenerate."""
    off = STEP_TOP_OVER_MM[1] if height < STEP_MAX_HEIGHT_MM else END_WALL_BAND_MM
    up = max(END_HEIGHT_MM[1], abs(height) + STEP_TOP_BAND_MM)
    sigma = float(np.linalg.svd(np.stack([out, skin, wall]), compute_uv=False)[-1])
    bound = float(np.sqrt(END_REACH_MM**2 + off**2 + up**2))
    return bound / sigma if sigma > 1e-9 else float("inf")


class EndProbe:
    """The cloud's points near each seam end, found with one pass over the cloud.

    ends : (E, 3) end points; radii_mm : (E,) radius about each end that matters
    (``probe_radius_mm``). The cloud is binned once into cubes as large as the largest
    radius and each end keeps the points of the 27 cubes about its own: a superset of
    its ball, so ``shortfall_mm`` counts the same points as over the whole cloud.
    """

    def __init__(
        self, cloud: Cloud | None, ends: NDArray[np.float64], radii_mm: NDArray[np.float64]
    ) -> None:
        self.near: list[NDArray[np.float64]] = [np.zeros((0, 3)) for _ in range(len(ends))]
        if cloud is None or len(cloud) == 0 or len(ends) == 0:
            return
        pts = np.asarray(cloud.points)
        edge = float(np.max(radii_mm))
        if not np.isfinite(edge):  # degenerate end frames: every end sees the whole cloud
            self.near = [pts] * len(ends)
            return
        origin = np.minimum(column_min(pts), ends.min(axis=0)) - edge
        top = np.maximum(column_max(pts), ends.max(axis=0))
        dims = np.floor((top - origin) / edge).astype(np.int64) + 2
        key = cell_keys(pts, edge, origin, dims)
        if key is None:  # unreachable for cubes of tens of mm: one more fallback
            self.near = [pts] * len(ends)
            return
        at = np.floor((ends - origin) / edge).astype(np.int64)
        cube = np.stack(np.meshgrid(*[[-1, 0, 1]] * 3, indexing="ij"), -1).reshape(-1, 3)
        wanted = ((at[:, None, :] + cube) @ np.array([dims[1] * dims[2], dims[2], 1])).ravel()
        index = np.flatnonzero(np.isin(key, wanted, kind="table"))
        by_cell = index[np.argsort(key[index], kind="stable")]
        sorted_key = key[by_cell]
        for e, mine in enumerate(wanted.reshape(len(ends), -1)):
            mine = np.unique(mine)
            lo, hi = np.searchsorted(sorted_key, mine), np.searchsorted(sorted_key, mine, "right")
            take = np.concatenate([by_cell[a:b] for a, b in zip(lo, hi, strict=True)])
            self.near[e] = pts[np.sort(take)]

    def shortfall_mm(
        self,
        e: int,
        end: NDArray[np.float64],
        out: NDArray[np.float64],
        skin: NDArray[np.float64],
        wall: NDArray[np.float64],
        wall_height_mm: float,
    ) -> float:
        """How far the wall goes on past end ``e`` at ``end`` along ``out`` (unit vectors,
        scan frame)."""
        points = self.near[e]
        if len(points) == 0:
            return 0.0
        d = points - end
        along, height, off = d @ out, d @ skin, d @ wall
        top = min(END_HEIGHT_MM[1], max(END_HEIGHT_MM[0], 0.8 * wall_height_mm))
        face = (np.abs(off) <= END_WALL_BAND_MM) & (height >= END_HEIGHT_MM[0]) & (height <= top)
        if wall_height_mm < STEP_MAX_HEIGHT_MM:
            face |= (
                (np.abs(height - wall_height_mm) <= STEP_TOP_BAND_MM)
                & (off <= -STEP_TOP_OVER_MM[0])
                & (off >= -STEP_TOP_OVER_MM[1])
            )
        on_wall = face & (along > 0) & (along <= END_REACH_MM)
        s = np.sort(along[on_wall])
        if len(s) == 0 or s[0] > END_BREAK_MM:
            return 0.0
        breaks = np.flatnonzero(np.diff(s) > END_BREAK_MM)
        return float(s[breaks[0]] if len(breaks) else s[-1])


def _end_geometry(c: Curve) -> list[tuple[NDArray, NDArray, NDArray, NDArray]]:
    """(end point, outward tangent, skin normal, wall normal) at both ends of ``c``."""
    out = []
    for u, sign in ((0.0, -1.0), (1.0, 1.0)):
        p = c.evaluate(np.array([u]))[0]
        t = c.evaluate(np.array([u]), derivative=1)[0]
        t = sign * t / max(float(np.linalg.norm(t)), 1e-12)
        skin, wall = (v[0] for v in c.normals_at(np.array([u])))
        out.append((p, t, skin, wall))
    return out


def judge_seams(
    curves: list[Curve],
    seams: list[SeamPoints],
    cloud: Cloud | None,
    limits: SeamAcceptance,
) -> list[SeamVerdict]:
    """Every seam's verdict against ``limits`` (curves and cloud in one frame, mm)."""
    support = {s.id: s for s in seams}
    heights = {}
    for c in curves:
        height = float(getattr(support.get(c.seam_id), "wall_height_mm", float("nan")))
        heights[c.seam_id] = (height, height if np.isfinite(height) else 3.0)
    ends = [(c.seam_id, *e) for c in curves for e in _end_geometry(c)]
    radii = [probe_radius_mm(t, n, w, heights[sid][1]) for sid, _, t, n, w in ends]
    probe = EndProbe(cloud, np.array([e[1] for e in ends]).reshape(-1, 3), np.array(radii))
    shortfall: dict[str, float] = {}
    for i, (sid, p, t, n, w) in enumerate(ends):
        here = probe.shortfall_mm(i, p, t, n, w, heights[sid][1])
        shortfall[sid] = max(shortfall.get(sid, here), here)
    return [
        SeamVerdict(c.seam_id, _criteria(c, heights[c.seam_id][0], shortfall[c.seam_id], limits))
        for c in curves
    ]


def _criteria(
    c: Curve, height: float, shortfall: float, lim: SeamAcceptance
) -> tuple[Criterion, ...]:
    sid, cov = c.seam_id, float(c.fit.coverage)
    hole = longest_unsupported_mm(c.gaps_mm)
    out = [
        Criterion(
            "coverage",
            cov,
            lim.min_coverage,
            "",
            cov >= lim.min_coverage,
            f"seam {sid}: only {cov:.0%} of its length is backed by scan points "
            f"(at least {lim.min_coverage:.0%} required)",
        ),
        Criterion(
            "unsupported",
            hole,
            lim.max_unsupported_mm,
            "mm",
            hole <= lim.max_unsupported_mm,
            f"seam {sid}: {hole:.1f} mm bridged without scan data "
            f"(at most {lim.max_unsupported_mm:g} mm allowed)",
        ),
        Criterion(
            "end_shortfall",
            shortfall,
            lim.max_end_shortfall_mm,
            "mm",
            shortfall <= lim.max_end_shortfall_mm,
            f"seam {sid}: ends {shortfall:.1f} mm short of where the scan shows its wall "
            f"ending (at most {lim.max_end_shortfall_mm:g} mm allowed)",
        ),
        Criterion(
            "fit_residual",
            float(c.fit.max_mm),
            lim.max_fit_residual_mm,
            "mm",
            float(c.fit.max_mm) <= lim.max_fit_residual_mm,
            f"seam {sid}: a support point lies {c.fit.max_mm:.3f} mm from the fitted curve "
            f"(at most {lim.max_fit_residual_mm:g} mm allowed)",
        ),
    ]
    if np.isfinite(height):
        band = (lim.min_wall_height_mm, lim.max_wall_height_mm)
        ok = band[0] <= height <= band[1]
        out.append(
            Criterion(
                "wall_height",
                height,
                band,
                "mm",
                ok,
                f"seam {sid}: its wall stands {height:.1f} mm high "
                f"({band[0]:g} to {band[1]:g} mm allowed)",
            )
        )
    return tuple(out)
