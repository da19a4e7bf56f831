"""ABB RAPID post-processor: one ``.mod`` module.

Declares ``PERS tooldata`` (the calibrated ``flange_from_tcp``), ``PERS
wobjdata`` (``user_frame`` or the robot frame), one ``speeddata`` per bead
speed, two ``triggdata`` and a ``CONST robtarget`` per pose (position 3
decimals, quaternion [q1..q4] = [w,x,y,z] 6 decimals). ``PROC main()``:
gun off, ``SetDO`` dispense-ready request, ``WaitDI``, then per seam
``MoveJ`` approach (``fine``, gun closed), ``MoveL``/``TriggL`` with zone
``zone`` through lead-in, bead and lead-out, and a ``MoveJ`` retract. The gun
is switched by ``TriggEquip trig, d, 0 \\DOp:=gun, 1|0;`` followed by the
``TriggL`` that ends ``d`` mm after the trigger point.

Limits handled: module/identifier names ≤ 32 characters of letters, digits
and ``_`` with a leading letter; speeds as speeddata in mm/s; zones from the
standard ``z*`` set (never ``fine`` while the gun is open).
"""

from __future__ import annotations

import re
from typing import Literal

import numpy as np
from gluekit_plugins.posts._common import (
    abb_quaternion_from_rotation,
    check_paths,
    program_stem,
    rotation_from_abb_quaternion,
    sanitize_name,
    tool_data,
    triggers,
)
from pydantic import Field

from gluekit.api import Params, Plugin, Program, RunContext, StageError, ToolPath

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
    conf_off: bool = Field(True, description="Write ConfJ \\Off and ConfL \\Off.")
    max_name_chars: int = Field(32, ge=6, le=32, description="Longest module name allowed.")
    name_prefix: str = Field("", max_length=12, description="Prefix of the module name.")


def _robtarget(pose: np.ndarray) -> str:
    x, y, z = (round(float(v), 3) + 0.0 for v in pose[:3, 3])
    q = [round(v, 6) + 0.0 for v in abb_quaternion_from_rotation(pose[:3, :3])]
    qs = ",".join(f"{v:.6f}" for v in q)
    return f"[[{x:.3f},{y:.3f},{z:.3f}],[{qs}],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]]"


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
    speeds = sorted({round(float(v)) for p in paths for v in _bead_speeds(p)})
    out += [f"  CONST speeddata vBead{v} := [{v},500,5000,1000];" for v in speeds]
    return out


def _bead_speeds(path: ToolPath) -> list[float]:
    return [
        float(v)
        for v, r in zip(np.asarray(path.speed_mm_s), path.roles, strict=True)
        if r not in ("approach", "retract")
    ]


def _seam(
    k: int, path: ToolPath, first: int, wobj_from_robot: np.ndarray, prm: AbbParams
) -> tuple[list[str], list[str]]:
    """(PROC lines, robtarget declarations) of one seam; targets p<first>...."""
    body, decl = [f"    ! SEAM {k} {path.seam_id}"], []
    trig = triggers(path)
    tail = f"{prm.tool_name} \\WObj:={prm.wobj_name};"
    for i, role in enumerate(path.roles):
        name = f"p{first + i}"
        decl.append(f"  CONST robtarget {name} := {_robtarget(wobj_from_robot @ path.poses[i])};")
        if role in ("approach", "retract"):
            body.append(f"    MoveJ {name}, {prm.air_speed}, fine, {tail}")
            continue
        v = float(np.asarray(path.speed_mm_s)[i])
        if v <= 0 or v > 7000:
            raise StageError(f"abb_rapid: seam {path.seam_id!r} pose {i}: speed {v:g} mm/s")
        speed = f"vBead{round(v)}"
        evs = trig.get(i, [])
        if len(evs) > 1:
            raise StageError(f"abb_rapid: seam {path.seam_id!r}: two gun events on pose {i}")
        if evs:
            tr, var = evs[0], "gunOn" if evs[0].on else "gunOff"
            state = 1 if tr.on else 0
            body.append(
                f"    TriggEquip {var}, {tr.dist_before_mm + 0.0:.3f}, 0 "
                f"\\DOp:={prm.gun_do}, {state};"
            )
            body.append(f"    TriggL {name}, {speed}, {var}, {prm.zone}, {tail}")
        else:
            body.append(f"    MoveL {name}, {speed}, {prm.zone}, {tail}")
    return body, decl


def _module(paths: list[ToolPath], prm: AbbParams, ctx: RunContext) -> tuple[str, str]:
    name = sanitize_name(
        program_stem(ctx),
        max_chars=prm.max_name_chars,
        prefix=prm.name_prefix,
        upper=False,
        reserved=RESERVED,
    )
    wobj_from_robot = np.linalg.inv(_robot_from_wobj(prm))
    decl = _declarations(paths, prm, ctx)
    body = [f"    SetDO {prm.gun_do}, 0;", f"    SetDO {prm.ready_request_do}, 1;"]
    body.append(f"    WaitDI {prm.ready_di}, 1;")
    if prm.conf_off:
        body += ["    ConfJ \\Off;", "    ConfL \\Off;"]
    first = 1
    for k, path in enumerate(paths, 1):
        b, d = _seam(k, path, first, wobj_from_robot, prm)
        body += b
        decl += d
        first += len(path.roles)
    body += [f"    SetDO {prm.gun_do}, 0;", f"    SetDO {prm.ready_request_do}, 0;"]
    lines = [f"MODULE {name}", *decl, "  PROC main()", *body, "  ENDPROC", "ENDMODULE"]
    return name, EOL.join(lines) + EOL


_TARGET_RE = re.compile(r"CONST robtarget (\w+) := \[\[([^\]]+)\],\[([^\]]+)\]", re.I)
_MOVE_RE = re.compile(r"^\s*(?:! SEAM (?P<seam>\d+)|(?:MoveJ|MoveL|TriggL) (?P<p>\w+),)")


def read_back(text: str) -> dict[int, np.ndarray]:
    """Poses per seam number (1-based) parsed from the module text.

    Returns seam → (M, 4, 4) ``wobj_from_tcp`` poses (mm) as written.
    """
    table = {}
    for m in _TARGET_RE.finditer(text):
        pose = np.eye(4)
        pose[:3, 3] = [float(v) for v in m.group(2).split(",")]
        pose[:3, :3] = rotation_from_abb_quaternion([float(v) for v in m.group(3).split(",")])
        table[m.group(1)] = pose
    seams: dict[int, list[np.ndarray]] = {}
    current = 0
    for line in text.splitlines():
        m = _MOVE_RE.match(line)
        if m is None:
            continue
        if m.group("seam"):
            current = int(m.group("seam"))
        else:
            seams.setdefault(current, []).append(table[m.group("p")])
    return {k: np.array(v) for k, v in seams.items()}


def run(paths: list[ToolPath], params: AbbParams, ctx: RunContext) -> Program:
    """Write the RAPID module for robot-frame ``paths``."""
    check_paths(paths, "abb_rapid")
    name, text = _module(paths, params, ctx)
    robot_from_wobj = _robot_from_wobj(params)
    back = read_back(text)
    readback = {
        p.seam_id: np.einsum("ij,mjk->mik", robot_from_wobj, back.get(k, np.zeros((0, 4, 4))))
        for k, p in enumerate(paths, 1)
    }
    return Program(
        name=name,
        post="abb_rapid",
        files={f"{name}.mod": text},
        line_counts={f"{name}.mod": text.count("\n")},
        readback=readback,
        meta={"main": f"{name}.mod", "tool": params.tool_name, "wobj": params.wobj_name},
    )


plugin = Plugin(
    kind="post",
    name="abb_rapid",
    summary="ABB RAPID .mod: tooldata/wobjdata, robtargets, MoveL and TriggL/TriggEquip gun.",
    params=AbbParams,
    run=run,
    example={"tool_name": "tGun", "zone": "z1", "gun_do": "doGun"},
)
