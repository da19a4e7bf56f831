"""The scans cropped, once, to the bands around the planned seams (plan frame, mm).

Every point within ``radius_mm`` of a station's corner is given to its nearest station,
over all seams at once (one tree over every station), so a point near two seams (both
sides of a web) belongs to the nearer corner only. Most of a panel's points are far
from every corner: a boolean grid lookup (cubes of ``radius_mm / CUBES``; a cube is
marked when some corner is near enough for it to hold such a point) drops them before
the tree's nearest-neighbour query, which is several times dearer per point.

The cloud is cut into chunks of ``CHUNK`` points, each looked up and queried on its
own (numpy and the tree release the GIL), on the threads of the given pool: both
cores where there are two, and temporaries small enough to stay in the caches. The
result is sorted by station (stable: a station's points keep the scan's order).
"""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass

import numpy as np
from gluekit_plugins.inspect._stations import Assigned, Sections, polar
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gluekit.api import FloatArray

#: Cubes per radius in the pre-selection grid.
CUBES = 4
#: Points per chunk (a chunk's temporaries are a few MB).
CHUNK = 1 << 17
#: A grid with more cubes than this is not built (no pre-selection).
MAX_CUBES = 4e8


@dataclass(frozen=True)
class Bands:
    """The stations of every seam, for cropping clouds to the bands around them."""

    sections: tuple[Sections, ...]
    radius_mm: float
    tree: cKDTree
    first: NDArray[np.int64]  # (S + 1,) each seam's first station in the tree
    lo: FloatArray  # (3,) the grid's origin, mm
    cell_mm: float
    occupied: NDArray[np.bool_] | None  # (I, J, K) cubes that may hold a band point

    @classmethod
    def around(cls, sections: list[Sections], radius_mm: float) -> Bands:
        """The bands of ``radius_mm`` around the corners of ``sections``."""
        corners = np.concatenate([sec.corner for sec in sections])
        first = np.cumsum([0, *(len(sec) for sec in sections)])
        cell = radius_mm / CUBES
        r = CUBES + 1
        lo = corners.min(axis=0) - (r + 1) * cell
        dims = (np.floor((corners.max(axis=0) - lo) / cell) + r + 2).astype(np.int64)
        occupied = None
        if float(np.prod(dims)) <= MAX_CUBES:
            occupied = np.zeros(dims, bool)
            c = np.unique(np.floor((corners - lo) / cell).astype(np.int64), axis=0)
            span = np.arange(-r, r + 1)
            offsets = np.stack(np.meshgrid(span, span, span, indexing="ij"), -1).reshape(-1, 3)
            gap = np.linalg.norm(np.maximum(np.abs(offsets) - 1, 0), axis=1) * cell
            for d in offsets[gap <= radius_mm]:  # the cubes a corner's sphere can reach
                k = c + d
                occupied[k[:, 0], k[:, 1], k[:, 2]] = True
        return cls(tuple(sections), radius_mm, cKDTree(corners), first, lo, cell, occupied)

    def _candidates(self, points: FloatArray) -> NDArray[np.bool_]:
        """A cheap superset of the ``points`` (n, 3) within the radius of some corner.

        Points outside the grid are clipped onto its outermost cubes, which no corner
        marks (the grid has a margin of more than the radius): no bounds test needed.
        """
        if self.occupied is None:
            return np.ones(len(points), bool)
        q = ((points - self.lo) * (1.0 / self.cell_mm)).astype(np.int64)  # ≥ 0: floor
        flat = np.ravel_multi_index((q[:, 0], q[:, 1], q[:, 2]), self.occupied.shape, mode="clip")
        return self.occupied.ravel()[flat]

    def _chunk(self, points: FloatArray) -> tuple[NDArray[np.int64], FloatArray]:
        """(station in the tree, point) of the ``points`` within the radius of a corner."""
        pts = points[self._candidates(points)]
        dist, idx = self.tree.query(pts, distance_upper_bound=self.radius_mm)
        hit = np.isfinite(dist)
        return idx[hit], pts[hit]

    def crop(self, points: FloatArray, pool: Executor | None = None) -> list[Assigned]:
        """The ``points`` (N, 3) within the radius, each at its nearest station, per seam."""
        chunks = [points[i : i + CHUNK] for i in range(0, len(points), CHUNK)]
        parts = list(pool.map(self._chunk, chunks) if pool else map(self._chunk, chunks))
        idx = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0, np.int64)
        pts = np.concatenate([p[1] for p in parts]) if parts else np.zeros((0, 3))
        order = np.argsort(idx, kind="stable")
        idx, pts = idx[order], pts[order]
        cut = np.searchsorted(idx, self.first)
        return [
            polar(sec, idx[cut[k] : cut[k + 1]] - self.first[k], pts[cut[k] : cut[k + 1]])
            for k, sec in enumerate(self.sections)
        ]
