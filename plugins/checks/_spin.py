"""Spin suggestion: which rotation about the tool axis would make a failing seam pass.

The check verifies the program as written, so a spin the program does not
contain never makes it pass. Where a seam fails on joint limits,
configuration flips or joint speeds, this module re-solves the seam with the
poses turned by a constant angle about their own tool z (within the recipe's
``tool_spin_deg`` bound, smallest angles first) and returns the first angle
with no kinematic failure left: the process engineer can then set the
recipe's frame spin. The gun's capsules are coaxial with the tool z, so the
clearance is unchanged by a spin and is not recomputed.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gluekit_plugins.checks._evaluate import evaluate_seam
from gluekit_plugins.checks._kin import Arm
from gluekit_plugins.checks._track import IkSettings, track

from gluekit.api import CheckFailure, FloatArray

# Failures a spin about the tool axis can remove, and every failure it must not leave.
FIXABLE = frozenset({"joint_limit", "config_flip", "joint_speed"})
KINEMATIC = FIXABLE | {"unreachable", "singularity"}


def spin_angles(bound_deg: float, steps: int) -> list[float]:
    """Trial spins (deg): ±k·bound/steps for k = 1..steps, smallest magnitude first."""
    if bound_deg <= 0 or steps <= 0:
        return []
    mags = bound_deg * np.arange(1, steps + 1) / steps
    return [float(s * m) for m in mags for s in (1.0, -1.0)]


def spun(poses_mm: FloatArray, spin_deg: float) -> FloatArray:
    """(M, 4, 4) poses turned by ``spin_deg`` about their own tool z (TCP fixed)."""
    a = np.radians(spin_deg)
    rz = np.eye(4)
    rz[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    return poses_mm @ rz


def suggest_spin(
    arm: Arm,
    poses_mm: FloatArray,
    path: Any,
    failures: list[CheckFailure],
    settings: IkSettings,
    p: Any,
) -> float | None:
    """Smallest trial spin (deg) that leaves the seam with no kinematic failure.

    None when the seam has no failure a spin can fix, no trial spin is allowed
    (``p.tool_spin_deg`` = 0), or none of them works. ``poses_mm`` (M, 4, 4)
    are the checked robot-frame TCP poses; ``p`` the check's parameters.
    """
    if not any(f.what in FIXABLE for f in failures):
        return None
    for deg in spin_angles(p.tool_spin_deg, p.tool_spin_steps):
        trial = spun(poses_mm, deg)
        joints = track(arm, arm.targets(trial), settings)
        verdict = evaluate_seam(arm, joints, trial, path, p)
        if not any(f.what in KINEMATIC for f in verdict.failures):
            return deg
    return None
