"""Simulated nozzle calibration sets shared by the calibration tests."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.sim.nozzle import NozzleSet, simulate_nozzle_set
from scipy.spatial.transform import Rotation


def rotation_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (deg) of the rotation between the 3×3 parts of two transforms."""
    return float(np.degrees(Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude()))


@pytest.fixture(scope="session")
def nozzle_set() -> NozzleSet:
    """6 nozzle poses, σ 25 µm, 2 passes per scan, some partial views, a few outliers."""
    return simulate_nozzle_set(6, seed=3)


@pytest.fixture(scope="session")
def exact_set() -> NozzleSet:
    """Noise-free poses (no touch or pose noise); scans still carry σ 25 µm."""
    return simulate_nozzle_set(5, seed=11, touch_sigma_mm=0.0, partial_fraction=0.0)
