"""Scan passes over the design seams: lanes, skin normals and stripe-centre poses (part frame).

Every design seam is passed over once per tilt with the stripe centred on it, as
the simulator's scanner passes over a stringer (``gluekit_plugins.sim.scanner``):
the seam then lies at the middle of the stripe and of the depth of field, and is
seen from both sides at exactly the given tilts. Why not one pass between a
stringer's two seams: the stripe would cover both, but a corner under an
overhang (a Z stringer's heel under its top flange) is then seen more steeply
and loses its ends in the camera's shadow (measured on the z-flat sample: 0.89
of the heel seam covered from between the seams, 1.00 centred on it).

A *lane* is the line one pass follows: a seam, or seams within ``MERGE_MM`` of
each other across (the two seams of a thin web standing on the skin, pieces of
one seam end to end), its centre line midway between the outermost ones, on the
skin, from ``overlap_mm`` before the first seam starts to ``overlap_mm`` after
the last ends (the run-in and run-out); every seam of a lane lies at least
``overlap_mm`` inside the stripe's edges (``stripe_width_mm`` at stand-off;
tilting only widens its footprint on the skin). Neighbouring seams' passes
overlap where their seams are closer than a stripe.

Per lane and tilt one pass: the stripe centre (the TCP) ``aim_height_mm`` above
the centre line, the view axis tilted by the tilt about the travel (+: the scanner
on the lane's left, skin normal × travel), as ``pass_rays`` of the simulator.
Consecutive passes run in opposite directions (the scanner keeping its
orientation, see ``pass_poses``); each starts and ends ``approach_mm`` back
along its view axis.

Skin normals: the nominal file's, where it gives them; otherwise a plane fitted
to the design points within ``NORMAL_RADIUS_MM`` (Gaussian weights) and refined by a
quadric height field over it (a curved skin), turned to the part frame's +z — a
design file without normals must have its part z on the side
the stringers stand on (the simulator's part frame does). Where those points
are nearly collinear (a lone seam) the normal is part +z made perpendicular to
the seam.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from gluekit.geometry.polyline import resample_even
from gluekit.scanpath_model import ScannerBlock
from gluekit.types import NominalLayout, NominalSeam

#: Seams at most this far apart across share a pass, mm.
MERGE_MM = 5.0
#: Poses of a pass at most this far apart along the lane, mm.
POSE_STEP_MM = 25.0
#: Seams within this angle of a lane's direction may share it, degrees.
PARALLEL_DEG = 15.0
#: Design points within this distance fix the skin normal, mm (Gaussian sigma: a third).
NORMAL_RADIUS_MM = 150.0
#: Below this RMS spread across the seams the points are a line: no plane, mm.
MIN_PLANE_SPREAD_MM = 5.0
#: Design polylines are resampled this finely before planning, mm.
SAMPLE_MM = 2.0


@dataclass(frozen=True)
class Lane:
    """A group of design seams one stripe covers, and its centre line (part frame, mm).

    seams : design ids. points : (K, 3) centre line on the skin at the stations.
    normals : (K, 3) unit skin normals. travel : (K, 3) unit reference direction.
    roles : per station ``lead_in``, ``bead`` or ``lead_out``.
    cross_mm : per seam [least, greatest] offset across from the centre line.
    """

    seams: tuple[str, ...]
    points: np.ndarray
    normals: np.ndarray
    travel: np.ndarray
    roles: tuple[str, ...]
    cross_mm: tuple[tuple[float, float], ...]


class DesignSkin:
    """Skin normals at any part-frame point, from the design (see the module docstring)."""

    def __init__(self, layout: NominalLayout) -> None:
        pts, nrm = [], []
        for seam in layout.seams:
            pts.append(seam.points)
            if seam.skin_normals is not None:
                nrm.append(seam.skin_normals)
        self.points = np.vstack(pts)
        self.given = np.vstack(nrm) if len(nrm) == len(pts) else None
        dense = np.vstack([resample_even(s.points, SAMPLE_MM * 5) for s in layout.seams])
        self.dense = dense
        self.tree = cKDTree(dense)
        self.given_tree = cKDTree(self.points) if self.given is not None else None

    def normal(self, at: np.ndarray, tangent: np.ndarray) -> np.ndarray:
        """(3,) unit skin normal at ``at`` (part frame), perpendicular to ``tangent``."""
        if self.given is not None and self.given_tree is not None:
            _, i = self.given_tree.query(at)
            n = self.given[i]
        else:
            n = self._fitted(at, tangent)
        n = n - np.dot(n, tangent) * tangent
        return n / np.linalg.norm(n)

    def _fitted(self, at: np.ndarray, tangent: np.ndarray) -> np.ndarray:
        idx = self.tree.query_ball_point(at, NORMAL_RADIUS_MM)
        up = np.array([0.0, 0.0, 1.0])
        fallback = up - np.dot(up, tangent) * tangent
        if np.linalg.norm(fallback) < 0.2:
            raise ValueError(
                "cannot tell the skin normal of a seam along the part frame's z: give skin "
                "normals in the nominal file (skin_nx, skin_ny, skin_nz)"
            )
        q = self.dense[idx]
        w = np.exp(-0.5 * (np.linalg.norm(q - at, axis=1) / (NORMAL_RADIUS_MM / 3.0)) ** 2)
        centre = (w[:, None] * q).sum(axis=0) / w.sum()
        d = (q - centre) * np.sqrt(w)[:, None]
        vals, vecs = np.linalg.eigh(d.T @ d / w.sum())
        if np.sqrt(max(vals[1], 0.0)) < MIN_PLANE_SPREAD_MM:
            return fallback
        n = vecs[:, 0] if np.dot(vecs[:, 0], up) >= 0 else -vecs[:, 0]
        return _quadric_normal(q - at, w, n, vecs[:, 2], vecs[:, 1])


def _quadric_normal(
    rel: np.ndarray, w: np.ndarray, n: np.ndarray, u: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """Normal at the origin of the weighted quadric height field through ``rel`` (N, 3).

    Heights along the plane's normal ``n`` over (``u``, ``v``): a plane is off by
    half the neighbourhood's curvature angle on a curved skin, a quadric is not.
    Falls back to ``n`` where the points do not fix the six terms.
    """
    a, b, h = rel @ u, rel @ v, rel @ n
    design = np.column_stack([np.ones_like(a), a, b, a * a, a * b, b * b])
    sw = np.sqrt(w)
    coef, _, rank, _ = np.linalg.lstsq(design * sw[:, None], h * sw, rcond=None)
    if rank < design.shape[1]:
        return n
    out = n - coef[1] * u - coef[2] * v
    return out / np.linalg.norm(out)


@dataclass(frozen=True)
class _SeamAxes:
    seam: NominalSeam
    along: np.ndarray  # (N,) coordinate along the group direction
    cross: np.ndarray  # (N,) coordinate across
    points: np.ndarray  # (N, 3) resampled


def _direction(points: np.ndarray) -> np.ndarray:
    d = points[-1] - points[0]
    return d / np.linalg.norm(d)


def _groups(layout: NominalLayout) -> list[list[NominalSeam]]:
    """Seams grouped by direction (within ``PARALLEL_DEG`` of the group's first)."""
    groups: list[tuple[np.ndarray, list[NominalSeam]]] = []
    cos = np.cos(np.radians(PARALLEL_DEG))
    for seam in layout.seams:
        d = _direction(seam.points)
        for ref, members in groups:
            if abs(float(np.dot(ref, d))) >= cos:
                members.append(seam)
                break
        else:
            groups.append((d, [seam]))
    return [m for _, m in groups]


def _axes(members: list[NominalSeam], skin: DesignSkin) -> tuple[np.ndarray, list[_SeamAxes]]:
    """The group's (origin, along, normal, cross) axes and each seam in them."""
    ref = _direction(members[0].points)
    dirs = [np.sign(np.dot(_direction(s.points), ref)) * _direction(s.points) for s in members]
    along = np.mean(dirs, axis=0)
    along /= np.linalg.norm(along)
    origin = np.mean(np.vstack([s.points for s in members]), axis=0)
    normal = skin.normal(origin, along)
    cross = np.cross(normal, along)
    out = []
    for seam in members:
        pts = resample_even(seam.points, SAMPLE_MM)
        a, c = (pts - origin) @ along, (pts - origin) @ cross
        order = np.argsort(a, kind="stable")
        out.append(_SeamAxes(seam, a[order], c[order], pts[order]))
    return np.vstack([origin, along, normal, cross]), out


def _spread(lane: list[_SeamAxes]) -> float:
    """Largest cross distance between the lane's seams at any along station.

    Beyond its ends a seam keeps its end's cross position (the lane's centre line
    does the same), so seams end to end in one line share a lane.
    """
    stations = np.unique(np.concatenate([s.along for s in lane]))
    cs = np.vstack([np.interp(stations, s.along, s.cross) for s in lane])
    return float(np.max(cs.max(axis=0) - cs.min(axis=0)))


def _pack(seams: list[_SeamAxes], usable_mm: float) -> list[list[_SeamAxes]]:
    """Greedy lanes in order across: a seam joins the lane while the spread stays within."""
    lanes: list[list[_SeamAxes]] = []
    for s in sorted(seams, key=lambda s: float(np.mean(s.cross))):
        if lanes and _spread([*lanes[-1], s]) <= usable_mm:
            lanes[-1].append(s)
        else:
            lanes.append([s])
    return lanes


def plan_lanes(layout: NominalLayout, block: ScannerBlock) -> list[Lane]:
    """The lanes that cover every design seam (part frame); ValueError when none can."""
    usable = min(MERGE_MM, block.stripe_width_mm - 2.0 * block.overlap_mm)
    if usable <= 0:
        raise ValueError(
            f"overlap_mm {block.overlap_mm:g} leaves nothing of a {block.stripe_width_mm:g} mm "
            "stripe: it must be less than half the stripe width"
        )
    skin = DesignSkin(layout)
    lanes: list[Lane] = []
    for members in _groups(layout):
        axes, seams = _axes(members, skin)
        for group in _pack(seams, usable):
            lanes.append(_lane(axes, group, skin, block))
    return lanes


def _lane(axes: np.ndarray, group: list[_SeamAxes], skin: DesignSkin, block: ScannerBlock) -> Lane:
    """The centre line of one lane at stations ``POSE_STEP_MM`` apart, run-in/out included."""
    origin, along, _, cross = axes
    a0 = min(float(s.along[0]) for s in group)
    a1 = max(float(s.along[-1]) for s in group)
    m = block.overlap_mm
    n = max(2, int(np.ceil((a1 - a0) / POSE_STEP_MM)) + 1)
    stations = np.linspace(a0, a1, n)
    if m > 0:
        stations = np.r_[a0 - m, stations, a1 + m]
    mids, pts = [], []
    for a in stations:
        cs = [float(np.interp(a, s.along, s.cross)) for s in group]
        p3 = [_point_at(s, a, along) for s in group]
        mid = 0.5 * (min(cs) + max(cs))
        mean = np.mean(p3, axis=0)
        pts.append(mean + (mid - float((mean - origin) @ cross)) * cross)
        mids.append(mid)
    points = np.asarray(pts)
    normals = np.asarray([skin.normal(p, along) for p in points])
    roles = tuple("lead_in" if a < a0 else "lead_out" if a > a1 else "bead" for a in stations)
    spans = []
    for s in group:
        rel = s.cross - np.interp(s.along, stations, np.asarray(mids))
        spans.append((float(rel.min()), float(rel.max())))
    travel = np.repeat(along[None, :], len(points), axis=0)
    return Lane(tuple(s.seam.id for s in group), points, normals, travel, roles, tuple(spans))


def _point_at(s: _SeamAxes, a: float, along: np.ndarray) -> np.ndarray:
    """The seam's point at along-coordinate ``a``, extended straight beyond its ends."""
    if a <= s.along[0]:
        return s.points[0] + (a - s.along[0]) * along
    if a >= s.along[-1]:
        return s.points[-1] + (a - s.along[-1]) * along
    return np.array([np.interp(a, s.along, s.points[:, k]) for k in range(3)])


def pass_poses(lane: Lane, tilt_deg: float, direction: int, block: ScannerBlock) -> np.ndarray:
    """(K, 4, 4) ``part_from_tcp`` of one pass over ``lane`` (stripe centre, scan stretch).

    ``direction`` +1 travels along ``lane.travel``, -1 against it: the same poses in
    reverse order. The scanner keeps its orientation either way (x along the
    lane's reference direction, the tilt on the lane's left): turning it half a
    turn about its view axis for the way back costs the wrist that much (on the
    KUKA KR 240 sample cell it put J5 past its limit), and a line scanner records
    the same travelling backwards.
    """
    t = np.radians(tilt_deg)
    out = []
    for p, n, d in zip(lane.points, lane.normals, lane.travel, strict=True):
        left = np.cross(n, d)
        back = np.cos(t) * n + np.sin(t) * left
        z = -back
        x = d - np.dot(d, z) * z
        x /= np.linalg.norm(x)
        pose = np.eye(4)
        pose[:3, 0], pose[:3, 1], pose[:3, 2] = x, np.cross(z, x), z
        pose[:3, 3] = p + block.aim_height_mm * n
        out.append(pose)
    poses = np.asarray(out)
    return poses if direction > 0 else poses[::-1]
