"""Replay a scan program (``scanpath.json``) on a simulated panel instead of the raster.

``gluekit simulate SPEC --scanpath DIR/scanpath.json`` scans the panel along the
program's passes: the scanner goes where the program sends it, in the robot frame
(``ScanPass.robot_from_tcp``, the TCP being the stripe centre), and the panel lies
where the simulator's cell holds it (``robot_from_panel``), so a program planned
with a wrong placement misses here as it would in the cell. Per pass, lines every
``scanner.line_pitch_mm`` of the spec along the TCP's path over its scanning poses
(roles other than approach and retract; positions interpolated linearly, axes
likewise and re-orthonormalised). Each line is the fan of the simulator's scanner
(``scanner.record_rays``: depth of field, incidence, camera shadowing, noise,
gaps, strays, artefacts) from the scanner origin ``stand_off_mm`` behind the TCP
along its z, across the TCP's y.

Which scanner: the geometry the program was planned for — ``stand_off_mm``,
``stripe_width_mm`` and ``depth_of_field_mm`` of the scanpath's ``scanner`` block
replace the spec's ``standoff_mm``, ``stripe_width_mm`` and ``depth_mm``; the rest
(line and point pitch, noise, camera baseline, incidence, artefacts) stays the
spec's. The scene is the whole panel even when ``scanner.chunk_lines`` is set.
The truth is the same as for the raster, plus ``scanpath`` (file, sha256, passes).
"""

from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from gluekit_plugins.sim.scanner import Chunk, PassScan, make_scene, record_rays
from gluekit_plugins.sim.simulate import SimulatedScan, _assemble, prepare, robot_from_panel
from gluekit_plugins.sim.spec import PanelSpec, ScannerSpec
from numpy.typing import NDArray

from gluekit.api import FloatArray, ScanPathFile, arc_length_mm, invert_transform

AIR_ROLES = ("approach", "retract")


def replay_scanner(spec: PanelSpec, path: ScanPathFile) -> ScannerSpec:
    """The spec's scanner with the program's stand-off, stripe width and depth of field."""
    block = path.scanner
    return spec.scanner.model_copy(
        update={
            "standoff_mm": float(block["stand_off_mm"]),
            "stripe_width_mm": float(block["stripe_width_mm"]),
            "depth_mm": float(block["depth_of_field_mm"]),
        }
    )


def line_poses(panel_from_tcp: FloatArray, pitch_mm: float) -> tuple[FloatArray, FloatArray]:
    """(arc length (L,), poses (L, 4, 4)) every ``pitch_mm`` along the TCP path."""
    pos = panel_from_tcp[:, :3, 3]
    s = arc_length_mm(pos)
    t = np.arange(0.0, s[-1] + 1e-9, pitch_mm)
    out = np.tile(np.eye(4), (len(t), 1, 1))
    for k in range(3):
        out[:, k, 3] = np.interp(t, s, pos[:, k])
    axes = [
        np.column_stack([np.interp(t, s, panel_from_tcp[:, r, c]) for r in range(3)])
        for c in (0, 2)
    ]
    z = axes[1] / np.linalg.norm(axes[1], axis=1, keepdims=True)
    x = axes[0] - np.sum(axes[0] * z, axis=1, keepdims=True) * z
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    out[:, :3, 0], out[:, :3, 1], out[:, :3, 2] = x, np.cross(z, x), z
    return t, out


def line_rays(
    poses: FloatArray, sc: ScannerSpec
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Rays of lines whose TCP (stripe centre) poses are ``poses``: as ``pass_rays``."""
    tcp, y, z = poses[:, :3, 3], poses[:, :3, 1], poses[:, :3, 2]
    origins = tcp - sc.standoff_mm * z
    n_pts = round(sc.stripe_width_mm / sc.point_pitch_mm) + 1
    u = np.linspace(-sc.stripe_width_mm / 2, sc.stripe_width_mm / 2, n_pts)
    targets = tcp[:, None, :] + u[None, :, None] * y[:, None, :]
    dirs = targets - origins[:, None, :]
    dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
    return origins, dirs, z.copy(), poses[:, :3, 0].copy()


def _pass_scan(
    scene: object, k: int, poses: FloatArray, tilt: float, sc: ScannerSpec, setup: Any
) -> PassScan:
    """One replayed pass, all lines at once, drawing from the setup's generator."""
    s, lines = line_poses(poses, sc.line_pitch_mm)
    rays = line_rays(lines, sc)
    art = setup.artefacts
    art_rng = art.rng(k, 0) if art is not None else None
    keep: list[NDArray[np.bool_]] = []
    pts, n, inten, line, label, stats = record_rays(
        scene, rays, sc, setup.rng, Chunk(s, 0, len(s), sc.stray_points), keep, art, art_rng
    )
    return PassScan(k, tilt, pts, n, inten, line, label, s, rays[0], stats=stats)


def simulate_replay(
    spec: PanelSpec, path: ScanPathFile, source: Path, seed: int | None = None, sealed: bool = False
) -> SimulatedScan:
    """The scan of ``spec`` along the passes of ``path`` (read from ``source``)."""
    sc = replay_scanner(spec, path)
    spec = spec.model_copy(update={"scanner": sc})
    setup = prepare(spec, seed, sealed)
    scene = setup.scene
    if scene is None:
        scene = make_scene(setup.mesh.vertices, setup.mesh.triangles)
    panel_from_robot = invert_transform(robot_from_panel())
    chunks = []
    for k, p in enumerate(path.passes):
        keep = [i for i, r in enumerate(p.roles) if r not in AIR_ROLES]
        robot = np.asarray(p.robot_from_tcp, dtype=float)[keep]
        poses = np.einsum("ij,mjk->mik", panel_from_robot, robot)
        chunks.append((k, _pass_scan(scene, k, poses, p.tilt_deg, sc, setup)))
    scan = _assemble(setup, chunks)
    truth = dict(scan.truth)
    truth["scanpath"] = {
        "file": str(source),
        "sha256": hashlib.sha256(Path(source).read_bytes()).hexdigest(),
        "passes": [{"id": p.id, "seams": p.seams, "tilt_deg": p.tilt_deg} for p in path.passes],
    }
    passes = tuple((p.lane, p.tilt_deg) for p in path.passes)
    scan = replace(scan, truth=truth, passes=passes)
    for arr in (scan.points, scan.normals, scan.intensity, scan.mesh_vertices, scan.labels):
        if arr is not None:
            arr.setflags(write=False)
    return scan
