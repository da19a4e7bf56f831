"""Rigid transforms as 4×4 float64 arrays named ``a_from_b`` (maps b-coordinates to a).

Compose with ``@`` where the inner names match:
``robot_from_tcp = robot_from_tracker @ tracker_from_tcp``.
Robot Euler conventions (FANUC WPR, KUKA ABC, ABB quaternions) live in
``gluekit.geometry.rotations``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gluekit.types import FloatArray


def make_transform(rotation: Any = None, translation_mm: Any = None) -> FloatArray:
    """Build a 4×4 from a 3×3 rotation and a translation (mm)."""
    out = np.eye(4)
    if rotation is not None:
        out[:3, :3] = np.asarray(rotation, dtype=float)
    if translation_mm is not None:
        out[:3, 3] = np.asarray(translation_mm, dtype=float)
    return out


def invert_transform(a_from_b: Any) -> FloatArray:
    """Return ``b_from_a`` for a rigid ``a_from_b`` (no general matrix inverse)."""
    t = np.asarray(a_from_b, dtype=float)
    out = np.eye(4)
    rot_t = t[:3, :3].T
    out[:3, :3] = rot_t
    out[:3, 3] = -rot_t @ t[:3, 3]
    return out


def apply_transform(a_from_b: Any, points_in_b: Any) -> FloatArray:
    """Map (N, 3) points (mm) from frame b to frame a."""
    t = np.asarray(a_from_b, dtype=float)
    p = np.asarray(points_in_b, dtype=float)
    return p @ t[:3, :3].T + t[:3, 3]


def rotation_about(axis: Any, angle_rad: float) -> FloatArray:
    """3×3 rotation by ``angle_rad`` about a unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle_rad) * kx + (1.0 - np.cos(angle_rad)) * (kx @ kx)


def check_rigid(a_from_b: Any, name: str, tol: float = 1e-6) -> FloatArray:
    """Return ``a_from_b`` as float64 after checking it is a proper rigid 4×4."""
    t = np.asarray(a_from_b, dtype=float)
    if t.shape != (4, 4):
        raise ValueError(f"{name}: expected a 4x4 matrix, got shape {t.shape}")
    rot = t[:3, :3]
    if not np.allclose(rot @ rot.T, np.eye(3), atol=tol) or np.linalg.det(rot) < 0:
        raise ValueError(f"{name}: the 3x3 part is not a rotation (orthonormal, det +1)")
    if not np.allclose(t[3], [0, 0, 0, 1], atol=tol):
        raise ValueError(f"{name}: the last row must be [0, 0, 0, 1], got {t[3].tolist()}")
    return t
