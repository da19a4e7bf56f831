"""Assertions shared by the post tests."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

POS_TOL_MM = 1e-3
ANG_TOL_DEG = 1e-3


def assert_poses_equal(got: np.ndarray, want: np.ndarray, what: str) -> None:
    """Positions within 0.001 mm and orientations within 0.001° of the plan."""
    assert got.shape == want.shape, f"{what}: {got.shape} poses, planned {want.shape}"
    dpos = np.linalg.norm(got[:, :3, 3] - want[:, :3, 3], axis=1)
    rel = np.einsum("mji,mjk->mik", got[:, :3, :3], want[:, :3, :3])
    dang = np.degrees(Rotation.from_matrix(rel).magnitude())
    assert dpos.max() <= POS_TOL_MM, f"{what}: position off by {dpos.max():.5f} mm"
    assert dang.max() <= ANG_TOL_DEG, f"{what}: orientation off by {dang.max():.5f} deg"


def split_by_seam(statements, is_marker, move_ref) -> list[list[tuple[int, list[str]]]]:
    """Motion statements grouped by seam markers: per seam [(statement index, values)]."""
    seams: list[list[tuple[int, list[str]]]] = []
    for k, (kind, vals) in enumerate(statements):
        if is_marker(kind, vals):
            seams.append([])
        elif move_ref(kind, vals) is not None and seams:
            seams[-1].append((k, vals))
    return seams


def planned_triggers(path, on_lead_mm: float, off_lead_mm: float) -> tuple[float, float]:
    """Arc lengths where the gun signals should fire: bead start/end minus the leads."""
    bead = [k for k, r in enumerate(path.roles) if r == "bead"]
    return path.s_mm[bead[0]] - on_lead_mm, path.s_mm[bead[-1]] - off_lead_mm
