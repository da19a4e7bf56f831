"""Synthetic designs and 'found' curves for the nominal plugin's tests.

A design: stringers along part x (0 … L), seams at the stringer centre + per-side
offsets, flat skin (z = 0) or a cylinder of hoop radius R across y. The found
curves are the design seams deformed (bow, sag, twist, per-stringer shift), moved
by a rigid ``tracker_from_part`` and fitted as degree-1 curves (polylines) with
their skin and wall normals.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gluekit.api import Curve, FitStats, NominalLayout, NominalSeam, apply_transform, make_transform


@dataclass(frozen=True)
class Design:
    """Stringer centres (mm, part y), seam offsets (right, left) from the centre, length;
    optionally the seam kinds (right, left) of every stringer (``web``/``step``)."""

    centres: tuple[float, ...]
    offsets: tuple[tuple[float, float], ...]
    length_mm: float = 600.0
    hoop_radius_mm: float | None = None
    kinds: tuple[str, str] | None = None

    def kind(self, side: str) -> str | None:
        return None if self.kinds is None else self.kinds[0 if side == "right" else 1]

    def seam_ids(self) -> list[str]:
        return [f"s{i:02d}-{side}" for i in range(len(self.centres)) for side in ("right", "left")]


@dataclass(frozen=True)
class Deform:
    """Deformation of the built panel relative to its design (mm)."""

    bow_mm: tuple[float, ...] = ()
    shift_mm: tuple[float, ...] = ()
    sag_mm: float = 0.0
    twist_mm: float = 0.0  # z at the far end, per 100 mm of y
    drop: tuple[str, ...] = ()  # seam ids not found
    as_step: tuple[str, ...] = ()  # seam ids the extractor calls step whatever they are
    extra_centres: tuple[float, ...] = ()  # stringers built but not designed
    keep: dict[str, tuple[float, float]] = field(default_factory=dict)  # id → found x range


def _skin(y: np.ndarray, r: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Design skin height and unit normal at y (part frame)."""
    if r is None:
        return np.zeros_like(y), np.tile([0.0, 0.0, 1.0], (len(y), 1))
    z = np.sqrt(r * r - y * y) - r
    n = np.stack([np.zeros_like(y), -y / r, (z + r) / r], axis=1)
    return z, n


def seam_points(design: Design, i_or_centre: float, side: str, dx: float = 2.0, **d: float):
    """Points, skin and wall normals of one seam (part frame), deformed by ``d``."""
    x = np.linspace(0.0, design.length_mm, int(design.length_mm / dx) + 1)
    centre, (right, left) = i_or_centre
    off, wy = (-right, -1.0) if side == "right" else (left, 1.0)
    phase = np.sin(np.pi * x / design.length_mm)
    y = centre + off + d.get("bow", 0.0) * phase + d.get("shift", 0.0)
    z, n = _skin(y, design.hoop_radius_mm)
    z = (
        z
        - d.get("sag", 0.0) * phase
        + d.get("twist", 0.0) * (x / design.length_mm - 0.5) * y / 100.0
    )
    pts = np.stack([x, y, z], axis=1)
    wall = np.cross(n, [1.0, 0.0, 0.0]) * wy  # across the skin, away from the stringer
    wall /= np.linalg.norm(wall, axis=1, keepdims=True)
    return pts, n, wall


def layout(
    design: Design, normals: bool = True, step_mm: float = 1.0, kinds: bool = True
) -> NominalLayout:
    seams = []
    for i, c in enumerate(design.centres):
        for side in ("right", "left"):
            p, n, w = seam_points(design, (c, design.offsets[i]), side, dx=step_mm)
            sid = f"s{i:02d}-{side}"
            nv = (n, w) if normals else (None, None)
            seams.append(NominalSeam(sid, p, *nv, kind=design.kind(side) if kinds else None))
    return NominalLayout("synthetic", tuple(seams))


def write_csv(path: Path, lay: NominalLayout) -> Path:
    normals = lay.has_normals
    kinds = all(s.kind is not None for s in lay.seams)
    head = "seam,x,y,z" + (",skin_nx,skin_ny,skin_nz,wall_nx,wall_ny,wall_nz" if normals else "")
    rows = [head + (",kind" if kinds else "")]
    for s in lay.seams:
        for k, p in enumerate(s.points):
            vals = list(p) + (list(s.skin_normals[k]) + list(s.wall_normals[k]) if normals else [])
            tail = f",{s.kind}" if kinds else ""
            rows.append(s.id + "," + ",".join(f"{v:.6f}" for v in vals) + tail)
    path.write_text("\n".join(rows) + "\n")
    return path


def curve(
    sid: str, pts: np.ndarray, skin: np.ndarray, wall: np.ndarray, kind: str = "step"
) -> Curve:
    """A degree-1 Curve through ``pts`` (chord parameters) with per-point normals."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    u = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    u[-1] = 1.0
    knots = np.concatenate([[0.0], u, [1.0]])
    return Curve(sid, kind, 1, knots, pts, u, skin, wall, FitStats(0.0, 0.0))  # type: ignore[arg-type]


def found_curves(
    design: Design, deform: Deform, tracker_from_part: np.ndarray, prefix: str = "f"
) -> tuple[list[Curve], dict[str, str]]:
    """The deformed seams in the scan frame as curves, and found id → true design id."""
    rot = tracker_from_part[:3, :3]
    curves, truth = [], {}
    stringers = [(c, design.offsets[i], f"s{i:02d}") for i, c in enumerate(design.centres)]
    stringers += [(c, design.offsets[0], f"x{k:02d}") for k, c in enumerate(deform.extra_centres)]
    for k, (c, off, name) in enumerate(stringers):
        i = k if k < len(design.centres) else None
        d = {
            "bow": deform.bow_mm[i] if i is not None and i < len(deform.bow_mm) else 0.0,
            "shift": deform.shift_mm[i] if i is not None and i < len(deform.shift_mm) else 0.0,
            "sag": deform.sag_mm,
            "twist": deform.twist_mm,
        }
        for side in ("right", "left"):
            sid = f"{name}-{side}"
            if sid in deform.drop:
                continue
            p, n, w = seam_points(design, (c, off), side, **d)
            if sid in deform.keep:
                lo, hi = deform.keep[sid]
                sel = (p[:, 0] >= lo) & (p[:, 0] <= hi)
                p, n, w = p[sel], n[sel], w[sel]
            fid = f"{prefix}{len(curves):02d}"
            kind = "step" if sid in deform.as_step else (design.kind(side) or "step")
            pts = apply_transform(tracker_from_part, p)
            curves.append(curve(fid, pts, n @ rot.T, w @ rot.T, kind))
            truth[fid] = sid
    return curves, truth


def random_rigid(rng: np.random.Generator, offset_mm: float = 3000.0) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return make_transform(rot, rng.uniform(-offset_mm, offset_mm, 3))
