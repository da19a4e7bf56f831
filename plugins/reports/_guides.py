"""Where the 3-D view's drawing sits, and its guides: a scale bar, the robot base's
axes and the direction to the robot base, plus the seams' labels.

Frames: ``scan`` (mm, the input's), node-local (scan minus ``origin``, metres: what
meshcat receives) and ``view`` (the local frame turned by ``rot`` = view_from_scan:
x along the panel, z out of the skin into the air; metres in the page's scene).
"""

from __future__ import annotations

import math

import numpy as np

from ._analysis import FloatArray, SeamDeviation
from ._meshcat import geometry as g
from ._offline_window import as_columns

_M = 1e-3  # m per mm
#: Scale bar lengths to choose from, mm.
NICE_MM = (5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 2500, 5000)
AXIS_RGB = ((0.85, 0.1, 0.1), (0.1, 0.6, 0.1), (0.1, 0.25, 0.9))
GUIDE_RGB = (0.1, 0.1, 0.1)
BASE_RGB = (0.55, 0.2, 0.7)


class Placement:
    """Where the drawing sits: scan-frame mm → node-local metres → view frame.

    origin : (3,) scan-frame mm at the drawing's centre; rot : (3, 3) view_from_scan;
    extent : (N, 3) scan-frame points that span the panel. The view frame is the
    turned local frame shifted so that the panel's box is centred on 0 (the camera
    orbits about 0: meshcat's orbit controls take their target in the camera
    parent's frame, which is only the scene's at the origin).
    """

    def __init__(self, origin: FloatArray, rot: FloatArray, extent: FloatArray) -> None:
        self.origin, self.rot, self.extent = origin, rot, extent
        v = (np.asarray(extent, dtype=float) - origin) @ rot.T
        self.shift_mm = 0.5 * (v.min(axis=0) + v.max(axis=0))
        self._box = np.stack([v.min(axis=0), v.max(axis=0)]) - self.shift_mm

    @property
    def up_scan(self) -> FloatArray:
        """(3,) the panel's air-side normal in the scan frame."""
        return self.rot[2]

    def node_transform(self) -> FloatArray:
        """(4, 4) world_from_local of the ``gluekit`` node (metres)."""
        out = np.eye(4)
        out[:3, :3] = self.rot
        out[:3, 3] = -self.shift_mm * _M
        return out

    def local(self, pts: FloatArray) -> FloatArray:
        """Scan-frame mm → node-local metres."""
        return (np.asarray(pts, dtype=float) - self.origin) * _M

    def view_mm(self, pts: FloatArray) -> FloatArray:
        """Scan-frame mm → view-frame mm."""
        return (np.asarray(pts, dtype=float) - self.origin) @ self.rot.T - self.shift_mm

    def local_from_view(self, v_mm: FloatArray) -> FloatArray:
        """View-frame mm → node-local metres."""
        return ((np.asarray(v_mm, dtype=float) + self.shift_mm) @ self.rot) * _M

    def box_mm(self) -> FloatArray:
        """(2, 3) min and max of the panel in the view frame, mm (centred on 0)."""
        return self._box.copy()

    def box_m(self) -> FloatArray:
        """(2, 3) the same in metres."""
        return self.box_mm() * _M


def nice_length_mm(target_mm: float) -> float:
    """The longest of ``NICE_MM`` not above ``target_mm`` (the shortest if none is)."""
    fits = [n for n in NICE_MM if n <= target_mm]
    return float(fits[-1] if fits else NICE_MM[0])


def _label(text: str, v_mm: FloatArray, layer: str, cls: str) -> dict:
    return {"t": text, "p": [float(x) * _M for x in v_mm], "layer": layer, "c": cls}


def _segments(vis_node, place: Placement, pairs_v_mm: list, rgb: list) -> None:
    pos = place.local_from_view(np.reshape(pairs_v_mm, (-1, 3)))
    col = np.repeat(np.reshape(rgb, (-1, 3)), 2, axis=0)
    geom = g.PointsGeometry(as_columns(pos, np.float32), as_columns(col, np.float32))
    mat = g.LineBasicMaterial(vertexColors=True, depthTest=False)
    vis_node.set_object(g.LineSegments(geom, mat))


def _arrow(a: FloatArray, b: FloatArray, head: float) -> list:
    """Segments of an arrow from a to b (view mm) with a two-stroke head."""
    d = b - a
    n = d / max(float(np.linalg.norm(d)), 1e-9)
    side = np.cross(n, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-6:
        side = np.array([1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    tip1, tip2 = b - head * (n - 0.5 * side), b - head * (n + 0.5 * side)
    return [[a, b], [b, tip1], [b, tip2]]


def guides(
    vis, place: Placement, scan_from_robot: FloatArray, robot_text: str, has_robot: bool
) -> tuple[float, list[dict]]:
    """Draw the scale bar, the base axes and the way to the robot base; (bar mm, labels)."""
    (x0, y0, z0), (x1, y1, _) = place.box_mm()
    dx, dy = x1 - x0, y1 - y0
    bar = nice_length_mm(0.3 * dx)
    y_bar, tick = y0 - 0.08 * max(dy, bar), 0.06 * bar
    a, b = np.array([x0, y_bar, z0]), np.array([x0 + bar, y_bar, z0])
    up = np.array([0.0, tick, 0.0])
    pairs = [[a, b], [a, a + up], [b, b + up]]
    _segments(vis["gluekit/guides/scale"], place, pairs, [GUIDE_RGB] * 3)
    labels = [_label(f"{bar:g} mm", 0.5 * (a + b) - up, "guides", "guide")]
    who = "robot" if has_robot else "scan"
    axes = scan_from_robot[:3, :3] if has_robot else np.eye(3)
    corner, arm = np.array([x1, y_bar, z0]), 0.5 * bar
    pairs, cols = [], []
    for k, name in enumerate("XYZ"):
        tip = corner + arm * (place.rot @ axes[:, k])
        pairs += _arrow(corner, tip, 0.15 * arm)
        cols += [AXIS_RGB[k]] * 3
        labels.append(_label(f"{who} {name}", tip, "guides", f"axis a{name.lower()}"))
    _segments(vis["gluekit/guides/axes"], place, pairs, cols)
    if has_robot:
        labels += _base(vis, place, scan_from_robot, robot_text)
    return bar, labels


def _base(vis, place: Placement, scan_from_robot: FloatArray, robot_text: str) -> list[dict]:
    """An arrow in the panel's plane from its edge towards the robot base, labelled with
    the distance (and the height of the base below or above the skin, when it is)."""
    (x0, y0, _), (x1, y1, z1) = place.box_mm()
    d = place.view_mm(scan_from_robot[:3, 3][None])[0]
    h = np.array([d[0], d[1], 0.0])
    hn, dist = float(np.linalg.norm(h)), float(np.linalg.norm(d))
    if hn < 1e-6:
        return []
    h /= hn
    t = min(0.5 * (x1 - x0) / max(abs(h[0]), 1e-9), 0.5 * (y1 - y0) / max(abs(h[1]), 1e-9))
    start = np.array([0.0, 0.0, z1]) + t * h
    size = 0.15 * float(np.linalg.norm([x1 - x0, y1 - y0]))
    end = start + size * h
    _segments(vis["gluekit/guides/base"], place, _arrow(start, end, 0.25 * size), [BASE_RGB] * 3)
    text = f"{robot_text}: {distance_text(dist)} this way"
    if abs(d[2]) >= 50.0:
        text += f", {distance_text(abs(d[2]))} {'below' if d[2] < 0 else 'above'} the skin"
    return [_label(text, end, "guides", "base")]


def seam_labels(
    devs: list[SeamDeviation], place: Placement, seam_ok: dict[str, bool]
) -> list[dict]:
    """One label per seam, over its corner, alternating along the panel so that the two
    seams of one stringer do not cover each other."""
    out = []
    for i, dev in enumerate(devs):
        if len(dev.points) == 0:
            continue
        k = round((0.3 if i % 2 == 0 else 0.7) * (len(dev.points) - 1))
        v = place.view_mm(dev.points[k][None])[0] + [0.0, 0.0, 4.0]
        ok = seam_ok.get(dev.seam_id, True)
        out.append(_label(dev.seam_id, v, "labels", "seam ok" if ok else "seam bad"))
    return out


def design_labels(design, place: Placement) -> list[dict]:
    """One label per placed design seam (``_nominal.DesignSeam``), half-way along it,
    in the ``nominal`` layer; red when it holds the scan."""
    out = []
    for seam in design:
        k = int(np.argmin(np.abs(seam.s_mm - 0.5 * (seam.s_mm.min() + seam.s_mm.max()))))
        v = place.view_mm(seam.points[k][None])[0] + [0.0, 0.0, 4.0]
        out.append(_label(seam.id, v, "nominal", "nominal bad" if seam.holds else "nominal"))
    return out


def distance_text(mm: float) -> str:
    """``2.9 m`` or ``350 mm``."""
    return f"{mm / 1000:.1f} m" if math.isfinite(mm) and mm >= 1000 else f"{mm:.0f} mm"
