"""Voxel grid downsampling: one point per occupied voxel, the centroid of its points.

Uses open3d's ``voxel_down_sample`` (normals and colours are averaged too;
other per-point properties are dropped, as they have no meaningful average).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from gluekit.api import Cloud, Params, Plugin, RunContext


class VoxelGridParams(Params):
    size_mm: float = Field(0.2, gt=0, le=100, description="Voxel edge length, mm.")


def run(cloud: Cloud, params: VoxelGridParams, ctx: RunContext) -> Cloud:
    """Return one centroid per occupied voxel."""
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.points.copy()))
    if cloud.normals is not None:
        pcd.normals = o3d.utility.Vector3dVector(cloud.normals.copy())
    if cloud.colors is not None:
        pcd.colors = o3d.utility.Vector3dVector(np.clip(cloud.colors, 0.0, 1.0))
    down = pcd.voxel_down_sample(params.size_mm)
    normals = np.asarray(down.normals) if cloud.normals is not None else None
    if normals is not None:
        normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    colors = np.asarray(down.colors) if cloud.colors is not None else None
    out = Cloud(np.asarray(down.points), frame=cloud.frame, normals=normals, colors=colors)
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
