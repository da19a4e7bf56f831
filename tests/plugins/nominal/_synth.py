"""Synthetic designs and 'found' curves for the nominal plugin's tests.

A design: stringers along part x (0 … L), seams at the stringer centre + per-side
offsets, flat skin (z = 0) or a cylinder of hoop radius R across y. The found
curves are the design seams deformed (bow, sag, twist, per-stringer shift), moved
by a rigid ``tracker_from_part`` and fitted as degree-1 curves (polylines) with
their skin and wall normals.
"""

from __future__ import annotations

import itertools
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
    """The layout as a nominal CSV: normals, kinds, sections and outline where it has them."""
    normals = lay.has_normals
    kinds = all(s.kind is not None for s in lay.seams)
    assert kinds or lay.outline is None, "outline rows need the kind column"
    sections = lay.has_sections
    head = "seam,x,y,z" + (",skin_nx,skin_ny,skin_nz,wall_nx,wall_ny,wall_nz" if normals else "")
    rows = [
        head + (",kind" if kinds else "") + (",wall_mm,flange_mm,height_mm" if sections else "")
    ]
    for s in lay.seams:
        tail = f",{s.kind or ''}" if kinds else ""
        if sections:
            nums = (s.wall_mm, s.flange_mm, s.height_mm)
            tail += "," + ",".join(f"{v:.3f}" if np.isfinite(v) else "" for v in nums)
        for k, p in enumerate(s.points):
            vals = list(p) + (list(s.skin_normals[k]) + list(s.wall_normals[k]) if normals else [])
            rows.append(s.id + "," + ",".join(f"{v:.6f}" for v in vals) + tail)
    if lay.outline is not None:
        tail = (",,,,,," if normals else "") + ",edge" + (",,," if sections else "")
        for p in lay.outline:
            rows.append("skin-edge," + ",".join(f"{v:.6f}" for v in p) + tail)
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


#: A Z-like section about a stringer centre (lateral v = part y - centre, height w),
#: its right seam at v = -10 (a 5 mm heel) and left seam at v = +10 (a 12 mm foot):
#: seen from the right seam (wall 2, flange 5, height 20), from the left (2, 12, 20).
Z_OUTLINE = np.array(
    [[10.0, 0.0], [10.0, 2.0], [-2.0, 2.0], [-2.0, 20.0], [-5.0, 20.0], [-5.0, 2.0], [-10.0, 2.0],
     [-10.0, 0.0]]
)  # fmt: skip
Z_SECTIONS = {"right": (2.0, 5.0, 20.0), "left": (2.0, 12.0, 20.0)}


def _polyline_points(vw: np.ndarray, step_mm: float) -> np.ndarray:
    out = []
    for a, b in itertools.pairwise(vw):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step_mm)))
        out.append(a + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * (b - a))
    return np.concatenate([*out, vw[-1:]])


def z_cloud(
    design: Design,
    y_range: tuple[float, float],
    tracker_from_part: np.ndarray,
    built: tuple[int, ...] | None = None,
    deform: Deform | None = None,
    step_mm: float = 1.0,
    noise_mm: float = 0.02,
    seed: int = 0,
) -> np.ndarray:
    """(N, 3) scan-frame points of a flat panel (z = 0) with ``Z_OUTLINE`` stringers at
    ``design.centres`` (those in ``built``; all by default), skin scanned over
    part y in ``y_range``, x in [0, L], ``step_mm`` apart, with Gaussian noise;
    bowed and sagged like ``found_curves`` with ``deform`` (its bow and sag only)."""
    rng = np.random.default_rng(seed)
    xs = np.arange(0.0, design.length_mm + 1e-9, step_mm)
    ys = np.arange(y_range[0], y_range[1] + 1e-9, step_mm)
    idx = range(len(design.centres)) if built is None else built
    section = _polyline_points(Z_OUTLINE, step_mm / 2)
    keep = np.ones(len(ys), dtype=bool)
    parts = []
    for i in idx:
        c = design.centres[i]
        keep &= (ys < c - 10.0) | (ys > c + 10.0)
        vw = section + np.array([c, 0.0])
        gx, k = np.meshgrid(xs, np.arange(len(vw)), indexing="ij")
        bow = deform.bow_mm[i] if deform and i < len(deform.bow_mm) else 0.0
        y = vw[k.ravel(), 0] + bow * np.sin(np.pi * gx.ravel() / design.length_mm)
        parts.append(np.stack([gx.ravel(), y, vw[k.ravel(), 1]], axis=1))
    gx, gy = np.meshgrid(xs, ys[keep], indexing="ij")
    parts.append(np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1))
    pts = np.concatenate(parts)
    if deform is not None:
        pts[:, 2] -= deform.sag_mm * np.sin(np.pi * pts[:, 0] / design.length_mm)
    pts += rng.normal(scale=noise_mm, size=pts.shape)
    return apply_transform(tracker_from_part, pts)


def with_evidence(
    lay: NominalLayout, outline: np.ndarray | None, sections: dict[str, tuple[float, float, float]]
) -> NominalLayout:
    """``lay`` with a skin outline (K, 3) and per-side sections (``Z_SECTIONS``)."""
    seams = tuple(
        NominalSeam(
            s.id,
            s.points,
            s.skin_normals,
            s.wall_normals,
            kind=s.kind,
            wall_mm=sections[s.id.split("-")[1]][0] if sections else np.nan,
            flange_mm=sections[s.id.split("-")[1]][1] if sections else np.nan,
            height_mm=sections[s.id.split("-")[1]][2] if sections else np.nan,
        )
        for s in lay.seams
    )
    return NominalLayout(lay.file, seams, outline)


def rectangle(length_mm: float, y_lo: float, y_hi: float) -> np.ndarray:
    """(4, 3) a flat skin outline, part frame."""
    return np.array(
        [[0.0, y_lo, 0.0], [length_mm, y_lo, 0.0], [length_mm, y_hi, 0.0], [0.0, y_hi, 0.0]]
    )
