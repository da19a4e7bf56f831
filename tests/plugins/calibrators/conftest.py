"""Simulated nozzle calibration sets shared by the calibration tests."""

from __future__ import annotations

import pytest
from gluekit_plugins.sim.nozzle import NozzleSet, simulate_nozzle_set


@pytest.fixture(scope="session")
def nozzle_set() -> NozzleSet:
    """6 nozzle poses, σ 25 µm, 2 passes per scan, some partial views, a few outliers."""
    return simulate_nozzle_set(6, seed=3)


@pytest.fixture(scope="session")
def exact_set() -> NozzleSet:
    """Noise-free poses (no touch or pose noise); scans still carry σ 25 µm."""
    return simulate_nozzle_set(5, seed=11, touch_sigma_mm=0.0, partial_fraction=0.0)
