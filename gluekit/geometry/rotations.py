"""Robot Euler-angle and quaternion conventions (degrees at the boundary).

Names read target-from-source: ``fanuc_wpr_deg_from_rotation(R)`` turns a 3×3
rotation matrix into FANUC W, P, R angles.

Conventions (R = [r_ij], 1-based in the formulas below):

FANUC W, P, R
    Rotations about the *fixed* X, Y, Z axes in that order:
    ``R = Rz(R) · Ry(P) · Rx(W)``.
KUKA A, B, C
    Intrinsic Z, Y', X'' rotations: ``R = Rz(A) · Ry(B) · Rx(C)``. The same
    matrix as FANUC's, so FANUC (W, P, R) ≡ KUKA (C, B, A).
ABB quaternion
    ``[q1, q2, q3, q4] = [w, x, y, z]``, scalar first, unit norm, written with
    ``q1 >= 0``.

At the pitch singularity (P = B = ±90°) only ``W − R`` (P = +90°) or
``W + R`` (P = −90°) is defined; the decomposition then returns ``W = 0``
(KUKA ``C = 0``) and puts the whole rotation about the vertical in R (A).
Every returned triple reconstructs the input matrix, singular or not.

Why a core module: the posts, the checks and the tests must agree on one
definition; pinning it here (numpy only) keeps the three posts consistent.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gluekit.types import FloatArray

#: below this |cos(pitch)| the decomposition uses the singular branch
GIMBAL_EPS = 1e-10


def _check_rotation(rotation: Any, name: str = "rotation") -> FloatArray:
    rot = np.asarray(rotation, dtype=float)
    if rot.shape == (4, 4):
        rot = rot[:3, :3]
    if rot.shape != (3, 3):
        raise ValueError(f"{name}: expected a 3x3 (or 4x4) matrix, got shape {rot.shape}")
    if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
        raise ValueError(f"{name}: not a proper rotation (orthonormal with det +1)")
    return rot


def _rx(a: float) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _zyx_rad_from_rotation(rot: FloatArray) -> tuple[float, float, float]:
    """Angles (z, y, x) in radians with ``rot = Rz(z) Ry(y) Rx(x)``."""
    cos_y = float(np.hypot(rot[0, 0], rot[1, 0]))
    y = float(np.arctan2(-rot[2, 0], cos_y))
    if cos_y > GIMBAL_EPS:
        x = float(np.arctan2(rot[2, 1], rot[2, 2]))
        z = float(np.arctan2(rot[1, 0], rot[0, 0]))
    else:
        # y = ±90°: only z ∓ x is defined; put it all in z (x = 0).
        x = 0.0
        z = float(np.arctan2(-rot[0, 1], rot[1, 1]))
    return z, y, x


def rotation_from_zyx_deg(z_deg: float, y_deg: float, x_deg: float) -> FloatArray:
    """3×3 rotation ``Rz(z) · Ry(y) · Rx(x)`` from angles in degrees."""
    z, y, x = np.radians([z_deg, y_deg, x_deg])
    return _rz(z) @ _ry(y) @ _rx(x)


def fanuc_wpr_deg_from_rotation(rotation: Any) -> tuple[float, float, float]:
    """FANUC (W, P, R) in degrees from a 3×3 (or 4×4) rotation.

    Returns W, P, R with ``R = Rz(R) Ry(P) Rx(W)``; P in [−90, 90], W and R in
    (−180, 180].
    """
    z, y, x = _zyx_rad_from_rotation(_check_rotation(rotation))
    w, p, r = np.degrees([x, y, z])
    return float(w), float(p), float(r)


def rotation_from_fanuc_wpr_deg(w_deg: float, p_deg: float, r_deg: float) -> FloatArray:
    """3×3 rotation from FANUC W, P, R (degrees): ``Rz(R) · Ry(P) · Rx(W)``."""
    return rotation_from_zyx_deg(r_deg, p_deg, w_deg)


def kuka_abc_deg_from_rotation(rotation: Any) -> tuple[float, float, float]:
    """KUKA (A, B, C) in degrees from a 3×3 (or 4×4) rotation.

    Returns A, B, C with ``R = Rz(A) Ry(B) Rx(C)``; B in [−90, 90].
    """
    z, y, x = _zyx_rad_from_rotation(_check_rotation(rotation))
    a, b, c = np.degrees([z, y, x])
    return float(a), float(b), float(c)


def rotation_from_kuka_abc_deg(a_deg: float, b_deg: float, c_deg: float) -> FloatArray:
    """3×3 rotation from KUKA A, B, C (degrees): ``Rz(A) · Ry(B) · Rx(C)``."""
    return rotation_from_zyx_deg(a_deg, b_deg, c_deg)


def abb_quaternion_from_rotation(rotation: Any) -> tuple[float, float, float, float]:
    """ABB quaternion (q1, q2, q3, q4) = (w, x, y, z) from a 3×3 (or 4×4) rotation.

    Shepperd's method (pivot on the largest of trace and diagonal, so it is
    stable near 180°); unit norm, ``q1 >= 0``.
    """
    r = _check_rotation(rotation)
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    diag = (r[0, 0], r[1, 1], r[2, 2])
    k = int(np.argmax(diag))
    if tr >= diag[k]:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif k == 0:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4]
    qa = np.asarray(q, dtype=float)
    qa /= np.linalg.norm(qa)
    if qa[0] < 0:
        qa = -qa
    return float(qa[0]), float(qa[1]), float(qa[2]), float(qa[3])


def rotation_from_abb_quaternion(q: Any) -> FloatArray:
    """3×3 rotation from an ABB quaternion [q1, q2, q3, q4] = [w, x, y, z].

    The quaternion is normalised first (a zero quaternion is an error).
    """
    qa = np.asarray(q, dtype=float).reshape(-1)
    if qa.shape != (4,):
        raise ValueError(f"quaternion: expected 4 numbers, got {qa.shape[0]}")
    norm = float(np.linalg.norm(qa))
    if norm < 1e-12:
        raise ValueError("quaternion: zero norm")
    w, x, y, z = qa / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_angle_deg(a: Any, b: Any) -> float:
    """Angle (degrees) of the relative rotation between two 3×3 (or 4×4) rotations."""
    ra = np.asarray(a, dtype=float)[:3, :3]
    rb = np.asarray(b, dtype=float)[:3, :3]
    cos = (np.trace(ra.T @ rb) - 1.0) / 2.0
    # arccos is ill-conditioned near 0; use the sine part as well.
    rel = ra.T @ rb
    sin = np.linalg.norm([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]]) / 2
    return float(np.degrees(np.arctan2(sin, np.clip(cos, -1.0, 1.0))))
