"""TCP by the 4-point method: flange poses that all put the tool tip on one fixed point.

Inputs ``{"flange_poses": (N, 4, 4)}``: ``robot_from_flange`` as the controller reports
them, mm (N ≥ ``min_poses``).

Outputs::

    flange_from_tcp     4×4; translation = the TCP in the flange frame (mm); rotation
                        identity (the paper takes the tool axes parallel to the flange)
    point_in_robot      (3,) the touched point, mm, robot frame
    residuals_mm        (N,) per pose: |R_i t + t_i − point|
    rms_mm              rms of residuals_mm
    condition_number    of the stacked rotation differences (1 = ideal)
    singular_values     (3,) of that matrix
    warnings            list of text (ill-conditioned poses, a pose far off)

Method (paper §2.1, Eq. 2–5): each pose gives R_i t + t_i = p. Eq. 4 stacks
differences of pose pairs; we difference every pose against the mean pose,
(R_i − R̄) t = t̄ − t_i, and solve with the pseudo-inverse (Eq. 5). With exact data
this is the paper's solution; with noisy data it is the least-squares optimum of
t and p jointly (the mean pose eliminates p exactly).

Why a condition-number warning: poses that rotate about one axis only (or barely
rotate) leave the TCP undetermined along it; the residuals then look small while
the TCP is wrong.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from gluekit.api import Params, Plugin, RunContext, StageError


class Tcp4Params(Params):
    """Parameters of the 4-point TCP calibration."""

    min_poses: int = Field(4, ge=3, le=100, description="Fewest flange poses accepted.")
    max_condition: float = Field(
        20.0, gt=1, description="Warn when the stacked rotation differences are worse conditioned."
    )
    max_residual_mm: float = Field(
        0.5, gt=0, description="Warn about any pose whose residual exceeds this."
    )
    min_spread_deg: float = Field(
        0.5,
        ge=0,
        le=90,
        description="Refuse poses whose rms rotation spread about their weakest axis is less.",
    )


def _check_poses(poses: Any, p: Tcp4Params) -> np.ndarray:
    arr = np.asarray(poses, dtype=float)
    if arr.ndim != 3 or arr.shape[1:] != (4, 4):
        raise StageError(f"tcp4: flange_poses must be (N, 4, 4), got shape {arr.shape}")
    if len(arr) < p.min_poses:
        raise StageError(
            f"tcp4: {len(arr)} flange poses given, at least {p.min_poses} are needed "
            "(paper Eq. 4: four poses touching one point)"
        )
    rot = arr[:, :3, :3]
    err = np.abs(np.einsum("nji,njk->nik", rot, rot) - np.eye(3)).max()
    if err > 1e-6 or np.any(np.linalg.det(rot) < 0):
        raise StageError("tcp4: a flange pose's 3×3 part is not a rotation")
    return arr


def run(inputs: dict[str, Any], params: Tcp4Params, ctx: RunContext) -> dict[str, Any]:
    """Solve the TCP; see the module docstring for keys."""
    poses = _check_poses(inputs.get("flange_poses"), params)
    rot, trans = poses[:, :3, :3], poses[:, :3, 3]
    a = (rot - rot.mean(axis=0)).reshape(-1, 3)
    b = (trans.mean(axis=0) - trans).reshape(-1)
    sv = np.linalg.svd(a, compute_uv=False)
    spread_deg = np.degrees(sv[-1] / np.sqrt(len(poses)))
    if spread_deg < params.min_spread_deg:
        raise StageError(
            "tcp4: the flange poses do not rotate about enough axes to fix the TCP "
            f"(singular values {np.round(sv, 4).tolist()}); tilt the tool about two "
            "different axes by 10° or more"
        )
    t = np.linalg.pinv(a) @ b
    tips = np.einsum("nij,j->ni", rot, t) + trans
    point = tips.mean(axis=0)
    res = np.linalg.norm(tips - point, axis=1)
    cond = float(sv[0] / sv[-1])
    warnings = []
    if cond > params.max_condition:
        warnings.append(
            f"tcp4: poses are ill-conditioned (condition number {cond:.1f} > "
            f"{params.max_condition}); the TCP is poorly determined along one direction — "
            "add poses tilted about other axes"
        )
    for i in np.flatnonzero(res > params.max_residual_mm):
        warnings.append(f"tcp4: pose {i} is {res[i]:.3f} mm off the common point")
    for w in warnings:
        ctx.warn(w)
    out = np.eye(4)
    out[:3, 3] = t
    return {
        "flange_from_tcp": out,
        "point_in_robot": point,
        "residuals_mm": res,
        "rms_mm": float(np.sqrt(np.mean(res**2))),
        "condition_number": cond,
        "singular_values": sv,
        "warnings": warnings,
    }


plugin = Plugin(
    kind="calibrator",
    name="tcp4",
    summary="TCP from flange poses touching one point (4-point method, pseudo-inverse).",
    params=Tcp4Params,
    run=run,
    example={"min_poses": 4, "max_condition": 20.0},
)
