"""Per-pose verdicts of one seam: limits, singularity, flips, joint speed, clearance.

Every test yields one value per pose; consecutive poses failing the same test
become one ``CheckFailure`` at the worst pose of the run, so a long bad
stretch reads as one finding with its extent visible in the joint plot.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from gluekit_plugins.checks._track import SeamJoints
from numpy.typing import NDArray

from gluekit.api import CheckFailure, FloatArray

BoolArray = NDArray[np.bool_]


@dataclass
class SeamVerdict:
    """Per-pose numbers of one seam (M poses) and its failures."""

    q_deg: FloatArray
    margin_deg: FloatArray
    manipulability: FloatArray
    speed_ratio: FloatArray
    clearance_mm: FloatArray | None
    reachable: BoolArray
    failures: list[CheckFailure] = field(default_factory=list)


def runs(mask: BoolArray) -> list[tuple[int, int]]:
    """Half-open index ranges [start, stop) of consecutive true entries."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def failures_of(
    what: str,
    mask: BoolArray,
    value: FloatArray,
    limit: float,
    seam_id: str,
    s_mm: FloatArray,
    worst: str = "min",
    *,
    quantity: str = "",
    unit: str = "",
    roles: tuple[str, ...] | None = None,
    bound: str = "",
) -> list[CheckFailure]:
    """One ``CheckFailure`` per run of ``mask``, at the run's worst ``value``.

    Each carries its stretch (first and last pose's arc length, pose count), the
    seam's pose count, what was measured (``quantity``, in ``unit``) and the worst
    pose's role, so reasons can say where and how much in plain words.
    """
    out = []
    n = len(np.asarray(mask))
    for a, b in runs(mask):
        seg = value[a:b]
        k = a + int(np.argmin(seg) if worst == "min" else np.argmax(seg))
        out.append(
            CheckFailure(
                check="reach",
                what=what,
                seam_id=seam_id,
                pose_index=k,
                s_mm=float(s_mm[k]),
                value=float(value[k]),
                limit=float(limit),
                quantity=quantity,
                unit=unit,
                s_start_mm=float(s_mm[a]),
                s_end_mm=float(s_mm[b - 1]),
                poses=b - a,
                seam_poses=n,
                role=roles[k] if roles is not None and k < len(roles) else "",
                bound=bound,
            )
        )
    return out


def joint_limit_failures(
    spec: Any, q_deg: FloatArray, ok: BoolArray, margin_deg: float, path: Any
) -> list[CheckFailure]:
    """``joint_limit`` failures per joint: value = the worst angle, limit = the bound near it."""
    lim = np.asarray(spec.limits_deg, dtype=float)
    s, out = np.asarray(path.s_mm), []
    for j in range(q_deg.shape[1]):
        for bound, sign in ((lim[j, 1], 1.0), (lim[j, 0], -1.0)):
            close = ok & (sign * (bound - q_deg[:, j]) < margin_deg)
            out += failures_of(
                "joint_limit",
                close,
                q_deg[:, j],
                float(bound),
                path.seam_id,
                s,
                "max" if sign > 0 else "min",
                quantity=f"J{j + 1}",
                unit="deg",
                roles=tuple(path.roles),
                bound="upper" if sign > 0 else "lower",
            )
    return out


def joint_margin(spec: Any, q_deg: FloatArray) -> FloatArray:
    """(M,) smallest distance (deg) of any joint to its controller limit; < 0 outside."""
    lim = np.asarray(spec.limits_deg, dtype=float)
    return np.minimum(q_deg - lim[:, 0], lim[:, 1] - q_deg).min(axis=1)


def speed_ratio(
    spec: Any, q_deg: FloatArray, positions: FloatArray, speed_mm_s: FloatArray | None
) -> FloatArray:
    """(M,) max over joints of (joint speed at the programmed TCP speed) / (max speed).

    The segment arriving at pose i takes ``|Δp| / speed_mm_s[i]`` seconds;
    segments shorter than 0.01 mm (pure reorientation) and pose 0 give 0.
    """
    out = np.zeros(q_deg.shape[0])
    if speed_mm_s is None or q_deg.shape[0] < 2:
        return out
    dist = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    v = np.asarray(speed_mm_s, dtype=float)[1:]
    moving = (dist > 0.01) & (v > 0)
    dt = np.where(moving, dist / np.where(v > 0, v, 1.0), np.inf)
    rate = np.abs(np.diff(q_deg, axis=0)) / dt[:, None]
    out[1:] = (rate / np.asarray(spec.max_speed_deg_s, dtype=float)).max(axis=1)
    return out


def flips(config: FloatArray, q_deg: FloatArray, ok: BoolArray, max_step_deg: float) -> tuple:
    """(M,) flip flags and the joint step (deg) arriving at each pose.

    A flip is a sign change of shoulder, elbow or wrist between two reached
    neighbours, or any joint moving more than ``max_step_deg`` between them.
    """
    step = np.zeros(q_deg.shape[0])
    flag = np.zeros(q_deg.shape[0], dtype=bool)
    if q_deg.shape[0] < 2:
        return flag, step
    step[1:] = np.abs(np.diff(q_deg, axis=0)).max(axis=1)
    both = ok[1:] & ok[:-1]
    sign_change = (config[1:] * config[:-1] < 0).any(axis=1)
    flag[1:] = both & (sign_change | (step[1:] > max_step_deg))
    return flag, step


def evaluate_seam(
    arm: Any,
    joints: SeamJoints,
    poses: FloatArray,
    path: Any,
    p: Any,
) -> SeamVerdict:
    """All per-pose tests of one seam but the gun clearance (``with_clearance`` adds it);
    ``p`` is the plugin's parameter object."""
    spec, sid, s = arm.spec, path.seam_id, np.asarray(path.s_mm)
    q_deg = spec.controller_from_urdf(joints.q)
    ok = joints.ok
    margin = joint_margin(spec, q_deg)
    ratio = speed_ratio(spec, q_deg, poses[:, :3, 3], path.speed_mm_s)
    ratio[~ok] = 0.0
    ratio[1:][~ok[:-1]] = 0.0
    flip, step = flips(arm.config(joints.q), q_deg, ok, p.max_joint_step_deg)
    roles = tuple(path.roles)
    fails = failures_of(
        "unreachable",
        ~ok,
        joints.pos_err_mm,
        p.ik_tol_mm,
        sid,
        s,
        "max",
        quantity="position",
        unit="mm",
        roles=roles,
    )
    fails += joint_limit_failures(spec, q_deg, ok, p.joint_margin_deg, path)
    fails += failures_of(
        "singularity",
        ok & (joints.manipulability < p.min_manipulability),
        joints.manipulability,
        p.min_manipulability,
        sid,
        s,
        quantity="manipulability",
        roles=roles,
    )
    fails += failures_of(
        "config_flip",
        flip,
        step,
        p.max_joint_step_deg,
        sid,
        s,
        "max",
        quantity="joint step",
        unit="deg",
        roles=roles,
    )
    fails += failures_of(
        "joint_speed",
        ratio > p.max_speed_ratio,
        ratio,
        p.max_speed_ratio,
        sid,
        s,
        "max",
        quantity="joint speed",
        unit="x",
        roles=roles,
    )
    return SeamVerdict(q_deg, margin, joints.manipulability, ratio, None, ok, fails)


def with_clearance(
    verdict: SeamVerdict, clearance_mm: FloatArray, path: Any, p: Any
) -> SeamVerdict:
    """``verdict`` of ``evaluate_seam`` with the gun clearance (mm, per pose) and, after
    the other tests' failures, those where the gun comes closer to the panel than
    ``p.min_clearance_mm``."""
    collisions = failures_of(
        "collision",
        clearance_mm < p.min_clearance_mm,
        clearance_mm,
        p.min_clearance_mm,
        path.seam_id,
        np.asarray(path.s_mm),
        quantity="clearance",
        unit="mm",
        roles=tuple(path.roles),
    )
    return replace(verdict, clearance_mm=clearance_mm, failures=[*verdict.failures, *collisions])
