"""Polyline sets, nearest-point projection, curve samples and the weighted Kabsch fit.

All lengths mm; every array is in one frame, the caller's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gluekit.api import Curve, FloatArray, arc_length_mm

IntArray = NDArray[np.int64]
#: Seam kinds as small integers (``Polylines.kinds``, ``Samples.kind``); -1: not known.
KIND_CODES = {"web": 0, "step": 1}


def kind_code(kind: str | None) -> int:
    """The code of a seam kind (``web``, ``step``), -1 for None or any other."""
    return KIND_CODES.get(kind or "", -1)


def unit_rows(v: FloatArray) -> FloatArray:
    """Rows of ``v`` scaled to unit length (zero rows stay zero)."""
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def densify(
    points: FloatArray, step_mm: float, *vectors: FloatArray | None
) -> tuple[FloatArray, FloatArray, list[FloatArray | None]]:
    """Subdivide a polyline so that no two points are more than ``step_mm`` apart.

    Returns (points (M, 3), arc length s_mm (M,), each of ``vectors`` interpolated
    linearly at the new points and renormalised, or None).
    """
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    pieces = np.maximum(1, np.ceil(seg / step_mm)).astype(int)
    first = np.repeat(np.cumsum(pieces) - pieces, pieces)
    t = np.repeat(np.arange(len(seg)), pieces) + (np.arange(pieces.sum()) - first) / np.repeat(
        pieces, pieces
    )
    t = np.concatenate([t, [len(seg)]])
    idx = np.arange(len(points))
    out = np.stack([np.interp(t, idx, points[:, k]) for k in range(3)], axis=1)
    vecs: list[FloatArray | None] = []
    for v in vectors:
        vecs.append(
            None
            if v is None
            else unit_rows(np.stack([np.interp(t, idx, v[:, k]) for k in range(3)], 1))
        )
    return out, np.interp(t, idx, s), vecs


def resample(
    points: FloatArray, step_mm: float, *vectors: FloatArray | None
) -> tuple[FloatArray, FloatArray, list[FloatArray | None]]:
    """Points every ``step_mm`` or less along a polyline, equally spaced, ends kept.

    Unlike ``densify`` this drops the polyline's own vertices between the stations
    (a chord error of ~step²/8R on a curve of radius R): for searches, not distances.
    """
    s = arc_length_mm(points)
    st = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / step_mm)) + 1))
    out = np.stack([np.interp(st, s, points[:, k]) for k in range(3)], axis=1)
    vecs = [
        None if v is None else unit_rows(np.stack([np.interp(st, s, v[:, k]) for k in range(3)], 1))
        for v in vectors
    ]
    return out, st, vecs


@dataclass(frozen=True)
class Projection:
    """Nearest points on a ``Polylines`` of N query points.

    dist : (N,) mm. seam : (N,) index of the polyline. s : (N,) arc length of the
    foot along it. foot : (N, 3) the nearest point. vertex : (N,) nearest vertex.
    """

    dist: FloatArray
    seam: IntArray
    s: FloatArray
    foot: FloatArray
    vertex: IntArray


class Polylines:
    """Several polylines, densified to ``step_mm`` (or resampled: ``uniform``), with a
    k-d tree for projections.

    With normals (skin and/or wall normals on every polyline) and ``normal_mm`` > 0,
    the tree searches in (point, ``normal_mm`` × skin normal, ``normal_mm`` × wall
    normal) space: a query with its own normals finds the nearest vertex whose
    faces point the same way, so the far side of a stringer is never taken for the
    near one. ``skin`` / ``wall`` are the vertices' normals (None when not given).
    ``kinds`` : (polylines,) seam kind codes (``kind_code``; -1 where not given).
    """

    def __init__(
        self,
        lines: list[tuple[FloatArray, FloatArray | None, FloatArray | None]],
        step_mm: float,
        normal_mm: float = 0.0,
        uniform: bool = False,
        kinds: list[str | None] | None = None,
    ) -> None:
        pts, seam, s, skin, wall = [], [], [], [], []
        for i, (p, sk, wa) in enumerate(lines):
            dp, ds, (dsk, dwa) = (resample if uniform else densify)(p, step_mm, sk, wa)
            pts.append(dp)
            s.append(ds)
            seam.append(np.full(len(dp), i))
            skin.append(dsk)
            wall.append(dwa)
        self.points = np.concatenate(pts)
        self.seam = np.concatenate(seam)
        self.s = np.concatenate(s)
        self.lengths = np.array([x[-1] for x in s])
        self.kinds = np.array([kind_code(k) for k in (kinds or [None] * len(lines))])
        self.starts = np.cumsum([0] + [len(x) for x in pts])
        self.skin = np.concatenate(skin) if all(x is not None for x in skin) else None
        self.wall = np.concatenate(wall) if all(x is not None for x in wall) else None
        given = self.skin is not None or self.wall is not None
        self.normal_mm = normal_mm if given else 0.0
        self.tree = cKDTree(self._aug(self.points, self.skin, self.wall))
        self._singles: dict[int, Polylines] = {}
        self._plain: cKDTree | None = None

    def single(self, j: int) -> Polylines:
        """Polyline ``j`` alone, positions only, at this set's vertices (vertex k of it is
        vertex ``starts[j] + k`` of the set); built once."""
        if j not in self._singles:
            sl = slice(self.starts[j], self.starts[j + 1])
            self._singles[j] = Polylines([(self.points[sl], None, None)], step_mm=np.inf)
        return self._singles[j]

    def weights(self) -> FloatArray:
        """(P,) length (mm) each vertex stands for: its segment ahead, 0 at a seam's end."""
        seg = np.r_[np.diff(self.s), 0.0]
        seg[self.starts[1:] - 1] = 0.0
        return np.maximum(seg, 0.0) + 1e-9

    def close_pairs(self, radius_mm: float) -> dict[int, set[int]]:
        """Per polyline, the others within ``radius_mm`` of at least half of its vertices."""
        if self._plain is None:
            self._plain = cKDTree(self.points)
        out: dict[int, set[int]] = {}
        for j in range(len(self.lengths)):
            mine = self.points[self.starts[j] : self.starts[j + 1]]
            hits = self._plain.query_ball_point(mine, radius_mm)
            count: dict[int, int] = {}
            for row in hits:
                for k in {int(self.seam[v]) for v in row} - {j}:
                    count[k] = count.get(k, 0) + 1
            out[j] = {k for k, n in count.items() if n >= len(mine) / 2}
        return out

    def seams_near(self, q: FloatArray, radius_mm: float) -> set[int]:
        """Indices of the polylines with a vertex within ``radius_mm`` of any point of ``q``."""
        if self._plain is None:
            self._plain = cKDTree(self.points)
        hits = self._plain.query_ball_point(q, radius_mm)
        return {int(self.seam[k]) for row in hits for k in row}

    @property
    def has_normals(self) -> bool:
        """True when projections take normals (skin, wall or both) into account."""
        return self.normal_mm > 0

    def _aug(self, p: FloatArray, skin: FloatArray | None, wall: FloatArray | None) -> FloatArray:
        if self.normal_mm <= 0:
            return p
        cols = [p]
        if self.skin is not None and skin is not None:
            cols.append(self.normal_mm * skin)
        if self.wall is not None and wall is not None:
            cols.append(self.normal_mm * wall)
        return np.hstack(cols) if len(cols) > 1 else p

    def project(
        self, q: FloatArray, skin: FloatArray | None = None, wall: FloatArray | None = None
    ) -> Projection:
        """Project (N, 3) points (with their normals, if the set has normals) onto the set."""
        if self.has_normals and (
            (self.skin is not None and skin is None) or (self.wall is not None and wall is None)
        ):
            raise ValueError("Polylines.project: this set needs the queries' normals")
        _, k = self.tree.query(self._aug(q, skin, wall))
        k = np.asarray(k, dtype=np.int64)
        best = np.full(len(q), np.inf)
        foot = np.zeros_like(q)
        s = np.zeros(len(q))
        for a in (k - 1, k):
            a = np.clip(a, 0, len(self.points) - 2)
            ok = self.seam[a] == self.seam[a + 1]  # a segment within one polyline
            pa, ab = self.points[a], self.points[a + 1] - self.points[a]
            t = np.clip(np.sum((q - pa) * ab, 1) / np.maximum(np.sum(ab * ab, 1), 1e-18), 0, 1)
            f = pa + t[:, None] * ab
            d = np.where(ok, np.linalg.norm(q - f, axis=1), np.inf)
            better = d < best
            best[better], foot[better] = d[better], f[better]
            s[better] = (self.s[a] + t * (self.s[a + 1] - self.s[a]))[better]
        return Projection(best, self.seam[k], s, foot, k)


@dataclass(frozen=True)
class Samples:
    """Points along found curves: (N, 3) ``points``, ``curve`` index, arc length ``s``,
    ``weight`` (mm of curve each sample stands for), unit ``skin``/``wall`` normals,
    the curve's seam ``kind`` code per sample (``kind_code``; None: not known), and
    ``unlike`` (curves, design seams) bool: the curve's cross-section, measured from
    the cloud, clearly differs from the seam's design one (``_evidence``; None: not
    known)."""

    points: FloatArray
    curve: IntArray
    s: FloatArray
    weight: FloatArray
    skin: FloatArray
    wall: FloatArray
    kind: IntArray | None = None
    unlike: NDArray[np.bool_] | None = None

    def curve_kinds(self, n_curves: int) -> IntArray:
        """(n_curves,) each curve's kind code (-1: not known)."""
        out = np.full(n_curves, -1, dtype=np.int64)
        if self.kind is not None:
            out[self.curve] = self.kind
        return out

    def moved(self, a_from_b: FloatArray) -> Samples:
        """The samples mapped by a rigid 4×4 (points and normals)."""
        rot, t = a_from_b[:3, :3], a_from_b[:3, 3]
        return Samples(
            self.points @ rot.T + t,
            self.curve,
            self.s,
            self.weight,
            self.skin @ rot.T,
            self.wall @ rot.T,
            self.kind,
            self.unlike,
        )


def thin(samples: Samples, every: int) -> Samples:
    """Every ``every``-th sample of each curve (and its last), weights recomputed."""
    if every <= 1 or len(samples.points) == 0:
        return samples
    c = samples.curve
    first = np.r_[True, c[1:] != c[:-1]]
    last = np.r_[c[1:] != c[:-1], True]
    start = np.maximum.accumulate(np.where(first, np.arange(len(c)), 0))
    keep = ((np.arange(len(c)) - start) % every == 0) | last
    s, ck = samples.s[keep], c[keep]
    gap = np.diff(s)
    same = ck[1:] == ck[:-1]
    half = np.where(same, gap, 0.0) / 2.0
    w = np.r_[half, 0.0] + np.r_[0.0, half]
    kind = None if samples.kind is None else samples.kind[keep]
    return Samples(
        samples.points[keep], ck, s, w, samples.skin[keep], samples.wall[keep], kind, samples.unlike
    )


def sample_curves(curves: list[Curve], step_mm: float) -> Samples:
    """Samples at most ``step_mm`` apart along every curve, in the curves' frame."""
    pts, cur, ss, ws, skin, wall, kind = [], [], [], [], [], [], []
    for i, c in enumerate(curves):
        u, s, p = c.sample(step_mm)
        seg = np.diff(s)
        ws.append(np.r_[seg, 0.0] / 2 + np.r_[0.0, seg] / 2)
        sk, wa = c.normals_at(u)
        pts.append(p)
        cur.append(np.full(len(p), i))
        kind.append(np.full(len(p), kind_code(c.kind), dtype=np.int64))
        ss.append(s)
        skin.append(sk)
        wall.append(wa)
    if not pts:
        z = np.zeros((0, 3))
        return Samples(z, np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), z, z)
    cat = np.concatenate
    return Samples(cat(pts), cat(cur), cat(ss), cat(ws), cat(skin), cat(wall), cat(kind))


def kabsch(
    src: FloatArray,
    dst: FloatArray,
    w: FloatArray,
    src_dirs: FloatArray | None = None,
    dst_dirs: FloatArray | None = None,
    dir_weight_mm2: float = 0.0,
) -> FloatArray:
    """Weighted rigid 4×4 ``dst_from_src`` minimising Σ w |R src + t − dst|².

    Optional unit directions add Σ w·``dir_weight_mm2``·|R src_dir − dst_dir|²: they fix
    the roll about a single straight seam, which its points alone leave free.
    """
    wsum = float(w.sum())
    cs, cd = (w @ src) / wsum, (w @ dst) / wsum
    h = (src - cs).T @ ((dst - cd) * w[:, None])
    if src_dirs is not None and dst_dirs is not None and dir_weight_mm2 > 0:
        h += dir_weight_mm2 * (src_dirs.T @ (dst_dirs * w[:, None]))
    u, _, vt = np.linalg.svd(h)
    fix = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T)) or 1.0])
    rot = vt.T @ fix @ u.T
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = cd - rot @ cs
    return out


def rotation_angle_axis(rot: FloatArray) -> tuple[float, FloatArray]:
    """Angle (rad) and unit axis of a 3×3 rotation (axis arbitrary at angle 0)."""
    angle = float(np.arccos(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0)))
    if angle > np.pi - 1e-3:  # near 180°: the axis is the eigenvector of eigenvalue 1
        vals, vecs = np.linalg.eigh((rot + rot.T) / 2.0)
        return angle, vecs[:, int(np.argmax(vals))]
    axis = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    n = np.linalg.norm(axis)
    return angle, axis / n if n > 1e-12 else np.array([1.0, 0.0, 0.0])
