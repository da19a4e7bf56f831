"""Stations along a planned seam and their cross-section frames (plan frame, mm).

At every station, at most ``step_mm`` apart along the plan's curve: C the corner,
T the unit tangent, n_s and n_w the skin and wall normals (into the air) made
perpendicular to T, e_s the skin's direction away from the corner and e_w the
wall's (both in the section plane), and the view point Q = C + view_mm · b, b the
bisector of n_s and n_w (into the air, out of the corner).

A point p of the section is described as seen from Q: ρ its distance, φ its angle
from the ray Q → C, positive towards the skin. Every ray from Q hits the bare
surfaces once and the bead's free surface at most once, for a fillet bead as for
one laid off the corner, so a profile is one function ρ(φ) and the area between
two profiles is ½ ∫ (ρ_bare² − ρ_after²) dφ.

Why a view point and not heights over the skin: near the corner the bead is a
height over the skin on one side of the bisector and a thickness on the wall on
the other; the rays from Q treat both, the corner and a bead off it alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gluekit.api import Curve, FloatArray, StageError


def _unit(v: FloatArray) -> FloatArray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _perp(v: FloatArray, t: FloatArray) -> FloatArray:
    """Unit part of ``v`` (M, 3) perpendicular to the unit vectors ``t`` (M, 3)."""
    return _unit(v - np.sum(v * t, axis=1, keepdims=True) * t)


@dataclass(frozen=True)
class Sections:
    """The cross-section frames of one seam's stations (plan frame, mm).

    s, u : (M,) arc length and curve parameter. corner, tangent : (M, 3).
    n_skin, n_wall, e_skin, e_wall : (M, 3) unit vectors (see the module docstring).
    view : (M, 3) the view points Q. x_axis : (M, 3) unit, Q → C; y_axis : (M, 3)
    unit, in the section plane, towards the skin side. view_mm : |Q − C|.
    """

    seam_id: str
    s: FloatArray
    u: FloatArray
    corner: FloatArray
    tangent: FloatArray
    n_skin: FloatArray
    n_wall: FloatArray
    e_skin: FloatArray
    e_wall: FloatArray
    view: FloatArray
    x_axis: FloatArray
    y_axis: FloatArray
    view_mm: float

    def __len__(self) -> int:
        return int(self.s.shape[0])

    def to_2d(self, vec: FloatArray) -> FloatArray:
        """(M, 2) section coordinates (x, y) of one vector per station, (M, 3)."""
        return np.stack([np.sum(vec * self.x_axis, 1), np.sum(vec * self.y_axis, 1)], 1)


def sections(curve: Curve, step_mm: float, view_mm: float) -> Sections:
    """Stations at most ``step_mm`` apart along ``curve`` and their frames."""
    u, s, pts = curve.sample(step_mm)
    tangent = _unit(curve.evaluate(u, derivative=1))
    skin, wall = curve.normals_at(u)
    n_s, n_w = _perp(skin, tangent), _perp(wall, tangent)
    bis = n_s + n_w
    if np.min(np.linalg.norm(bis, axis=1)) < 0.2:
        raise StageError(
            f"seam {curve.seam_id!r}: its skin and wall normals are nearly opposite; "
            "no corner to inspect"
        )
    bis = _unit(bis)
    e_s = _perp(n_w, n_s)
    e_w = _perp(n_s, n_w)
    x_axis = -bis
    y_axis = np.cross(tangent, x_axis)
    y_axis *= np.sign(np.sum(y_axis * e_s, axis=1, keepdims=True))
    return Sections(
        curve.seam_id,
        s,
        u,
        pts,
        tangent,
        n_s,
        n_w,
        e_s,
        e_w,
        pts + view_mm * bis,
        x_axis,
        y_axis,
        float(view_mm),
    )


@dataclass(frozen=True)
class Assigned:
    """Points assigned to their nearest station of one seam.

    station : (K,) int station index. phi, rho : (K,) angle (rad) and distance (mm)
    from the station's view point in its section plane. along : (K,) mm from the
    section plane (along T). x, y : (K,) the same point in the section's axes from
    the view point (mm; ρ cos φ, ρ sin φ).
    """

    station: NDArray[np.int64]
    phi: FloatArray
    rho: FloatArray
    along: FloatArray
    x: FloatArray
    y: FloatArray


def polar(sec: Sections, station: NDArray[np.int64], pts: FloatArray) -> Assigned:
    """Section coordinates of ``pts`` (K, 3), each in its station's plane.

    Points sorted by station (as ``_bands`` gives them) take their station's frame by
    ``np.repeat``, about twice as fast as gathering it point by point.
    """
    frames = np.stack([sec.tangent, sec.x_axis, sec.y_axis], axis=1)  # (M, 3, 3)
    if station.size and np.all(station[1:] >= station[:-1]):
        counts = np.bincount(station, minlength=len(sec))
        v = pts - np.repeat(sec.view, counts, axis=0)
        along, x, y = np.einsum("kij,kj->ik", np.repeat(frames, counts, axis=0), v)
    else:
        v = pts - sec.view[station]
        along, x, y = np.einsum("kij,kj->ik", frames[station], v)
    return Assigned(station.astype(np.int64), np.arctan2(y, x), np.hypot(x, y), along, x, y)


def face_rho(sec: Sections, phi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Distance from Q to the plan's faces (M, B) along the rays ``phi`` (B,), and the
    signed position on them (mm from the corner: + along the skin, − up the wall).

    The faces are the half-planes from the corner along e_s and e_w; NaN where a
    ray misses both.
    """
    c2 = np.stack([np.full(len(sec), sec.view_mm), np.zeros(len(sec))], 1)  # C seen from Q
    ray = np.stack([np.cos(phi), np.sin(phi)], 1)
    best = np.full((len(sec), len(phi)), np.inf)
    pos = np.full_like(best, np.nan)
    for direction, sign in ((sec.e_skin, 1.0), (sec.e_wall, -1.0)):
        d = sec.to_2d(direction)
        denom = ray[None, :, 0] * d[:, None, 1] - ray[None, :, 1] * d[:, None, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = (c2[:, None, 0] * d[:, None, 1] - c2[:, None, 1] * d[:, None, 0]) / denom
            lam = (c2[:, None, 0] * ray[None, :, 1] - c2[:, None, 1] * ray[None, :, 0]) / denom
        ok = (rho > 0) & (lam >= -1e-9) & (rho < best)
        best = np.where(ok, rho, best)
        pos = np.where(ok, sign * lam, pos)
    best[~np.isfinite(best)] = np.nan
    return best, pos


def window_angles(sec: Sections, window_mm: float) -> tuple[float, float]:
    """(φ_wall, φ_skin): the angles from Q of the faces ``window_mm`` from the corner."""
    out = []
    for direction in (sec.e_wall, sec.e_skin):
        p = sec.to_2d(sec.corner + window_mm * direction - sec.view)
        out.append(float(np.median(np.arctan2(p[:, 1], p[:, 0]))))
    return out[0], out[1]
