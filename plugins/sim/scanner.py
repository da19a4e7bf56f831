"""A line-laser scanner moved along each stringer, ray cast against the panel mesh.

Per pass (one stringer, one tilt) the scanner travels along the stringer's
nominal centre line (the skin line it would be programmed on, without the
bow). Each line is a fan of rays from the scanner origin ``standoff_mm`` from
an aim point ``aim_height_mm`` above the skin, tilted by ``tilt`` about the
travel direction (+tilt puts the scanner on the panel's +y side). All rays of
a pass go to open3d's ``RaycastingScene`` in one call; what comes back is
thinned by depth of field, grazing incidence and the camera's line of sight
(a triangulating scanner only records a lit point its camera also sees; the
camera sits ``camera_baseline_mm`` ahead of the laser along the travel), then
made noisy: Gaussian
range noise along the ray, a few gross range outliers, dropped stretches of
lines and a few stray points in the air. Everything is in the panel frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gluekit_plugins.sim.geometry import PanelShape
from gluekit_plugins.sim.spec import ScannerSpec
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PassScan:
    """Points of one pass, panel frame.

    points : (N, 3) float64, mm. normals : (N, 3) true unit normals facing the scanner.
    intensity : (N,) float64 in [0, 1]. line : (N,) int line index within the pass.
    line_x_mm : (L,) nominal x of each line. origins : (L, 3) scanner origin per line.
    """

    stringer: int
    tilt_deg: float
    points: FloatArray
    normals: FloatArray
    intensity: FloatArray
    line: NDArray[np.int64]
    line_x_mm: FloatArray
    origins: FloatArray


def make_scene(vertices: FloatArray, triangles: NDArray[np.int32]):
    """An open3d ``RaycastingScene`` holding the mesh (panel frame)."""
    import open3d as o3d

    mesh = o3d.t.geometry.TriangleMesh()
    mesh.vertex.positions = o3d.core.Tensor(vertices.astype(np.float32))
    mesh.triangle.indices = o3d.core.Tensor(triangles.astype(np.int32))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(mesh)
    return scene


def _pass_rays(
    shape: PanelShape, y_centre: float, tilt_rad: float, sc: ScannerSpec
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Rays of one pass, panel frame.

    Returns origins (L, 3), unit ray directions (L, P, 3), view axes (L, 3),
    nominal line x (L,) and unit travel directions (L, 3).
    """
    half = shape.length / 2.0
    xs = np.arange(-half, half + 1e-9, sc.line_pitch_mm)
    pts, tx, ty, nrm = shape.frame_at(xs, y_centre)
    aim = pts + sc.aim_height_mm * nrm
    back = np.cos(tilt_rad) * nrm + np.sin(tilt_rad) * ty
    lateral = np.cos(tilt_rad) * ty - np.sin(tilt_rad) * nrm
    origins = aim + sc.standoff_mm * back
    n_pts = round(sc.stripe_width_mm / sc.point_pitch_mm) + 1
    u = np.linspace(-sc.stripe_width_mm / 2, sc.stripe_width_mm / 2, n_pts)
    targets = aim[:, None, :] + u[None, :, None] * lateral[:, None, :]
    dirs = targets - origins[:, None, :]
    dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
    return origins, dirs, -back, xs, tx


def _keep_lines(xs: FloatArray, sc: ScannerSpec, rng: np.random.Generator) -> NDArray[np.bool_]:
    """(L,) mask of lines that were recorded (dropped stretches removed)."""
    keep = np.ones(xs.shape[0], dtype=bool)
    n_gaps = rng.poisson(sc.gaps_per_pass) if sc.gaps_per_pass > 0 else 0
    lo, hi = sorted(sc.gap_length_mm)
    for _ in range(n_gaps):
        start = rng.uniform(xs[0], xs[-1])
        keep &= ~((xs >= start) & (xs < start + rng.uniform(lo, hi)))
    return keep


def scan_pass(
    scene: object,
    shape: PanelShape,
    stringer: int,
    tilt_deg: float,
    sc: ScannerSpec,
    rng: np.random.Generator,
) -> PassScan:
    """Simulate one pass along stringer ``stringer`` at ``tilt_deg``."""
    import open3d as o3d

    origins, dirs, view, xs, travel = _pass_rays(
        shape, shape.centres[stringer], np.radians(tilt_deg), sc
    )
    n_lines, n_pts = dirs.shape[:2]
    rays = np.concatenate([np.repeat(origins[:, None, :], n_pts, 1), dirs], axis=2)
    hit = scene.cast_rays(o3d.core.Tensor(rays.reshape(-1, 6).astype(np.float32)))
    t_hit = hit["t_hit"].numpy().astype(float).reshape(n_lines, n_pts)
    nrm = hit["primitive_normals"].numpy().astype(float).reshape(n_lines, n_pts, 3)
    cos_inc = np.abs(np.sum(nrm * dirs, axis=2))
    depth = t_hit * np.sum(dirs * view[:, None, :], axis=2) - sc.standoff_mm
    cos_max = np.cos(np.radians(sc.max_incidence_deg))
    cos_soft = np.cos(np.radians(sc.max_incidence_deg - 12.0))
    p_keep = np.clip((cos_inc - cos_max) / (cos_soft - cos_max), 0.0, 1.0)
    ok = np.isfinite(t_hit) & (np.abs(depth) <= sc.depth_mm)
    ok &= rng.random(ok.shape) < p_keep
    ok &= _keep_lines(xs, sc, rng)[:, None]
    if sc.camera_baseline_mm > 0:
        cams = origins + sc.camera_baseline_mm * travel
        ok[ok] = _camera_sees(scene, origins, dirs, t_hit, nrm, cams, ok)
    line_idx, pt_idx = np.nonzero(ok)
    t = t_hit[line_idx, pt_idx] + rng.normal(0.0, sc.range_sigma_mm, line_idx.shape[0])
    gross = rng.random(t.shape[0]) < sc.outlier_fraction
    t[gross] += rng.uniform(-sc.outlier_range_mm, sc.outlier_range_mm, int(gross.sum()))
    d = dirs[line_idx, pt_idx]
    n = nrm[line_idx, pt_idx]
    n *= -np.sign(np.sum(n * d, axis=1))[:, None]
    inten = np.clip(cos_inc[line_idx, pt_idx] * rng.normal(1.0, 0.03, t.shape[0]), 0.0, 1.0)
    pts = origins[line_idx] + t[:, None] * d
    stray = _stray_points(origins, dirs, t_hit, ok, sc, rng)
    if stray[0].shape[0]:
        pts = np.concatenate([pts, stray[0]])
        n = np.concatenate([n, -dirs[stray[1], stray[2]]])
        inten = np.concatenate([inten, rng.uniform(0.0, 0.2, stray[0].shape[0])])
        line_idx = np.concatenate([line_idx, stray[1]])
    order = np.argsort(line_idx, kind="stable")
    return PassScan(
        stringer, tilt_deg, pts[order], n[order], inten[order], line_idx[order], xs, origins
    )


def _camera_sees(
    scene: object,
    origins: FloatArray,
    dirs: FloatArray,
    t_hit: FloatArray,
    nrm: FloatArray,
    cams: FloatArray,
    ok: NDArray[np.bool_],
) -> NDArray[np.bool_]:
    """(M,) bool for the M ``ok`` hits: is the segment hit → camera free of the mesh?"""
    import open3d as o3d

    line_idx, pt_idx = np.nonzero(ok)
    d = dirs[line_idx, pt_idx]
    n = nrm[line_idx, pt_idx]
    n = n * -np.sign(np.sum(n * d, axis=1))[:, None]
    start = origins[line_idx] + t_hit[line_idx, pt_idx, None] * d + 1e-3 * n
    seg = cams[line_idx] - start
    rays = np.concatenate([start, seg], axis=1).astype(np.float32)
    hidden = scene.test_occlusions(o3d.core.Tensor(rays), tnear=1e-5, tfar=1.0).numpy()
    return ~hidden.astype(bool)


def _stray_points(
    origins: FloatArray,
    dirs: FloatArray,
    t_hit: FloatArray,
    ok: NDArray[np.bool_],
    sc: ScannerSpec,
    rng: np.random.Generator,
) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.int64]]:
    """A few points in the air between the scanner and the surface, on recorded lines."""
    lines, cols = np.nonzero(ok)
    if sc.stray_points == 0 or lines.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64)
    pick = rng.integers(0, lines.shape[0], sc.stray_points)
    li, ci = lines[pick], cols[pick]
    near = sc.standoff_mm - sc.depth_mm
    t = rng.uniform(near, np.maximum(near, t_hit[li, ci] - 3.0))
    return origins[li] + t[:, None] * dirs[li, ci], li.astype(np.int64), ci.astype(np.int64)
