"""The inspection page's 3-D view: the after-scan coloured by bead area deviation.

Every drawn point near a planned seam takes the colour of its nearest station's
area deviation from the plan (measured − planned, mm²) on a diverging ramp: blue
(too little) through white (as planned) to red (too much), the ramp spanning
± the planned section; a station without bead is drawn in magenta, points further
than ``NEAR_MM`` from every station in grey. The seams are drawn as lines in the
same colours. Plan frame (the plan's scan frame), shifted to the scan's centre and
scaled to metres (meshcat's unit), as the QA report's scene.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gluekit.api import FloatArray

from ._analysis import colormap, downsample_index, skin_heights
from ._meshcat import Visualizer
from ._meshcat import geometry as g
from ._offline_window import ColorPointsGeometry, OfflineWindow, as_columns
from ._scene import BACKGROUND_RGB, _safe, view_from_scan

NEAR_MM = 12.0
GAP_RGB = np.array([0.85, 0.0, 0.85])
GREY_RGB = np.array([0.62, 0.62, 0.62])
# Blue → white → red (diverging), for area deviation.
DIVERGING = np.array(
    [
        [0.13, 0.30, 0.80],
        [0.55, 0.70, 0.95],
        [0.97, 0.97, 0.97],
        [0.95, 0.60, 0.45],
        [0.80, 0.10, 0.10],
    ]
)
_M = 1e-3


def deviation_colours(dev: FloatArray, present: NDArray[np.bool_], scale: float) -> FloatArray:
    """(N, 3) RGB of area deviations ``dev`` (mm²) on ±``scale``; no bead magenta, NaN grey."""
    rgb = colormap(dev, -scale, scale, DIVERGING)
    rgb[~present] = GAP_RGB
    rgb[~np.isfinite(dev)] = GREY_RGB
    return rgb


def station_table(result: dict) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], list]:
    """All seams' station xyz (N, 3), area deviation (N,), present (N,), per-seam slices."""
    xyz, dev, present, seams = [], [], [], []
    for s in result.get("seams") or []:
        st = s.get("stations") or {}
        pts = np.asarray(st.get("xyz") or np.zeros((0, 3)), dtype=float).reshape(-1, 3)
        area = np.array([np.nan if a is None else a for a in st.get("area_mm2") or []], float)
        plan = s.get("planned_area_mm2")
        d = area - plan if isinstance(plan, int | float) else np.full(len(area), np.nan)
        obs = np.asarray(st.get("observed") or [], bool)
        d[~obs] = np.nan
        seams.append((s.get("id", ""), len(np.concatenate(xyz)) if xyz else 0, len(pts)))
        xyz.append(pts)
        dev.append(d)
        present.append(np.asarray(st.get("present") or [], bool) | ~obs)
    if not xyz:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool), []
    return np.concatenate(xyz), np.concatenate(dev), np.concatenate(present), seams


def build(
    points: FloatArray,
    result: dict,
    scale: float,
    max_points: int,
    size_mm: float,
    air_hint: FloatArray | None,
) -> str:
    """The static meshcat viewer page (HTML) of the scene (see the module docstring).

    points : (N, 3) the after-scan, plan frame, mm. air_hint : (3,) a direction into
    the air (the seams' mean skin normal), to put the panel face up.
    """
    xyz, dev, present, seams = station_table(result)
    if len(points) < 3 and len(xyz) < 2:
        return ""
    pts = points[downsample_index(len(points), max_points)] if len(points) else xyz
    origin = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    rgb = np.tile(GREY_RGB, (len(pts), 1))
    _, normal = skin_heights(pts, air_hint)
    if len(xyz):
        dist, idx = cKDTree(xyz).query(pts, distance_upper_bound=NEAR_MM)
        near = np.isfinite(dist)
        rgb[near] = deviation_colours(dev[idx[near]], present[idx[near]], scale)
    window = OfflineWindow()
    vis = Visualizer(window)
    for key in ("/Grid", "/Axes"):
        vis[key].set_property("visible", False)
    for key in ("top_color", "bottom_color"):
        vis["/Background"].set_property(key, list(BACKGROUND_RGB))
    col = np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)
    geom = ColorPointsGeometry(
        as_columns((pts - origin) * _M, np.float32), as_columns(col, np.uint8)
    )
    vis["gluekit/cloud"].set_object(g.Points(geom, g.PointsMaterial(size=size_mm * _M)))
    seam_rgb = deviation_colours(dev, present, scale)
    for sid, first, n in seams:
        if n < 2:
            continue
        line = as_columns((xyz[first : first + n] - origin) * _M, np.float32)
        colours = as_columns(seam_rgb[first : first + n], np.float32)
        vis["gluekit/seams"][_safe(sid)].set_object(
            g.Points(g.PointsGeometry(line, colours), g.PointsMaterial(size=3 * size_mm * _M))
        )
    view = view_from_scan(pts, normal, origin)
    vis["gluekit"].set_transform(view)
    _camera(vis, pts, origin, view)
    return window.get_scene()


def _camera(vis, extent_pts: FloatArray, origin: FloatArray, view_from: FloatArray) -> None:
    """Frame the panel from the air side, 35° off its normal, looking across its width
    (the QA report frames its own view in the page; this page keeps meshcat's camera)."""
    local = (extent_pts - origin) @ view_from[:3, :3].T
    half = 0.5 * np.ptp(local, axis=0) * _M
    tan_v = np.tan(np.deg2rad(75.0 / 2))
    dist = 1.6 * max(half[1] / tan_v, half[0] / (tan_v * 2.0), 0.05) + half[2]
    tilt = np.deg2rad(35.0)
    cam = dist * np.array([0.0, -np.sin(tilt), np.cos(tilt)])
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(cam[0]), float(cam[2]), float(-cam[1])]
    )
