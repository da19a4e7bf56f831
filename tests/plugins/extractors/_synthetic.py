"""A small synthetic stringer-panel generator for the seam tests (planes + noise).

Panel frame: x along the stringers, y across, z up (out of the skin, into the air).
The skin is the height field z = s(x, y); every stringer face is extruded along x and
lifted by s(x, y_face), so the skin–wall corner is exactly (x, y_face, s(x, y_face)).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gluekit.api import FloatArray


@dataclass
class Synth:
    points: FloatArray
    seams: list[dict] = field(default_factory=list)
    internal: list[dict] = field(default_factory=list)


def _skin_height(kind: str, radius_mm: float):
    if kind == "flat":
        return lambda x, y: np.zeros_like(x)
    if kind == "curved":  # cylinder about the x axis, concave side up
        return lambda x, y: radius_mm - np.sqrt(radius_mm**2 - y**2)
    if kind == "double":
        return lambda x, y: (radius_mm - np.sqrt(radius_mm**2 - y**2)) + x**2 / (2 * 4000.0)
    raise ValueError(kind)


def _grid(
    a0: float, a1: float, b0: float, b1: float, step: float, rng
) -> tuple[FloatArray, FloatArray]:
    na = max(2, int((a1 - a0) / step))
    nb = max(1, int((b1 - b0) / step))
    a, b = np.meshgrid(np.linspace(a0, a1, na), np.linspace(b0, b1, nb), indexing="ij")
    a = a.ravel() + rng.uniform(-0.3, 0.3, a.size) * step
    b = b.ravel() + rng.uniform(-0.3, 0.3, b.size) * step
    return a, np.clip(b, b0, b1)


def _profile_faces(profile: str, y0: float, h: float, t: float, wf: float, tw: float):
    """Faces as (orientation, const, lo, hi): 'h' = z' const over y in [lo, hi];
    'v' = y const over z' in [lo, hi]. Also seams (y, side, kind, height) and internals."""
    if profile == "z":
        faces = [
            ("v", y0 - wf, 0.0, t),
            ("h", t, y0 - wf, y0 - tw),
            ("v", y0 - tw, t, h),
            ("h", h, y0 - tw, y0 + wf),
            ("v", y0 + wf, h - t, h),
            ("v", y0, 0.0, h - t),
        ]
        seams = [(y0 - wf, "left", "step", t, -1.0), (y0, "right", "web", h - t, 1.0)]
        internal = [(y0 - tw, t)]
        skin_gaps = [(y0 - wf, y0)]
    elif profile == "t":
        faces = [
            ("v", y0 - wf, 0.0, t),
            ("h", t, y0 - wf, y0 - tw / 2),
            ("v", y0 - tw / 2, t, h),
            ("h", h, y0 - tw / 2, y0 + tw / 2),
            ("v", y0 + tw / 2, t, h),
            ("h", t, y0 + tw / 2, y0 + wf),
            ("v", y0 + wf, 0.0, t),
        ]
        seams = [(y0 - wf, "left", "step", t, -1.0), (y0 + wf, "right", "step", t, 1.0)]
        internal = [(y0 - tw / 2, t), (y0 + tw / 2, t)]
        skin_gaps = [(y0 - wf, y0 + wf)]
    else:
        raise ValueError(profile)
    return faces, seams, internal, skin_gaps


def make_panel(
    profile: str = "z",
    skin: str = "flat",
    stringers: int = 2,
    length_mm: float = 150.0,
    pitch_mm: float = 90.0,
    spacing_mm: float = 0.3,
    noise_mm: float = 0.025,
    outlier_frac: float = 0.0005,
    gap: tuple[float, float] | None = None,
    radius_mm: float = 1500.0,
    height_mm: float = 25.0,
    thick_mm: float = 2.0,
    seed: int = 0,
) -> Synth:
    """Return points (N, 3) in the panel frame plus truth seams/internal corners."""
    rng = np.random.default_rng(seed)
    s = _skin_height(skin, radius_mm)
    width = stringers * pitch_mm
    y_first = -width / 2 + pitch_mm / 2
    pts, seams, internal, skin_gaps = [], [], [], []
    xs = np.arange(0.0, length_mm + 1e-9, 0.5)
    for i in range(stringers):
        faces, sm, ic, sg = _profile_faces(
            profile, y_first + i * pitch_mm, height_mm, thick_mm, 20.0, 2.0
        )
        skin_gaps += sg
        for ori, c, lo, hi in faces:
            a, b = _grid(0.0, length_mm, lo, hi, spacing_mm, rng)
            if ori == "h":
                pts.append(np.c_[a, b, c + s(a, b)])
            else:
                yy = np.full_like(a, c)
                pts.append(np.c_[a, yy, b + s(a, yy)])
        for y, side, kind, hgt, wall_dir in sm:
            yy = np.full_like(xs, y)
            seams.append(
                {
                    "id": f"s{i:02d}-{side}-{kind}",
                    "kind": kind,
                    "stringer": f"s{i:02d}",
                    "side": side,
                    "wall_height_mm": hgt,
                    "wall_dir": wall_dir,
                    "points": np.c_[xs, yy, s(xs, yy)],
                }
            )
        for y, z0 in ic:
            yy = np.full_like(xs, y)
            internal.append({"id": f"s{i:02d}-int", "points": np.c_[xs, yy, z0 + s(xs, yy)]})
    a, b = _grid(0.0, length_mm, -width / 2, width / 2, spacing_mm, rng)
    keep = np.ones(a.size, bool)
    for lo, hi in skin_gaps:
        keep &= ~((b > lo) & (b < hi))
    pts.append(np.c_[a[keep], b[keep], s(a[keep], b[keep])])
    p = np.concatenate(pts)
    p = p + rng.normal(0.0, noise_mm, p.shape)
    if gap is not None:
        p = p[~((p[:, 0] > gap[0]) & (p[:, 0] < gap[1]))]
    n_out = int(outlier_frac * len(p))
    if n_out:
        lo, hi = p.min(0), p.max(0)
        p = np.concatenate([p, rng.uniform(lo, hi, (n_out, 3))])
    return Synth(points=p, seams=seams, internal=internal)
