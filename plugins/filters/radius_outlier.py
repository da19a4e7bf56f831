"""Radius outlier removal: drop points with under ``min_neighbors`` others within ``radius_mm``.

The paper's first filter (PCL RadiusOutlierRemoval, radius 1, 5 neighbours).
A point stays when its ``min_neighbors``-th nearest other point lies within
``radius_mm`` (the same rule as counting neighbours in the ball). Two exact
shortcuts make it fast on dense scans: points sharing a cube of edge
radius/√3 are all within the radius of each other, so a cube holding more
than ``min_neighbors`` points keeps all of them without a search, in a grid
and in a second one shifted by half a cube (``GRID_OFFSETS``: the shifted grid
keeps 60 % of the points the first leaves, on the 5 M-point speed panel, and
halves the search); only the rest are searched, with scipy's cKDTree
k-nearest query bounded by the radius (all cores); the tree is built on a
second thread while the cubes are counted (both release the GIL). open3d's
``remove_radius_outlier`` and ball counting took 25–50 s on 5 M points here
(benchmarks/load_filter.py). Every per-point property is kept through ``Cloud.select``.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from pydantic import Field
from scipy.spatial import cKDTree

from gluekit.api import Cloud, Params, Plugin, RunContext, StageError, column_min, voxel_groups


class RadiusOutlierParams(Params):
    radius_mm: float = Field(1.0, gt=0, le=100, description="Neighbourhood radius, mm.")
    min_neighbors: int = Field(
        5, ge=1, le=1000, description="Fewest other points within the radius for a point to stay."
    )


#: The grids of cubes whose dense cubes keep their points: the first starts at the
#: cloud's minimum corner, the second half a cube (``edge``) below it on every axis.
GRID_OFFSETS = (0.0, 0.5)


def _dense_cells(points: np.ndarray, edge_mm: float, k: int, offset: float) -> np.ndarray:
    """Mask of points whose cube of edge ``edge_mm`` holds at least ``k`` points, in the
    grid starting ``offset`` cubes below the points' minimum corner."""
    inverse, counts = voxel_groups(points, edge_mm, column_min(points) - offset * edge_mm)
    return counts[inverse] >= k


def run(cloud: Cloud, params: RadiusOutlierParams, ctx: RunContext) -> Cloud:
    """Return the cloud without isolated points."""
    k = params.min_neighbors + 1  # the point itself is its own nearest neighbour
    with ThreadPoolExecutor(1) as pool:  # the tree builds (C++, no GIL) beside the cubes
        tree = pool.submit(cKDTree, cloud.points, balanced_tree=False, compact_nodes=False)
        edge = params.radius_mm / np.sqrt(3.0)
        keep = _dense_cells(cloud.points, edge, k, GRID_OFFSETS[0])
        for offset in GRID_OFFSETS[1:]:
            if not keep.all():
                keep |= _dense_cells(cloud.points, edge, k, offset)
        rest = np.flatnonzero(~keep)
        if not rest.size:
            tree.cancel()
    if rest.size:
        dist, _ = tree.result().query(
            cloud.points[rest], k=[k], distance_upper_bound=params.radius_mm, workers=-1
        )
        keep[rest] = np.isfinite(dist[:, 0])
    if not keep.any():
        raise StageError(
            f"radius_outlier removed every point (radius_mm={params.radius_mm}, "
            f"min_neighbors={params.min_neighbors}); is the scan in mm?"
        )
    ctx.info(f"removed {int((~keep).sum())} of {len(cloud)} points as outliers")
    return cloud.select(keep)


plugin = Plugin(
    kind="filter",
    name="radius_outlier",
    summary="Drop points with too few neighbours within a radius (the paper's outlier filter)",
    params=RadiusOutlierParams,
    run=run,
    example={"radius_mm": 1.0, "min_neighbors": 5},
)
