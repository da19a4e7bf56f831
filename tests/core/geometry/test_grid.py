"""gluekit.geometry.grid's voxel grouping against the plain np.unique grouping of the same cubes."""

from __future__ import annotations

import numpy as np
import pytest

from gluekit.geometry.grid import (
    _THREAD_ROWS,
    cell_keys,
    column_max,
    column_min,
    voxel_firsts,
    voxel_groups,
)


def reference(points: np.ndarray, edge_mm: float, origin_mm: np.ndarray):
    """(inverse, counts, firsts) by np.unique over the (i, j, k) cube triples."""
    idx = np.floor((points - origin_mm) / edge_mm).astype(np.int64)
    _, firsts, inverse, counts = np.unique(
        idx, axis=0, return_index=True, return_inverse=True, return_counts=True
    )
    return inverse.ravel(), counts, firsts


def clouds(seed: int):
    """Random clouds of several sizes, scales and offsets; every 3rd snapped onto cube
    faces (floor at an exact boundary), every 4th Fortran-ordered and read-only."""
    rng = np.random.default_rng(seed)
    for case in range(60):
        n = int(rng.integers(1, 3000))
        pts = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-1, 3.5) + rng.uniform(-1e4, 1e4, 3)
        edge = float(10.0 ** rng.uniform(-1.5, 1.5))
        if case % 3 == 0:
            pts = np.round(pts / edge) * edge
        if case % 4 == 0:
            pts = np.asfortranarray(pts)
            pts.setflags(write=False)
        origin = pts.min(0) - (0.0 if case % 5 == 0 else rng.uniform(0, edge, 3))
        yield pts, edge, origin


@pytest.mark.parametrize("seed", [0, 1])
def test_voxel_groups_equal_the_unique_grouping_and_leave_the_input_alone(seed: int) -> None:
    for pts, edge, origin in clouds(seed):
        before = pts.copy()
        inverse, counts = voxel_groups(pts, edge, origin)
        ref_inverse, ref_counts, ref_firsts = reference(pts, edge, origin)
        assert inverse.dtype == np.int64 and np.array_equal(inverse, ref_inverse)
        assert np.array_equal(counts, ref_counts)
        assert np.array_equal(voxel_firsts(pts, edge, origin), ref_firsts)
        assert np.array_equal(pts, before)


def test_cell_keys_fall_back_when_the_grid_is_too_big() -> None:
    pts = np.array([[0.0, 0.0, 0.0], [2e6, 2e6, 2e6]])
    assert cell_keys(pts, 1e-3, np.zeros(3)) is None
    inverse, counts = voxel_groups(pts, 1e-3, np.zeros(3))
    assert inverse.tolist() == [0, 1] and counts.tolist() == [1, 1]
    assert len(cell_keys(np.zeros((0, 3)), 1.0, np.zeros(3))) == 0


def test_cell_keys_of_a_large_cloud_on_two_threads_equal_the_plain_keys() -> None:
    """Above ``_THREAD_ROWS`` the keys are built in two halves on two threads; with a
    given ``dims`` (larger than the points need) they are that grid's row-major index."""
    rng = np.random.default_rng(7)
    n = _THREAD_ROWS + 12345
    edge = 0.5
    pts = rng.uniform(-300.0, 900.0, (n, 3))
    pts[::3] = np.round(pts[::3] / edge) * edge  # on cube faces
    origin = pts.min(0) - 0.25
    idx = np.floor((pts - origin) / edge).astype(np.int64)
    dims = idx.max(0) + np.array([1, 3, 2])
    want = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
    assert np.array_equal(cell_keys(pts, edge, origin, dims), want)
    inverse, counts = voxel_groups(pts, edge, origin)
    ref_inverse, ref_counts, _ = reference(pts, edge, origin)
    assert np.array_equal(inverse, ref_inverse) and np.array_equal(counts, ref_counts)


@pytest.mark.parametrize("seed", [0, 1])
def test_column_bounds_equal_numpys_axis_zero_reduction(seed: int) -> None:
    for pts, _, _ in clouds(seed):
        assert np.array_equal(column_min(pts), pts.min(axis=0))
        assert np.array_equal(column_max(pts), pts.max(axis=0))
    nan = np.array([[0.0, 1.0, 2.0], [np.nan, 3.0, -1.0]])
    assert np.array_equal(column_min(nan), nan.min(axis=0), equal_nan=True)
