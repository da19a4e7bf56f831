"""ABB RAPID post-processor: one ``.mod`` module.

Declares ``PERS tooldata`` (the calibrated ``flange_from_tcp``), ``PERS
wobjdata`` (``user_frame`` or the robot frame), one ``speeddata`` per bead
speed, two ``triggdata`` and a ``CONST robtarget`` per pose (position 3
decimals, quaternion [q1..q4] = [w,x,y,z] 6 decimals). ``PROC main()``:
gun off, ``SetDO`` dispense-ready request, ``WaitDI``, then per seam
``MoveJ`` approach (``fine``, gun closed), ``MoveL``/``TriggL`` with zone
``zone`` through lead-in, bead and lead-out, and a ``MoveJ`` retract. The gun
is switched by ``TriggEquip trig, d, 0 \\DOp:=gun, 1|0;`` followed by the
``TriggL`` that ends ``d`` mm after the trigger point. A scan program (``gluekit
scanpath``: every path a scanner pass) has no dispenser I/O (no ``SetDO``/``WaitDI``
head and tail; ``_common.dispenser_io``).

Limits handled: module/identifier names ≤ 32 characters of letters, digits
and ``_`` with a leading letter; speeds as speeddata in mm/s; zones from the
standard ``z*`` set (never ``fine`` while the gun is open).

Configuration: every robtarget's confdata ``[cf1,cf4,cf6,cfx]`` is that of
the joint solution the reach check attached (``ToolPath.joints_deg``,
``postures``; see ``abb_confdata``), with configuration monitoring on
(``ConfJ \\On; ConfL \\On``): the controller then stops rather than reach a
target in another configuration. The check verifies after the post that the
confdata gives exactly those joints. ``conf_off: true`` writes ``\\Off``; the
read-back then carries no configuration and the check holds the scan.

Flow (``flow_ao``): ``TriggSpeed flowOn, 0 \\Start, flow_lag_s, <ao>,
scale;`` on the seam's first linear move and ``TriggSpeed flowOff, 0,
flow_lag_s, <ao>, 0;`` at the end of its last, each fired by that move's
``TriggL``. The controller sets the analog output to ``scale`` × the actual
TCP speed (mm/s) from there on, ``flow_lag_s`` ahead (the dispenser's lag):
``scale = flow_volts_per_ml_s · π r² / 1000`` (volts per mm/s, F = π r² V /
1000). TriggSpeed has no offset: a dispenser offset belongs in the AO's
signal configuration (its logical-to-physical mapping).
"""

from __future__ import annotations

import re
from typing import Literal

import numpy as np
from gluekit_plugins.posts._axis import (
    abb_extax,
    cell_track,
    readback_maps,
    readings,
    written_pose,
)
from gluekit_plugins.posts._common import (
    abb_quaternion_from_rotation,
    check_paths,
    dispenser_io,
    flow_volts_per_mm_s,
    joint_solution,
    program_stem,
    rotation_from_abb_quaternion,
    sanitize_name,
    tool_data,
    triggers,
)
from gluekit_plugins.posts._configs import ABB_DEFAULT, abb_confdata, abb_pose_config
from gluekit_plugins.posts._marks import abb_mark
from pydantic import Field

from gluekit.api import (
    Params,
    Plugin,
    PoseConfig,
    Program,
    RunContext,
    StageError,
    ToolPath,
    TrackSpec,
)

_RESERVED_TEXT = """
MODULE ENDMODULE PROC ENDPROC FUNC ENDFUNC TRAP ENDTRAP IF THEN ELSE ENDIF FOR ENDFOR
WHILE ENDWHILE TEST ENDTEST CASE DEFAULT CONST VAR PERS LOCAL TASK RETURN GOTO AND OR NOT
XOR DIV MOD TRUE FALSE
"""
#: RAPID reserved words a module name must not be
RESERVED = frozenset(_RESERVED_TEXT.split())
#: CRLF, as RobotStudio writes modules on Windows
EOL = "\r\n"
NAME_RE = r"[A-Za-z][A-Za-z0-9_]{0,31}"


class AbbParams(Params):
    """Cell options of the ABB RAPID post."""

    tool_name: str = Field("tGun", pattern=NAME_RE, description="Name of the tooldata.")
    tool_mass_kg: float = Field(5.0, gt=0.0, le=500.0, description="Tool mass for tooldata.")
    tool_cog_mm: list[float] = Field(
        [0.0, 0.0, 100.0], min_length=3, max_length=3, description="Tool centre of gravity."
    )
    wobj_name: str = Field("wPanel", pattern=NAME_RE, description="Name of the wobjdata.")
    user_frame: list[float] | None = Field(
        None,
        min_length=7,
        max_length=7,
        description="wobj uframe as x,y,z,q1,q2,q3,q4 (mm); None = the robot frame.",
    )
    gun_do: str = Field("doGun", pattern=NAME_RE, description="Digital output opening the gun.")
    ready_request_do: str = Field("doSealReq", pattern=NAME_RE, description="Ready request DO.")
    ready_di: str = Field("diSealRdy", pattern=NAME_RE, description="DI set when ready.")
    zone: Literal["z0", "z1", "z5", "z10", "z15", "z20"] = Field(
        "z1", description="Zone of the moves along the seam."
    )
    air_speed: str = Field("v500", pattern=NAME_RE, description="speeddata of MoveJ moves.")
    conf_off: bool = Field(
        False, description="Write ConfJ \\Off and ConfL \\Off (the check then holds the scan)."
    )
    flow_ao: str | None = Field(
        None, pattern=NAME_RE, description="AO carrying the dispenser's flow command (None: none)."
    )
    flow_volts_per_ml_s: float = Field(
        1.0, gt=0.0, le=100.0, description="Dispenser flow command per ml/s of flow, volts."
    )
    flow_lag_s: float = Field(
        0.0, ge=0.0, le=1.0, description="TriggSpeed ScaleLag: the dispenser's response lag."
    )
    max_name_chars: int = Field(32, ge=6, le=32, description="Longest module name allowed.")
    name_prefix: str = Field("", max_length=12, description="Prefix of the module name.")


def _robtarget(pose: np.ndarray, conf: tuple[int, int, int, int], extax: str) -> str:
    x, y, z = (round(float(v), 3) + 0.0 for v in pose[:3, 3])
    q = [round(v, 6) + 0.0 for v in abb_quaternion_from_rotation(pose[:3, :3])]
    qs = ",".join(f"{v:.6f}" for v in q)
    cf = ",".join(str(c) for c in conf)
    return f"[[{x:.3f},{y:.3f},{z:.3f}],[{qs}],[{cf}],[{extax}]]"


def _robot_from_wobj(prm: AbbParams) -> np.ndarray:
    """``robot_from_wobj`` 4×4 of the work object's user frame (identity when unset)."""
    out = np.eye(4)
    if prm.user_frame is not None:
        out[:3, :3] = rotation_from_abb_quaternion(prm.user_frame[3:])
        out[:3, 3] = prm.user_frame[:3]
    return out


def _pose_data(pose: np.ndarray) -> str:
    x, y, z = (round(float(v), 3) + 0.0 for v in pose[:3, 3])
    q = ",".join(f"{v:.6f}" for v in abb_quaternion_from_rotation(pose[:3, :3]))
    return f"[[{x:.3f},{y:.3f},{z:.3f}],[{q}]]"


def _declarations(paths: list[ToolPath], prm: AbbParams, ctx: RunContext) -> list[str]:
    cog = ",".join(f"{v:.3f}" for v in prm.tool_cog_mm)
    tool = _pose_data(tool_data(ctx))
    uf = _robot_from_wobj(prm)
    out = [
        f"  PERS tooldata {prm.tool_name} := [TRUE,{tool},"
        f"[{prm.tool_mass_kg:.3f},[{cog}],[1,0,0,0],0,0,0]];",
        f'  PERS wobjdata {prm.wobj_name} := [FALSE,TRUE,"",{_pose_data(uf)},[[0,0,0],[1,0,0,0]]];',
        "  VAR triggdata gunOn;",
        "  VAR triggdata gunOff;",
    ]
    if prm.flow_ao is not None:
        out += ["  VAR triggdata flowOn;", "  VAR triggdata flowOff;"]
    speeds = sorted({round(float(v)) for p in paths for v in _bead_speeds(p)})
    track = cell_track(ctx)
    leax = _leax(track)
    out += [f"  CONST speeddata vBead{v} := [{v},500,{leax},1000];" for v in speeds]
    if track is not None:
        out.append(f"  CONST speeddata {AIR_TRACK} := [{_air_tcp(prm)},500,{leax},1000];")
    return out


#: The air moves' speeddata in a track cell: ``air_speed`` with the track's top speed.
AIR_TRACK = "vAirTrack"
#: v_leax of ABB's predefined speeddata (v5 … v7000), mm/s.
PREDEFINED_LEAX_MM_S = 5000


def _leax(track: TrackSpec | None) -> str:
    """speeddata's v_leax (mm/s): the track's top speed, so that the controller slows the
    move rather than drive the track faster (the rail moves between stretches and with
    the arm); the predefined 5000 without a track."""
    if track is None:
        return str(PREDEFINED_LEAX_MM_S)
    return f"{track.max_speed_mm_s:.3f}".rstrip("0").rstrip(".")


def _air_tcp(prm: AbbParams) -> str:
    """v_tcp (mm/s) of the predefined ``air_speed`` (``v500`` → 500): a track cell writes
    its own speeddata for the air moves with the track's v_leax."""
    m = re.fullmatch(r"v(\d+)", prm.air_speed)
    if m is None:
        raise StageError(
            f"abb_rapid: air_speed {prm.air_speed!r}: a track cell needs a predefined "
            "speeddata (v5 … v7000), to write it with the track's top speed as v_leax"
        )
    return m.group(1)


def _bead_speeds(path: ToolPath) -> list[float]:
    return [
        float(v)
        for v, r in zip(np.asarray(path.speed_mm_s), path.roles, strict=True)
        if r not in ("approach", "retract")
    ]


def _confs(path: ToolPath, ctx: RunContext) -> list[tuple[int, int, int, int]]:
    """confdata of every pose of ``path``: from its joint solution, else the default."""
    sol = joint_solution(path, "abb_rapid", ctx)
    if sol is None:
        return [ABB_DEFAULT] * len(path.roles)
    q, postures = sol
    return [abb_confdata(q[i], postures[i]) for i in range(len(q))]


def _flow_triggers(path: ToolPath, prm: AbbParams) -> dict[int, tuple[str, str]]:
    """Pose index → (TriggSpeed statement, triggdata) switching the flow command on/off."""
    if prm.flow_ao is None:
        return {}
    moves = [i for i, r in enumerate(path.roles) if r not in ("approach", "retract")]
    scale = flow_volts_per_mm_s(path, prm.flow_volts_per_ml_s)
    lag = f"{prm.flow_lag_s:.3f}"
    on = f"    TriggSpeed flowOn, 0 \\Start, {lag}, {prm.flow_ao}, {scale:.6f};"
    off = f"    TriggSpeed flowOff, 0, {lag}, {prm.flow_ao}, 0;"
    return {moves[0]: (on, "flowOn"), moves[-1]: (off, "flowOff")}


def _move(i: int, name: str, path: ToolPath, flows: dict, trig: dict, prm: AbbParams) -> list[str]:
    """RAPID lines of the linear move to pose ``i``: MoveL, or TriggEquip/TriggSpeed + TriggL."""
    v = float(np.asarray(path.speed_mm_s)[i])
    if v <= 0 or v > 7000:
        raise StageError(f"abb_rapid: seam {path.seam_id!r} pose {i}: speed {v:g} mm/s")
    tail = f"{prm.zone}, {prm.tool_name} \\WObj:={prm.wobj_name};"
    evs = trig.get(i, [])
    if len(evs) > 1:
        raise StageError(f"abb_rapid: seam {path.seam_id!r}: two gun events on pose {i}")
    lines, datas = [], []
    for tr in evs:
        var = "gunOn" if tr.on else "gunOff"
        lines.append(
            f"    TriggEquip {var}, {tr.dist_before_mm + 0.0:.3f}, 0 "
            f"\\DOp:={prm.gun_do}, {1 if tr.on else 0};"
        )
        datas.append(var)
    if i in flows:
        lines.append(flows[i][0])
        datas.append(flows[i][1])
    if not datas:
        return [f"    MoveL {name}, vBead{round(v)}, {tail}"]
    more = "".join(f" \\T{n}:={d}" for n, d in enumerate(datas[1:], 2))
    return [*lines, f"    TriggL {name}, vBead{round(v)}, {datas[0]}{more}, {tail}"]


def _seam(
    k: int, path: ToolPath, first: int, wobj_from_robot: np.ndarray, prm: AbbParams, ctx: RunContext
) -> tuple[list[str], list[str]]:
    """(PROC lines, robtarget declarations) of one seam; targets p<first>...."""
    body, decl = [f"    ! SEAM {k} {path.seam_id}"], []
    trig, flows = triggers(path), _flow_triggers(path, prm)
    track = cell_track(ctx)
    rail = readings(path, track, "abb_rapid")
    for i, (role, conf) in enumerate(zip(path.roles, _confs(path, ctx), strict=True)):
        name = f"p{first + i}"
        e = None if rail is None else float(rail[i])
        pose = wobj_from_robot @ written_pose(path.poses[i], e, track)
        target = _robtarget(pose, conf, abb_extax(e, track))
        decl.append(f"  CONST robtarget {name} := {target};")
        if role in ("approach", "retract"):
            tail = f"{prm.tool_name} \\WObj:={prm.wobj_name};"
            air = prm.air_speed if track is None else AIR_TRACK
            body.append(f"    MoveJ {name}, {air}, fine, {tail}")
        else:
            body += _move(i, name, path, flows, trig, prm)
    return body, decl


def program_name(scan_id: str, params: AbbParams) -> str:
    """The module's name for ``scan_id`` (the ``program_name`` extra)."""
    return sanitize_name(
        scan_id,
        max_chars=params.max_name_chars,
        prefix=params.name_prefix,
        upper=False,
        reserved=RESERVED,
    )


def _module(paths: list[ToolPath], prm: AbbParams, ctx: RunContext) -> tuple[str, str]:
    name = program_name(program_stem(ctx), prm)
    wobj_from_robot = np.linalg.inv(_robot_from_wobj(prm))
    decl = _declarations(paths, prm, ctx)
    io = dispenser_io(paths)
    body = []
    if io:
        body += [f"    SetDO {prm.gun_do}, 0;", f"    SetDO {prm.ready_request_do}, 1;"]
        body.append(f"    WaitDI {prm.ready_di}, 1;")
    state = "\\Off" if prm.conf_off else "\\On"
    if prm.conf_off:
        ctx.warn("abb_rapid: conf_off: configuration monitoring off, the check cannot verify it")
    body += [f"    ConfJ {state};", f"    ConfL {state};"]
    first = 1
    for k, path in enumerate(paths, 1):
        b, d = _seam(k, path, first, wobj_from_robot, prm, ctx)
        body += b
        decl += d
        first += len(path.roles)
    if io:
        body += [f"    SetDO {prm.gun_do}, 0;", f"    SetDO {prm.ready_request_do}, 0;"]
    lines = [f"MODULE {name}", *decl, "  PROC main()", *body, "  ENDPROC", "ENDMODULE"]
    return name, EOL.join(lines) + EOL


_TARGET_RE = re.compile(
    r"CONST robtarget (\w+) := \[\[([^\]]+)\],\[([^\]]+)\],\[([^\]]+)\],\[([^\]]+)\]\]", re.I
)
_MOVE_RE = re.compile(r"^\s*(?:! SEAM (?P<seam>\d+)|(?:MoveJ|MoveL|TriggL) (?P<p>\w+),)")
_CONF_RE = re.compile(r"^\s*ConfL \\(On|Off);", re.M)


def read_back(
    text: str, axis: int | None = None
) -> dict[int, list[tuple[np.ndarray, PoseConfig, float | None]]]:
    """Poses and configurations per seam number (1-based) parsed from the module text.

    Returns seam → [(``wobj_from_tcp`` 4×4 pose (mm), ``PoseConfig``, external axis
    ``axis`` of the extjoint (1 = eax_a; mm, None without ``axis`` or when 9E9))] as
    written; with ``ConfL \\Off`` (or none) the confdata binds nothing and the
    configurations are empty.
    """
    monitored = [m.group(1) for m in _CONF_RE.finditer(text)] == ["On"]
    table = {}
    for m in _TARGET_RE.finditer(text):
        pose = np.eye(4)
        pose[:3, 3] = [float(v) for v in m.group(2).split(",")]
        pose[:3, :3] = rotation_from_abb_quaternion([float(v) for v in m.group(3).split(",")])
        conf = tuple(int(v) for v in m.group(4).split(","))
        eax = m.group(5).split(",")
        ext = (
            None if axis is None or eax[axis - 1].strip().upper() == "9E9" else float(eax[axis - 1])
        )
        table[m.group(1)] = (pose, abb_pose_config(conf) if monitored else PoseConfig(), ext)
    seams: dict[int, list[tuple[np.ndarray, PoseConfig, float | None]]] = {}
    current = 0
    for line in text.splitlines():
        m = _MOVE_RE.match(line)
        if m is None:
            continue
        if m.group("seam"):
            current = int(m.group("seam"))
        else:
            seams.setdefault(current, []).append(table[m.group("p")])
    return seams


def run(paths: list[ToolPath], params: AbbParams, ctx: RunContext) -> Program:
    """Write the RAPID module for robot-frame ``paths``."""
    check_paths(paths, "abb_rapid")
    name, text = _module(paths, params, ctx)
    robot_from_wobj = _robot_from_wobj(params)
    track = cell_track(ctx)
    back = read_back(text, None if track is None else track.external_axis)
    readback, configs, rails = readback_maps(paths, back, robot_from_wobj, track)
    return Program(
        name=name,
        post="abb_rapid",
        files={f"{name}.mod": text},
        line_counts={f"{name}.mod": text.count("\n")},
        readback=readback,
        readback_config=configs,
        readback_track=rails,
        meta={"main": f"{name}.mod", "tool": params.tool_name, "wobj": params.wobj_name},
    )


plugin = Plugin(
    kind="post",
    name="abb_rapid",
    summary="ABB RAPID .mod: robtargets with confdata, MoveL, TriggL/TriggEquip gun, TriggSpeed.",
    params=AbbParams,
    run=run,
    example={"tool_name": "tGun", "zone": "z1", "gun_do": "doGun"},
    # program_name(scan_id, params) -> module name; mark_not_for_production(files, reason)
    # -> files marked in their first comment lines (see the functions).
    extras={"program_name": program_name, "mark_not_for_production": abb_mark},
)
