"""Voxel grid downsampling: one point per occupied voxel, the centroid of its points.

The grid starts half a voxel below the cloud's minimum corner (open3d's
``voxel_down_sample`` convention, so results match it). Normals and colours
are averaged too (normals renormalised); other per-point properties are
dropped, as they have no meaningful average.

Why not open3d's ``voxel_down_sample``: on this 2-core machine it took 12 s
for 5 M points, the sort-based numpy grouping below about 1 s
(benchmarks/load_filter.py), with identical centroids.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from gluekit.api import (
    Cloud,
    Params,
    Plugin,
    RunContext,
    column_min,
    group_means,
    voxel_groups,
)


class VoxelGridParams(Params):
    size_mm: float = Field(0.2, gt=0, le=100, description="Voxel edge length, mm.")


def run(cloud: Cloud, params: VoxelGridParams, ctx: RunContext) -> Cloud:
    """Return one centroid per occupied voxel."""
    origin = column_min(cloud.points) - 0.5 * params.size_mm
    inverse, counts = voxel_groups(cloud.points, params.size_mm, origin)
    normals = colors = None
    if cloud.normals is not None:
        normals = group_means(cloud.normals, inverse, counts)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    if cloud.colors is not None:
        colors = group_means(cloud.colors, inverse, counts)
    out = Cloud(
        group_means(cloud.points, inverse, counts),
        frame=cloud.frame,
        normals=normals,
        colors=colors,
    )
    ctx.info(f"{len(cloud)} → {len(out)} points at {params.size_mm} mm voxels")
    return out


plugin = Plugin(
    kind="filter",
    name="voxel_grid",
    summary="Downsample to one centroid per voxel",
    params=VoxelGridParams,
    run=run,
    example={"size_mm": 0.2},
)
