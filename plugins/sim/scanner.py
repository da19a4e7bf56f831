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

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gluekit_plugins.sim.artefacts import GHOST, MIXED, ArtefactModel
from gluekit_plugins.sim.geometry import PanelShape
from gluekit_plugins.sim.spec import ScannerSpec
from numpy.typing import NDArray

from gluekit.api import FloatArray


@dataclass(frozen=True)
class PassScan:
    """Points of one pass (or of a chunk of its lines), panel frame.

    points : (N, 3) float64, mm. normals : (N, 3) true unit normals facing the scanner.
    intensity : (N,) float64 in [0, 1]. line : (N,) int line index within the pass.
    label : (N,) uint8 artefact label (``artefacts.LABELS``).
    line_x_mm : (L,) nominal x of each line. origins : (L, 3) scanner origin per line.
    stats : artefact counters (empty without artefacts).
    """

    stringer: int
    tilt_deg: float
    points: FloatArray
    normals: FloatArray
    intensity: FloatArray
    line: NDArray[np.int64]
    label: NDArray[np.uint8]
    line_x_mm: FloatArray
    origins: FloatArray
    stats: dict[str, int] = field(default_factory=dict)


_ARRAY_FIELDS = ("points", "normals", "intensity", "line", "label", "line_x_mm", "origins")


def make_scene(vertices: FloatArray, triangles: NDArray[np.int32]):
    """An open3d ``RaycastingScene`` holding the mesh (panel frame)."""
    import open3d as o3d

    mesh = o3d.t.geometry.TriangleMesh()
    mesh.vertex.positions = o3d.core.Tensor(vertices.astype(np.float32))
    mesh.triangle.indices = o3d.core.Tensor(triangles.astype(np.int32))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(mesh)
    return scene


def pass_lines_x(shape: PanelShape, sc: ScannerSpec) -> FloatArray:
    """(L,) nominal x (panel frame, mm) of every line of a pass: the whole panel length."""
    half = shape.length / 2.0
    return np.arange(-half, half + 1e-9, sc.line_pitch_mm)


def pass_rays(
    shape: PanelShape,
    xs: FloatArray,
    y_centre: float,
    tilt_rad: float,
    sc: ScannerSpec,
    u: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Rays of the lines at ``xs`` of one pass, panel frame.

    Returns origins (L, 3), unit ray directions (L, P, 3), view axes (L, 3) and
    unit travel directions (L, 3). ``u`` (P,): lateral stripe positions at the
    aim point (mm); default the stripe's ``point_pitch_mm`` raster.
    """
    pts, tx, ty, nrm = shape.frame_at(xs, y_centre)
    aim = pts + sc.aim_height_mm * nrm
    back = np.cos(tilt_rad) * nrm + np.sin(tilt_rad) * ty
    lateral = np.cos(tilt_rad) * ty - np.sin(tilt_rad) * nrm
    origins = aim + sc.standoff_mm * back
    if u is None:
        n_pts = round(sc.stripe_width_mm / sc.point_pitch_mm) + 1
        u = np.linspace(-sc.stripe_width_mm / 2, sc.stripe_width_mm / 2, n_pts)
    targets = aim[:, None, :] + u[None, :, None] * lateral[:, None, :]
    dirs = targets - origins[:, None, :]
    dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
    return origins, dirs, -back, tx


def _keep_lines(xs: FloatArray, sc: ScannerSpec, rng: np.random.Generator) -> NDArray[np.bool_]:
    """(L,) mask of lines that were recorded (dropped stretches removed)."""
    keep = np.ones(xs.shape[0], dtype=bool)
    n_gaps = rng.poisson(sc.gaps_per_pass) if sc.gaps_per_pass > 0 else 0
    lo, hi = sorted(sc.gap_length_mm)
    for _ in range(n_gaps):
        start = rng.uniform(xs[0], xs[-1])
        keep &= ~((xs >= start) & (xs < start + rng.uniform(lo, hi)))
    return keep


def join_chunks(chunks: list[PassScan]) -> PassScan:
    """One ``PassScan`` from the chunks of a pass (in order)."""
    if len(chunks) == 1:
        return chunks[0]
    cat = np.concatenate
    return PassScan(
        chunks[0].stringer,
        chunks[0].tilt_deg,
        *(cat([getattr(c, f) for c in chunks]) for f in _ARRAY_FIELDS),
        stats=sum_stats(c.stats for c in chunks),
    )


def sum_stats(stats: Iterable[dict[str, int]]) -> dict[str, int]:
    """Add artefact counters key by key."""
    out: dict[str, int] = {}
    for st in stats:
        for k, v in st.items():
            out[k] = out.get(k, 0) + v
    return out


def pass_chunks(
    scene: object,
    shape: PanelShape,
    stringer: int,
    tilt_deg: float,
    sc: ScannerSpec,
    rng: np.random.Generator,
    artefacts: ArtefactModel | None = None,
    pass_index: int = 0,
) -> Iterator[PassScan]:
    """One pass, ``sc.chunk_lines`` lines at a time (all at once when 0).

    Draws from ``rng`` in a fixed order per chunk; the dropped stretches of the
    whole pass are drawn during the first chunk. ``artefacts`` (optional) adds
    ghosts and mixed points from its own generator.
    """
    xs = pass_lines_x(shape, sc)
    step = sc.chunk_lines or len(xs)
    starts = list(range(0, len(xs), step))
    strays = np.diff(np.round(np.linspace(0, sc.stray_points, len(starts) + 1))).astype(int)
    keep: list[NDArray[np.bool_]] = []
    for k, a in enumerate(starts):
        ctx = Chunk(xs, a, min(a + step, len(xs)), int(strays[k]))
        art_rng = artefacts.rng(pass_index, k) if artefacts is not None else None
        yield _scan_chunk(scene, shape, stringer, tilt_deg, sc, rng, ctx, keep, artefacts, art_rng)


@dataclass(frozen=True)
class Chunk:
    """Lines ``a:b`` of a pass whose line positions are ``xs`` (mm), with ``strays`` strays."""

    xs: FloatArray
    a: int
    b: int
    strays: int


def _scan_chunk(
    scene: object,
    shape: PanelShape,
    stringer: int,
    tilt_deg: float,
    sc: ScannerSpec,
    rng: np.random.Generator,
    ctx: Chunk,
    keep: list[NDArray[np.bool_]],
    artefacts: ArtefactModel | None,
    art_rng: np.random.Generator | None,
) -> PassScan:
    """Lines ``ctx.a:ctx.b`` of a pass; ``keep`` holds the pass's line mask once drawn."""
    xs = ctx.xs[ctx.a : ctx.b]
    rays = pass_rays(shape, xs, shape.centres[stringer], np.radians(tilt_deg), sc)
    pts, n, inten, line, label, stats = record_rays(
        scene, rays, sc, rng, ctx, keep, artefacts, art_rng
    )
    return PassScan(stringer, tilt_deg, pts, n, inten, line, label, xs, rays[0], stats=stats)


def record_rays(
    scene: object,
    rays: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    sc: ScannerSpec,
    rng: np.random.Generator,
    ctx: Chunk,
    keep: list[NDArray[np.bool_]],
    artefacts: ArtefactModel | None,
    art_rng: np.random.Generator | None,
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64], Any, dict[str, int]]:
    """What the scanner records of the lines ``ctx.a:ctx.b`` whose rays are given.

    ``rays``: origins (L, 3), unit directions (L, P, 3), view axes (L, 3), travel
    directions (L, 3), as ``pass_rays`` returns them (any pass geometry: the
    replay of a scan program gives its own). Returns points, normals, intensity,
    line index, label and artefact counters, sorted by line.
    """
    origins, dirs, view, travel = rays
    t_hit, nrm, cos_inc = _cast(scene, origins, dirs)
    depth = t_hit * np.sum(dirs * view[:, None, :], axis=2) - sc.standoff_mm
    cos_max = np.cos(np.radians(sc.max_incidence_deg))
    cos_soft = np.cos(np.radians(sc.max_incidence_deg - 12.0))
    p_keep = np.clip((cos_inc - cos_max) / (cos_soft - cos_max), 0.0, 1.0)
    ok = np.isfinite(t_hit) & (np.abs(depth) <= sc.depth_mm)
    ok &= rng.random(ok.shape) < p_keep
    if not keep:
        keep.append(_keep_lines(ctx.xs, sc, rng))
    ok &= keep[0][ctx.a : ctx.b, None]
    if sc.camera_baseline_mm > 0:
        cams = origins + sc.camera_baseline_mm * travel
        ok[ok] = _camera_sees(scene, origins, dirs, t_hit, nrm, cams, ok)
    out, stats = _points(origins, dirs, t_hit, nrm, cos_inc, ok, sc, rng, ctx, artefacts, art_rng)
    if artefacts is not None and art_rng is not None:
        mix = artefacts.mixed(scene, origins, dirs, t_hit, ok, ctx.a, art_rng)
        out.append(mix.points, mix.normals, mix.intensity, mix.line, MIXED)
        stats |= {"occluding_jumps": mix.jumps, "mixed_jumps": mix.jumps_mixed}
        stats["mixed_points"] = len(mix.points)
    pts, n, inten, line, label = out.sorted()
    return pts, n, inten, line, label, stats


def _cast(
    scene: object, origins: FloatArray, dirs: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Cast every ray: hit distance (L, P) (inf = none), normals (L, P, 3), |cos incidence|."""
    import open3d as o3d

    n_lines, n_pts = dirs.shape[:2]
    rays = np.concatenate([np.repeat(origins[:, None, :], n_pts, 1), dirs], axis=2)
    hit = scene.cast_rays(o3d.core.Tensor(rays.reshape(-1, 6).astype(np.float32)))
    del rays
    t_hit = hit["t_hit"].numpy().astype(float).reshape(n_lines, n_pts)
    nrm = hit["primitive_normals"].numpy().astype(float).reshape(n_lines, n_pts, 3)
    return t_hit, nrm, np.abs(np.sum(nrm * dirs, axis=2))


class _Parts:
    """Points of a chunk collected in parts, sorted by line at the end (stable)."""

    def __init__(self) -> None:
        self.parts: list[tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64], Any]] = []

    def append(
        self, pts: FloatArray, n: FloatArray, inten: FloatArray, line: NDArray[np.int64], label: Any
    ) -> None:
        lab = np.broadcast_to(np.asarray(label, np.uint8), (len(pts),))
        self.parts.append((pts, n, inten, line, lab))

    def sorted(self) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64], Any]:
        cols = [np.concatenate([p[k] for p in self.parts]) for k in range(5)]
        order = np.argsort(cols[3], kind="stable")
        pts, n, inten, line, label = (c[order] for c in cols)
        return pts, n, inten, line, label


def _points(
    origins: FloatArray,
    dirs: FloatArray,
    t_hit: FloatArray,
    nrm: FloatArray,
    cos_inc: FloatArray,
    ok: NDArray[np.bool_],
    sc: ScannerSpec,
    rng: np.random.Generator,
    ctx: Chunk,
    artefacts: ArtefactModel | None,
    art_rng: np.random.Generator | None,
) -> tuple[_Parts, dict[str, int]]:
    """The recorded hits made noisy (range noise, gross outliers, ghosts) and the strays."""
    line_idx, pt_idx = np.nonzero(ok)
    t = t_hit[line_idx, pt_idx] + rng.normal(0.0, sc.range_sigma_mm, line_idx.shape[0])
    gross = rng.random(t.shape[0]) < sc.outlier_fraction
    t[gross] += rng.uniform(-sc.outlier_range_mm, sc.outlier_range_mm, int(gross.sum()))
    d = dirs[line_idx, pt_idx]
    n = nrm[line_idx, pt_idx]
    n *= -np.sign(np.sum(n * d, axis=1))[:, None]
    inten = np.clip(cos_inc[line_idx, pt_idx] * rng.normal(1.0, 0.03, t.shape[0]), 0.0, 1.0)
    label = gross.astype(np.uint8)
    stats: dict[str, int] = {}
    if artefacts is not None and art_rng is not None:
        hits = origins[line_idx] + t_hit[line_idx, pt_idx, None] * d
        g = artefacts.ghosts(hits, n, ~gross, art_rng)
        t[g.mask] += g.depth_mm[g.mask] / cos_inc[line_idx, pt_idx][g.mask]
        label[g.mask] = GHOST
        stats = {"ghost_points": int(g.mask.sum()), "ghost_zone_points": g.zone_points}
        stats["ghost_clusters"] = g.clusters
    out = _Parts()
    out.append(origins[line_idx] + t[:, None] * d, n, inten, line_idx + ctx.a, label)
    stray = _stray_points(origins, dirs, t_hit, ok, sc, rng, ctx.strays)
    if stray[0].shape[0]:
        inten_s = rng.uniform(0.0, 0.2, stray[0].shape[0])
        out.append(stray[0], -dirs[stray[1], stray[2]], inten_s, stray[1] + ctx.a, 2)
    return out, stats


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
    count: int,
) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.int64]]:
    """``count`` points in the air between the scanner and the surface, on recorded lines."""
    lines, cols = np.nonzero(ok)
    if count == 0 or lines.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64)
    pick = rng.integers(0, lines.shape[0], count)
    li, ci = lines[pick], cols[pick]
    near = sc.standoff_mm - sc.depth_mm
    t = rng.uniform(near, np.maximum(near, t_hit[li, ci] - 3.0))
    return origins[li] + t[:, None] * dirs[li, ci], li.astype(np.int64), ci.astype(np.int64)
