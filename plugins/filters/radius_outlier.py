"""Radius outlier removal: drop points with under ``min_neighbors`` others within ``radius_mm``.

The paper's first filter (PCL RadiusOutlierRemoval, radius 1, 5 neighbours).
Neighbour counting uses scipy's cKDTree with all cores (``query_ball_point``
with ``return_length``), which on this machine beats open3d's
``remove_radius_outlier`` on millions of points and keeps every per-point
property through ``Cloud.select``.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field
from scipy.spatial import cKDTree

from gluekit.api import Cloud, Params, Plugin, RunContext, StageError


class RadiusOutlierParams(Params):
    radius_mm: float = Field(1.0, gt=0, le=100, description="Neighbourhood radius, mm.")
    min_neighbors: int = Field(
        5, ge=1, le=1000, description="Fewest other points within the radius for a point to stay."
    )


def run(cloud: Cloud, params: RadiusOutlierParams, ctx: RunContext) -> Cloud:
    """Return the cloud without isolated points."""
    tree = cKDTree(cloud.points, balanced_tree=False, compact_nodes=False)
    counts = tree.query_ball_point(cloud.points, r=params.radius_mm, workers=-1, return_length=True)
    keep = np.asarray(counts) - 1 >= params.min_neighbors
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
