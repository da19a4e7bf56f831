"""The report's 3-D scene, recorded with meshcat into a static page.

Everything is drawn in the scan frame, shifted so the panel centre is the origin
and scaled to metres (meshcat's unit; float32 keeps µm there), under one node
``gluekit`` whose transform turns the panel's length along x and its air side up
(``view_from_scan``). Layers (paths under ``/meshcat/gluekit/``): ``cloud``,
``seams`` (thick tubes drawn over everything, coloured by the scan points' distance
against the fit tolerance, grey where the fit bridged a gap), ``path`` (the TCP
along the beads), ``air`` (approach and retract moves), ``frames`` (tool triads),
``gun``, ``failed``, ``nominal`` (the design seams placed by ``tracker_from_part``:
thin dashed tubes, grey where a found seam covers them, red where none does, so a
missing design seam is all red) and ``guides`` (scale bar, axes, robot base; ``_guides``).
Labels, layer toggles, camera framing and the print snapshot are done in the
page by ``_viewer``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from gluekit.api import ScanState

from ._analysis import (
    FloatArray,
    SeamDeviation,
    colormap,
    downsample_index,
    height_rgb,
    skin_heights,
)
from ._guides import Placement, design_labels, guides, seam_labels
from ._meshcat import Visualizer
from ._meshcat import geometry as g
from ._nominal import DesignSeam
from ._offline_window import ColorPointsGeometry, OfflineWindow, as_columns

BACKGROUND_RGB = (0.96, 0.96, 0.96)
_M = 1e-3  # m per mm
#: Seam colours: green at 0, amber at the tolerance; red beyond it; grey without data.
TOL_STOPS = np.array([[0.10, 0.62, 0.22], [0.55, 0.75, 0.15], [0.96, 0.70, 0.05]])
BEYOND_RGB = np.array([0.85, 0.08, 0.08])
GAP_RGB = np.array([0.55, 0.55, 0.55])
AIR_RGB = (0.35, 0.65, 0.95)
#: Design seams: where a found seam covers them, and where none does.
NOMINAL_RGB = np.array([0.42, 0.44, 0.47])
UNCOVERED_RGB = np.array([0.86, 0.10, 0.10])
#: Design seam dashes: radius as a fraction of the found seams', dash and gap in radii.
NOMINAL_RADIUS, DASH_RADII, GAP_RADII = 0.4, 10.0, 6.0
#: Samples per seam tube (longer seams are resampled), and sides of its cross-section.
TUBE_SAMPLES, TUBE_SIDES = 400, 8
LAYER_ROOT = "/meshcat/gluekit"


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
    """Drawing options (mm unless suffixed).

    deviation_scale_mm : the seams' colour tolerance (amber there, red beyond).
    seam_radius_mm : the seam tubes' radius (None: 0.4 % of the panel's diagonal,
        1–15 mm). gaps_mm : seam id → bridged [s0, s1] intervals (drawn grey).
    seam_ok : seam id → accepted (labels red when not). robot_text : the robot's name
        for the base arrow; has_robot : robot_from_tracker is known.
    """

    max_points: int = 200_000
    cloud_colour: str = "height"
    point_size_mm: float = 1.5
    triad_every: int = 10
    triad_size_mm: float = 15.0
    deviation_scale_mm: float = 0.5
    seam_radius_mm: float | None = None
    gaps_mm: dict[str, list] = field(default_factory=dict)
    seam_ok: dict[str, bool] = field(default_factory=dict)
    robot_text: str = "robot base"
    has_robot: bool = True


@dataclass
class View:
    """The recorded scene and what the page around it needs to explain it.

    html : the static viewer page (``_viewer.static_view`` adds the overlay).
    height_top_mm : the cloud's height ramp ends here (0 at the skin); None: not drawn.
    scale_mm : the scale bar's length. layers : present layer names → paths.
    labels : text, position (view frame, m), layer and style of each label.
    box_m : (2, 3) the panel's box in the view frame (m), for the camera.
    """

    blobs: list[bytes]
    height_top_mm: float | None
    drawn_points: int
    total_points: int
    scale_mm: float
    layers: dict[str, list[str]]
    labels: list[dict]
    box_m: FloatArray


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name) or "_"


def seam_rgb(dev_mm: FloatArray, tol_mm: float) -> FloatArray:
    """(N,) distances (mm) → RGB: green→amber up to ``tol_mm``, red beyond, grey NaN."""
    rgb = colormap(np.minimum(dev_mm, tol_mm), 0.0, tol_mm, TOL_STOPS)
    rgb[np.asarray(dev_mm) > tol_mm] = BEYOND_RGB
    rgb[~np.isfinite(dev_mm)] = GAP_RGB
    return rgb


def tube(points: FloatArray, radius: float, up: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Vertices (M·k, 3) and faces of a tube of ``radius`` around a polyline (M, 3)."""
    tan = np.gradient(points, axis=0)
    tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-12)
    u = np.cross(tan, up)
    bad = np.linalg.norm(u, axis=1) < 1e-6
    u[bad] = np.cross(tan[bad], np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else [0, 1.0, 0])
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    v = np.cross(tan, u)
    ang = np.linspace(0, 2 * np.pi, TUBE_SIDES, endpoint=False)
    ring = np.cos(ang)[None, :, None] * u[:, None] + np.sin(ang)[None, :, None] * v[:, None]
    verts = (points[:, None, :] + radius * ring).reshape(-1, 3)
    i = np.arange(len(points) - 1)[:, None] * TUBE_SIDES
    j = np.arange(TUBE_SIDES)[None, :]
    a, b = i + j, i + (j + 1) % TUBE_SIDES
    faces = np.stack(
        [np.stack([a, b, a + TUBE_SIDES], -1), np.stack([b, b + TUBE_SIDES, a + TUBE_SIDES], -1)], 2
    )
    return verts, faces.reshape(-1, 3).astype(np.uint32)


def _seams(vis, devs: list[SeamDeviation], opts: SceneOptions, place: Placement, radius: float):
    up = place.up_scan
    for dev in devs:
        if len(dev.points) < 2:
            continue
        idx = np.unique(np.linspace(0, len(dev.points) - 1, TUBE_SAMPLES).astype(int))
        pts, s, d = dev.points[idx], dev.s_mm[idx], np.array(dev.dev_mm[idx], dtype=float)
        for a, b in opts.gaps_mm.get(dev.seam_id) or []:
            d[(s >= a) & (s <= b)] = np.nan
        verts, faces = tube(pts, radius, up)
        col = np.repeat(seam_rgb(d, opts.deviation_scale_mm), TUBE_SIDES, axis=0)
        geom = g.TriangularMeshGeometry(place.local(verts), faces, col.astype(np.float32))
        mat = g.MeshBasicMaterial(vertexColors=True, depthTest=False)
        vis["gluekit/seams"][_safe(dev.seam_id)].set_object(g.Mesh(geom, mat))


def dashes(s_mm: FloatArray, dash_mm: float, gap_mm: float) -> list[FloatArray]:
    """Arc-length stations (mm) of each dash along [s0, s1]: dash, gap, dash, … (the
    last dash may be short); each dash sampled at most ``dash_mm / 4`` apart."""
    s0, s1 = float(np.nanmin(s_mm)), float(np.nanmax(s_mm))
    out = []
    a = s0
    while a < s1 - 1e-9:
        b = min(a + dash_mm, s1)
        out.append(np.linspace(a, b, max(2, int(np.ceil(4 * (b - a) / dash_mm)) + 1)))
        a = b + gap_mm
    return out


def _nominal(vis, design: list[DesignSeam], place: Placement, radius: float) -> None:
    """Each placed design seam as one mesh of dashed thin tubes (see the module doc)."""
    r = NOMINAL_RADIUS * radius
    for seam in design:
        order = np.argsort(seam.s_mm, kind="stable")
        s, pts, covered = seam.s_mm[order], seam.points[order], seam.covered[order]
        verts, faces, cols = [], [], []
        n = 0
        for st in dashes(s, DASH_RADII * r, GAP_RADII * r):
            p = np.stack([np.interp(st, s, pts[:, k]) for k in range(3)], axis=1)
            near = np.clip(np.searchsorted(s, st), 0, len(s) - 1)
            v, f = tube(p, r, place.up_scan)
            rgb = np.where(covered[near][:, None], NOMINAL_RGB, UNCOVERED_RGB)
            verts.append(v)
            faces.append(f + n)
            cols.append(np.repeat(rgb, TUBE_SIDES, axis=0))
            n += len(v)
        if not verts:
            continue
        geom = g.TriangularMeshGeometry(
            place.local(np.concatenate(verts)),
            np.concatenate(faces).astype(np.uint32),
            np.concatenate(cols).astype(np.float32),
        )
        mat = g.MeshBasicMaterial(vertexColors=True, depthTest=False)
        vis["gluekit/nominal"][_safe(seam.id)].set_object(g.Mesh(geom, mat))


def _cloud(vis, state: ScanState, opts: SceneOptions, place: Placement) -> float | None:
    """Draw the downsampled cloud; return where its height ramp ends (mm), if coloured so."""
    cloud = state.cloud
    if cloud is None or len(cloud) == 0:
        return None
    idx = downsample_index(len(cloud), opts.max_points)
    pts = cloud.points[idx]
    heights, _ = skin_heights(pts, place.up_scan)
    top: float | None = None
    if opts.cloud_colour == "height":
        top = max(float(np.percentile(heights, 99.5)), 1e-3) if heights.size else 1.0
        rgb = height_rgb(heights)
    elif opts.cloud_colour == "native" and cloud.colors is not None:
        rgb = cloud.colors[idx]
    else:  # grey shaded lightly by height so the relief stays readable
        rgb = 0.35 + 0.35 * np.clip(heights / max(np.percentile(heights, 99.5), 1e-3), 0, 1)
        rgb = np.repeat(rgb[:, None], 3, axis=1)
    col = np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)
    geom = ColorPointsGeometry(as_columns(place.local(pts), np.float32), as_columns(col, np.uint8))
    vis["gluekit/cloud"].set_object(g.Points(geom, g.PointsMaterial(size=opts.point_size_mm * _M)))
    return top


def _line(pts_local: FloatArray, rgb, segments: bool = False):
    col = as_columns(np.tile(rgb, (len(pts_local), 1)), np.float32)
    geom = g.PointsGeometry(as_columns(pts_local, np.float32), col)
    kind = g.LineSegments if segments else g.Line
    return kind(geom, g.LineBasicMaterial(vertexColors=True))


def _triads(poses: FloatArray, size_mm: float, place: Placement, rgb: FloatArray | None):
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
    geom = g.PointsGeometry(as_columns(place.local(pos), np.float32), as_columns(col, np.float32))
    return g.LineSegments(geom, g.LineBasicMaterial(vertexColors=True))


def _paths(vis, state: ScanState, scan_from_robot: FloatArray, opts: SceneOptions, place):
    paths = [(p, np.eye(4)) for p in state.paths_scan]
    if not paths:
        paths = [(p, scan_from_robot) for p in state.paths_robot]
    for path, scan_from_frame in paths:
        if len(path.poses) < 2:
            continue
        poses = scan_from_frame @ path.poses
        roles = np.asarray(path.roles)
        tcp = place.local(poses[:, :3, 3])
        work = np.flatnonzero(~np.isin(roles, ("approach", "retract")))
        name = _safe(path.seam_id)
        if len(work) >= 2:
            vis["gluekit/path"][name].set_object(
                _line(tcp[work[0] : work[-1] + 1], (0.2, 0.2, 0.2))
            )
        air = [
            k for k in range(len(roles) - 1) if {roles[k], roles[k + 1]} & {"approach", "retract"}
        ]
        if air:
            pairs = np.concatenate([tcp[[k, k + 1]] for k in air])
            vis["gluekit/air"][name].set_object(_line(pairs, AIR_RGB, segments=True))
        keep = np.zeros(len(poses), dtype=bool)
        keep[:: max(1, opts.triad_every)] = True
        bead = np.flatnonzero(roles == "bead")
        if bead.size:
            keep[[bead[0], bead[-1]]] = True
        vis["gluekit/frames"][name].set_object(
            _triads(poses[keep], opts.triad_size_mm, place, None)
        )


def _markers(vis, markers: Markers, opts: SceneOptions, place: Placement, radius: float) -> None:
    for name, pts, colour in (
        ("gun_on", markers.gun_on, 0x20B030),
        ("gun_off", markers.gun_off, 0x202020),
    ):
        for k, p in enumerate(pts):
            node = vis["gluekit/gun"][name][str(k)]
            node.set_object(g.Sphere(1.8 * radius * _M), g.MeshLambertMaterial(color=colour))
            node.set_transform(_translation(place.local(p[None])[0]))
    if len(markers.failed):
        red = as_columns(np.tile([0.9, 0.0, 0.0], (len(markers.failed), 1)), np.float32)
        geom = g.PointsGeometry(as_columns(place.local(markers.failed), np.float32), red)
        size = max(4.0 * radius, 4.0 * opts.point_size_mm) * _M
        vis["gluekit/failed/poses"].set_object(g.Points(geom, g.PointsMaterial(size=size)))
        frames = markers.failed_frames[np.all(np.isfinite(markers.failed_frames), axis=(1, 2))]
        if len(frames):
            triads = _triads(frames, 1.5 * opts.triad_size_mm, place, np.array([0.9, 0.0, 0.0]))
            vis["gluekit/failed/frames"].set_object(triads)


def _translation(t: FloatArray) -> FloatArray:
    out = np.eye(4)
    out[:3, 3] = t
    return out


def view_from_scan(extent_pts: FloatArray, normal: FloatArray, origin: FloatArray) -> FloatArray:
    """Rotation (4, 4) putting the panel's length along x and its air-side normal along z.

    Why: the scan frame can be oriented any way (tracker coordinates); drawn
    as is, the panel would sit skewed on screen under the camera's fixed z-up.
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


def build_view(
    state: ScanState,
    devs: list[SeamDeviation],
    markers: Markers,
    scan_from_robot: FloatArray,
    opts: SceneOptions,
    design: list[DesignSeam] | None = None,
) -> View | None:
    """Record the scan's scene (None when there is nothing to draw).

    design : the placed design seams (``_nominal.design_seams``), drawn as ``nominal``.
    """
    design = list(design or [])
    extent = _extent_points(state, devs, design)
    if extent is None:
        return None
    origin = 0.5 * (extent.min(axis=0) + extent.max(axis=0))
    air = _air_hint(state)
    _, normal = skin_heights(extent, air)
    rot = view_from_scan(extent, normal, origin)
    place = Placement(origin, rot[:3, :3], extent)
    diag = float(np.linalg.norm(np.ptp(place.view_mm(extent), axis=0)))
    radius = opts.seam_radius_mm or float(np.clip(0.004 * diag, 1.0, 15.0))
    window = OfflineWindow()
    vis = Visualizer(window)
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", list(BACKGROUND_RGB))
    vis["/Background"].set_property("bottom_color", list(BACKGROUND_RGB))
    top = _cloud(vis, state, opts, place)
    _seams(vis, devs, opts, place, radius)
    _paths(vis, state, scan_from_robot, opts, place)
    _markers(vis, markers, opts, place, radius)
    _nominal(vis, design, place, radius)
    scale_mm, guide_labels = guides(vis, place, scan_from_robot, opts.robot_text, opts.has_robot)
    vis["gluekit"].set_transform(place.node_transform())
    labels = seam_labels(devs, place, opts.seam_ok) + design_labels(design, place)
    labels += guide_labels
    n_total = len(state.cloud) if state.cloud is not None else 0
    return View(
        window.blobs(),
        top,
        min(n_total, opts.max_points),
        n_total,
        scale_mm,
        _layers(window),
        labels,
        place.box_m(),
    )


def _layers(window: OfflineWindow) -> dict[str, list[str]]:
    """Layer name → its node path, for the layers the scene has."""
    parts = LAYER_ROOT.strip("/").split("/")
    node = window.tree
    for part in parts:
        if part not in node:
            return {}
        node = node[part]
    return {name: [*parts, name] for name in node}


def build_scene(
    state: ScanState,
    devs: list[SeamDeviation],
    markers: Markers,
    scan_from_robot: FloatArray,
    opts: SceneOptions,
    design: list[DesignSeam] | None = None,
) -> str:
    """The static viewer page (HTML text) of ``build_view``; empty when nothing to draw."""
    from ._viewer import static_view

    view = build_view(state, devs, markers, scan_from_robot, opts, design)
    return static_view(view) if view is not None else ""


def _extent_points(
    state: ScanState, devs: list[SeamDeviation], design: list[DesignSeam]
) -> FloatArray | None:
    if state.cloud is not None and len(state.cloud) >= 3:
        pts = state.cloud.points
        return pts[downsample_index(len(pts), 50_000, seed=1)]
    seam_pts = [d.points for d in devs if len(d.points)] + [d.points for d in design]
    if seam_pts:
        return np.concatenate(seam_pts)
    return None


def _air_hint(state: ScanState) -> FloatArray | None:
    normals = [s.skin_normals for s in state.seams if len(s.skin_normals)]
    if normals:
        return np.concatenate(normals).mean(axis=0)
    normals = [c.skin_normals for c in state.curves if len(c.skin_normals)]
    return np.concatenate(normals).mean(axis=0) if normals else None
