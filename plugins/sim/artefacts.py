"""Shiny-part artefacts of a line-laser scan: inter-reflection ghosts and mixed points.

Bare aluminium returns spurious points where it matters most (issue 17):

* **Ghosts.** In a concave corner the laser line, reflected by one face onto the
  other, is seen by the camera as a second line that triangulates *behind* the lit
  face. Modelled as clusters: a corner is cut into cells of ``ghost_cluster_mm``
  along its length; in a chosen cell every recorded point of one face (normals
  within ~25° of a random point's) within ``ghost_zone_mm`` of the corner is moved
  along its ray until it lies a depth d behind that face (normal distance), d within
  ``ghost_depth_mm`` and nearly constant over the cluster (its own d ± 0.25 mm).
  Cells are chosen in random order until ``ghost_fraction`` of the points within
  the zone are ghosts. The real point is replaced (the camera keeps one peak per
  column). Dense and one-sided: an outlier filter keeps them.
* **Mixed points.** Where the stripe jumps across an occluding edge (two
  neighbouring recorded points of a line whose ranges differ by more than
  ``mixed_jump_mm`` and whose mid-ray hits one of the two surfaces, not a surface
  between them), the spot straddling the edge returns ranges between the two
  surfaces. At ``mixed_edge_fraction`` of these jumps, 1 to ``mixed_points_max``
  points are added on rays between the two, at ranges interpolated between them
  (plus the range noise).

Concave corners are the truth's seams and internal corners. Draws come from their
own generator per pass and chunk (``rng``), so switching the artefacts on leaves
every other point of the scan as it was. Per-point labels (``LABELS``) go to the
``<stem>.artefacts.npy`` sidecar when an artefact rate is non-zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gluekit_plugins.sim.geometry import Corner
from gluekit_plugins.sim.spec import ScannerSpec
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gluekit.api import FloatArray, arc_length_mm

IntArray = NDArray[np.int64]
#: Per-point label codes of the ``<stem>.artefacts.npy`` sidecar (uint8).
LABELS = {0: "surface", 1: "range outlier", 2: "stray", 3: "ghost", 4: "mixed"}
GHOST, MIXED = 3, 4
_SAMPLE_MM = 0.25
_FACE_COS = 0.9
_CLUSTER_SPREAD_MM = 0.25
_ARTEFACT_STREAM = 0xA47E


def enabled(sc: ScannerSpec) -> bool:
    """Whether ``sc`` asks for any shiny-part artefact."""
    return sc.ghost_fraction > 0 or sc.mixed_edge_fraction > 0


@dataclass(frozen=True)
class Ghosts:
    """Ghost points of one chunk: which hits, how deep behind their face (mm)."""

    mask: NDArray[np.bool_]
    depth_mm: FloatArray
    zone_points: int
    clusters: int


@dataclass(frozen=True)
class Mixed:
    """Mixed points of one chunk (panel frame) and the jumps they came from."""

    points: FloatArray
    normals: FloatArray
    intensity: FloatArray
    line: IntArray
    jumps: int
    jumps_mixed: int


class ArtefactModel:
    """The artefacts of one panel: its concave corners and the scanner's rates."""

    def __init__(
        self, sc: ScannerSpec, corners: tuple[Corner, ...], seed: int, stream: tuple[int, ...] = ()
    ) -> None:
        self.sc = sc
        self.seed = seed
        self.stream = stream
        samples, which, arc = [], [], []
        for k, c in enumerate(corners):
            s = arc_length_mm(c.points)
            fine = np.linspace(0.0, s[-1], int(np.ceil(s[-1] / _SAMPLE_MM)) + 1)
            samples.append(np.stack([np.interp(fine, s, c.points[:, j]) for j in range(3)], 1))
            which.append(np.full(len(fine), k))
            arc.append(fine)
        self._tree = cKDTree(np.concatenate(samples)) if samples else None
        self._corner = np.concatenate(which) if which else np.zeros(0, np.int64)
        self._arc = np.concatenate(arc) if arc else np.zeros(0)

    def rng(self, pass_index: int, chunk: int) -> np.random.Generator:
        """The artefacts' own generator for one pass and chunk (``stream``: e.g. the after-scan)."""
        return np.random.default_rng([self.seed, _ARTEFACT_STREAM, *self.stream, pass_index, chunk])

    def ghosts(
        self,
        hits: FloatArray,
        normals: FloatArray,
        candidate: NDArray[np.bool_],
        rng: np.random.Generator,
    ) -> Ghosts:
        """Choose ghost clusters among ``hits`` (M, 3) with ``normals`` (M, 3) facing the scanner.

        ``candidate`` (M,) marks the hits that may become ghosts (not already outliers).
        """
        none = Ghosts(np.zeros(len(hits), bool), np.zeros(len(hits)), 0, 0)
        if self._tree is None or self.sc.ghost_fraction <= 0 or not len(hits):
            return none
        dist, idx = self._tree.query(hits, distance_upper_bound=self.sc.ghost_zone_mm)
        zone = np.isfinite(dist) & candidate
        target = round(self.sc.ghost_fraction * int(zone.sum()))
        if target == 0:
            return Ghosts(none.mask, none.depth_mm, int(zone.sum()), 0)
        members = np.flatnonzero(zone)
        cell = np.floor(self._arc[idx[members]] / self.sc.ghost_cluster_mm).astype(np.int64)
        key = self._corner[idx[members]] * (1 << 32) + cell
        _, group = np.unique(key, return_inverse=True)
        order = np.argsort(group, kind="stable")
        bounds = np.flatnonzero(np.r_[True, np.diff(group[order]) != 0, True])
        mask = np.zeros(len(hits), bool)
        depth = np.zeros(len(hits))
        lo, hi = sorted(self.sc.ghost_depth_mm)
        count = clusters = 0
        for g in rng.permutation(len(bounds) - 1):
            if count >= target:
                break
            pts = members[order[bounds[g] : bounds[g + 1]]]
            ref = normals[pts[rng.integers(len(pts))]]
            face = pts[normals[pts] @ ref > _FACE_COS]
            centre = rng.uniform(lo, hi)
            a, b = max(lo, centre - _CLUSTER_SPREAD_MM), min(hi, centre + _CLUSTER_SPREAD_MM)
            mask[face] = True
            depth[face] = rng.uniform(a, b, len(face))
            count += len(face)
            clusters += 1
        return Ghosts(mask, depth, int(zone.sum()), clusters)

    def mixed(
        self,
        scene: object,
        origins: FloatArray,
        dirs: FloatArray,
        t_hit: FloatArray,
        ok: NDArray[np.bool_],
        line_offset: int,
        rng: np.random.Generator,
    ) -> Mixed:
        """Mixed points at the occluding edges the stripe jumps across (panel frame).

        origins (L, 3), dirs (L, P, 3), t_hit (L, P) and ok (L, P) are one chunk's
        rays; ``line_offset`` is its first line's index in the pass.
        """
        sc = self.sc
        empty = Mixed(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int64), 0, 0)
        if sc.mixed_edge_fraction <= 0:
            return empty
        line, a, b = _jumps(t_hit, ok, sc.mixed_jump_mm)
        if not len(line):
            return empty
        occluding = _occluding(scene, origins, dirs, t_hit, line, a, b)
        line, a, b = line[occluding], a[occluding], b[occluding]
        pick = rng.random(len(line)) < sc.mixed_edge_fraction
        line, a, b = line[pick], a[pick], b[pick]
        n = rng.integers(1, sc.mixed_points_max + 1, len(line))
        line, a, b = np.repeat(line, n), np.repeat(a, n), np.repeat(b, n)
        g = rng.uniform(0.0, 1.0, len(line))[:, None]
        f = rng.uniform(0.15, 0.85, len(line))
        d = (1 - g) * dirs[line, a] + g * dirs[line, b]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        t = t_hit[line, a] + f * (t_hit[line, b] - t_hit[line, a])
        t += rng.normal(0.0, sc.range_sigma_mm, len(t))
        pts = origins[line] + t[:, None] * d
        inten = rng.uniform(0.1, 0.5, len(line))
        return Mixed(pts, -d, inten, line + line_offset, int(occluding.sum()), int(pick.sum()))


def _jumps(
    t_hit: FloatArray, ok: NDArray[np.bool_], jump_mm: float
) -> tuple[IntArray, IntArray, IntArray]:
    """Neighbouring recorded columns (at most 3 apart) of a line whose ranges jump."""
    line, col = np.nonzero(ok)
    same = (line[1:] == line[:-1]) & (col[1:] - col[:-1] <= 3)
    a, b = col[:-1][same], col[1:][same]
    ln = line[:-1][same]
    big = np.abs(t_hit[ln, b] - t_hit[ln, a]) > jump_mm
    return ln[big], a[big], b[big]


def _occluding(
    scene: object,
    origins: FloatArray,
    dirs: FloatArray,
    t_hit: FloatArray,
    line: IntArray,
    a: IntArray,
    b: IntArray,
) -> NDArray[np.bool_]:
    """(J,) bool: the mid-ray of each jump hits near one end's range, not between them."""
    import open3d as o3d

    d = dirs[line, a] + dirs[line, b]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = np.concatenate([origins[line], d], axis=1).astype(np.float32)
    t_mid = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(float)
    ta, tb = t_hit[line, a], t_hit[line, b]
    between = np.abs(t_mid - 0.5 * (ta + tb)) < 0.25 * np.abs(tb - ta)
    return ~between
