"""Rotation comparisons for the calibration tests."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def rotation_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (deg) of the rotation between the 3×3 parts of two transforms."""
    return float(np.degrees(Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude()))
