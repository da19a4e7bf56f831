"""A sealed panel: every truth seam's bead (planned stretches and defects), its mesh, its truth.

Per seam the ``seal:`` spec gives the planned bead (``bead.fillet_section``) and
defect stretches [s0, s1) in arc length from the seam's first point (ordered along
+x), clipped to the seam; a seam's defects must not overlap. The after-scan is the
before-scan's panel plus these beads, scanned by the same scanner in the same
tracker frame with fresh noise (``simulate``).

Truth file ``<stem>.bead-truth.json`` (schema ``gluekit.bead-truth/1``, frame scan, mm):
``seams[]`` with ``id``, ``length_mm``, ``planned`` (the planned section's skin and
wall legs and area in the profile plane), ``volume_ml`` (bead volume) and
``stations`` at the truth seam's points (≤ 1 mm apart): ``s_mm``, ``xyz`` (the
corner), ``present``, ``skin_leg_mm`` (corner to the far toe on the skin),
``wall_leg_mm`` (corner to the toe on the wall; 0 off the wall), ``area_mm2``
(cross-section added over the bare surfaces), ``offset_mm`` (corner to the near
toe; 0 when the bead wets the corner), all measured in the plane perpendicular
to the seam; ``defects[]`` with ``kind``, ``seam``, ``s0_mm``, ``s1_mm``,
``length_mm``, ``start_xyz``, ``end_xyz`` and ``worst`` (gap: its length in mm;
thin: the least area, excess: the largest area, mm²; offset: the largest offset, mm).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gluekit_plugins.sim.bead import (
    CornerFrame,
    Section,
    corner_frame,
    fillet_section,
    offset_section,
)
from gluekit_plugins.sim.geometry import Corner, PanelMesh, PanelShape, grid_triangles, stringer_xs
from gluekit_plugins.sim.polygons import triangulate
from gluekit_plugins.sim.spec import BeadDefect, PanelSpec, SealSpec

from gluekit.api import FloatArray, apply_transform, arc_length_mm

BEAD_TRUTH_SCHEMA = "gluekit.bead-truth/1"
WORST_OF = {"gap": "length_mm", "thin": "area_mm2", "excess": "area_mm2", "offset": "offset_mm"}


@dataclass(frozen=True)
class Piece:
    """A stretch [s0, s1) (mm of arc) of one seam's bead: planned, a defect, or nothing."""

    s0: float
    s1: float
    section: Section | None
    defect: BeadDefect | None


@dataclass(frozen=True)
class SeamBead:
    """One sealed seam: its corner, stations (flat x, arc length) and pieces."""

    seam: Corner
    centre: float
    frame: CornerFrame
    xs: FloatArray
    s: FloatArray
    planned: Section
    pieces: tuple[Piece, ...]

    def x_at(self, s: float) -> float:
        """Flat x (panel frame) of arc length ``s`` along the seam."""
        return float(np.interp(s, self.s, self.xs))


def seam_beads(spec: PanelSpec, shape: PanelShape, seams: tuple[Corner, ...]) -> list[SeamBead]:
    """Every seam's bead layout for ``spec.seal`` (ValueError on an unknown seam id)."""
    seal = spec.seal or SealSpec()
    ids = [c.id for c in seams]
    unknown = sorted({d.seam for d in seal.defects} - set(ids))
    if unknown:
        raise ValueError(f"seal.defects: unknown seam {unknown}; the seams are {ids}")
    out = []
    for c in seams:
        i = int(c.stringer[1:])
        frame = corner_frame(shape.outlines[i], c.side)
        s = arc_length_mm(c.points)
        planned = fillet_section(frame, seal.skin_leg_mm, seal.wall_leg_mm, seal.bulge)
        pieces = _pieces(c.id, [d for d in seal.defects if d.seam == c.id], float(s[-1]))
        sections = tuple(
            Piece(p.s0, p.s1, _section_of(frame, planned, seal, p.defect), p.defect) for p in pieces
        )
        out.append(
            SeamBead(c, float(shape.centres[i]), frame, stringer_xs(spec, i), s, planned, sections)
        )
    return out


def _pieces(seam_id: str, defects: list[BeadDefect], length: float) -> list[Piece]:
    """Cut [0, length] into planned stretches and the defects (clipped, checked for overlap)."""
    out: list[Piece] = []
    at = 0.0
    for d in sorted(defects, key=lambda d: d.s0_mm):
        s0, s1 = min(d.s0_mm, length), min(d.s1_mm, length)
        if s0 < at - 1e-9:
            raise ValueError(f"seal.defects on {seam_id}: stretches overlap at {s0:.1f} mm")
        if s1 - s0 <= 1e-6:
            continue
        if s0 > at:
            out.append(Piece(at, s0, None, None))
        out.append(Piece(s0, s1, None, d))
        at = s1
    if at < length:
        out.append(Piece(at, length, None, None))
    return out


def _section_of(
    f: CornerFrame, planned: Section, seal: SealSpec, d: BeadDefect | None
) -> Section | None:
    if d is None:
        return planned
    if d.kind == "gap":
        return None
    if d.kind == "offset":
        return offset_section(f, planned.area_mm2, d.offset)
    k = d.legs_scale
    return fillet_section(f, k * seal.skin_leg_mm, k * seal.wall_leg_mm, seal.bulge)


def piece_xs(b: SeamBead, p: Piece) -> FloatArray:
    """Flat x of a piece's stations: its ends and the seam stations between them."""
    x0, x1 = b.x_at(p.s0), b.x_at(p.s1)
    inner = b.xs[(b.xs > x0 + 1e-6) & (b.xs < x1 - 1e-6)]
    return np.concatenate([[x0], inner, [x1]])


def profile_points(shape: PanelShape, centre: float, xs: FloatArray, vw: FloatArray) -> FloatArray:
    """(len(xs), K, 3) panel points of profile-plane points ``vw`` (K, 2) at stations ``xs``."""
    flat = np.stack(
        np.broadcast_arrays(xs[:, None], centre + vw[None, :, 0], vw[None, :, 1]), axis=-1
    )
    return shape.map(flat)


def bead_mesh(shape: PanelShape, beads: list[SeamBead], first: int) -> tuple[FloatArray, Any]:
    """Vertices (V, 3) and triangles (T, 3) (indices from ``first``) of every bead tube."""
    verts: list[FloatArray] = []
    tris: list[Any] = []
    count = first
    for b in beads:
        for p in b.pieces:
            if p.section is None:
                continue
            xs = piece_xs(b, p)
            ring = p.section.ring
            verts.append(profile_points(shape, b.centre, xs, ring).reshape(-1, 3))
            tris.append(grid_triangles(len(xs), len(ring), count))
            count += len(xs) * len(ring)
            cap = p.section.cap
            tri = triangulate(cap)
            for x, flip in ((xs[0], True), (xs[-1], False)):
                verts.append(profile_points(shape, b.centre, np.array([x]), cap)[0])
                tris.append((tri[:, ::-1] if flip else tri) + count)
                count += len(cap)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int32)
    return np.concatenate(verts), np.concatenate(tris).astype(np.int32)


def sealed_mesh(spec: PanelSpec, shape: PanelShape, mesh: PanelMesh) -> tuple[PanelMesh, list]:
    """``mesh`` with every bead of ``spec.seal`` added, and the bead layouts."""
    beads = seam_beads(spec, shape, mesh.seams)
    v, t = bead_mesh(shape, beads, len(mesh.vertices))
    merged = PanelMesh(
        np.concatenate([mesh.vertices, v]),
        np.concatenate([mesh.triangles, t]),
        mesh.seams,
        mesh.internal,
    )
    return merged, beads


def to_scan(tracker_from_panel: FloatArray, pts: FloatArray) -> list:
    """Panel points (N, 3) as scan-frame lists rounded to 1e-5 mm."""
    return np.round(apply_transform(tracker_from_panel, pts), 5).tolist()
