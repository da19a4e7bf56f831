"""FANUC TP ASCII listing (.LS) post-processor.

Writes one program (``/PROG /ATTR /MN /POS /END``, CRLF) following the
paper's sequence (Fig. 8): gun off, request dispense-ready (``DO``), ``WAIT
DI``, then per seam a ``J`` approach (FINE, gun closed), ``L`` moves at
``mm/sec`` with ``CNTn`` through lead-in, bead and lead-out, the gun switched
with ``TB .xxsec,DO[n]=ON/OFF`` on the motion line the trigger falls on, and a
``J`` retract. Past ``max_lines`` lines the seams go into sub-programs
``NAME_01, NAME_02, ...`` called from the main ``NAME``.

Limits handled: program names (letters, digits, ``_``, leading letter,
uppercase, ``max_name_chars`` ≤ 36), integer speeds 1..``max_speed_mm_s``,
CNT 0..100, UFRAME 0..9 / UTOOL 1..9, positions and angles to 3 decimals,
TB in 0.01 s steps, gapless line numbers and a matching ``LINE_COUNT``,
comments ≤ 20 characters.

Positions are written in user frame ``uframe``: ``uframe_from_tcp =
inv(robot_from_user) @ robot_from_tcp`` with ``user_frame`` the controller's
UFRAME values (None: the user frame is the robot frame).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
from gluekit_plugins.posts._common import (
    check_paths,
    fanuc_wpr_deg_from_rotation,
    listing_time,
    program_stem,
    rotation_from_fanuc_wpr_deg,
    sanitize_name,
    triggers,
    user_frame,
)
from pydantic import Field, field_validator

from gluekit.api import Params, Plugin, Program, RunContext, StageError, ToolPath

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
    config: str = Field("N U T, 0, 0, 0", description="CONFIG string of every position.")
    max_lines: int = Field(9999, ge=20, le=99999, description="Most /MN lines per program.")
    max_name_chars: int = Field(36, ge=6, le=36, description="Longest program name allowed.")
    name_prefix: str = Field("", max_length=12, description="Prefix of the program name.")
    comment: str = Field("GLUEKIT", max_length=16, description="/ATTR COMMENT.")

    @field_validator("config")
    @classmethod
    def _config_ok(cls, v: str) -> str:
        if not re.fullmatch(r"[NF] [UD] [TB], -?\d+, -?\d+, -?\d+", v):
            raise ValueError(f"config {v!r} is not like 'N U T, 0, 0, 0'")
        return v


@dataclass
class _Prog:
    """One TP program being assembled: /MN statements and its positions."""

    name: str
    lines: list[str] = field(default_factory=list)
    positions: list[np.ndarray] = field(default_factory=list)

    def add(self, stmt: str) -> None:
        self.lines.append(stmt)

    def add_pos(self, uframe_from_tcp: np.ndarray) -> int:
        self.positions.append(uframe_from_tcp)
        return len(self.positions)


def _fmt_tb(t: float) -> str:
    txt = f"{round(t, 2):.2f}"
    return txt[1:] if txt.startswith("0.") and txt != "0.00" else txt


def _seam_items(
    k: int, path: ToolPath, user_from_robot: np.ndarray, prm: FanucParams, ctx: RunContext
) -> list[tuple[str, np.ndarray | None]]:
    """(statement with ``{P}`` for the position number, pose) items of one seam."""
    items: list[tuple[str, np.ndarray | None]] = [
        (f"!SEAM {k} {path.seam_id}"[:COMMENT_CHARS], None)
    ]
    trig = triggers(path)
    speeds = np.asarray(path.speed_mm_s)
    term = f"CNT{prm.cnt}"
    for i, role in enumerate(path.roles):
        pose = user_from_robot @ path.poses[i]
        if role in ("approach", "retract"):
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
        stmt = f"L P[{{P}}] {round(v)}mm/sec {term}"
        for tr in trig.get(i, []):
            state = "ON" if tr.on else "OFF"
            stmt += f" TB {_fmt_tb(tr.time_before_s)}sec,DO[{prm.gun_do}]={state}"
        items.append((stmt, pose))
    return items


def _pack(
    seams: list[list[tuple[str, np.ndarray | None]]], cap: int, ctx: RunContext
) -> list[list[tuple[str, np.ndarray | None]]]:
    """Group seam items into chunks of at most ``cap`` lines, at seam borders if possible."""
    chunks: list[list[tuple[str, np.ndarray | None]]] = [[]]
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


def _fill(prog: _Prog, items: list[tuple[str, np.ndarray | None]]) -> None:
    for stmt, pose in items:
        if pose is None:
            prog.add(stmt)
        else:
            prog.add(stmt.replace("{P}", str(prog.add_pos(pose))))


def _frames(prog: _Prog, prm: FanucParams) -> None:
    prog.add(f"UFRAME_NUM={prm.uframe}")
    prog.add(f"UTOOL_NUM={prm.utool}")


def _programs(paths: list[ToolPath], prm: FanucParams, ctx: RunContext) -> list[_Prog]:
    name = sanitize_name(program_stem(ctx), max_chars=prm.max_name_chars, prefix=prm.name_prefix)
    user_from_robot = np.linalg.inv(user_frame(prm.user_frame, "wpr"))
    seams = [_seam_items(k, p, user_from_robot, prm, ctx) for k, p in enumerate(paths, 1)]
    io_head = [f"DO[{prm.gun_do}]=OFF", f"DO[{prm.ready_request_do}]=ON"]
    io_head.append(f"WAIT DI[{prm.ready_di}]=ON")
    io_tail = [f"DO[{prm.gun_do}]=OFF", f"DO[{prm.ready_request_do}]=OFF"]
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
        sub = _Prog(f"{name[: prm.max_name_chars - width - 1].rstrip('_')}_{j:0{width}d}")
        _frames(sub, prm)
        _fill(sub, chunk)
        subs.append(sub)
        main.add(f"CALL {sub.name}")
    for stmt in io_tail:
        main.add(stmt)
    return [main, *subs]


def _pos_text(n: int, pose: np.ndarray, prm: FanucParams) -> list[str]:
    x, y, z = (round(float(v), 3) + 0.0 for v in pose[:3, 3])
    w, p, r = (round(v, 3) + 0.0 for v in fanuc_wpr_deg_from_rotation(pose[:3, :3]))
    return [
        f"P[{n}]{{",
        "   GP1:",
        f"\tUF : {prm.uframe}, UT : {prm.utool},\t\tCONFIG : '{prm.config}',",
        f"\tX = {x:9.3f}  mm,\tY = {y:9.3f}  mm,\tZ = {z:9.3f}  mm,",
        f"\tW = {w:9.3f} deg,\tP = {p:9.3f} deg,\tR = {r:9.3f} deg",
        "};",
    ]


def _listing(prog: _Prog, prm: FanucParams) -> str:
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
    for n, pose in enumerate(prog.positions, 1):
        out += _pos_text(n, pose, prm)
    out.append("/END")
    return EOL.join(out) + EOL


_POS_RE = re.compile(
    r"P\[(\d+)(?::\"[^\"]*\")?\]\{.*?X =\s*(\S+)\s+mm,\s*Y =\s*(\S+)\s+mm,\s*Z =\s*(\S+)\s+mm,"
    r"\s*W =\s*(\S+)\s+deg,\s*P =\s*(\S+)\s+deg,\s*R =\s*(\S+)\s+deg",
    re.S,
)
_MN_RE = re.compile(
    r"^\s*\d+:\s*(?:(?P<move>[JL]) P\[(?P<p>\d+)\]|!SEAM (?P<seam>\d+)|CALL (?P<call>\w+))"
)


def read_back(files: dict[str, str], main: str) -> dict[int, np.ndarray]:
    """Poses per seam number (1-based) parsed from LS texts, following ``CALL``s.

    Returns seam → (M, 4, 4) ``uframe_from_tcp`` poses (mm) as written.
    """
    seams: dict[int, list[np.ndarray]] = {}
    current = [0]

    def walk(name: str) -> None:
        text = files.get(f"{name}.LS")
        if text is None:
            raise StageError(f"fanuc_ls: read-back: program {name!r} is called but not written")
        mn, pos = text.split("/MN", 1)[1].split("/POS", 1)
        table = {}
        for m in _POS_RE.finditer(pos):
            vals = [float(v) for v in m.groups()[1:]]
            pose = np.eye(4)
            pose[:3, :3] = rotation_from_fanuc_wpr_deg(*vals[3:])
            pose[:3, 3] = vals[:3]
            table[int(m.group(1))] = pose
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
    return {k: np.array(v) for k, v in seams.items()}


def run(paths: list[ToolPath], params: FanucParams, ctx: RunContext) -> Program:
    """Write the LS program(s) for robot-frame ``paths``."""
    check_paths(paths, "fanuc_ls")
    progs = _programs(paths, params, ctx)
    files = {f"{p.name}.LS": _listing(p, params) for p in progs}
    robot_from_user = user_frame(params.user_frame, "wpr")
    back = read_back(files, progs[0].name)
    readback = {
        p.seam_id: np.einsum("ij,mjk->mik", robot_from_user, back.get(k, np.zeros((0, 4, 4))))
        for k, p in enumerate(paths, 1)
    }
    return Program(
        name=progs[0].name,
        post="fanuc_ls",
        files=files,
        line_counts={f"{p.name}.LS": len(p.lines) for p in progs},
        readback=readback,
        meta={"main": f"{progs[0].name}.LS", "uframe": params.uframe, "utool": params.utool},
    )


plugin = Plugin(
    kind="post",
    name="fanuc_ls",
    summary="FANUC TP ASCII listing (.LS): J approach, L CNT bead, TB gun DO, sub-programs.",
    params=FanucParams,
    run=run,
    example={"uframe": 1, "utool": 1, "gun_do": 1, "cnt": 50},
)
