"""Helpers shared by the FANUC, KUKA and ABB posts (private to ``posts``)."""

from __future__ import annotations

import hashlib
import math
import os
import re
import time
from dataclasses import dataclass

import numpy as np

from gluekit.api import (
    SCAN_PASS,
    ArmPosture,
    RunContext,
    StageError,
    ToolPath,
    abb_quaternion_from_rotation,
    calibration_transform,
    fanuc_wpr_deg_from_rotation,
    kuka_abc_deg_from_rotation,
    rotation_from_abb_quaternion,
    rotation_from_fanuc_wpr_deg,
    rotation_from_kuka_abc_deg,
)

__all__ = [
    "Trigger",
    "abb_quaternion_from_rotation",
    "check_paths",
    "dispenser_io",
    "fanuc_wpr_deg_from_rotation",
    "flow_volts_per_mm_s",
    "joint_solution",
    "kuka_abc_deg_from_rotation",
    "listing_time",
    "marker_lines",
    "program_stem",
    "rotation_from_abb_quaternion",
    "rotation_from_fanuc_wpr_deg",
    "rotation_from_kuka_abc_deg",
    "sanitize_name",
    "triggers",
    "user_frame",
]


_BASE36 = "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ"
#: characters of the hash that ends a shortened name (36**4 ≈ 1.7 million values)
HASH_CHARS = 4


def short_hash(text: str, n: int = HASH_CHARS) -> str:
    """``n`` base-36 characters (0-9, A-Z) of the SHA-256 of ``text``."""
    value = int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "big")
    out = []
    for _ in range(n):
        value, digit = divmod(value, 36)
        out.append(_BASE36[digit])
    return "".join(out)


def sanitize_name(
    stem: str,
    *,
    max_chars: int,
    prefix: str = "",
    upper: bool = True,
    reserved: frozenset[str] = frozenset(),
    fallback: str = "GLUEKIT",
) -> str:
    """A controller-safe program name from ``prefix + stem`` (the one place of this rule).

    Letters, digits and ``_`` only (others become ``_``, runs collapse), starts
    with a letter (``P`` is prepended otherwise), at most ``max_chars`` long,
    not one of ``reserved`` (a ``_P`` suffix is added, within the length).

    Why the hash: a name longer than ``max_chars`` is cut and ends in ``_``
    plus ``HASH_CHARS`` base-36 characters of the hash of the whole cleaned
    name, so two long ids that differ only at the end (``…_ZSTR_001`` and
    ``…_ZSTR_002``) keep two names on the controller instead of one
    replacing the other. Names that fit are unchanged.
    """
    name = re.sub(r"[^A-Za-z0-9_]+", "_", prefix + stem)
    name = re.sub(r"_+", "_", name).strip("_") or fallback
    name = name.upper() if upper else name
    if not name[0].isalpha():
        name = ("P" if upper else "p") + name
    if len(name) > max_chars:
        tag = "_" + (short_hash(name) if upper else short_hash(name).lower())
        name = name[: max_chars - len(tag)].rstrip("_") + tag
    if name.upper() in reserved:
        name = name[: max_chars - 2] + ("_P" if upper else "_p")
    return name


def joint_solution(
    path: ToolPath, post: str, ctx: RunContext
) -> tuple[np.ndarray, tuple[ArmPosture, ...]] | None:
    """(joints_deg (M, 6), postures) the check attached to ``path``, or None (with a warning).

    Without them the post writes its maker's default configuration, which no
    check chose: the reach check then verifies what that default gives.
    """
    if path.joints_deg is not None and len(path.postures) == len(path.s_mm):
        return np.asarray(path.joints_deg), path.postures
    why = "no joint solution" if path.joints_deg is None else "no arm postures (robot model)"
    ctx.warn(
        f"{post}: seam {path.seam_id!r}: {why} attached (recipe without the reach check?); "
        "writing the default configuration, not one a check chose"
    )
    return None


def flow_volts_per_mm_s(path: ToolPath, volts_per_ml_s: float) -> float:
    """Flow command gain in volts per mm/s of TCP speed for ``path``'s bead.

    The seed's flow ``F = π r² V / 1000`` (r mm, V mm/s, F ml/s) times the
    dispenser's ``volts_per_ml_s``: a command that follows the TCP speed
    keeps the bead cross-section at π r².
    """
    if path.bead_radius_mm <= 0:
        raise StageError(
            f"seam {path.seam_id!r}: no bead radius on the path (process stage missing): "
            "cannot scale the flow command"
        )
    return volts_per_ml_s * math.pi * path.bead_radius_mm**2 / 1000.0


def marker_lines(reason: str, width: int) -> list[str]:
    """``NOT FOR PRODUCTION: <reason>`` as comment-safe ASCII pieces of at most ``width``.

    Non-ASCII characters become ``-``/``?``, ``;`` (ends FANUC statements)
    becomes ``,``; the first piece always starts with ``NOT FOR PRODUCTION``.
    """
    clean = reason.replace("—", "-").replace("–", "-").replace(";", ",")
    clean = clean.encode("ascii", "replace").decode("ascii")
    clean = " ".join(clean.split())
    text = f"NOT FOR PRODUCTION: {clean}" if clean else "NOT FOR PRODUCTION"
    out: list[str] = []
    for word in text.split(" "):
        if out and len(out[-1]) + 1 + len(word) <= width:
            out[-1] += " " + word
        else:
            out.extend(word[i : i + width] for i in range(0, len(word), width))
    return out


def program_stem(ctx: RunContext) -> str:
    """The scan id (``ctx.scan_id``, unique in a batch), else the scan's stem.

    The batch gives two scans with one stem different ids, so their programs do
    not overwrite each other on the controller; a scan planned for several cells
    keeps its id in every cell's subfolder.
    """
    if ctx.scan_id:
        return ctx.scan_id
    if ctx.out_dir is not None:
        return ctx.out_dir.name or "gluekit"
    if ctx.scan_path is None:
        return "gluekit"
    return ctx.scan_path.name.split(".")[0] or "gluekit"


def listing_time() -> time.struct_time:
    """UTC time for listing headers; ``SOURCE_DATE_EPOCH`` makes it reproducible."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    return time.gmtime(int(epoch) if epoch and epoch.isdigit() else None)


def check_paths(paths: list[ToolPath], post: str) -> None:
    """Raise StageError unless every path is processed and in the robot frame."""
    if not paths:
        raise StageError(f"{post}: no tool paths to write")
    for p in paths:
        if p.frame != "robot":
            raise StageError(
                f"{post}: seam {p.seam_id!r} is in frame {p.frame!r}; run the process stage "
                "first (posts need robot-frame paths)"
            )
        if p.speed_mm_s is None:
            raise StageError(f"{post}: seam {p.seam_id!r} has no speeds (process stage missing)")


def dispenser_io(paths: list[ToolPath]) -> bool:
    """Whether the program carries the dispenser's I/O head and tail.

    The head: gun off, dispense-ready request, wait for ready; the tail: gun off,
    request reset. A scan program (every path a scanner pass, ``kind ==
    SCAN_PASS``: ``gluekit scanpath``) carries none: it moves the scanner, and a cell
    running it must neither switch the sealant gun nor wait for the dispenser. A
    sealing program is written exactly as before.
    """
    return not paths or any(p.kind != SCAN_PASS for p in paths)


def user_frame(values: list[float] | None, euler: str) -> np.ndarray:
    """``robot_from_user`` 4×4 from the controller's user-frame values.

    values : [x, y, z, a1, a2, a3] in mm and degrees — FANUC W, P, R or KUKA
        A, B, C as ``euler`` says — or None for the identity (the user frame
        coincides with the robot frame the calibration maps into).
    """
    out = np.eye(4)
    if values is None:
        return out
    x, y, z, a1, a2, a3 = values
    if euler == "wpr":
        rot = rotation_from_fanuc_wpr_deg(a1, a2, a3)
    else:
        rot = rotation_from_kuka_abc_deg(a1, a2, a3)
    out[:3, :3] = rot
    out[:3, 3] = [x, y, z]
    return out


@dataclass(frozen=True)
class Trigger:
    """A gun switch as a post writes it: so far/long before reaching ``pose_index``."""

    pose_index: int
    on: bool
    dist_before_mm: float
    time_before_s: float
    s_trigger_mm: float


def triggers(path: ToolPath) -> dict[int, list[Trigger]]:
    """Gun triggers of ``path`` keyed by the pose they are attached to.

    The signal fires at arc length ``s_mm − lead_mm``; it is expressed as a
    distance (mm) and a time (s, at the speed arriving at the pose) before the
    attached pose.
    """
    speed = path.speed_mm_s if path.speed_mm_s is not None else np.ones(len(path.s_mm))
    out: dict[int, list[Trigger]] = {}
    for ev in path.gun_events:
        s_trig = ev.s_mm - ev.lead_mm
        dist = max(0.0, float(path.s_mm[ev.pose_index]) - s_trig)
        t = dist / float(speed[ev.pose_index])
        out.setdefault(ev.pose_index, []).append(Trigger(ev.pose_index, ev.on, dist, t, s_trig))
    return out


def tool_data(ctx: RunContext) -> np.ndarray:
    """``flange_from_tcp`` from the calibration (``calibration_transform``: identity when
    absent, said once per run)."""
    return calibration_transform(ctx, "flange_from_tcp")
