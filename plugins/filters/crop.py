"""Crop: keep the points inside an axis-aligned box, or inside a band along a direction.

Coordinates are the scan's own (mm). ``box``: ``min_mm <= p <= max_mm`` per
axis. ``band``: ``low_mm <= dot(p - origin_mm, axis) <= high_mm``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from gluekit.api import Cloud, Params, Plugin, RunContext, StageError

Vec3 = tuple[float, float, float]


class CropParams(Params):
    mode: Literal["box", "band"] = Field("box", description="Crop to a box or a band.")
    min_mm: Vec3 = Field((-1e9, -1e9, -1e9), description="Box lower corner, scan frame, mm.")
    max_mm: Vec3 = Field((1e9, 1e9, 1e9), description="Box upper corner, scan frame, mm.")
    origin_mm: Vec3 = Field((0.0, 0.0, 0.0), description="Band origin, scan frame, mm.")
    axis: Vec3 = Field((0.0, 0.0, 1.0), description="Band direction (normalised), scan frame.")
    low_mm: float = Field(-1e9, description="Band lower bound along the axis, mm.")
    high_mm: float = Field(1e9, description="Band upper bound along the axis, mm.")

    @model_validator(mode="after")
    def _check(self) -> CropParams:
        if any(lo > hi for lo, hi in zip(self.min_mm, self.max_mm, strict=True)):
            raise ValueError("min_mm must not exceed max_mm on any axis")
        if self.low_mm > self.high_mm:
            raise ValueError("low_mm must not exceed high_mm")
        if np.linalg.norm(self.axis) < 1e-9:
            raise ValueError("axis must not be the zero vector")
        return self


def run(cloud: Cloud, params: CropParams, ctx: RunContext) -> Cloud:
    """Return the points inside the box or band."""
    p = cloud.points
    if params.mode == "box":
        keep = np.all((p >= np.array(params.min_mm)) & (p <= np.array(params.max_mm)), axis=1)
    else:
        axis = np.array(params.axis) / np.linalg.norm(params.axis)
        d = (p - np.array(params.origin_mm)) @ axis
        keep = (d >= params.low_mm) & (d <= params.high_mm)
    if not keep.any():
        raise StageError(f"crop ({params.mode}) kept no points; check its bounds (scan frame, mm)")
    ctx.info(f"kept {int(keep.sum())} of {len(cloud)} points")
    return cloud.select(keep)


plugin = Plugin(
    kind="filter",
    name="crop",
    summary="Keep points inside a box or a band (scan frame, mm)",
    params=CropParams,
    run=run,
    example={"mode": "box", "min_mm": [-500, -500, -500], "max_mm": [500, 500, 500]},
)
