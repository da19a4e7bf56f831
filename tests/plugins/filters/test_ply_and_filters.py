"""PLY loader variants and the first filters, checked against known point sets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gluekit_testkit.scans import plane_with_step, write_ply

from gluekit.api import InputError, RunContext
from gluekit.registry import get_plugin


def load(path: Path):
    ply = get_plugin("loader", "ply")
    return ply.run(path, ply.params(), RunContext())


@pytest.mark.parametrize(
    ("fmt", "dtype"), [("binary_little_endian", "f4"), ("binary_big_endian", "f8"), ("ascii", "f8")]
)
def test_ply_variants_load_identically(tmp_path: Path, fmt: str, dtype: str) -> None:
    pts = plane_with_step(500)
    extra = {"quality": np.arange(500, dtype=np.uint8)}
    cloud = load(write_ply(tmp_path / "a.ply", pts, fmt=fmt, dtype=dtype, extra=extra))
    tol = 1e-4 if dtype == "f4" else 1e-12
    assert np.allclose(cloud.points, pts, atol=tol)
    assert np.array_equal(cloud.extra["quality"], extra["quality"])


def test_truncated_ply_is_refused_with_counts(tmp_path: Path) -> None:
    path = write_ply(tmp_path / "t.ply", plane_with_step(1000))
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(InputError, match=r"t\.ply: truncated: header declares 1000 vertices"):
        load(path)


def test_not_a_ply_and_empty(tmp_path: Path) -> None:
    bad = tmp_path / "bad.ply"
    bad.write_text("hello")
    with pytest.raises(InputError, match="not a PLY file"):
        load(bad)
    with pytest.raises(InputError, match="empty"):
        load(write_ply(tmp_path / "e.ply", np.zeros((0, 3))))


def test_nan_points_are_dropped_with_warning(tmp_path: Path) -> None:
    pts = plane_with_step(100)
    pts[5] = np.nan
    ctx = RunContext()
    ply = get_plugin("loader", "ply")
    cloud = ply.run(write_ply(tmp_path / "n.ply", pts), ply.params(), ctx)
    assert len(cloud) == 99
    assert any("NaN" in m.text for m in ctx.messages)


def test_radius_outlier_removes_isolated_points() -> None:
    from gluekit.api import Cloud

    rng = np.random.default_rng(1)
    dense = rng.uniform(0, 10, (5000, 3)) * [1, 1, 0]
    lonely = np.array([[100.0, 100, 100], [-50, 0, 0]])
    f = get_plugin("filter", "radius_outlier")
    out = f.run(
        Cloud(np.vstack([dense, lonely])), f.params(radius_mm=1.0, min_neighbors=5), RunContext()
    )
    assert len(out) == 5000
    assert np.abs(out.points).max() <= 10


def test_voxel_grid_gives_the_centroid_of_each_voxel() -> None:
    from gluekit.api import Cloud

    rng = np.random.default_rng(2)
    pts = rng.uniform(0, 10, (20000, 3))
    f = get_plugin("filter", "voxel_grid")
    out = f.run(Cloud(pts), f.params(size_mm=1.0), RunContext())
    keys = np.floor((pts - (pts.min(axis=0) - 0.5)) / 1.0).astype(int)  # open3d grid origin
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    centroids = np.stack([np.bincount(inverse.ravel(), pts[:, k]) for k in range(3)], 1)
    centroids /= np.bincount(inverse.ravel())[:, None]
    assert len(out) == len(uniq)
    order = np.lexsort(out.points.T)
    assert np.allclose(out.points[order], centroids[np.lexsort(centroids.T)], atol=1e-9)


def test_crop_box_and_band() -> None:
    from gluekit.api import Cloud

    pts = np.array([[0.0, 0, 0], [5, 5, 5], [20, 0, 0]])
    f = get_plugin("filter", "crop")
    box = f.run(Cloud(pts), f.params(min_mm=(-1, -1, -1), max_mm=(10, 10, 10)), RunContext())
    assert len(box) == 2
    band = f.run(
        Cloud(pts), f.params(mode="band", axis=(1, 0, 0), low_mm=1, high_mm=30), RunContext()
    )
    assert np.allclose(band.points, pts[1:])


def test_radius_outlier_matches_brute_force_neighbour_counts() -> None:
    from scipy.spatial.distance import cdist

    from gluekit.api import Cloud

    rng = np.random.default_rng(3)
    pts = np.vstack([rng.uniform(0, 6, (1500, 3)) * [1, 1, 0.1], rng.uniform(-5, 11, (60, 3))])
    f = get_plugin("filter", "radius_outlier")
    for radius, need in ((0.4, 3), (1.0, 5), (2.0, 12)):
        out = f.run(Cloud(pts), f.params(radius_mm=radius, min_neighbors=need), RunContext())
        counts = (cdist(pts, pts) <= radius).sum(axis=1) - 1
        expected = pts[counts >= need]
        assert len(out) == len(expected)
        assert np.array_equal(out.points, expected)
