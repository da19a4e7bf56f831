"""Fixtures of the seam tests: simulated scans (plugins/sim) and their extraction."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.extractors.corner import plugin as corner
from gluekit_plugins.fitters.bspline import plugin as bspline
from gluekit_plugins.sim import PanelSpec, simulate_panel

from gluekit.api import Cloud, RunContext


class Extracted:
    """A simulated scan with the corner + bspline result."""

    def __init__(self, scan, **corner_params) -> None:
        self.scan = scan
        self.truth = scan.truth
        self.ctx = RunContext()
        self.seams = corner.run(Cloud(scan.points), corner.params(**corner_params), self.ctx)
        self.curves = [bspline.run(s, bspline.params(), self.ctx) for s in self.seams]

    @property
    def panel_from_tracker(self) -> np.ndarray:
        return np.linalg.inv(np.array(self.truth["tracker_from_panel"]))


@pytest.fixture(scope="session")
def z_flat() -> Extracted:
    spec = PanelSpec.example(profile="z", skin="flat", stringers=2, length_mm=300)
    return Extracted(simulate_panel(spec, seed=1))


@pytest.fixture(scope="session")
def hat_curved() -> Extracted:
    spec = PanelSpec.example(profile="hat", skin="cylinder", stringers=2, length_mm=300)
    spec = spec.model_copy(update={"skin": spec.skin.model_copy(update={"hoop_radius_mm": 1500.0})})
    return Extracted(simulate_panel(spec, seed=2))
