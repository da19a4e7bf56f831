"""Clearance of the dispensing gun from the scanned panel (KD-tree on the cloud).

The gun is two coaxial capsules along the tool's −z axis: the nozzle and the
body behind it. The nozzle's first ``tip_mm`` from the TCP (its tip, which
sits in the corner being sealed) is not modelled, so the corner's own points
never count as a collision. Clearance of a pose is the smallest distance from
a cloud point to a capsule's axis segment minus its radius, in mm; negative
means the gun is inside the scanned surface.

Why sampling plus exact distances: the cloud is thinned to one point per
``voxel_mm`` cube; the k nearest points of samples spaced along each segment
are the candidates for the closest point and their exact point-to-segment
distances are taken, so the result is within half a sample spacing of the
truth (exact when the closest point is among the candidates, the usual case).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gluekit.api import FloatArray, column_max, column_min, voxel_firsts


@dataclass(frozen=True)
class GunShape:
    """Gun geometry in the TCP frame (mm): capsule axes (z_near, z_far, radius), z ≤ 0."""

    segments: tuple[tuple[float, float, float], ...]
    cap_mm: float = 25.0
    voxel_mm: float = 1.0

    @property
    def reach_mm(self) -> float:
        """Farthest any part of the gun gets from the TCP, mm."""
        return max(abs(z_far) + r for _, z_far, r in self.segments)


class Clearance:
    """Gun-to-cloud clearance for batches of TCP poses.

    points : (N, 3) cloud points, mm, in the cloud's frame.
    region_mm : (2, 3) box (min, max corners) of the TCP positions to be
        checked, robot frame; points farther than the gun's reach from it are dropped.
    robot_from_cloud : 4×4 (mm) mapping the cloud into the robot frame of the
        poses; None when the cloud is already in it. Only the points near the
        region are mapped.

    The cloud is cropped, thinned and put in a KD-tree on the first query, in the
    process that asks (the reach check's clearance job, beside the seams' jobs).
    """

    def __init__(
        self,
        points: FloatArray,
        gun: GunShape,
        region_mm: FloatArray,
        robot_from_cloud: FloatArray | None = None,
    ) -> None:
        self.gun = gun
        self._args = (points, region_mm, robot_from_cloud)
        self._points: FloatArray | None = None
        self._tree: cKDTree | None = None

    def _prepare(
        self, points: FloatArray, region_mm: FloatArray, robot_from_cloud: FloatArray | None
    ) -> None:
        gun = self.gun
        pad = gun.reach_mm + gun.cap_mm
        lo, hi = np.asarray(region_mm[0]) - pad, np.asarray(region_mm[1]) + pad
        pts = np.asarray(points, dtype=float)
        m = np.eye(4) if robot_from_cloud is None else np.asarray(robot_from_cloud, float)
        rot, shift = m[:3, :3], m[:3, 3]
        # thinned in the cloud frame (cheaper: only the kept points are mapped)
        pts = _thin(_near_box(pts, rot, shift, lo, hi), gun.voxel_mm)
        pts = pts @ rot.T + shift
        inside = np.all((pts >= lo) & (pts <= hi), axis=1)
        self._points = np.ascontiguousarray(pts[inside])
        # An unbalanced tree builds in less than half the time; queries are as fast here.
        if len(self._points):
            self._tree = cKDTree(self._points, balanced_tree=False, compact_nodes=False)

    @property
    def points(self) -> FloatArray:
        """(K, 3) the thinned cloud points near the region, robot frame, mm."""
        self._ready()
        assert self._points is not None
        return self._points

    @property
    def tree(self) -> cKDTree | None:
        """KD-tree of ``points``; None when there are none."""
        self._ready()
        return self._tree

    def _ready(self) -> None:
        if self._points is None:
            self._prepare(*self._args)

    def __call__(self, poses: FloatArray, chunk: int = 2000) -> FloatArray:
        """(M,) clearance (mm, capped at ``cap_mm``) of (M, 4, 4) TCP poses."""
        out = np.full(poses.shape[0], self.gun.cap_mm)
        if self.tree is None:
            return out
        for start in range(0, poses.shape[0], chunk):
            sl = slice(start, start + chunk)
            for seg in self.gun.segments:
                out[sl] = np.minimum(out[sl], self._segment(poses[sl], seg))
        return out

    def _segment(
        self, poses: FloatArray, seg: tuple[float, float, float], k: int = 8
    ) -> FloatArray:
        z_near, z_far, radius = seg
        spacing = float(np.clip(radius, 1.0, 10.0))
        z = np.linspace(z_near, z_far, int(np.ceil(abs(z_far - z_near) / spacing)) + 1)
        half = 0.5 * abs(z[1] - z[0]) if len(z) > 1 else 0.0
        origin, axis = poses[:, :3, 3], poses[:, :3, 2]
        samples = origin[:, None, :] + z[None, :, None] * axis[:, None, :]
        flat = samples.reshape(-1, 3)
        cap = self.gun.cap_mm
        # Pass 1: the nearest point of every sample; its exact distance bounds the pose's
        # clearance from above. A point whose distance to the axis is d lies within d + half
        # of some sample, so a sample whose nearest point is farther than the pose's bound
        # plus ``half`` cannot hold a closer point: only the others get the k-nearest query.
        near, idx1 = self.tree.query(
            flat, k=1, distance_upper_bound=radius + cap + half, workers=-1
        )
        near = near.reshape(poses.shape[0], -1)
        best = self._exact(idx1.reshape(poses.shape[0], -1), origin, axis, z_near, z_far)
        best = np.minimum(best, radius + cap)
        need = (near - half < best[:, None]).ravel()
        if need.any():
            idx = np.full((flat.shape[0], k), len(self.points))
            _, idx[need] = self.tree.query(
                flat[need], k=k, distance_upper_bound=radius + cap + half, workers=-1
            )
            idx = idx.reshape(poses.shape[0], -1)
            best = np.minimum(best, self._exact(idx, origin, axis, z_near, z_far))
        return np.minimum(best - radius, cap)

    def _exact(
        self, idx: NDArray[np.intp], origin: FloatArray, axis: FloatArray, z0: float, z1: float
    ) -> FloatArray:
        """(M,) least exact distance (mm) of points ``idx`` (M, K) to each pose's axis segment.

        Indices equal to ``len(points)`` (no neighbour) give +inf.
        """
        valid = idx < len(self.points)
        rel = self.points[np.where(valid, idx, 0)] - origin[:, None, :]
        u = np.einsum("mkj,mj->mk", rel, axis)
        r2 = np.einsum("mkj,mkj->mk", rel, rel)
        zc = np.clip(u, min(z0, z1), max(z0, z1))
        dist = np.sqrt(np.maximum(r2 - u * u, 0.0) + (u - zc) ** 2)
        return np.where(valid, dist, np.inf).min(axis=1)


def _thin(pts: FloatArray, voxel_mm: float) -> FloatArray:
    """Points (N, 3), one per ``voxel_mm`` cube (0: all), mm: the first of each cube in
    input order."""
    if len(pts) == 0 or voxel_mm <= 0:
        return pts.reshape(-1, 3)
    return pts[np.sort(voxel_firsts(pts, voxel_mm, column_min(pts)))]


def _near_box(
    pts: FloatArray, rot: FloatArray, shift: FloatArray, lo: FloatArray, hi: FloatArray
) -> FloatArray:
    """Cloud points (N, 3) that may map into the robot-frame box [lo, hi] under
    ``rot @ p + shift``: the box's corners mapped into the cloud frame bound a larger
    axis-aligned box there, and points outside it are dropped."""
    corners = np.array(
        [[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])]
    )
    local = (corners - shift) @ rot  # cloud_from_robot applied to the corners
    c_lo, c_hi = local.min(axis=0), local.max(axis=0)
    if len(pts) == 0 or (np.all(column_min(pts) >= c_lo) and np.all(column_max(pts) <= c_hi)):
        return pts  # the whole cloud is inside (the usual case): no mask, no copy
    keep = np.ones(len(pts), dtype=bool)
    for j in range(3):
        keep &= (pts[:, j] >= c_lo[j]) & (pts[:, j] <= c_hi[j])
    return pts[keep]
