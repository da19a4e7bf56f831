"""The panel scan simulator: stringer panels, a line-laser scanner, truth and writers.

Python API::

    from gluekit_plugins.sim import PanelSpec, simulate_panel
    scan = simulate_panel(PanelSpec.example(profile="z", skin="flat"), seed=0)

CLI: ``python -m gluekit_plugins.sim.cli SPEC.yaml -o OUTDIR`` (``gluekit simulate``).
"""

from gluekit_plugins.sim.simulate import SimulatedScan, robot_from_panel, simulate_panel
from gluekit_plugins.sim.spec import (
    OutputSpec,
    PanelSpec,
    ScannerSpec,
    SkinSpec,
    StringerSpec,
    TrackerSpec,
)

__all__ = [
    "OutputSpec",
    "PanelSpec",
    "ScannerSpec",
    "SimulatedScan",
    "SkinSpec",
    "StringerSpec",
    "TrackerSpec",
    "robot_from_panel",
    "simulate_panel",
]
