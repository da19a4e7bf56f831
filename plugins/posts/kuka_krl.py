"""KUKA KRL post-processor: a ``.src`` + ``.dat`` pair.

``.src``: ``DEF name( )`` with ``BAS(#INITMOV,0)``, ``$TOOL``/``$BASE``,
``$APO.CDIS``, a BCO ``PTP $AXIS_ACT``, dispense-ready request (``$OUT``) and
``WAIT FOR $IN``, then per seam a ``PTP`` approach, ``LIN ... C_DIS`` moves
at ``$VEL.CP`` (m/s), and a ``PTP`` retract. A scan program (``gluekit scanpath``:
every path a scanner pass) has no dispenser I/O (no gun ``$OUT``, ready request or
``WAIT FOR $IN``; ``_common.dispenser_io``). The gun is switched with
``TRIGGER WHEN PATH=-d DELAY=0 DO $OUT[n]=TRUE/FALSE`` (or ``DISTANCE=1
DELAY=-t`` in ms) written just before the LIN that *ends* after the trigger
point — KSS applies a TRIGGER to the next motion and only shifts it back
within that motion, so the trigger must lie on it.

Both files use CRLF line ends. ``.dat``: ``DEFDAT name`` with one
``DECL E6POS XPn={X,Y,Z,A,B,C,S,T,...}`` per pose, A B C as
``Rz(A) Ry(B) Rx(C)``; 3 decimals.

Status and Turn (``S``, ``T``) of every E6POS, the PTP approach and retract
included, are those of the joint solution the reach check attached
(``ToolPath.joints_deg``, ``postures``; see ``kuka_status_turn``). KSS uses
them for PTP moves (LIN/CIRC keep the configuration they start with); the
check verifies after the post that they give exactly those joints.

Flow (``flow_anout``): ``ANOUT ON <flow_signal> = k * $VEL_ACT + c`` after
the approach and ``ANOUT OFF <flow_signal>`` before the retract, the signal
declared in the .dat (``SIGNAL <flow_signal> $ANOUT[n]``). KSS updates the
output every interpolation cycle from the actual path speed ``$VEL_ACT``
(m/s), so the flow follows the speed through C_DIS blends:
``k = flow_volts_per_ml_s · π r² / anout_full_scale_v`` (F = π r² V / 1000
with V in mm/s is π r² V with V in m/s) and ``c = flow_offset_v /
anout_full_scale_v`` ($ANOUT is normalised to ±1 = ± full scale). The
statement's DELAY/MINIMUM/MAXIMUM options are not written: the ANTLR
``krl.g4`` grammar used as outside validator rejects them.

Limits handled: names ≤ 24 characters of A–Z, 0–9, ``_`` (leading letter, not
a keyword), ``$VEL.CP`` ≤ 2 m/s, C_DIS > 0, TRIGGER DELAY in whole ms.
"""

from __future__ import annotations

import re
from typing import Any, Literal

import numpy as np
from gluekit_plugins.posts._axis import cell_track, readback_maps, readings, written_pose
from gluekit_plugins.posts._common import (
    Trigger,
    check_paths,
    dispenser_io,
    flow_volts_per_mm_s,
    joint_solution,
    kuka_abc_deg_from_rotation,
    program_stem,
    rotation_from_kuka_abc_deg,
    sanitize_name,
    tool_data,
    triggers,
    user_frame,
)
from gluekit_plugins.posts._configs import kuka_pose_config, kuka_status_turn
from gluekit_plugins.posts._marks import kuka_mark
from pydantic import Field, field_validator

from gluekit.api import (
    Params,
    Plugin,
    PoseConfig,
    Program,
    RunContext,
    StageError,
    ToolPath,
)

#: KSS runs on Windows; its own editors write CRLF
EOL = "\r\n"
_KEYWORDS_TEXT = """
DEF END DEFDAT ENDDAT DEFFCT ENDFCT LIN PTP CIRC IF THEN ELSE ENDIF FOR ENDFOR WHILE
ENDWHILE LOOP ENDLOOP REPEAT UNTIL SWITCH CASE DEFAULT ENDSWITCH WAIT SEC TRIGGER WHEN
DISTANCE DELAY DO PATH DECL GLOBAL PUBLIC EXT INT REAL BOOL CHAR FRAME POS E6POS AXIS
E6AXIS STRUC ENUM TRUE FALSE AND OR NOT EXOR GOTO HALT RETURN CONTINUE INTERRUPT
"""
#: KRL keywords a program name must not be
KEYWORDS = frozenset(_KEYWORDS_TEXT.split())


class KukaParams(Params):
    """Cell options of the KUKA KRL post."""

    tool: int = Field(1, ge=1, le=16, description="TOOL_DATA index for $TOOL.")
    base: int = Field(1, ge=1, le=32, description="BASE_DATA index for $BASE.")
    user_frame: list[float] | None = Field(
        None, min_length=6, max_length=6, description="BASE_DATA[base] as X,Y,Z,A,B,C (mm, deg)."
    )
    tool_from_calibration: bool = Field(
        False, description="Write $TOOL as a FRAME literal from the calibrated flange_from_tcp."
    )
    gun_out: int = Field(1, ge=1, le=4096, description="$OUT number that opens the gun.")
    ready_request_out: int = Field(2, ge=1, le=4096, description="$OUT requesting ready.")
    ready_in: int = Field(1, ge=1, le=4096, description="$IN the dispenser sets when ready.")
    c_dis_mm: float = Field(2.0, gt=0.0, le=100.0, description="$APO.CDIS for LIN C_DIS.")
    ptp_vel_pct: int = Field(30, ge=1, le=100, description="BAS(#VEL_PTP) for approach/retract.")
    advance: int = Field(3, ge=1, le=5, description="$ADVANCE (≥ 1 for approximation).")
    trigger: Literal["path", "distance"] = Field(
        "path", description="TRIGGER WHEN PATH (mm) or WHEN DISTANCE=1 DELAY (ms)."
    )
    status: int | None = Field(
        None, description="Removed: S comes from the joint solution the reach check verifies."
    )
    turn: int | None = Field(
        None, description="Removed: T comes from the joint solution the reach check verifies."
    )
    max_name_chars: int = Field(24, ge=6, le=24, description="Longest KRL name allowed.")
    name_prefix: str = Field("", max_length=12, description="Prefix of the program name.")
    flow_anout: int | None = Field(
        None, ge=1, le=32, description="$ANOUT carrying the dispenser's flow command (None: none)."
    )
    flow_signal: str = Field(
        "gkFlow", pattern=r"^[A-Za-z][A-Za-z0-9_]{0,23}$", description="SIGNAL name of the AO."
    )
    flow_volts_per_ml_s: float = Field(
        1.0, gt=0.0, le=100.0, description="Dispenser flow command per ml/s of flow, volts."
    )
    flow_offset_v: float = Field(
        0.0, ge=-10.0, le=10.0, description="Dispenser flow command at zero flow, volts."
    )
    anout_full_scale_v: float = Field(
        10.0, gt=0.0, le=100.0, description="Volts of $ANOUT = 1.0 on the cell's AO module."
    )

    @field_validator("status", "turn")
    @classmethod
    def _fixed_bits_removed(cls, v: int | None) -> None:
        if v is not None:
            raise ValueError(
                f"a fixed S/T ({v!r}) is no longer used: every E6POS now gets the Status and "
                "Turn of the joint solution the reach check verifies; delete it from the cell"
            )
        return None


def _frame_literal(pose: np.ndarray) -> str:
    x, y, z = (round(float(v), 3) + 0.0 for v in pose[:3, 3])
    a, b, c = (round(v, 3) + 0.0 for v in kuka_abc_deg_from_rotation(pose[:3, :3]))
    return f"X {x:.3f},Y {y:.3f},Z {z:.3f},A {a:.3f},B {b:.3f},C {c:.3f}"


def _header(name: str, prm: KukaParams, ctx: RunContext, io: bool = True) -> list[str]:
    """The .src head; ``io``: with the dispenser's (gun off, ready request and wait)."""
    tool = f"TOOL_DATA[{prm.tool}]"
    if prm.tool_from_calibration:
        tool = "{FRAME: " + _frame_literal(tool_data(ctx)) + "}"
    head = [
        "&ACCESS RVP",
        "&REL 1",
        f"DEF {name}( )",
        ";FOLD INI",
        "  BAS(#INITMOV,0)",
        ";ENDFOLD (INI)",
        f"$TOOL = {tool}",
        f"$BASE = BASE_DATA[{prm.base}]",
        f"$ADVANCE = {prm.advance}",
        f"$APO.CDIS = {prm.c_dis_mm:.1f}",
        f"BAS(#VEL_PTP,{prm.ptp_vel_pct})",
    ]
    track = cell_track(ctx)
    if track is not None:
        # the track's PTP speed, % of its top speed (machine data): set here, not left to
        # what BAS or an earlier program set; it moves between stretches in the PTPs
        head.append(f"$VEL_EXTAX[{track.external_axis}] = {prm.ptp_vel_pct}")
    if not io:
        return [*head, "PTP $AXIS_ACT"]
    return [
        *head,
        f"$OUT[{prm.gun_out}] = FALSE",
        "PTP $AXIS_ACT",
        f"$OUT[{prm.ready_request_out}] = TRUE",
        f"WAIT FOR $IN[{prm.ready_in}] == TRUE",
    ]


def _trigger_line(tr: Trigger, prm: KukaParams) -> str:
    state = "TRUE" if tr.on else "FALSE"
    if prm.trigger == "path":
        cond = f"PATH={-tr.dist_before_mm + 0.0:.3f} DELAY=0"
    else:
        cond = f"DISTANCE=1 DELAY={-round(tr.time_before_s * 1000)}"
    return f"TRIGGER WHEN {cond} DO $OUT[{prm.gun_out}]={state}"


def _status_turns(path: ToolPath, ctx: RunContext) -> list[str]:
    """``,S s,T t`` of every pose of ``path`` ("" where no check attached a solution)."""
    sol = joint_solution(path, "kuka_krl", ctx)
    if sol is None:
        return [""] * len(path.roles)
    q, postures = sol
    return [",S {},T {}".format(*kuka_status_turn(q[i], postures[i])) for i in range(len(q))]


def _anout_on(path: ToolPath, prm: KukaParams) -> str:
    k = flow_volts_per_mm_s(path, prm.flow_volts_per_ml_s) * 1000.0 / prm.anout_full_scale_v
    c = prm.flow_offset_v / prm.anout_full_scale_v
    sign = "-" if c < 0 else "+"
    return f"ANOUT ON {prm.flow_signal} = {k:.6f} * $VEL_ACT {sign} {abs(c):.6f}"


def _seam_lines(
    k: int,
    path: ToolPath,
    first: int,
    base_from_robot: np.ndarray,
    prm: KukaParams,
    ctx: RunContext,
) -> tuple[list[str], list[str]]:
    """(.src lines, .dat declarations) of one seam; points named XP<first>...."""
    src, dat = [f"; SEAM {k} {path.seam_id}"], []
    trig = triggers(path)
    vel = None
    flow = prm.flow_anout is not None
    track = cell_track(ctx)
    rail = readings(path, track, "kuka_krl")
    for i, (role, st) in enumerate(zip(path.roles, _status_turns(path, ctx), strict=True)):
        pname = f"XP{first + i}"
        e = None if rail is None else float(rail[i])
        pose = base_from_robot @ written_pose(path.poses[i], e, track)
        dat.append(f"DECL E6POS {pname}={{{_frame_literal(pose)}{st},{_ext(e, track)}}}")
        if role in ("approach", "retract"):
            if role == "retract" and flow:
                src.append(f"ANOUT OFF {prm.flow_signal}")
            src.append(f"PTP {pname}")
            if role == "approach" and flow:
                src.append(_anout_on(path, prm))
            continue
        v = float(np.asarray(path.speed_mm_s)[i]) / 1000.0
        if not 0.0 < v <= 2.0:
            raise StageError(f"kuka_krl: seam {path.seam_id!r} pose {i}: $VEL.CP {v:g} m/s")
        if vel is None or abs(v - vel) > 1e-9:
            src.append(f"$VEL.CP = {v:.4f}")
            vel = v
        src += [_trigger_line(tr, prm) for tr in trig.get(i, [])]
        src.append(f"LIN {pname} C_DIS")
    return src, dat


def program_name(scan_id: str, params: KukaParams) -> str:
    """The module's name for ``scan_id`` (the ``program_name`` extra)."""
    return sanitize_name(
        scan_id,
        max_chars=params.max_name_chars,
        prefix=params.name_prefix,
        upper=False,
        reserved=KEYWORDS,
    )


def _texts(paths: list[ToolPath], prm: KukaParams, ctx: RunContext) -> tuple[str, str, str]:
    name = program_name(program_stem(ctx), prm)
    base_from_robot = np.linalg.inv(user_frame(prm.user_frame, "abc"))
    io = dispenser_io(paths)
    src, dat = _header(name, prm, ctx, io), ["&ACCESS RVP", "&REL 1", f"DEFDAT {name}"]
    if prm.flow_anout is not None:
        dat.append(f"SIGNAL {prm.flow_signal} $ANOUT[{prm.flow_anout}]")
    first = 1
    for k, path in enumerate(paths, 1):
        s_lines, d_lines = _seam_lines(k, path, first, base_from_robot, prm, ctx)
        src += s_lines
        dat += d_lines
        first += len(path.roles)
    if io:
        src += [f"$OUT[{prm.gun_out}] = FALSE", f"$OUT[{prm.ready_request_out}] = FALSE"]
    src.append("END")
    dat.append("ENDDAT")
    return name, EOL.join(src) + EOL, EOL.join(dat) + EOL


_DECL_RE = re.compile(
    r"DECL E6POS (\w+)=\{X (\S+?),Y (\S+?),Z (\S+?),A (\S+?),B (\S+?),C ([^,}]+)"
    r"(?:,S (\d+),T (\d+))?((?:,E\d \S+?)*)\}",
    re.I,
)
_EXT_RE = re.compile(r",E(\d) ([^,}]+)", re.I)


def _ext(e_mm: float | None, track: Any) -> str:
    """E1..E6 of an E6POS: the track's axis at ``e_mm`` (mm), the others 0."""
    vals = ["0.0"] * 6
    if track is not None and e_mm is not None:
        vals[track.external_axis - 1] = f"{round(e_mm, 3) + 0.0:.3f}"
    return ",".join(f"E{n} {v}" for n, v in enumerate(vals, 1))


_SRC_RE = re.compile(r"^\s*(?:; SEAM (?P<seam>\d+)|(?:PTP|LIN) (?P<p>XP\d+))", re.I)


def read_back(
    src: str, dat: str, axis: int | None = None
) -> dict[int, list[tuple[np.ndarray, PoseConfig, float | None]]]:
    """Poses and configurations per seam number (1-based) parsed from the .src/.dat texts.

    Returns seam → [(``base_from_tcp`` 4×4 pose (mm), ``PoseConfig``, external axis
    ``E<axis>`` (mm; None without ``axis`` or when not written))] as written; a point
    without S and T gets an empty ``PoseConfig``.
    """
    table = {}
    for m in _DECL_RE.finditer(dat):
        vals = [float(v) for v in m.groups()[1:7]]
        pose = np.eye(4)
        pose[:3, :3] = rotation_from_kuka_abc_deg(*vals[3:])
        pose[:3, 3] = vals[:3]
        cfg = (
            PoseConfig()
            if m.group(8) is None
            else kuka_pose_config(int(m.group(8)), int(m.group(9)))
        )
        ext = {int(n): float(v) for n, v in _EXT_RE.findall(m.group(10) or "")}
        table[m.group(1).upper()] = (pose, cfg, None if axis is None else ext.get(axis))
    seams: dict[int, list[tuple[np.ndarray, PoseConfig, float | None]]] = {}
    current = 0
    for line in src.splitlines():
        m = _SRC_RE.match(line)
        if m is None:
            continue
        if m.group("seam"):
            current = int(m.group("seam"))
        else:
            seams.setdefault(current, []).append(table[m.group("p").upper()])
    return seams


def run(paths: list[ToolPath], params: KukaParams, ctx: RunContext) -> Program:
    """Write the KRL .src/.dat pair for robot-frame ``paths``."""
    check_paths(paths, "kuka_krl")
    name, src, dat = _texts(paths, params, ctx)
    files = {f"{name}.src": src, f"{name}.dat": dat}
    robot_from_base = user_frame(params.user_frame, "abc")
    track = cell_track(ctx)
    back = read_back(src, dat, None if track is None else track.external_axis)
    readback, configs, rails = readback_maps(paths, back, robot_from_base, track)
    return Program(
        name=name,
        post="kuka_krl",
        files=files,
        line_counts={fn: text.count("\n") for fn, text in files.items()},
        readback=readback,
        readback_config=configs,
        readback_track=rails,
        meta={"main": f"{name}.src", "tool": params.tool, "base": params.base},
    )


plugin = Plugin(
    kind="post",
    name="kuka_krl",
    summary="KUKA KRL .src/.dat: PTP approach, LIN C_DIS bead, TRIGGER gun, ANOUT flow, S/T.",
    params=KukaParams,
    run=run,
    example={"tool": 1, "base": 1, "gun_out": 1, "c_dis_mm": 2.0},
    # program_name(scan_id, params) -> module name; mark_not_for_production(files, reason)
    # -> files marked in their first comment lines (see the functions).
    extras={"program_name": program_name, "mark_not_for_production": kuka_mark},
)
