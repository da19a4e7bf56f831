"""FANUC TP ASCII listing (.LS) post-processor.

Writes one program (``/PROG /ATTR /MN /POS /END``, CRLF) following the
paper's sequence (Fig. 8): gun off, request dispense-ready (``DO``), ``WAIT
DI``, then per seam a ``J`` approach (FINE, gun closed), ``L`` moves at
``mm/sec`` with ``CNTn`` through lead-in, bead and lead-out, the gun switched
with ``TB .xxsec,DO[n]=ON/OFF`` on the motion line the trigger falls on, and a
``J`` retract. Past ``max_lines`` lines the seams go into sub-programs
``NAME_01, NAME_02, ...`` called from the main ``NAME``. A scan program
(``gluekit scanpath``: every path a scanner pass) has no dispenser I/O: no
``DO``/``WAIT DI`` head and tail (``_common.dispenser_io``).

Limits handled: program names (letters, digits, ``_``, leading letter,
uppercase, ``max_name_chars`` ≤ 36), integer speeds 1..``max_speed_mm_s``,
CNT 0..100, UFRAME 0..9 / UTOOL 1..9, positions and angles to 3 decimals,
TB in 0.01 s steps, gapless line numbers and a matching ``LINE_COUNT``,
comments ≤ 20 characters.

Positions are written in user frame ``uframe``: ``uframe_from_tcp =
inv(robot_from_user) @ robot_from_tcp`` with ``user_frame`` the controller's
UFRAME values (None: the user frame is the robot frame).

Configuration (``CONFIG : 'F U T, t4, t5, t6'``) of every P[] is that of the
joint solution the reach check attached (``ToolPath.joints_deg``,
``postures``; see ``fanuc_config``): the check verifies after the post that
this configuration gives exactly those joints at the written pose.

Flow (``flow_ao``): ``AO[n]=counts`` before every L move whose programmed
speed changes the command, ``counts = ao_counts_per_v · (flow_offset_v +
flow_volts_per_ml_s · π r² V / 1000)``, and the zero-flow value after the
seam. This follows the *programmed* speed per segment, not the speed the arm
really has through CNT blends: true speed-following needs the controller's
TCP-speed analog output function (FANUC's dispense application software,
set up on the controller, not in the TP program).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
from gluekit_plugins.posts._axis import cell_track, readback_maps, readings, written_pose
from gluekit_plugins.posts._common import (
    check_paths,
    dispenser_io,
    fanuc_wpr_deg_from_rotation,
    flow_volts_per_mm_s,
    joint_solution,
    listing_time,
    program_stem,
    rotation_from_fanuc_wpr_deg,
    sanitize_name,
    triggers,
    user_frame,
)
from gluekit_plugins.posts._configs import FANUC_DEFAULT, fanuc_config, fanuc_pose_config
from gluekit_plugins.posts._marks import fanuc_mark
from pydantic import Field, field_validator, model_validator

from gluekit.api import (
    Params,
    Plugin,
    PoseConfig,
    Program,
    RunContext,
    StageError,
    ToolPath,
)

EOL = "\r\n"
COMMENT_CHARS = 20


class FanucParams(Params):
    """Cell options of the FANUC LS post."""

    uframe: int = Field(1, ge=0, le=9, description="User frame number (UFRAME_NUM, UF).")
    utool: int = Field(1, ge=1, le=9, description="Tool frame number (UTOOL_NUM, UT).")
    user_frame: list[float] | None = Field(
        None, min_length=6, max_length=6, description="Controller UFRAME as X,Y,Z,W,P,R (mm, deg)."
    )
    gun_do: int = Field(1, ge=1, le=512, description="Digital output that opens the gun.")
    ready_request_do: int = Field(2, ge=1, le=512, description="DO requesting dispense-ready.")
    ready_di: int = Field(1, ge=1, le=512, description="DI the dispenser sets when ready.")
    cnt: int = Field(50, ge=0, le=100, description="CNT value of the linear moves.")
    joint_speed_pct: int = Field(30, ge=1, le=100, description="Speed of J approach/retract.")
    max_speed_mm_s: float = Field(2000.0, gt=0, le=4000, description="Largest linear speed.")
    config: str | None = Field(
        None,
        description="Removed: every P[] gets the CONFIG of the joint solution the reach check "
        "verifies.",
    )
    turn_axes: tuple[int, int, int] = Field(
        (4, 5, 6),
        description="Joints whose turn numbers CONFIG lists, in order ($SCR_GRP.$TURN_AXIS).",
    )
    max_lines: int = Field(9999, ge=20, le=99999, description="Most /MN lines per program.")
    max_name_chars: int = Field(36, ge=6, le=36, description="Longest program name allowed.")
    name_prefix: str = Field("", max_length=12, description="Prefix of the program name.")
    comment: str = Field("GLUEKIT", max_length=16, description="/ATTR COMMENT.")
    flow_ao: int | None = Field(
        None, ge=1, le=512, description="AO carrying the dispenser's flow command (None: none)."
    )
    flow_volts_per_ml_s: float = Field(
        1.0, gt=0.0, le=100.0, description="Dispenser flow command per ml/s of flow, volts."
    )
    flow_offset_v: float = Field(
        0.0, ge=-10.0, le=10.0, description="Dispenser flow command at zero flow, volts."
    )
    ao_counts_per_v: float | None = Field(
        None, gt=0.0, le=1e5, description="AO value per volt of the cell's analog output module."
    )

    @field_validator("config")
    @classmethod
    def _config_removed(cls, v: str | None) -> None:
        if v is not None:
            raise ValueError(
                f"config {v!r} is no longer used: each P[] now gets the configuration of the "
                "joint solution the reach check verifies; delete `config:` from the cell"
            )
        return None

    @field_validator("turn_axes")
    @classmethod
    def _turn_axes_ok(cls, v: tuple[int, int, int]) -> tuple[int, int, int]:
        if len(set(v)) != 3 or not all(1 <= a <= 6 for a in v):
            raise ValueError(f"turn_axes {list(v)} must be three different joints 1..6")
        return v

    @model_validator(mode="after")
    def _flow_scale_given(self) -> FanucParams:
        if self.flow_ao is not None and self.ao_counts_per_v is None:
            raise ValueError("flow_ao needs ao_counts_per_v (AO value per volt of the module)")
        return self


@dataclass
class _Prog:
    """One TP program being assembled: /MN statements and its positions (pose, CONFIG)."""

    name: str
    lines: list[str] = field(default_factory=list)
    positions: list[tuple[np.ndarray, str, float | None]] = field(default_factory=list)

    def add(self, stmt: str) -> None:
        self.lines.append(stmt)

    def add_pos(self, uframe_from_tcp: np.ndarray, config: str, track_mm: float | None) -> int:
        self.positions.append((uframe_from_tcp, config, track_mm))
        return len(self.positions)


def _fmt_tb(t: float) -> str:
    txt = f"{round(t, 2):.2f}"
    return txt[1:] if txt.startswith("0.") and txt != "0.00" else txt


Item = tuple[str, tuple[np.ndarray, str, float | None] | None]


def _configs(path: ToolPath, prm: FanucParams, ctx: RunContext) -> list[str]:
    """CONFIG string of every pose of ``path``: from its joint solution, else the default."""
    sol = joint_solution(path, "fanuc_ls", ctx)
    if sol is None:
        return [FANUC_DEFAULT] * len(path.roles)
    q, postures = sol
    return [fanuc_config(q[i], postures[i], prm.turn_axes) for i in range(len(path.roles))]


def _flow_counts(path: ToolPath, v_mm_s: float, prm: FanucParams) -> int:
    """AO value of the flow command at TCP speed ``v_mm_s`` (0 mm/s: zero flow)."""
    volts = prm.flow_offset_v + flow_volts_per_mm_s(path, prm.flow_volts_per_ml_s) * v_mm_s
    if not -10.0 <= volts <= 10.0:
        raise StageError(
            f"fanuc_ls: seam {path.seam_id!r}: flow command {volts:.2f} V at {v_mm_s:g} mm/s "
            "is outside ±10 V; lower flow_volts_per_ml_s or the bead speed"
        )
    return round(float(prm.ao_counts_per_v or 1.0) * volts)


def _seam_items(
    k: int, path: ToolPath, user_from_robot: np.ndarray, prm: FanucParams, ctx: RunContext
) -> list[Item]:
    """(statement with ``{P}`` for the position number, (pose, CONFIG)) items of one seam."""
    items: list[Item] = [(f"!SEAM {k} {path.seam_id}"[:COMMENT_CHARS], None)]
    trig = triggers(path)
    speeds = np.asarray(path.speed_mm_s)
    term = f"CNT{prm.cnt}"
    configs = _configs(path, prm, ctx)
    track = cell_track(ctx)
    rail = readings(path, track, "fanuc_ls")
    flow = None
    for i, role in enumerate(path.roles):
        e = None if rail is None else float(rail[i])
        pose = (user_from_robot @ written_pose(path.poses[i], e, track), configs[i], e)
        if role in ("approach", "retract"):
            if role == "retract" and flow is not None:
                items.append((f"AO[{prm.flow_ao}]={_flow_counts(path, 0.0, prm)}", None))
                flow = None
            items.append((f"J P[{{P}}] {prm.joint_speed_pct}% FINE", pose))
            continue
        v = float(speeds[i])
        if not 1.0 <= v <= prm.max_speed_mm_s:
            raise StageError(
                f"fanuc_ls: seam {path.seam_id!r} pose {i}: speed {v:g} mm/s outside "
                f"1..{prm.max_speed_mm_s:g} mm/sec"
            )
        if abs(v - round(v)) > 1e-6:
            ctx.warn(f"fanuc_ls: seam {path.seam_id!r}: speed {v:g} mm/s rounded to {round(v)}")
        if prm.flow_ao is not None and flow != (counts := _flow_counts(path, v, prm)):
            items.append((f"AO[{prm.flow_ao}]={counts}", None))
            flow = counts
        stmt = f"L P[{{P}}] {round(v)}mm/sec {term}"
        for tr in trig.get(i, []):
            state = "ON" if tr.on else "OFF"
            stmt += f" TB {_fmt_tb(tr.time_before_s)}sec,DO[{prm.gun_do}]={state}"
        items.append((stmt, pose))
    if flow is not None:
        items.append((f"AO[{prm.flow_ao}]={_flow_counts(path, 0.0, prm)}", None))
    return items


def _pack(seams: list[list[Item]], cap: int, ctx: RunContext) -> list[list[Item]]:
    """Group seam items into chunks of at most ``cap`` lines, at seam borders if possible."""
    chunks: list[list[Item]] = [[]]
    for items in seams:
        if chunks[-1] and len(chunks[-1]) + len(items) > cap:
            chunks.append([])
        if len(items) > cap:
            ctx.warn(
                f"fanuc_ls: {items[0][0]!r} needs {len(items)} lines, more than {cap}; split "
                "across sub-programs mid-seam (CNT blending across CALL is unverified)"
            )
        for item in items:
            if len(chunks[-1]) >= cap:
                chunks.append([])
            chunks[-1].append(item)
    return chunks


def _fill(prog: _Prog, items: list[Item]) -> None:
    for stmt, pos in items:
        if pos is None:
            prog.add(stmt)
        else:
            prog.add(stmt.replace("{P}", str(prog.add_pos(*pos))))


def _frames(prog: _Prog, prm: FanucParams) -> None:
    prog.add(f"UFRAME_NUM={prm.uframe}")
    prog.add(f"UTOOL_NUM={prm.utool}")


def program_name(scan_id: str, params: FanucParams) -> str:
    """The main program's name for ``scan_id`` (the ``program_name`` extra)."""
    return sanitize_name(scan_id, max_chars=params.max_name_chars, prefix=params.name_prefix)


def _programs(paths: list[ToolPath], prm: FanucParams, ctx: RunContext) -> list[_Prog]:
    stem = program_stem(ctx)
    name = program_name(stem, prm)
    user_from_robot = np.linalg.inv(user_frame(prm.user_frame, "wpr"))
    seams = [_seam_items(k, p, user_from_robot, prm, ctx) for k, p in enumerate(paths, 1)]
    io_head = [f"DO[{prm.gun_do}]=OFF", f"DO[{prm.ready_request_do}]=ON"]
    io_head.append(f"WAIT DI[{prm.ready_di}]=ON")
    io_tail = [f"DO[{prm.gun_do}]=OFF", f"DO[{prm.ready_request_do}]=OFF"]
    if not dispenser_io(paths):  # a scan program: no gun, no dispenser
        io_head, io_tail = [], []
    n_lines = 2 + len(io_head) + sum(len(s) for s in seams) + len(io_tail)
    main = _Prog(name)
    _frames(main, prm)
    for stmt in io_head:
        main.add(stmt)
    if n_lines <= prm.max_lines:
        for items in seams:
            _fill(main, items)
        for stmt in io_tail:
            main.add(stmt)
        return [main]
    chunks = _pack(seams, prm.max_lines - 2, ctx)
    width = max(2, len(str(len(chunks))))
    subs = []
    for j, chunk in enumerate(chunks, 1):
        sub = _Prog(program_name(f"{stem}_{j:0{width}d}", prm))
        _frames(sub, prm)
        _fill(sub, chunk)
        subs.append(sub)
        main.add(f"CALL {sub.name}")
    for stmt in io_tail:
        main.add(stmt)
    return [main, *subs]


def _pos_text(
    n: int, pose: np.ndarray, config: str, track_mm: float | None, prm: FanucParams, axis: int
) -> list[str]:
    """One P[] of GP1; with a track, its extended axis ``E<axis>`` after W, P, R."""
    x, y, z = (round(float(v), 3) + 0.0 for v in pose[:3, 3])
    w, p, r = (round(v, 3) + 0.0 for v in fanuc_wpr_deg_from_rotation(pose[:3, :3]))
    wpr = f"\tW = {w:9.3f} deg,\tP = {p:9.3f} deg,\tR = {r:9.3f} deg"
    ext = []
    if track_mm is not None:
        wpr += ","
        ext = [f"\tE{axis}={round(track_mm, 3) + 0.0:10.3f}  mm"]
    return [
        f"P[{n}]{{",
        "   GP1:",
        f"\tUF : {prm.uframe}, UT : {prm.utool},\t\tCONFIG : '{config}',",
        f"\tX = {x:9.3f}  mm,\tY = {y:9.3f}  mm,\tZ = {z:9.3f}  mm,",
        wpr,
        *ext,
        "};",
    ]


def _listing(prog: _Prog, prm: FanucParams, axis: int = 1) -> str:
    t = listing_time()
    date = f"DATE {t.tm_year % 100:02d}-{t.tm_mon:02d}-{t.tm_mday:02d}  "
    date += f"TIME {t.tm_hour:02d}:{t.tm_min:02d}:{t.tm_sec:02d}"
    out = [f"/PROG  {prog.name}", "/ATTR", "OWNER\t\t= MNEDITOR;"]
    out += [f'COMMENT\t\t= "{prm.comment}";', "PROG_SIZE\t= 0;", f"CREATE\t\t= {date};"]
    out += [f"MODIFIED\t= {date};", "FILE_NAME\t= ;", "VERSION\t\t= 0;"]
    out += [f"LINE_COUNT\t= {len(prog.lines)};", "MEMORY_SIZE\t= 0;", "PROTECT\t\t= READ_WRITE;"]
    out += ["TCD:  STACK_SIZE\t= 0,", "      TASK_PRIORITY\t= 50,", "      TIME_SLICE\t= 0,"]
    out += ["      BUSY_LAMP_OFF\t= 0,", "      ABORT_REQUEST\t= 0,", "      PAUSE_REQUEST\t= 0;"]
    out += ["DEFAULT_GROUP\t= 1,*,*,*,*;", "CONTROL_CODE\t= 00000000 00000000;", "/MN"]
    for n, stmt in enumerate(prog.lines, 1):
        sep = "" if stmt[:2] in ("J ", "L ") else "  "
        out.append(f"{n:4d}:{sep}{stmt} ;")
    out.append("/POS")
    for n, (pose, config, track_mm) in enumerate(prog.positions, 1):
        out += _pos_text(n, pose, config, track_mm, prm, axis)
    out.append("/END")
    return EOL.join(out) + EOL


_POS_RE = re.compile(
    r"P\[(\d+)(?::\"[^\"]*\")?\]\{.*?CONFIG : '([^']*)'.*?"
    r"X =\s*(\S+)\s+mm,\s*Y =\s*(\S+)\s+mm,\s*Z =\s*(\S+)\s+mm,"
    r"\s*W =\s*(\S+)\s+deg,\s*P =\s*(\S+)\s+deg,\s*R =\s*(\S+?)\s+deg"
    r"(?:,\s*E\d+=\s*(\S+)\s+mm)?\s*\};",
    re.S,
)
_MN_RE = re.compile(
    r"^\s*\d+:\s*(?:(?P<move>[JL]) P\[(?P<p>\d+)\]|!SEAM (?P<seam>\d+)|CALL (?P<call>\w+))"
)


def read_back(
    files: dict[str, str], main: str, turn_axes: tuple = (4, 5, 6)
) -> dict[int, list[tuple[np.ndarray, PoseConfig, float | None]]]:
    """Poses and configurations per seam number (1-based) parsed from LS texts, following CALLs.

    Returns seam → [(``uframe_from_tcp`` 4×4 pose (mm), ``PoseConfig``, extended axis
    (mm) or None)] as written.
    """
    seams: dict[int, list[tuple[np.ndarray, PoseConfig, float | None]]] = {}
    current = [0]

    def walk(name: str) -> None:
        text = files.get(f"{name}.LS")
        if text is None:
            raise StageError(f"fanuc_ls: read-back: program {name!r} is called but not written")
        mn, pos = text.split("/MN", 1)[1].split("/POS", 1)
        table = {}
        for m in _POS_RE.finditer(pos):
            vals = [float(v) for v in m.groups()[2:8]]
            pose = np.eye(4)
            pose[:3, :3] = rotation_from_fanuc_wpr_deg(*vals[3:])
            pose[:3, 3] = vals[:3]
            ext = None if m.group(9) is None else float(m.group(9))
            table[int(m.group(1))] = (pose, fanuc_pose_config(m.group(2), turn_axes), ext)
        for line in mn.splitlines():
            m = _MN_RE.match(line)
            if m is None:
                continue
            if m.group("seam"):
                current[0] = int(m.group("seam"))
            elif m.group("call"):
                walk(m.group("call"))
            else:
                seams.setdefault(current[0], []).append(table[int(m.group("p"))])

    walk(main)
    return seams


def run(paths: list[ToolPath], params: FanucParams, ctx: RunContext) -> Program:
    """Write the LS program(s) for robot-frame ``paths``."""
    check_paths(paths, "fanuc_ls")
    progs = _programs(paths, params, ctx)
    track = cell_track(ctx)
    axis = track.external_axis if track is not None else 1
    files = {f"{p.name}.LS": _listing(p, params, axis) for p in progs}
    robot_from_user = user_frame(params.user_frame, "wpr")
    back = read_back(files, progs[0].name, params.turn_axes)
    readback, configs, rails = readback_maps(paths, back, robot_from_user, track)
    return Program(
        name=progs[0].name,
        post="fanuc_ls",
        files=files,
        line_counts={f"{p.name}.LS": len(p.lines) for p in progs},
        readback=readback,
        readback_config=configs,
        readback_track=rails,
        meta={"main": f"{progs[0].name}.LS", "uframe": params.uframe, "utool": params.utool},
    )


plugin = Plugin(
    kind="post",
    name="fanuc_ls",
    summary="FANUC TP ASCII listing (.LS): J approach, L CNT bead, TB gun DO, AO flow, CONFIG.",
    params=FanucParams,
    run=run,
    example={"uframe": 1, "utool": 1, "gun_do": 1, "cnt": 50},
    # program_name(scan_id, params) -> main program name; mark_not_for_production(files,
    # reason) -> files marked in their first comment lines (see the functions).
    extras={"program_name": program_name, "mark_not_for_production": fanuc_mark},
)
