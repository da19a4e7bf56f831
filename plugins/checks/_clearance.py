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

FloatArray = NDArray[np.float64]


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

    points : (N, 3) cloud points, mm, in the same frame as the poses.
    region_mm : (2, 3) box (min, max corners) of the TCP positions to be
        checked; points farther than the gun's reach from it are dropped.
    """

    def __init__(self, points: FloatArray, gun: GunShape, region_mm: FloatArray) -> None:
        pad = gun.reach_mm + gun.cap_mm
        lo, hi = np.asarray(region_mm[0]) - pad, np.asarray(region_mm[1]) + pad
        pts = np.asarray(points, dtype=float)
        pts = pts[np.all((pts >= lo) & (pts <= hi), axis=1)]
        if gun.voxel_mm > 0 and len(pts):
            cells = np.floor((pts - lo) / gun.voxel_mm).astype(np.int64)
            dims = cells.max(axis=0) + 1
            keys = np.ravel_multi_index(cells.T, tuple(int(d) for d in dims))
            pts = pts[np.unique(keys, return_index=True)[1]]
        self.points = np.ascontiguousarray(pts)
        self.gun = gun
        self.tree = cKDTree(self.points) if len(self.points) else None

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
        origin, axis = poses[:, :3, 3], poses[:, :3, 2]
        samples = origin[:, None, :] + z[None, :, None] * axis[:, None, :]
        bound = radius + self.gun.cap_mm + spacing
        flat = samples.reshape(-1, 3)
        # Most samples of a gun held clear of the panel have no point within the bound: a
        # cheap 1-nearest query finds them, and only the others need the k-nearest query
        # (identical result: a sample with no point in the bound gets no candidates).
        near, _ = self.tree.query(flat, k=1, distance_upper_bound=bound, workers=-1)
        idx = np.full((flat.shape[0], k), len(self.points))
        some = np.isfinite(near)
        if some.any():
            _, idx[some] = self.tree.query(
                flat[some], k=k, distance_upper_bound=bound, workers=-1
            )
        idx = idx.reshape(poses.shape[0], -1)
        valid = idx < len(self.points)
        rel = self.points[np.where(valid, idx, 0)] - origin[:, None, :]
        u = np.einsum("mkj,mj->mk", rel, axis)
        r2 = np.einsum("mkj,mkj->mk", rel, rel)
        zc = np.clip(u, min(z_near, z_far), max(z_near, z_far))
        dist = np.sqrt(np.maximum(r2 - u * u, 0.0) + (u - zc) ** 2) - radius
        dist = np.where(valid, dist, self.gun.cap_mm)
        return np.minimum(dist.min(axis=1), self.gun.cap_mm)
