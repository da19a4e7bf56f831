"""Scanner-to-panel clearance of a scan program, from the design alone (part frame, mm).

No scan exists when the program is planned, so the panel is what the design says of
it: the skin through the design seams (which lie on it) with its normals
(``scanpath_plan.DesignSkin``), and over the design's footprint — the design seams' extent
on the skin, ``KEEP_OUT_MARGIN_MM`` beyond the outermost — a keep-out layer
``keep_out_mm`` thick (the tallest stringer, clamps: the cell's ``scanner.keep_out_mm``).
The scanner is its housing, the box ``body_mm`` in the scanner frame (origin at the
optical origin, z the view axis towards the work), placed ``stand_off_mm`` back
along the view axis from each pose's TCP (the stripe centre).

Clearance of a pose: the least height, over samples of the box's surface at most
``BODY_STEP_MM`` apart, above the keep-out layer where the sample lies over the
footprint and above the skin elsewhere (height along the skin normal of the nearest
design point; a point behind the skin is negative). A pose is too close when that is
under ``clearance_mm``; every such pose holds the program, named by pass, role and
tilt. Approach and retract poses are checked like the scanning ones; the moves between
poses are not (poses are at most 25 mm apart along a lane parallel to the skin).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from gluekit.geometry.polyline import resample_even
from gluekit.scanpath_model import ScannerBlock
from gluekit.scanpath_plan import DesignSkin
from gluekit.types import NominalLayout

#: The keep-out layer runs this far beyond the outermost design seams, mm.
KEEP_OUT_MARGIN_MM = 25.0
#: Samples of the scanner housing's surface at most this far apart, mm.
BODY_STEP_MM = 10.0
#: The design seams are sampled this finely for the envelope, mm.
ENVELOPE_STEP_MM = 10.0


def body_samples(
    body_mm: tuple[tuple[float, float], ...], step: float = BODY_STEP_MM
) -> np.ndarray:
    """(N, 3) points on the surface of the box ``body_mm`` ((x0, x1), (y0, y1), (z0, z1))."""
    axes = [np.linspace(lo, hi, max(2, int(np.ceil((hi - lo) / step)) + 1)) for lo, hi in body_mm]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    lo = np.array([a[0] for a in axes])
    hi = np.array([a[-1] for a in axes])
    on_face = np.any(np.isclose(grid, lo) | np.isclose(grid, hi), axis=1)
    return grid[on_face]


class PanelEnvelope:
    """The design's skin and keep-out layer: height of any point above them (mm)."""

    def __init__(self, layout: NominalLayout, keep_out_mm: float) -> None:
        skin = DesignSkin(layout)
        pts, nrm = [], []
        for seam in layout.seams:
            p = resample_even(seam.points, ENVELOPE_STEP_MM)
            tangent = np.gradient(p, axis=0)
            tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
            pts.append(p)
            nrm += [skin.normal(q, t) for q, t in zip(p, tangent, strict=True)]
        self.points = np.vstack(pts)
        self.normals = np.asarray(nrm)
        self.tree = cKDTree(self.points)
        self.keep_out_mm = keep_out_mm
        centre = self.points.mean(axis=0)
        _, _, vt = np.linalg.svd(self.points - centre, full_matrices=False)
        self._origin, self._plane = centre, vt[:2]
        flat = (self.points - centre) @ vt[:2].T
        try:
            self._hull: np.ndarray | None = ConvexHull(flat).equations
        except QhullError:  # the design is a line (one seam): a band around it
            self._hull = None

    def over_footprint(self, points: np.ndarray, lateral_mm: np.ndarray) -> np.ndarray:
        """(N,) bool: the point lies over the design's footprint (+ ``KEEP_OUT_MARGIN_MM``)."""
        if self._hull is None:
            return lateral_mm <= KEEP_OUT_MARGIN_MM
        flat = (points - self._origin) @ self._plane.T
        dist = flat @ self._hull[:, :2].T + self._hull[:, 2]  # signed distance to each edge
        return np.all(dist <= KEEP_OUT_MARGIN_MM, axis=1)

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """(N,) height (mm) of ``points`` above the keep-out layer or, off it, the skin."""
        _, k = self.tree.query(points)
        rel = points - self.points[k]
        height = np.sum(rel * self.normals[k], axis=1)
        lateral = np.linalg.norm(rel - height[:, None] * self.normals[k], axis=1)
        return height - np.where(self.over_footprint(points, lateral), self.keep_out_mm, 0.0)


@dataclass(frozen=True)
class PassClearance:
    """One pass's clearance: per pose (mm, program order) and the poses too close."""

    pass_id: str
    tilt_deg: float
    per_pose_mm: np.ndarray
    too_close: tuple[int, ...]


def pass_clearances(
    passes: list[tuple[str, float, np.ndarray]], layout: NominalLayout, block: ScannerBlock
) -> list[PassClearance]:
    """Clearance of every pose of ``passes`` ((id, tilt, (M, 4, 4) part_from_tcp))."""
    env = PanelEnvelope(layout, block.keep_out_mm)
    body = body_samples(block.body_mm)
    body_h = np.c_[body, np.ones(len(body))]
    stripe_from_scanner = np.eye(4)
    stripe_from_scanner[2, 3] = -block.stand_off_mm
    out = []
    for pid, tilt, part_from_tcp in passes:
        part_from_scanner = part_from_tcp @ stripe_from_scanner
        pts = np.einsum("mij,nj->mni", part_from_scanner, body_h)[..., :3]
        per_pose = env.clearance(pts.reshape(-1, 3)).reshape(len(part_from_tcp), -1).min(axis=1)
        close = tuple(int(i) for i in np.flatnonzero(per_pose < block.clearance_mm))
        out.append(PassClearance(pid, float(tilt), per_pose, close))
    return out


def clearance_reasons(
    found: list[PassClearance], roles: dict[str, tuple[str, ...]], block: ScannerBlock
) -> list[str]:
    """One sentence per pass with poses too close (empty: every pose is clear)."""
    out = []
    for c in found:
        if not c.too_close:
            continue
        kinds = sorted({roles[c.pass_id][i] for i in c.too_close})
        worst = float(c.per_pose_mm[list(c.too_close)].min())
        out.append(
            f"scanner clearance: pass {c.pass_id} (tilt {c.tilt_deg:+g}°): "
            f"{len(c.too_close)} of {len(c.per_pose_mm)} poses ({', '.join(kinds)}; pose "
            f"{c.too_close[0] + 1}–{c.too_close[-1] + 1}) leave the scanner body "
            f"{worst:.1f} mm clear of the panel (< 0: inside it), under clearance_mm "
            f"{block.clearance_mm:g} "
            f"(keep_out_mm {block.keep_out_mm:g} over the design, the skin beside it)"
        )
    return out
