"""KUKA KRL post: parse the .src/.dat pair back with the clean-room grammars."""

from __future__ import annotations

import re

import numpy as np
import pytest
from gluekit_plugins.posts.kuka_krl import plugin as kuka
from gluekit_testkit.curves import FLANGE_FROM_TCP, make_ctx
from gluekit_testkit.parsers import parse_krl, pose_from_zyx

from ._check import assert_poses_equal, planned_triggers, split_by_seam

OPTS = {"tool": 4, "base": 2, "gun_out": 11, "ready_request_out": 12, "ready_in": 13}


def _parse(prog):
    src, dat = prog.files[f"{prog.name}.src"], prog.files[f"{prog.name}.dat"]
    assert src.count("\r\n") == src.count("\n") and dat.count("\r\n") == dat.count("\n")
    lst = parse_krl(src, dat)
    assert lst.name == lst.attrs["DEFDAT"] == prog.name
    assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]{0,23}", prog.name)
    return lst


def _check(prog, paths, lead_on_mm, lead_off_mm, tol_mm, mode="path"):
    lst = _parse(prog)
    st = lst.statements
    code = [(k, v) for k, v in st if k != "comment"]
    assert code[0] == ("bas", ["INITMOV", "0"])
    assert ("assign", ["$TOOL", "TOOL_DATA", "4"]) in code
    assert ("assign", ["$BASE", "BASE_DATA", "2"]) in code
    first_motion = next(i for i, (k, _) in enumerate(code) if k in ("ptp", "lin"))
    assert code[first_motion] == ("ptp", ["$AXIS_ACT"])  # BCO run first
    assert code.index(("wait", ["$IN[13]", "TRUE"])) < first_motion + 3
    # declared vs used: every E6POS used once, nothing undeclared
    used = [v[0] for k, v in st if k in ("ptp", "lin") and v[0] != "$AXIS_ACT"]
    assert sorted(used) == sorted(lst.positions) and len(set(used)) == len(used)
    seams = split_by_seam(
        st,
        lambda k, v: k == "comment" and v[0].startswith("; SEAM"),
        lambda k, v: v if k in ("ptp", "lin") and v[0] != "$AXIS_ACT" else None,
    )
    assert len(seams) == len(paths)
    for path, moves in zip(paths, seams, strict=True):
        poses = np.array([lst.positions[v[0]] for _, v in moves])
        assert_poses_equal(poses, path.poses, f"seam {path.seam_id}")
        assert_poses_equal(prog.readback[path.seam_id], path.poses, "readback")
        fired, vel = [], None
        for j, (i, vals) in enumerate(moves):
            kind = st[i][0]
            assert (kind == "ptp") == (path.roles[j] in ("approach", "retract"))
            if kind == "lin":
                assert vals[1] == "C_DIS"
                back = i - 1
                while st[back][0] in ("trigger", "assign"):
                    k, v = st[back]
                    if k == "assign" and v[0] == "$VEL.CP" and vel is None:
                        vel = float(v[1])
                    if k == "trigger":  # PATH/DISTANCE value, DELAY, output, state
                        assert v[2] == "$OUT[11]"
                        if mode == "path":
                            assert float(v[1]) == 0.0
                            fired.append((path.s_mm[j] + float(v[0]), v[3]))
                        else:
                            assert v[0] == "1"
                            t = -float(v[1]) / 1000.0
                            fired.append((path.s_mm[j] - t * path.speed_mm_s[j], v[3]))
                    back -= 1
        assert vel == pytest.approx(path.speed_mm_s[2] / 1000.0)
        assert [f[1] for f in fired] == ["TRUE", "FALSE"]
        s_on, s_off = planned_triggers(path, lead_on_mm, lead_off_mm)
        assert fired[0][0] == pytest.approx(s_on, abs=tol_mm)
        assert fired[1][0] == pytest.approx(s_off, abs=tol_mm)


def test_program_parses_back_equal_to_plan(robot_paths, ctx):
    prog = kuka.run(robot_paths, kuka.params(**OPTS), ctx)
    assert sorted(prog.files) == ["panel_07_A.dat", "panel_07_A.src"]
    _check(prog, robot_paths, 6.0, 3.6, 1e-3)
    src = prog.files["panel_07_A.src"]
    assert "$APO.CDIS = 2.0" in src and "$VEL.CP = 0.1200" in src


def test_distance_trigger_in_ms(robot_paths, ctx):
    prog = kuka.run(robot_paths, kuka.params(**OPTS, trigger="distance"), ctx)
    # DELAY in whole ms: ±0.5 ms at 120 mm/s = 0.06 mm
    _check(prog, robot_paths, 6.0, 3.6, 0.06 + 1e-6, mode="distance")


def test_tool_literal_from_calibration(robot_paths, ctx):
    prog = kuka.run(robot_paths, kuka.params(**OPTS, tool_from_calibration=True), ctx)
    src = prog.files[f"{prog.name}.src"]
    m = re.search(r"\$TOOL = \{FRAME: X (\S+),Y (\S+),Z (\S+),A (\S+),B (\S+),C (\S+)\}", src)
    vals = [float(v) for v in m.groups()]
    got = pose_from_zyx(vals[:3], *vals[3:])
    assert_poses_equal(got[None], FLANGE_FROM_TCP[None], "$TOOL")
    parse_krl(src, prog.files[f"{prog.name}.dat"])


def test_names_follow_krl_rules(robot_paths):
    prog = kuka.run(robot_paths, kuka.params(), make_ctx("end.ply"))
    assert prog.name == "end_p"  # a keyword gets a suffix
    long = kuka.run(robot_paths, kuka.params(), make_ctx("a" * 40 + ".ply"))
    assert len(long.name) == 24


def test_flow_follows_vel_act(robot_paths, ctx):
    """ANOUT ON after the approach, OFF before the retract; $ANOUT = volts / full scale."""
    prm = kuka.params(
        flow_anout=3, flow_volts_per_ml_s=2.5, flow_offset_v=-0.4, anout_full_scale_v=10
    )
    prog = kuka.run(robot_paths, prm, ctx)
    lst = _parse(prog)
    assert lst.signals == {"gkFlow": "$ANOUT[3]"}
    ons = [v for k, v in lst.statements if k == "anout_on"]
    offs = [v for k, v in lst.statements if k == "anout_off"]
    assert len(ons) == len(offs) == len(robot_paths) and offs[0] == ["gkFlow"]
    for path, (sig, k, var, sign, c) in zip(robot_paths, ons, strict=True):
        assert sig == "gkFlow" and var == "$VEL_ACT" and sign == "-"
        v_m_s = 0.12  # the bead speed, as $VEL.CP writes it
        volts = (float(k) * v_m_s - float(c)) * 10.0
        want = -0.4 + 2.5 * np.pi * path.bead_radius_mm**2 * 120.0 / 1000.0
        assert volts == pytest.approx(want, abs=1e-5)
    order = [k for k, _ in lst.statements if k in ("ptp", "lin", "anout_on", "anout_off")]
    assert order[1:4] == ["ptp", "anout_on", "lin"]  # $AXIS_ACT, approach, ON, first LIN
    assert order[-2:] == ["anout_off", "ptp"]
