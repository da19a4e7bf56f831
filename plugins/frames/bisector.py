"""Tool frames on the bisector of skin and wall normals (paper §3.5).

Frame convention (``ToolPath.poses`` are ``scan_from_tcp``):

- z: tool axis, out of the nozzle into the corner. With zero work angle it is
  ``z = −normalise(n_skin + n_wall)``, the normals pointing into the air.
- x: direction of travel: the curve's derivative (smoothed like the axis, so
  a kink or the seam of a closed curve cannot make it jump) made orthogonal
  to z.
- y = z × x.

``work_angle_deg`` turns the tool about x, away from the bisector: positive
tilts the tool axis towards the skin normal (the tool becomes more upright on
the skin), negative towards the wall. ``travel_angle_deg`` turns it about y:
positive is a push angle (the nozzle points ahead, z leans towards +x),
negative a drag angle.

Each seam runs: approach (``standoff_mm`` back along −z of the first pose),
lead-in (``lead_in_mm`` before the bead start, on the tangent's extension for
open seams, along the seam for closed ones), bead (the seam, plus
``overlap_mm`` past the start on closed seams), lead-out, retract. ``s_mm``
is the arc length from the bead start (negative on the lead-in).

Why a density function for the pose spacing: poses must be at most
``step_mm`` apart, closer where the chord error (κ·h²/8) or the orientation
change per step would be too big; integrating 1/h(s) and cutting it into
equal parts meets all limits at once with the fewest poses.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from gluekit_plugins.frames._order import plan_order
from pydantic import Field
from scipy.ndimage import gaussian_filter1d

from gluekit.api import Curve, Params, Plugin, RunContext, StageError, ToolPath

DENSE_MM = 0.5


class BisectorParams(Params):
    """Options of the bisector frames."""

    step_mm: float = Field(5.0, gt=0.1, le=200.0, description="Largest spacing of poses.")
    chord_tol_mm: float = Field(
        0.05, gt=0.0, le=5.0, description="Largest chord error between poses on curved seams."
    )
    max_angle_step_deg: float = Field(
        2.0, gt=0.0, le=30.0, description="Largest orientation change between two poses."
    )
    work_angle_deg: float = Field(
        0.0, ge=-60.0, le=60.0, description="Tilt about travel from the bisector; + = to skin."
    )
    travel_angle_deg: float = Field(
        0.0, ge=-45.0, le=45.0, description="Tilt about y; + = push (nozzle ahead), − = drag."
    )
    smooth_mm: float = Field(
        8.0, ge=0.0, le=500.0, description="Gaussian sigma smoothing tool axis and tangent."
    )
    standoff_mm: float = Field(
        50.0, ge=0.0, le=1000.0, description="Approach/retract distance back along the tool axis."
    )
    lead_in_mm: float = Field(10.0, ge=0.0, le=500.0, description="Path before the bead start.")
    lead_out_mm: float = Field(10.0, ge=0.0, le=500.0, description="Path after the bead end.")
    overlap_mm: float = Field(
        10.0, ge=0.0, le=500.0, description="Closed seams: bead continues past its start."
    )
    order: Literal["as_found", "shortest"] = Field(
        "shortest", description="Seam order and direction: as given, or shortest air moves."
    )


@dataclass(frozen=True)
class _Field:
    """Smoothed frame ingredients on a uniform arc-length grid of one curve."""

    s: np.ndarray  # (G,) mm along the curve from u = 0
    u: np.ndarray  # (G,)
    z: np.ndarray  # (G, 3) smoothed bisector axis
    tan: np.ndarray  # (G, 3) smoothed unit tangent (direction of increasing u)
    skin: np.ndarray  # (G, 3) smoothed skin normal
    length: float
    closed: bool


def _build_field(curve: Curve, smooth_mm: float) -> _Field:
    u_tab, s_tab = curve.arc_length_table()
    length = float(s_tab[-1])
    if length <= 1e-6:
        raise StageError(f"frames: seam {curve.seam_id!r} has zero length")
    n = max(3, int(np.ceil(length / DENSE_MM)) + 1)
    # closed: one period without the duplicated end, so that smoothing wraps cleanly
    s = np.linspace(0.0, length, n, endpoint=not curve.closed)
    u = np.interp(s, s_tab, u_tab)
    tan = curve.evaluate(u, derivative=1)
    skin, wall = curve.normals_at(u)
    bis = skin + wall
    norm = np.linalg.norm(bis, axis=1)
    if np.min(norm) < 0.2:
        k = int(np.argmin(norm))
        raise StageError(
            f"frames: seam {curve.seam_id!r}: skin and wall normals are nearly opposite at "
            f"s = {s[k]:.1f} mm; no bisector (check the fitted normals)"
        )
    z = -bis / norm[:, None]
    if smooth_mm > 0:
        mode = "wrap" if curve.closed else "nearest"
        sigma = smooth_mm / (s[1] - s[0])
        z = gaussian_filter1d(z, sigma, axis=0, mode=mode)
        skin = gaussian_filter1d(skin, sigma, axis=0, mode=mode)
        tan = gaussian_filter1d(tan, sigma, axis=0, mode=mode)
    unit = [v / np.linalg.norm(v, axis=1, keepdims=True) for v in (z, tan, skin)]
    return _Field(s, u, unit[0], unit[1], unit[2], length, curve.closed)


def _interp(fld: _Field, s_c: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of a field on the grid (periodic for closed curves)."""
    period = fld.length if fld.closed else None
    return np.interp(s_c, fld.s, values, period=period)


def _curve_s(fld: _Field, sigma: np.ndarray, reverse: bool) -> tuple[np.ndarray, np.ndarray]:
    """Curve arc length for travel coordinates ``sigma`` and the beyond-end offsets.

    Returns (s_curve clamped to [0, L], extension_mm signed along travel).
    """
    length = fld.length
    if fld.closed:
        s_c = np.mod(sigma, length)
        ext = np.zeros_like(sigma)
    else:
        ext = np.where(sigma < 0, sigma, np.where(sigma > length, sigma - length, 0.0))
        s_c = np.clip(sigma, 0.0, length)
    if reverse:
        s_c = length - s_c
    return s_c, ext


def _frames_at(
    curve: Curve, fld: _Field, sigma: np.ndarray, reverse: bool, prm: BisectorParams
) -> np.ndarray:
    """(M, 4, 4) scan_from_tcp poses at travel coordinates ``sigma`` (mm)."""
    s_c, ext = _curve_s(fld, sigma, reverse)
    u = np.interp(s_c, fld.s, fld.u)
    if fld.closed:  # u is not periodic: take it from the arc-length table directly
        u_tab, s_tab = curve.arc_length_table()
        u = np.interp(s_c, s_tab, u_tab)
    tan = np.stack([_interp(fld, s_c, fld.tan[:, k]) for k in range(3)], 1)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    if reverse:
        tan = -tan
    z0 = np.stack([_interp(fld, s_c, fld.z[:, k]) for k in range(3)], 1)
    z0 /= np.linalg.norm(z0, axis=1, keepdims=True)
    skin = np.stack([_interp(fld, s_c, fld.skin[:, k]) for k in range(3)], 1)
    x0 = tan - np.sum(tan * z0, axis=1, keepdims=True) * z0
    x0 /= np.linalg.norm(x0, axis=1, keepdims=True)
    y0 = np.cross(z0, x0)
    side = np.sign(np.sum(-skin * y0, axis=1, keepdims=True))
    side[side == 0] = 1.0
    wa, ta = np.radians(prm.work_angle_deg), np.radians(prm.travel_angle_deg)
    z1 = np.cos(wa) * z0 + side * np.sin(wa) * y0
    y1 = np.cross(z1, x0)
    z2 = np.cos(ta) * z1 + np.sin(ta) * x0
    x2 = np.cos(ta) * x0 - np.sin(ta) * z1
    pts = curve.evaluate(u) + ext[:, None] * tan
    poses = np.tile(np.eye(4), (len(sigma), 1, 1))
    poses[:, :3, 0], poses[:, :3, 1], poses[:, :3, 2], poses[:, :3, 3] = x2, y1, z2, pts
    return poses


def _spacing_grid(
    curve: Curve, fld: _Field, lo: float, hi: float, reverse: bool, prm: BisectorParams
) -> np.ndarray:
    """Travel coordinates from ``lo`` to ``hi`` (both included) meeting the spacing limits."""
    span = hi - lo
    if span <= 1e-9:
        return np.array([lo])
    n = max(2, int(np.ceil(span / min(DENSE_MM, prm.step_mm / 4))) + 1)
    sig = np.linspace(lo, hi, n)
    poses = _frames_at(curve, fld, sig, reverse, prm)
    ds = np.diff(sig)
    pts = poses[:, :3, 3]
    chord = np.diff(pts, axis=0)
    dirs = chord / np.maximum(np.linalg.norm(chord, axis=1, keepdims=True), 1e-12)
    turn = np.zeros(n - 1)
    turn[1:] = np.arccos(np.clip(np.sum(dirs[1:] * dirs[:-1], axis=1), -1, 1))
    kappa = turn / ds
    rel = np.einsum("mij,mik->mjk", poses[:-1, :3, :3], poses[1:, :3, :3])
    rot = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)) / ds
    h = np.full(n - 1, prm.step_mm)
    with np.errstate(divide="ignore"):
        h = np.minimum(h, np.sqrt(8 * prm.chord_tol_mm / np.maximum(kappa, 1e-12)))
        h = np.minimum(h, np.radians(prm.max_angle_step_deg) / np.maximum(rot, 1e-12))
    density = np.concatenate([[0.0], np.cumsum(ds / h)])
    m = max(1, int(np.ceil(density[-1] - 1e-9)))
    out = np.interp(np.linspace(0.0, density[-1], m + 1), density, sig)
    out[0], out[-1] = lo, hi
    return out


def _seam_path(
    curve: Curve, reverse: bool, prm: BisectorParams, ctx: RunContext, meta: dict
) -> ToolPath:
    fld = _build_field(curve, prm.smooth_mm)
    bead_end = fld.length + (prm.overlap_mm if curve.closed else 0.0)
    if curve.closed and prm.lead_in_mm > fld.length:
        ctx.warn(f"frames: seam {curve.seam_id!r}: lead-in longer than the closed seam")
    pieces = [
        ("lead_in", _spacing_grid(curve, fld, -prm.lead_in_mm, 0.0, reverse, prm)[:-1]),
        ("bead", _spacing_grid(curve, fld, 0.0, bead_end, reverse, prm)),
        ("lead_out", _spacing_grid(curve, fld, bead_end, bead_end + prm.lead_out_mm, reverse, prm)),
    ]
    pieces[2] = ("lead_out", pieces[2][1][1:])
    sig = np.concatenate([p[1] for p in pieces])
    roles = [name for name, arr in pieces for _ in arr]
    poses = _frames_at(curve, fld, sig, reverse, prm)
    _check_smooth(poses, curve.seam_id, prm, ctx)
    approach, retract = poses[0].copy(), poses[-1].copy()
    approach[:3, 3] -= prm.standoff_mm * approach[:3, 2]
    retract[:3, 3] -= prm.standoff_mm * retract[:3, 2]
    all_poses = np.concatenate([approach[None], poses, retract[None]])
    s_all = np.concatenate([[sig[0]], sig, [sig[-1]]])
    roles_all = ("approach", *roles, "retract")
    meta = {**meta, "length_mm": fld.length, "bead_end_mm": bead_end, "closed": curve.closed}
    return ToolPath(
        seam_id=curve.seam_id,
        poses=all_poses,
        s_mm=s_all,
        roles=roles_all,
        frame=curve.frame,
        kind=curve.kind,
        meta=meta,
    )


def _check_smooth(poses: np.ndarray, seam_id: str, prm: BisectorParams, ctx: RunContext) -> None:
    """Warn when the orientation jumps between two consecutive poses."""
    rel = np.einsum("mij,mik->mjk", poses[:-1, :3, :3], poses[1:, :3, :3])
    ang = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    limit = 1.5 * prm.max_angle_step_deg + 0.5
    if ang.size and float(ang.max()) > limit:
        k = int(np.argmax(ang))
        ctx.warn(
            f"frames: seam {seam_id!r}: orientation changes {ang[k]:.1f}° between poses "
            f"{k} and {k + 1} (limit {limit:.1f}°); check the seam's normals"
        )


def run(curves: list[Curve], params: BisectorParams, ctx: RunContext) -> list[ToolPath]:
    """Tool paths (scan frame) for ``curves``, in the planned order and direction."""
    if not curves:
        return []
    ends = [(c.evaluate(np.array([0.0]))[0], c.evaluate(np.array([1.0]))[0]) for c in curves]
    plan = plan_order(ends, params.order)
    paths = []
    for rank, (idx, reverse, air_mm) in enumerate(plan):
        meta = {"order": rank, "reversed": reverse, "air_from_previous_mm": air_mm}
        paths.append(_seam_path(curves[idx], reverse, params, ctx, meta))
    return paths


plugin = Plugin(
    kind="frames",
    name="bisector",
    summary="Tool frames on the skin/wall normal bisector, with lead-in/out and stand-off.",
    params=BisectorParams,
    run=run,
    example={"step_mm": 5.0, "work_angle_deg": 0.0, "travel_angle_deg": 10.0, "order": "shortest"},
)
