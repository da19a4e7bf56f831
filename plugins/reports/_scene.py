"""The report's 3-D scene, recorded with meshcat into a static page.

Everything is drawn in the scan frame, shifted so the panel centre is the
origin and scaled to metres (meshcat's unit; float32 keeps µm there).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import meshcat
import numpy as np
from meshcat import geometry as g

from gluekit.api import ScanState, apply_transform

from ._analysis import (
    FloatArray,
    SeamDeviation,
    deviation_rgb,
    downsample_index,
    height_rgb,
    skin_heights,
)
from ._offline_window import ColorPointsGeometry, OfflineWindow, as_columns

BACKGROUND_RGB = (0.96, 0.96, 0.96)
_M = 1e-3  # m per mm


@dataclass
class Markers:
    """Event positions in the scan frame (mm), for the scene and the tables.

    gun_on, gun_off : (K, 3). failed : (F, 3) positions, failed_frames (F, 4, 4)
    scan_from_tcp where the pose was known (NaN-filled where only s was).
    """

    gun_on: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    gun_off: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    failed: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    failed_frames: FloatArray = field(default_factory=lambda: np.zeros((0, 4, 4)))


@dataclass(frozen=True)
class SceneOptions:
    """Drawing options (mm unless suffixed)."""

    max_points: int = 200_000
    cloud_colour: str = "height"
    point_size_mm: float = 1.5
    triad_every: int = 10
    triad_size_mm: float = 15.0
    deviation_scale_mm: float = 0.5


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name) or "_"


def _triads(poses: FloatArray, size_mm: float, origin: FloatArray, rgb: FloatArray | None):
    """One LineSegments of an RGB (or single-colour) triad per pose; poses (K, 4, 4) mm."""
    p = poses[:, :3, 3]
    seg = []
    for axis in range(3):
        seg.append(p)
        seg.append(p + size_mm * poses[:, :3, axis])
    pos = np.stack(seg, axis=1).reshape(-1, 3)
    if rgb is None:
        base = np.array([[1, 0, 0], [1, 0.6, 0], [0, 0.7, 0], [0.6, 1, 0], [0, 0, 1], [0, 0.6, 1]])
        col = np.tile(base, (len(poses), 1))
    else:
        col = np.tile(rgb, (len(pos), 1))
    geom = g.PointsGeometry(
        as_columns((pos - origin) * _M, np.float32), as_columns(col, np.float32)
    )
    return g.LineSegments(geom, g.LineBasicMaterial(vertexColors=True))


def _cloud(vis, state: ScanState, opts: SceneOptions, origin, air_hint) -> FloatArray:
    """Draw the downsampled cloud; return the (3,) panel normal into the air."""
    cloud = state.cloud
    if cloud is None or len(cloud) == 0:
        return air_hint if air_hint is not None else np.array([0.0, 0.0, 1.0])
    idx = downsample_index(len(cloud), opts.max_points)
    pts = cloud.points[idx]
    heights, normal = skin_heights(pts, air_hint)
    if opts.cloud_colour == "height":
        rgb = height_rgb(heights)
    elif opts.cloud_colour == "native" and cloud.colors is not None:
        rgb = cloud.colors[idx]
    else:  # grey shaded lightly by height so the relief stays readable
        rgb = 0.35 + 0.35 * np.clip(heights / max(np.percentile(heights, 99.5), 1e-3), 0, 1)
        rgb = np.repeat(rgb[:, None], 3, axis=1)
    col = np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)
    geom = ColorPointsGeometry(
        as_columns((pts - origin) * _M, np.float32), as_columns(col, np.uint8)
    )
    vis["gluekit/cloud"].set_object(g.Points(geom, g.PointsMaterial(size=opts.point_size_mm * _M)))
    return normal


def _seams(vis, devs: list[SeamDeviation], opts: SceneOptions, origin) -> None:
    for dev in devs:
        if len(dev.points) < 2:
            continue
        rgb = deviation_rgb(dev.dev_mm, opts.deviation_scale_mm)
        pos = as_columns((dev.points - origin) * _M, np.float32)
        col = as_columns(rgb, np.float32)
        node = vis["gluekit/seams"][_safe(dev.seam_id)]
        node["line"].set_object(
            g.Line(g.PointsGeometry(pos, col), g.LineBasicMaterial(vertexColors=True))
        )
        dots = g.PointsGeometry(pos, col)
        node["beads"].set_object(
            g.Points(dots, g.PointsMaterial(size=2.5 * opts.point_size_mm * _M))
        )


def _paths(vis, state: ScanState, scan_from_robot: FloatArray, opts: SceneOptions, origin) -> None:
    paths = [(p, np.eye(4)) for p in state.paths_scan]
    if not paths:
        paths = [(p, scan_from_robot) for p in state.paths_robot]
    for path, scan_from_frame in paths:
        if len(path.poses) == 0:
            continue
        poses = scan_from_frame @ path.poses
        node = vis["gluekit/paths"][_safe(path.seam_id)]
        tcp = as_columns((poses[:, :3, 3] - origin) * _M, np.float32)
        grey = as_columns(np.full((len(poses), 3), 0.25), np.float32)
        node["tcp"].set_object(
            g.Line(g.PointsGeometry(tcp, grey), g.LineBasicMaterial(vertexColors=True))
        )
        keep = np.zeros(len(poses), dtype=bool)
        keep[:: max(1, opts.triad_every)] = True
        bead = np.flatnonzero(np.asarray(path.roles) == "bead")
        if bead.size:
            keep[[bead[0], bead[-1]]] = True
        node["frames"].set_object(_triads(poses[keep], opts.triad_size_mm, origin, None))


def _markers(vis, markers: Markers, opts: SceneOptions, origin) -> None:
    radius = max(2.0, 2.0 * opts.point_size_mm) * _M
    for name, pts, colour in (
        ("gun_on", markers.gun_on, 0x20B030),
        ("gun_off", markers.gun_off, 0x202020),
    ):
        for k, p in enumerate(pts):
            node = vis["gluekit/gun"][name][str(k)]
            node.set_object(g.Sphere(radius), g.MeshLambertMaterial(color=colour))
            node.set_transform(_translation((p - origin) * _M))
    if len(markers.failed):
        red = as_columns(np.tile([0.9, 0.0, 0.0], (len(markers.failed), 1)), np.float32)
        geom = g.PointsGeometry(as_columns((markers.failed - origin) * _M, np.float32), red)
        vis["gluekit/failed/poses"].set_object(g.Points(geom, g.PointsMaterial(size=4 * radius)))
        frames = markers.failed_frames[np.all(np.isfinite(markers.failed_frames), axis=(1, 2))]
        if len(frames):
            triads = _triads(frames, 1.5 * opts.triad_size_mm, origin, np.array([0.9, 0.0, 0.0]))
            vis["gluekit/failed/frames"].set_object(triads)


def _translation(t: FloatArray) -> FloatArray:
    out = np.eye(4)
    out[:3, 3] = t
    return out


def view_from_scan(extent_pts: FloatArray, normal: FloatArray, origin: FloatArray) -> FloatArray:
    """Rotation (4, 4) putting the panel's length along x and its air-side normal along z.

    Why: the scan frame can be oriented any way (tracker coordinates); drawn
    as is, the panel would sit skewed on screen under the camera's fixed z-up.
    Also returns nothing about scale: the drawing stays in mm → m.
    """
    local = extent_pts - origin
    _, _, vt = np.linalg.svd(local[:: max(1, len(local) // 20000)], full_matrices=False)
    n = normal / max(np.linalg.norm(normal), 1e-12)
    e0 = vt[0] - np.dot(vt[0], n) * n
    if np.linalg.norm(e0) < 1e-6:
        e0 = vt[1] - np.dot(vt[1], n) * n
    e0 /= np.linalg.norm(e0)
    out = np.eye(4)
    out[:3, :3] = np.stack([e0, np.cross(n, e0), n])
    return out


def _camera(vis, extent_pts: FloatArray, origin: FloatArray, view_from: FloatArray) -> None:
    """Frame the panel from the air side, 35° off its normal, looking across its width."""
    local = (extent_pts - origin) @ view_from[:3, :3].T
    half = 0.5 * np.ptp(local, axis=0) * _M
    tan_v = np.tan(np.deg2rad(75.0 / 2))
    dist = 1.6 * max(half[1] / tan_v, half[0] / (tan_v * 2.0), 0.05) + half[2]
    tilt = np.deg2rad(35.0)
    cam = dist * np.array([0.0, -np.sin(tilt), np.cos(tilt)])
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(cam[0]), float(cam[2]), float(-cam[1])]
    )


def build_scene(
    state: ScanState,
    devs: list[SeamDeviation],
    markers: Markers,
    scan_from_robot: FloatArray,
    opts: SceneOptions,
) -> str:
    """Record the scan's scene and return the static viewer page (HTML text)."""
    extent = _extent_points(state, devs)
    if extent is None:
        return ""
    origin = 0.5 * (extent.min(axis=0) + extent.max(axis=0))
    window = OfflineWindow()
    vis = meshcat.Visualizer(window=window)
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", list(BACKGROUND_RGB))
    vis["/Background"].set_property("bottom_color", list(BACKGROUND_RGB))
    air = _air_hint(state)
    normal = _cloud(vis, state, opts, origin, air)
    _seams(vis, devs, opts, origin)
    _paths(vis, state, scan_from_robot, opts, origin)
    _markers(vis, markers, opts, origin)
    view_from = view_from_scan(extent, normal, origin)
    vis["gluekit"].set_transform(view_from)
    _camera(vis, extent, origin, view_from)
    return window.get_scene()


def _extent_points(state: ScanState, devs: list[SeamDeviation]) -> FloatArray | None:
    if state.cloud is not None and len(state.cloud) >= 3:
        pts = state.cloud.points
        return pts[downsample_index(len(pts), 50_000, seed=1)]
    seam_pts = [d.points for d in devs if len(d.points)]
    if seam_pts:
        return np.concatenate(seam_pts)
    return None


def _air_hint(state: ScanState) -> FloatArray | None:
    normals = [s.skin_normals for s in state.seams if len(s.skin_normals)]
    if normals:
        return np.concatenate(normals).mean(axis=0)
    normals = [c.skin_normals for c in state.curves if len(c.skin_normals)]
    return np.concatenate(normals).mean(axis=0) if normals else None


def to_scan(points_in_robot: FloatArray, scan_from_robot: FloatArray) -> FloatArray:
    """(N, 3) robot-frame points → scan frame (mm)."""
    return apply_transform(scan_from_robot, points_in_robot)
