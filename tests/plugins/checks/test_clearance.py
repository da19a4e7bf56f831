"""Gun clearance against brute force: the pruned k-nearest search and the cropping of a
cloud given in another frame give the exact point-to-capsule distances."""

from __future__ import annotations

import numpy as np
from gluekit_plugins.checks._clearance import Clearance, GunShape, _thin

from gluekit.api import make_transform, rotation_about

GUN = GunShape(segments=((-10.0, -60.0, 3.0), (-60.0, -310.0, 30.0)), cap_mm=25.0, voxel_mm=0.0)


def brute(points: np.ndarray, poses: np.ndarray, gun: GunShape) -> np.ndarray:
    """(M,) exact clearance (mm, capped) of (M, 4, 4) poses from (N, 3) points."""
    out = []
    for t in poses:
        rel = points - t[:3, 3]
        u, r2 = rel @ t[:3, 2], (rel * rel).sum(axis=1)
        best = gun.cap_mm
        for z0, z1, r in gun.segments:
            zc = np.clip(u, min(z0, z1), max(z0, z1))
            best = min(
                best, float((np.sqrt(np.maximum(r2 - u * u, 0.0) + (u - zc) ** 2) - r).min())
            )
        out.append(best)
    return np.array(out)


def corner_scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A skin (z = 0) and a wall (x = 0) on a 1 mm grid, robot frame; gun poses near the
    corner, tilted up to 50°, many of them in collision (mm)."""
    g = np.arange(-150.0, 150.0, 1.0)
    a, b = np.meshgrid(g, g)
    skin = np.c_[a.ravel() + 150.0, b.ravel(), np.zeros(a.size)]
    wall = np.c_[np.zeros(a.size), b.ravel(), a.ravel() + 150.0]
    poses = np.tile(np.eye(4), (150, 1, 1))
    for t in poses:
        down = np.diag([1.0, -1.0, -1.0])  # tool z pointing down into the skin
        t[:3, :3] = rotation_about(rng.normal(size=3), np.radians(rng.uniform(0, 50))) @ down
        t[:3, 3] = rng.uniform([2.0, -50.0, 2.0], [80.0, 50.0, 60.0])
    return np.concatenate([skin, wall]), poses


def test_clearance_matches_brute_force_in_a_corner() -> None:
    pts, poses = corner_scene(np.random.default_rng(3))
    box = np.stack([poses[:, :3, 3].min(axis=0), poses[:, :3, 3].max(axis=0)])
    got = Clearance(pts, GUN, box)(poses)
    want = brute(pts, poses, GUN)
    assert (want < 2.0).sum() > 25 and (want >= GUN.cap_mm).sum() > 3  # both regimes
    # Within half the body's sample spacing (5 mm) by design; exact when not embedded.
    clear = want > -5.0
    np.testing.assert_allclose(got[clear], want[clear], atol=1e-9)
    assert np.abs(got - want).max() < 5.0


def test_cloud_in_another_frame_is_cropped_and_mapped() -> None:
    # The scene is built in the cloud's (scan) frame; the poses are given in the robot's.
    pts, poses = corner_scene(np.random.default_rng(4))
    robot_from_cloud = make_transform(
        rotation_about([0.3, -0.5, 0.8], np.radians(70.0)), [1500.0, -300.0, 250.0]
    )
    poses_r = robot_from_cloud @ poses
    pts_r = pts @ robot_from_cloud[:3, :3].T + robot_from_cloud[:3, 3]
    far = pts + 5000.0  # beyond the gun's reach of the region: must be dropped
    box = np.stack([poses_r[:, :3, 3].min(axis=0), poses_r[:, :3, 3].max(axis=0)])
    clr = Clearance(np.concatenate([pts, far]), GUN, box, robot_from_cloud)
    assert 0 < len(clr.points) <= len(pts)
    np.testing.assert_allclose(clr.points.min(axis=0) >= box[0] - 400.0, True)
    want = brute(pts_r, poses_r, GUN)
    got = clr(poses_r)
    clear = want > -5.0
    np.testing.assert_allclose(got[clear], want[clear], atol=1e-6)


def test_thinned_cloud_keeps_one_point_per_cube_within_the_cube_size() -> None:
    # a 0.25 mm grid thinned to 2 mm cubes (in the cloud's frame): one point per cube,
    # and the clearance moves by no more than a cube's diagonal
    pts, poses = corner_scene(np.random.default_rng(5))
    fine = np.concatenate([pts + off for off in np.linspace(0.0, 0.75, 4)[:, None] * [1, 1, 0]])
    robot_from_cloud = make_transform(rotation_about([1.0, 2.0, 0.5], 0.4), [200.0, 0.0, 0.0])
    poses_r = robot_from_cloud @ poses
    box = np.stack([poses_r[:, :3, 3].min(axis=0), poses_r[:, :3, 3].max(axis=0)])
    gun = GunShape(segments=GUN.segments, cap_mm=GUN.cap_mm, voxel_mm=2.0)
    kept = _thin(fine, 2.0)
    cubes = np.floor((kept - fine.min(axis=0)) / 2.0)
    assert len(np.unique(cubes, axis=0)) == len(cubes)
    assert len(np.unique(np.floor((fine - fine.min(axis=0)) / 2.0), axis=0)) == len(kept)
    clr = Clearance(fine, gun, box, robot_from_cloud)
    assert len(clr.points) < len(fine) / 10
    fine_r = fine @ robot_from_cloud[:3, :3].T + robot_from_cloud[:3, 3]
    want = brute(fine_r, poses_r[:30], gun)
    clear = want > -5.0
    assert np.abs(clr(poses_r[:30])[clear] - want[clear]).max() <= 2.0 * np.sqrt(3.0)
