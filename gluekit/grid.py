"""Grouping points by the cube (voxel) they fall in, without Python loops.

Used by the voxel-grid and outlier filters and the corner extractor's skin model;
numpy only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def voxel_groups(
    points: NDArray[np.float64], edge_mm: float, origin_mm: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Group (N, 3) points (mm) by cubes of ``edge_mm`` whose grid starts at ``origin_mm``.

    Returns (inverse (N,): each point's voxel, counts (V,): points per voxel).
    Cells are keyed by one int64 when the grid fits, else by their index triples.
    """
    idx = np.floor((points - origin_mm) / edge_mm).astype(np.int64)
    dims = idx.max(axis=0) + 1
    if np.prod(dims.astype(float)) < 2**62:
        key = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    else:
        _, inverse, counts = np.unique(idx, axis=0, return_inverse=True, return_counts=True)
    return inverse.ravel(), counts


def group_means(
    values: NDArray[np.float64], inverse: NDArray[np.int64], counts: NDArray[np.int64]
) -> NDArray[np.float64]:
    """(V, C) mean of the (N, C) ``values`` per voxel, from ``voxel_groups``' output."""
    sums = np.stack(
        [np.bincount(inverse, values[:, k], len(counts)) for k in range(values.shape[1])], 1
    )
    return sums / counts[:, None]
