"""The cell's linear track (``robot: track:``) in the reach check.

Stop-and-seal: the track stands still while a seam stretch is sealed, so each
path (a seam or a part of one) carries one track reading e (``ToolPath.track_mm``,
mm as the controller reads the axis). Solving a stretch is solving the arm with
its base at ``TrackSpec.world_from_carriage(e) @ world_from_base`` (``Rails.at``):
the prismatic joint locked at e. The whole chain — the track as a prismatic
joint at the root of the Pinocchio model, the arm on its carriage
(``rail_model``) — gives the forward kinematics the check verifies the written
program with: the written track reading and the solved arm joints must put the
TCP on the written pose (``chain_failures``).

Coordinated motion (``motion: continuous``): the reading changes from pose to
pose. The arm at reading e reaching world pose T is the arm at the track's zero
reaching ``carriage_from_world(e) @ T`` (``carried``), so every pose is solved with
the reading it will have, the joint tests (limits, flips, joint speeds) follow
that solution, the clearance and the programmed speed stay in the world, and the
track's own speed is checked against its top speed (``track_speed_failures``).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from gluekit_plugins.checks._evaluate import failures_of
from gluekit_plugins.checks._kin import MM, Arm

from gluekit.api import CheckFailure, FloatArray, StageError, ToolPath, TrackSpec
from gluekit.trackplan import track_speed_mm_s

#: A track reading: one for a stretch sealed standing still, (M,) per pose when it moves.
Reading = float | FloatArray | None


def cell_track(ctx: Any) -> TrackSpec | None:
    """The cell's track, None without one."""
    return getattr(getattr(getattr(ctx, "cell", None), "robot", None), "track", None)


def reading(path: ToolPath, track: TrackSpec | None) -> Reading:
    """The track reading (mm) ``path`` is sealed at: one value when the track stands still,
    (M,) per pose when it moves with the arm (coordinated tracks); None without a track."""
    if track is None:
        if path.track_mm is not None:
            raise StageError(f"reach: {path.key} carries track positions but the cell has no track")
        return None
    if path.track_mm is None:
        raise StageError(
            f"reach: {path.key}: the cell has a track but the path has no track position "
            "(the plan chooses one per stretch; was the path made outside gluekit's pipeline?)"
        )
    e = np.asarray(path.track_mm, dtype=float)
    if float(np.ptp(e)) <= 1e-6:
        return float(e[0])
    if not track.coordinated:
        raise StageError(
            f"reach: {path.key}: the track moves during the stretch ({e.min():.1f}–{e.max():.1f} "
            "mm) but the cell's track is not coordinated with the arm (coordinated: false)"
        )
    return e


def carried(rails: Rails, e: Reading, poses: FloatArray) -> tuple[Arm, FloatArray]:
    """The arm to solve ``poses`` (M, 4, 4) world, mm, with and the poses as it sees them:
    the arm at reading ``e`` and the poses themselves for one reading; for a reading per
    pose, the arm at the track's zero and each pose in the frame the track carries."""
    if e is None or np.ndim(e) == 0:
        return rails.at(None if e is None else float(e)), poses
    assert rails.track is not None
    carriage_from_world = np.linalg.inv(rails.track.world_from_carriage(np.asarray(e)))
    local = np.einsum("mij,mjk->mik", carriage_from_world, np.asarray(poses, dtype=float))
    return rails.at(rails.track.zero_mm), local


def on_carriage(rails: Rails, path: ToolPath) -> tuple[Arm, ToolPath]:
    """The arm to solve ``path`` with and the path as it sees it (``carried``)."""
    e = reading(path, rails.track)
    arm, local = carried(rails, e, np.asarray(path.poses))
    return arm, path if local is path.poses else replace(path, poses=local)


def track_speed_failures(
    path: ToolPath, e: Reading, poses: FloatArray, track: TrackSpec | None
) -> list[CheckFailure]:
    """Failures where the track, moving with the arm, exceeds its top speed at the
    programmed TCP speed (world poses (M, 4, 4), mm); none for a track standing still."""
    if track is None or e is None or np.ndim(e) == 0:
        return []
    speed = track_speed_mm_s(np.asarray(poses)[:, :3, 3], np.asarray(e), path.speed_mm_s)
    return failures_of(
        "track_speed",
        speed > track.max_speed_mm_s,
        speed,
        track.max_speed_mm_s,
        path.seam_id,
        np.asarray(path.s_mm),
        "max",
        quantity="track speed",
        unit="mm/s",
        roles=tuple(path.roles),
    )


class Rails:
    """The cell's arm with its base where the track puts it: one ``Arm`` per reading (cached)."""

    def __init__(
        self, spec: Any, flange_from_tcp: FloatArray, world_from_base: FloatArray, track: Any
    ) -> None:
        self.spec, self.flange_from_tcp, self.world_from_base = (
            spec,
            flange_from_tcp,
            world_from_base,
        )
        self.track: TrackSpec | None = track
        self._arms: dict[float | None, Arm] = {}
        self._chain: Any = None

    def at(self, e: float | None) -> Arm:
        """The arm with the track at reading ``e`` (mm); the fixed arm for None."""
        key = None if e is None else round(float(e), 6)
        if key not in self._arms:
            base = np.asarray(self.world_from_base, dtype=float)
            if key is not None and self.track is not None:
                base = self.track.world_from_carriage(np.array([key]))[0] @ base
            self._arms[key] = Arm(self.spec, self.flange_from_tcp, base)
        return self._arms[key]

    def chain(self) -> tuple[Any, Any, int, Arm]:
        """(model, data, TCP frame id, arm at the track's zero) of ``rail_model``."""
        if self._chain is None:
            assert self.track is not None
            zero = self.at(self.track.zero_mm)
            model = rail_model(zero, self.track)
            self._chain = (model, model.createData(), model.getFrameId("gluekit_tcp"), zero)
        return self._chain


def rail_model(arm: Arm, track: TrackSpec) -> Any:
    """Pinocchio model: the track as a prismatic joint (metres past its zero) carrying ``arm``.

    ``arm`` is the arm with the track at its zero; the joint's axis is the
    track's axis in that arm's URDF base frame. q = [track (m), six arm joints (rad)].
    """
    pin = arm.pin
    rail = pin.Model()
    axis = arm.urdf_from_world[:3, :3] @ np.asarray(track.axis, dtype=float)
    joint = rail.addJoint(0, pin.JointModelPrismaticUnaligned(axis), pin.SE3.Identity(), "track")
    frame = rail.addFrame(pin.Frame("carriage", joint, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    return pin.appendModel(rail, arm.model, frame, pin.SE3.Identity())


def chain_failures(
    rails: Rails,
    path: ToolPath,
    e: float | FloatArray,
    q_urdf: FloatArray,
    poses: FloatArray,
    ok: Any,
    tol_mm: float,
) -> list[CheckFailure]:
    """Failures where the whole chain (track at ``e``, one reading or (M,), arm at ``q_urdf``
    (M, 6) rad) puts the TCP more than ``tol_mm`` from the written world poses (M, 4, 4) —
    checked where ``ok``."""
    model, data, fid, zero = rails.chain()
    pin = zero.pin
    assert rails.track is not None
    err = np.zeros(len(poses))
    at = np.broadcast_to(np.asarray(e, dtype=float), (len(poses),))
    for i, q in enumerate(np.asarray(q_urdf)):
        q7 = np.r_[(at[i] - rails.track.zero_mm) * MM, q]
        pin.forwardKinematics(model, data, q7)
        t = zero.world_from_urdf @ pin.updateFramePlacement(model, data, fid).homogeneous
        err[i] = np.linalg.norm(t[:3, 3] / MM - poses[i, :3, 3])
    bad = np.asarray(ok, dtype=bool) & (err > tol_mm)
    return failures_of(
        "track",
        bad,
        err,
        tol_mm,
        path.seam_id,
        np.asarray(path.s_mm),
        "max",
        quantity="TCP position through the track",
        unit="mm",
        roles=tuple(path.roles),
    )


def reading_failures(
    path: ToolPath,
    e_plan: float | FloatArray,
    written: FloatArray | None,
    track: TrackSpec,
    tol_mm: float,
) -> tuple[float | FloatArray, list[CheckFailure]]:
    """The written track reading (mm; (M,) when it moves) and failures where it is missing,
    differs from the plan by more than ``tol_mm``, or lies outside the track's travel."""
    s, roles = np.asarray(path.s_mm), tuple(path.roles)
    m = len(s)
    if written is None or len(written) != m:
        fail = CheckFailure("reach", "readback", path.seam_id, -1, float("nan"), float(m), 0.0)
        return e_plan, [fail]
    w = np.asarray(written, dtype=float)
    diff = np.abs(w - e_plan)
    fails = failures_of(
        "readback",
        diff > tol_mm,
        diff,
        tol_mm,
        path.seam_id,
        s,
        "max",
        quantity="track position",
        unit="mm",
        roles=roles,
    )
    lo, hi = track.range_mm
    out = np.maximum(lo - w, w - hi)
    fails += failures_of(
        "track_range",
        out > 0,
        out,
        0.0,
        path.seam_id,
        s,
        "max",
        quantity="track travel",
        unit="mm",
        roles=roles,
    )
    return (float(w[0]) if np.ndim(e_plan) == 0 else w), fails
