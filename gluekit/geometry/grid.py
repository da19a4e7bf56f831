"""Grouping points by the cube (voxel) they fall in, without Python loops.

Used by the voxel-grid and outlier filters and the corner extractor's skin model;
numpy only.

Why not ``np.unique(key, return_inverse=True)``: the stable argsort below (timsort)
uses the runs a line scanner leaves in its point order and took 0.6 s instead of
1.3 s on a 5 M-point simulated scan here, and about the same on shuffled points;
the keys are built one column at a time through one float64 buffer (exact below
2**53) into one int64 array, about the time of flooring an (N, 3) integer array with
a fifth less peak memory (20 M points: 749 MB instead of 915 MB); the input is never
written (the old contiguous-copy version wrote into Fortran-ordered inputs).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numpy.typing import NDArray

#: Fewer points than this get their cube keys on one thread (a thread costs more).
_THREAD_ROWS = 1 << 20


def column_min(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """(C,) least value of each column of (N, C) ``points``: ``points.min(axis=0)``, column
    by column, which is ten times faster on (N, 3) clouds than numpy's axis-0 reduction
    (that loops over rows three values at a time)."""
    return np.array([points[:, k].min() for k in range(points.shape[1])])


def column_max(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """(C,) greatest value of each column of (N, C) ``points`` (see ``column_min``)."""
    return np.array([points[:, k].max() for k in range(points.shape[1])])


def cell_keys(
    points: NDArray[np.float64],
    edge_mm: float,
    origin_mm: NDArray[np.float64],
    dims: NDArray[np.int64] | None = None,
) -> NDArray[np.int64] | None:
    """One int64 key per point for its cube, or None when the grid has ≥ 2**52 cells:
    ``(i * dims[1] + j) * dims[2] + k`` of its (i, j, k) cube.

    ``dims`` (cubes per axis) defaults to the points' maxima (floor is monotone), and the key is
    built column by column in one int64 array with one float64 buffer: no (N, 3)
    temporaries, whose fresh pages cost as much system time as the arithmetic (40 M
    points, here); large clouds in two halves on two threads."""
    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64)
    if dims is None:
        dims = np.floor((column_max(points) - origin_mm) / edge_mm).astype(np.int64) + 1
    if float(dims[0]) * float(dims[1]) * float(dims[2]) >= 2.0**52:
        return None
    key = np.zeros(n, np.int64)

    def rows(lo: int, hi: int) -> None:
        buf = np.empty(hi - lo)
        for k in range(3):
            np.subtract(points[lo:hi, k], origin_mm[k], out=buf)
            buf /= edge_mm
            np.floor(buf, out=buf)
            key[lo:hi] *= dims[k]
            np.add(key[lo:hi], buf, out=key[lo:hi], casting="unsafe")  # exact: all < 2**52

    if n < _THREAD_ROWS:
        rows(0, n)
        return key
    # ufuncs release the GIL: the second half of the rows on a second thread (same values)
    with ThreadPoolExecutor(1) as pool:
        half = pool.submit(rows, n // 2, n)
        rows(0, n // 2)
        half.result()
    return key


def _stable_order(key: NDArray[np.int64]) -> NDArray[np.int64]:
    """``np.argsort(key, kind="stable")``: when key and index fit in 64 bits together,
    by sorting the packed values (key << index bits | index), which needs no
    indirection and takes about half the time."""
    n = len(key)
    index_bits = max(1, int(n - 1).bit_length())
    if n == 0 or int(key.max()).bit_length() + index_bits > 63 or int(key.min()) < 0:
        return np.argsort(key, kind="stable")
    packed = key << index_bits
    packed |= np.arange(n, dtype=np.int64)
    packed.sort()
    packed &= (1 << index_bits) - 1
    return packed


def _sorted_cells(
    points: NDArray[np.float64], edge_mm: float, origin_mm: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.bool_]] | None:
    """(order, first): a stable argsort of the points by cube and, in that order, True
    at the first point of each cube; None when the grid is too big for one key."""
    key = cell_keys(points, edge_mm, origin_mm)
    if key is None:
        return None
    order = _stable_order(key)
    sorted_key = key[order]
    first = np.empty(len(key), dtype=bool)
    first[:1] = True
    np.not_equal(sorted_key[1:], sorted_key[:-1], out=first[1:])
    return order, first


def voxel_groups(
    points: NDArray[np.float64], edge_mm: float, origin_mm: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Group (N, 3) points (mm) by cubes of ``edge_mm`` whose grid starts at ``origin_mm``
    (no point may lie below it).

    Returns (inverse (N,): each point's voxel, counts (V,): points per voxel); voxels
    are numbered in the order of their (i, j, k) index triples.
    """
    cells = _sorted_cells(points, edge_mm, origin_mm)
    if cells is None:
        idx = np.floor((points - origin_mm) / edge_mm).astype(np.int64)
        _, inverse, counts = np.unique(idx, axis=0, return_inverse=True, return_counts=True)
        return inverse.ravel(), counts
    order, first = cells
    inverse = np.empty(len(order), dtype=np.int64)
    rank = np.cumsum(first, dtype=np.int64)
    rank -= 1
    inverse[order] = rank
    counts = np.diff(np.append(np.flatnonzero(first), len(order)))
    return inverse, counts


def voxel_firsts(
    points: NDArray[np.float64], edge_mm: float, origin_mm: NDArray[np.float64]
) -> NDArray[np.int64]:
    """Index of the first point (in input order) of every occupied cube, ascending by
    cube; the grid as in ``voxel_groups``."""
    cells = _sorted_cells(points, edge_mm, origin_mm)
    if cells is None:
        idx = np.floor((points - origin_mm) / edge_mm).astype(np.int64)
        return np.unique(idx, axis=0, return_index=True)[1]
    order, first = cells
    return order[first]


def group_means(
    values: NDArray[np.float64], inverse: NDArray[np.int64], counts: NDArray[np.int64]
) -> NDArray[np.float64]:
    """(V, C) mean of the (N, C) ``values`` per voxel, from ``voxel_groups``' output."""
    sums = np.stack(
        [np.bincount(inverse, values[:, k], len(counts)) for k in range(values.shape[1])], 1
    )
    return sums / counts[:, None]
