"""FANUC LS post: parse every program back with the clean-room grammar."""

from __future__ import annotations

import re

import numpy as np
import pytest
from gluekit_plugins.posts.fanuc_ls import plugin as fanuc
from gluekit_testkit.curves import make_ctx
from gluekit_testkit.parsers import check_ls_layout, parse_ls

from gluekit.api import StageError

from ._check import assert_poses_equal, planned_triggers, split_by_seam

OPTS = {"uframe": 2, "utool": 3, "gun_do": 5, "ready_request_do": 7, "ready_di": 8, "cnt": 30}
NAME_RE = re.compile(r"[A-Z][A-Z0-9_]{0,35}")


def _parse_all(prog):
    listings = {}
    for fname, text in prog.files.items():
        assert fname.endswith(".LS")
        assert check_ls_layout(text) == []
        lst = parse_ls(text)
        assert lst.name == fname[:-3] and NAME_RE.fullmatch(lst.name)
        # gapless numbering and a LINE_COUNT that matches
        assert lst.line_numbers == list(range(1, len(lst.statements) + 1))
        assert int(lst.attrs["LINE_COUNT"]) == len(lst.statements) == prog.line_counts[fname]
        # positions declared once each, every one used exactly once, none undeclared
        used = [v[0] for kind, v in lst.statements if kind in ("jmove", "lmove")]
        assert (
            sorted(used, key=int)
            == sorted(lst.positions, key=int)
            == [str(n) for n in range(1, len(used) + 1)]
        )
        # frames set before the first motion, and equal in every P[]
        kinds = [k for k, _ in lst.statements]
        first_move = min(kinds.index(k) for k in ("jmove", "lmove") if k in kinds) if used else 0
        assert ("uframe", [str(OPTS["uframe"])]) in lst.statements[:first_move] or not used
        assert ("utool", [str(OPTS["utool"])]) in lst.statements[:first_move] or not used
        assert {f[:2] for f in lst.pos_frames.values()} <= {(OPTS["uframe"], OPTS["utool"])}
        listings[lst.name] = lst
    return listings


def _motion_order(listings, main):
    """Statements of main with CALLs expanded, with the listing each came from."""
    out = []
    for kind, vals in listings[main].statements:
        if kind == "call":
            out += _motion_order(listings, vals[0])
        else:
            out.append((kind, vals, main))
    return out


def _check_against_plan(prog, paths, lead_on_mm, lead_off_mm, tb_tol_mm):
    listings = _parse_all(prog)
    flat = _motion_order(listings, prog.name)
    stmts = [(k, v) for k, v, _ in flat]
    seams = split_by_seam(
        stmts,
        lambda k, v: k == "comment" and v[0].startswith("!SEAM"),
        lambda k, v: v if k in ("jmove", "lmove") else None,
    )
    assert len(seams) == len(paths)
    gun_open = False
    for path, moves in zip(paths, seams, strict=True):
        poses = np.array([listings[flat[i][2]].positions[v[0]] for i, v in moves])
        assert_poses_equal(poses, path.poses, f"seam {path.seam_id}")
        assert_poses_equal(prog.readback[path.seam_id], path.poses, "readback")
        s_on, s_off = planned_triggers(path, lead_on_mm, lead_off_mm)
        fired = []
        for j, (i, vals) in enumerate(moves):
            kind = stmts[i][0]
            role = path.roles[j]
            assert (kind == "jmove") == (role in ("approach", "retract"))
            if kind == "jmove":
                assert vals[1:] == ["30%", "FINE"] and not gun_open
                continue
            assert vals[1] == f"{round(path.speed_mm_s[j])}mm/sec" and vals[2] == "CNT30"
            for t, do, state in zip(vals[3::3], vals[4::3], vals[5::3], strict=True):
                assert do == "5"
                fired.append((path.s_mm[j] - float(t) * path.speed_mm_s[j], state))
                gun_open = state == "ON"
        assert [f[1] for f in fired] == ["ON", "OFF"]
        assert fired[0][0] == pytest.approx(s_on, abs=tb_tol_mm)
        assert fired[1][0] == pytest.approx(s_off, abs=tb_tol_mm)
    # dispense-ready handshake before the first motion of the main program
    main = [k for k, _ in listings[prog.name].statements]
    assert listings[prog.name].statements[main.index("do_set") + 1] == ("do_set", ["7", "ON"])
    assert ("wait_di", ["8", "ON"]) in listings[prog.name].statements
    return listings


def test_program_parses_back_equal_to_plan(robot_paths, ctx):
    prog = fanuc.run(robot_paths, fanuc.params(**OPTS), ctx)
    assert list(prog.files) == ["PANEL_07_A.LS"]
    text = prog.files["PANEL_07_A.LS"]
    assert text.count("\r\n") == text.count("\n")
    # 0.05 s and 0.03 s at 120 mm/s; TB rounds to 0.01 s = 1.2 mm, so ±0.6 mm
    _check_against_plan(prog, robot_paths, 6.0, 3.6, 0.6 + 1e-6)


def test_split_into_called_subprograms(robot_paths, ctx):
    prog = fanuc.run(robot_paths, fanuc.params(**OPTS, max_lines=60), ctx)
    assert len(prog.files) > 3
    listings = _check_against_plan(prog, robot_paths, 6.0, 3.6, 0.6 + 1e-6)
    calls = [v[0] for k, v in listings[prog.name].statements if k == "call"]
    assert sorted(calls) == sorted(n for n in listings if n != prog.name)
    assert max(prog.line_counts.values()) <= 60
    assert any("mid-seam" in m.text for m in ctx.messages)  # the ring needs > 60 lines


@pytest.mark.parametrize(
    ("stem", "limit", "want"),
    [
        ("panel-07 A.ply", 36, "PANEL_07_A"),
        ("3rd panel (copy).e57", 36, "P3RD_PANEL_COPY"),
        ("stringer_panel.ply", 14, "STRINGER_PANEL"),
        ("%%%.ply", 36, "GLUEKIT"),
    ],
)
def test_program_names(robot_paths, stem, limit, want):
    prog = fanuc.run(robot_paths, fanuc.params(max_name_chars=limit), make_ctx(stem))
    assert prog.name == want and list(prog.files) == [f"{want}.LS"]
    assert parse_ls(prog.files[f"{want}.LS"]).name == want


def test_user_frame_offsets_positions(robot_paths, ctx):
    uf = [250.0, -40.0, 10.0, 0.0, 0.0, 90.0]
    prog = fanuc.run(robot_paths, fanuc.params(user_frame=uf), ctx)
    lst = parse_ls(prog.files[prog.name + ".LS"])
    robot_from_user = np.eye(4)
    robot_from_user[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    robot_from_user[:3, 3] = uf[:3]
    first = np.linalg.inv(robot_from_user) @ robot_paths[0].poses[0]
    assert_poses_equal(lst.positions["1"][None], first[None], "P[1] in UF")
    for p in robot_paths:
        assert_poses_equal(prog.readback[p.seam_id], p.poses, "readback")


def test_rejects_unframed_and_too_fast_paths(robot_paths, curves, ctx):
    from dataclasses import replace

    with pytest.raises(StageError, match="frame 'scan'"):
        fanuc.run([replace(robot_paths[0], frame="scan")], fanuc.params(), ctx)
    fast = replace(robot_paths[0], speed_mm_s=np.full(len(robot_paths[0].s_mm), 5000.0))
    with pytest.raises(StageError, match="outside"):
        fanuc.run([fast], fanuc.params(), ctx)


def test_flow_command_per_segment(robot_paths, ctx):
    """AO[n] before the seam's linear moves: counts per volt × (offset + scale · π r² V / 1000)."""
    prm = fanuc.params(flow_ao=3, flow_volts_per_ml_s=2.5, flow_offset_v=0.5, ao_counts_per_v=100)
    prog = fanuc.run(robot_paths, prm, ctx)
    lst = parse_ls(prog.files[f"{prog.name}.LS"])
    seams = split_by_seam(
        lst.statements,
        lambda k, v: k == "comment" and v[0].startswith("!SEAM"),
        lambda k, v: v if k in ("jmove", "lmove", "ao_set") else None,
    )
    for path, items in zip(robot_paths, seams, strict=True):
        kinds = [lst.statements[i][0] for i, _ in items]
        ao = [v for i, v in items if lst.statements[i][0] == "ao_set"]
        # set after the approach J, before the first L; back to zero flow before the retract J
        assert kinds[:3] == ["jmove", "ao_set", "lmove"] and kinds[-2:] == ["ao_set", "jmove"]
        flow_ml_s = np.pi * path.bead_radius_mm**2 * 120.0 / 1000.0
        assert ao == [["3", str(round(100 * (0.5 + 2.5 * flow_ml_s)))], ["3", "50"]]
    with pytest.raises(ValueError, match="ao_counts_per_v"):
        fanuc.params(flow_ao=1)
    with pytest.raises(StageError, match="outside ±10 V"):
        fanuc.run(
            robot_paths, fanuc.params(flow_ao=1, ao_counts_per_v=1, flow_volts_per_ml_s=50), ctx
        )
