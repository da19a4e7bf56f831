"""Joint least squares of the TCP and ``robot_from_tracker`` over all poses (casadi).

Inputs::

    flange_poses        (N, 4, 4) robot_from_flange at the nozzle scans, mm
    points_in_tracker   (N, 3) end-face centres fitted in those scans, mm
    flange_from_tcp     4×4 starting TCP (e.g. from tcp4)
    robot_from_tracker  4×4 starting transform (e.g. from tracker_svd)
    touch_poses         optional (M, 4, 4) robot_from_flange of the 4-point touches
    used                optional (N,) bool, scans to use (e.g. tracker_svd's ``used``)

Outputs::

    flange_from_tcp, robot_from_tracker   refined 4×4 (the TCP rotation is kept)
    point_in_robot      (3,) refined touched point (touch poses given) or None
    residuals_mm        (N,) |robot_from_tracker·q_j − robot_from_flange_j·tcp| per scan
    touch_residuals_mm  (M,) per touch pose (empty without touches)
    rms_mm              rms of residuals_mm over the used scans
    moved               {"tcp_mm", "robot_from_tracker_mm", "robot_from_tracker_deg"}
    sigma               1-σ from the fit: {"tcp_mm": (3,), "robot_from_tracker_deg": (3,)}
    warnings            list of text

Model: unknowns TCP t (flange frame), rotation vector w and translation T of
robot_from_tracker = [exp(w)·R0 | T], and the touched point p. Residuals, each
divided by its σ: (exp(w) R0 q_j + T) − (R_j t + t_j) per scan; R_i t + t_i − p per
touch; (t − t0) as a weak prior (``tcp_prior_mm``) so that a set without touches and
with little rotation stays well posed.

casadi builds the residual and its exact jacobian; Gauss-Newton (a few steps from
the sequential solution) minimises the sum of squares.

Why a joint fit: the sequential solution (tcp4, then SVD) puts all the TCP error into
``robot_from_tracker``; the nozzle scans also see the TCP when the tool rotates
between poses, so solving both together uses all the data.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from gluekit.api import Params, Plugin, RunContext, StageError


class RefineParams(Params):
    """Weights of the joint calibration."""

    sigma_scan_mm: float = Field(0.02, gt=0, description="1-σ of a fitted nozzle centre.")
    sigma_touch_mm: float = Field(0.03, gt=0, description="1-σ of touching the fixed point.")
    tcp_prior_mm: float = Field(1.0, gt=0, description="1-σ of the starting TCP, as a weak prior.")
    max_move_mm: float = Field(
        1.0, gt=0, description="Warn when the TCP or the transform moves more than this."
    )
    max_iter: int = Field(50, ge=2, le=1000, description="Gauss-Newton iteration limit.")


def _rotation(w: Any, ca: Any) -> Any:
    """Rodrigues rotation matrix of a casadi 3-vector (safe at w = 0)."""
    theta = ca.sqrt(ca.dot(w, w) + 1e-24)
    k = ca.skew(w)
    return ca.SX.eye(3) + ca.sin(theta) / theta * k + (1 - ca.cos(theta)) / theta**2 * (k @ k)


def _problem(data: dict[str, Any], p: RefineParams) -> tuple[Any, np.ndarray]:
    """casadi Function x → (scaled residuals, jacobian) and the starting x."""
    import casadi as ca

    r0, t0 = data["robot_from_tracker"][:3, :3], data["robot_from_tracker"][:3, 3]
    tcp0 = data["flange_from_tcp"][:3, 3]
    touch = data["touch_poses"]
    x = ca.SX.sym("x", 12 if len(touch) else 9)
    t, w, tt = x[0:3], x[3:6], x[6:9]
    rot = _rotation(w, ca) @ ca.DM(r0)
    res = []
    for pose, q in zip(data["flange_poses"], data["points_in_tracker"], strict=True):
        pred = rot @ ca.DM(q) + tt - (ca.DM(pose[:3, :3]) @ t + ca.DM(pose[:3, 3]))
        res.append(pred / p.sigma_scan_mm)
    for pose in touch:
        res.append((ca.DM(pose[:3, :3]) @ t + ca.DM(pose[:3, 3]) - x[9:12]) / p.sigma_touch_mm)
    res.append((t - ca.DM(tcp0)) / p.tcp_prior_mm)
    r = ca.vertcat(*res)
    x0 = np.concatenate([tcp0, np.zeros(3), t0])
    if len(touch):
        tips = np.einsum("nij,j->ni", touch[:, :3, :3], tcp0) + touch[:, :3, 3]
        x0 = np.concatenate([x0, tips.mean(axis=0)])
    return ca.Function("res", [x], [r, ca.jacobian(r, x)]), x0


def _solve(data: dict[str, Any], p: RefineParams) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton on the casadi residual: (optimal x, scaled-residual jacobian there)."""
    fun, x0 = _problem(data, p)
    x = x0.copy()
    for _ in range(p.max_iter):
        r, jac = (np.asarray(v) for v in fun(x))
        step = np.linalg.lstsq(jac, -r.ravel(), rcond=None)[0]
        x = x + step
        if np.linalg.norm(step) < 1e-10:
            break
    else:
        raise StageError(f"refine: Gauss-Newton did not converge in {p.max_iter} iterations")
    return x, np.asarray(fun(x)[1])


def _inputs(inputs: dict[str, Any]) -> dict[str, Any]:
    try:
        poses = np.asarray(inputs["flange_poses"], float)
        q = np.asarray(inputs["points_in_tracker"], float)
        data = {
            "flange_from_tcp": np.asarray(inputs["flange_from_tcp"], float),
            "robot_from_tracker": np.asarray(inputs["robot_from_tracker"], float),
            "touch_poses": np.asarray(inputs.get("touch_poses", np.zeros((0, 4, 4))), float),
        }
    except KeyError as err:
        raise StageError(f"refine: input {err} is missing") from err
    if poses.ndim != 3 or len(poses) != len(q) or len(q) < 3:
        raise StageError(
            f"refine: need ≥ 3 flange poses with one tracker point each, got "
            f"{poses.shape} poses and {q.shape} points"
        )
    used = np.asarray(inputs.get("used", np.ones(len(q), bool)), bool)
    data.update(
        flange_poses=poses[used],
        points_in_tracker=q[used],
        used=used,
        all_poses=poses,
        all_points=q,
    )
    return data


def run(inputs: dict[str, Any], params: RefineParams, ctx: RunContext) -> dict[str, Any]:
    """Refine TCP and robot_from_tracker jointly; see the module docstring for keys."""
    from scipy.spatial.transform import Rotation

    data = _inputs(inputs)
    xs, jac = _solve(data, params)
    r_new = Rotation.from_rotvec(xs[3:6]).as_matrix() @ data["robot_from_tracker"][:3, :3]
    rft = np.eye(4)
    rft[:3, :3], rft[:3, 3] = r_new, xs[6:9]
    tcp = data["flange_from_tcp"].copy()
    tcp[:3, 3] = xs[0:3]
    q, poses = data["all_points"], data["all_poses"]
    pred = q @ r_new.T + xs[6:9]
    tips = np.einsum("nij,j->ni", poses[:, :3, :3], xs[0:3]) + poses[:, :3, 3]
    res = np.linalg.norm(pred - tips, axis=1)
    touch = data["touch_poses"]
    point = xs[9:12] if len(touch) else None
    t_res = np.zeros(0)
    if len(touch):
        t_tips = np.einsum("nij,j->ni", touch[:, :3, :3], xs[0:3]) + touch[:, :3, 3]
        t_res = np.linalg.norm(t_tips - point, axis=1)
    cov = np.linalg.pinv(jac.T @ jac)
    r0 = data["robot_from_tracker"]
    centroid = data["points_in_tracker"].mean(axis=0)
    moved = {
        "tcp_mm": float(np.linalg.norm(xs[0:3] - data["flange_from_tcp"][:3, 3])),
        "robot_from_tracker_mm": float(
            np.linalg.norm(r_new @ centroid + xs[6:9] - (r0[:3, :3] @ centroid + r0[:3, 3]))
        ),
        "robot_from_tracker_deg": float(np.degrees(np.linalg.norm(xs[3:6]))),
    }
    warnings = [
        f"refine: {k} moved {v:.3f} (> {params.max_move_mm}); check the inputs"
        for k, v in moved.items()
        if k.endswith("_mm") and v > params.max_move_mm
    ]
    for w in warnings:
        ctx.warn(w)
    used = data["used"]
    return {
        "flange_from_tcp": tcp,
        "robot_from_tracker": rft,
        "point_in_robot": point,
        "residuals_mm": res,
        "touch_residuals_mm": t_res,
        "rms_mm": float(np.sqrt(np.mean(res[used] ** 2))),
        "moved": moved,
        "sigma": {
            "tcp_mm": np.sqrt(np.diag(cov)[0:3]),
            "robot_from_tracker_deg": np.degrees(np.sqrt(np.diag(cov)[3:6])),
        },
        "warnings": warnings,
    }


plugin = Plugin(
    kind="calibrator",
    name="refine",
    summary="Joint least squares of TCP and robot_from_tracker over all poses (casadi).",
    params=RefineParams,
    run=run,
    example={"sigma_scan_mm": 0.02, "sigma_touch_mm": 0.03},
    needs=("casadi",),
)
