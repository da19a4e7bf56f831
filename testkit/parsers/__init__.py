"""Clean-room lark parsers for the program subsets the posts emit (tests only).

Each ``parse_*`` raises ``lark.exceptions.LarkError`` on a syntax error and
returns plain data: statements in order, each a (kind, values) tuple, and the
position table. Poses are rebuilt here with scipy, independently of
``gluekit.geometry.rotations``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np
from lark import Lark, Token, Tree
from scipy.spatial.transform import Rotation

HERE = Path(__file__).parent


@cache
def _parser(name: str) -> Lark:
    return Lark((HERE / f"{name}.lark").read_text(), parser="lalr", lexer="contextual")


def _vals(tree: Tree) -> list[str]:
    """All token values below ``tree`` (skipping NL), in order."""
    return [str(t) for t in tree.scan_values(lambda v: isinstance(v, Token) and v.type != "NL")]


def pose_from_zyx(xyz: list[float], z_deg: float, y_deg: float, x_deg: float) -> np.ndarray:
    """4×4 from a position and Rz(z)·Ry(y)·Rx(x) angles (scipy intrinsic 'ZYX')."""
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("ZYX", [z_deg, y_deg, x_deg], degrees=True).as_matrix()
    out[:3, 3] = xyz
    return out


@dataclass
class Listing:
    """A parsed program: header data, statements in order, named positions."""

    name: str
    attrs: dict[str, str] = field(default_factory=dict)
    statements: list[tuple[str, list[str]]] = field(default_factory=list)
    line_numbers: list[int] = field(default_factory=list)
    positions: dict[str, np.ndarray] = field(default_factory=dict)
    pos_frames: dict[str, tuple[int, int, str]] = field(default_factory=dict)
    configs: dict[str, str] = field(default_factory=dict)
    signals: dict[str, str] = field(default_factory=dict)
    external: dict[str, dict[str, float]] = field(default_factory=dict)


def parse_ls(text: str) -> Listing:
    """Parse a FANUC LS listing (CRLF line ends)."""
    tree = _parser("fanuc_ls").parse(text)
    prog, attr, mn, pos, _ = tree.children
    out = Listing(name=_vals(prog)[0])
    for item in attr.children:
        if isinstance(item, Tree) and item.data == "attr_line":
            key, _, value = _vals(item)[0].partition("=")
            out.attrs[key.strip()] = value.strip().rstrip(";").strip()
    for line in mn.children:
        if not isinstance(line, Tree):
            continue
        number, stmt = line.children[0], line.children[1]
        out.line_numbers.append(int(number))
        out.statements.append((stmt.data, _vals(stmt)))
    for pdef in pos.children:
        if not isinstance(pdef, Tree):
            continue
        v = _vals(pdef)
        n, uf, ut, config = v[0], int(v[1]), int(v[2]), v[3]
        x, y, z, w, p, r = (float(s) for s in v[4:10])
        out.positions[n] = pose_from_zyx([x, y, z], r, p, w)
        out.pos_frames[n] = (uf, ut, config)
        out.configs[n] = config.strip("'")
        out.external[n] = {v[i]: float(v[i + 1]) for i in range(10, len(v) - 1, 2)}
    return out


MN_LAYOUT = re.compile(r"^ {0,3}\d{1,5}:(?:[JL] |  \S)")


def check_ls_layout(text: str) -> list[str]:
    """Problems with CRLF and the /MN column layout (empty list when fine)."""
    problems = []
    if "\n" in text.replace("\r\n", ""):
        problems.append("bare LF line end")
    if not text.endswith("\r\n"):
        problems.append("no CRLF after /END")
    mn = text.split("/MN\r\n", 1)[1].split("/POS\r\n", 1)[0]
    for line in mn.split("\r\n")[:-1]:
        if not MN_LAYOUT.match(line) or not line.endswith(" ;"):
            problems.append(f"bad /MN line {line!r}")
        num = line.split(":", 1)[0]
        if len(num) != 4 and len(num.strip()) <= 4:
            problems.append(f"line number not right-aligned to width 4: {line!r}")
    return problems


def parse_krl(src: str, dat: str) -> Listing:
    """Parse a KRL .src/.dat pair."""
    s_tree = _parser("krl_src").parse(src)
    d_tree = _parser("krl_dat").parse(dat)
    name_src = next(str(t) for t in s_tree.children if isinstance(t, Token) and t.type == "NAME")
    name_dat = next(str(t) for t in d_tree.children if isinstance(t, Token) and t.type == "NAME")
    out = Listing(name=name_src)
    out.attrs["DEFDAT"] = name_dat
    body = next(t for t in s_tree.children if isinstance(t, Tree) and t.data == "body")
    for stmt in body.children:
        if isinstance(stmt, Tree):
            out.statements.append((stmt.data, _vals(stmt)))
    for decl in d_tree.children:
        if isinstance(decl, Tree) and decl.data == "signal":
            name, target = _vals(decl)
            out.signals[name] = target
        if isinstance(decl, Tree) and decl.data == "decl":
            v = _vals(decl)
            fields = dict(zip(v[1::2], (float(x) for x in v[2::2]), strict=True))
            out.positions[v[0]] = pose_from_zyx(
                [fields["X"], fields["Y"], fields["Z"]], fields["A"], fields["B"], fields["C"]
            )
            if "S" in fields:
                out.configs[v[0]] = f"S {int(fields['S'])},T {int(fields['T'])}"
            out.external[v[0]] = {k: x for k, x in fields.items() if re.fullmatch(r"E\d", k)}
    return out


def _agg_numbers(tree: Tree) -> list[float]:
    return [float(v) for v in _vals(tree) if re.fullmatch(r"-?\d+(\.\d+)?(E\d+)?", v)]


def parse_rapid(text: str) -> Listing:
    """Parse a RAPID module."""
    tree = _parser("rapid").parse(text)
    out = Listing(name=str(tree.children[0]))
    for node in tree.children:
        if not isinstance(node, Tree):
            continue
        if node.data == "decl":
            _storage, typ, name = (str(t) for t in node.children[:3])
            out.attrs[name] = typ
            if typ == "robtarget":
                nums = _agg_numbers(node.children[3])
                q = nums[3:7]
                pose = np.eye(4)
                pose[:3, :3] = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
                pose[:3, 3] = nums[:3]
                out.positions[name] = pose
                out.configs[name] = "[{},{},{},{}]".format(*(int(c) for c in nums[7:11]))
                eax = zip("abcdef", nums[11:17], strict=False)
                out.external[name] = {f"eax_{a}": v for a, v in eax if v != 9e9}
            elif typ in ("tooldata", "wobjdata", "speeddata"):
                out.pos_frames[name] = (
                    0,
                    0,
                    ",".join(str(v) for v in _agg_numbers(node.children[3])),
                )
        elif node.data == "proc":
            for stmt in node.children:
                if isinstance(stmt, Tree):
                    out.statements.append((stmt.data, _vals(stmt)))
    return out
