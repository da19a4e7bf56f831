"""ABB RAPID post: parse the module back with the clean-room grammar."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.posts.abb_rapid import plugin as abb
from gluekit_testkit.curves import FLANGE_FROM_TCP
from gluekit_testkit.parsers import parse_rapid
from scipy.spatial.transform import Rotation

from ._check import assert_poses_equal, planned_triggers, split_by_seam


def test_module_parses_back_equal_to_plan(robot_paths, ctx):
    prog = abb.run(robot_paths, abb.params(zone="z5"), ctx)
    text = prog.files[f"{prog.name}.mod"]
    assert text.count("\r\n") == text.count("\n")
    lst = parse_rapid(text)
    assert lst.name == prog.name
    # tooldata = calibrated flange_from_tcp
    nums = [float(v) for v in lst.pos_frames["tGun"][2].split(",")]
    tool = np.eye(4)
    tool[:3, 3] = nums[:3]
    q = nums[3:7]
    tool[:3, :3] = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    assert_poses_equal(tool[None], FLANGE_FROM_TCP[None], "tooldata")
    assert lst.pos_frames["vBead120"][2].startswith("120.0,")
    st = lst.statements
    assert st[:3] == [
        ("setdo", ["doGun", "0"]),
        ("setdo", ["doSealReq", "1"]),
        ("waitdi", ["diSealRdy", "1"]),
    ]
    used = [v[0] for k, v in st if k in ("movej", "movel", "triggl")]
    assert sorted(used) == sorted(lst.positions) and len(set(used)) == len(used)
    seams = split_by_seam(
        st,
        lambda k, v: k == "comment",
        lambda k, v: v if k in ("movej", "movel", "triggl") else None,
    )
    for path, moves in zip(robot_paths, seams, strict=True):
        poses = np.array([lst.positions[v[0]] for _, v in moves])
        assert_poses_equal(poses, path.poses, f"seam {path.seam_id}")
        assert_poses_equal(prog.readback[path.seam_id], path.poses, "readback")
        fired = []
        for j, (i, vals) in enumerate(moves):
            kind = st[i][0]
            air = path.roles[j] in ("approach", "retract")
            assert (kind == "movej") == air
            zone = vals[2] if kind != "triggl" else vals[3]
            assert vals[1] == ("v500" if air else "vBead120")
            assert zone == ("fine" if air else "z5")
            if kind == "triggl":
                k, eq = st[i - 1]
                assert k == "triggequip" and eq[0] == vals[2] and eq[2] == "0"
                assert eq[3] == "doGun"
                fired.append((path.s_mm[j] - float(eq[1]), eq[4]))
        s_on, s_off = planned_triggers(path, 6.0, 3.6)
        assert [f[1] for f in fired] == ["1", "0"]
        assert fired[0][0] == pytest.approx(s_on, abs=1e-3)
        assert fired[1][0] == pytest.approx(s_off, abs=1e-3)


def test_flow_by_triggspeed_and_configuration_monitoring(robot_paths, ctx):
    from dataclasses import replace

    # the gun-on event moved onto the first linear move: TriggL carries both (\T2)
    on, off = robot_paths[0].gun_events
    paths = [replace(robot_paths[0], gun_events=(replace(on, pose_index=1), off)), *robot_paths[1:]]
    prog = abb.run(
        paths, abb.params(flow_ao="aoFlow", flow_volts_per_ml_s=2.5, flow_lag_s=0.04), ctx
    )
    text = prog.files[f"{prog.name}.mod"]
    lst = parse_rapid(text)
    st = lst.statements
    assert ("conf", ["ConfJ", "\\On"]) in st and ("conf", ["ConfL", "\\On"]) in st
    speeds = [v for k, v in st if k == "triggspeed"]
    assert len(speeds) == 2 * len(paths)
    scale = 2.5 * np.pi * paths[0].bead_radius_mm ** 2 / 1000.0  # V per mm/s: F = π r² V / 1000
    assert speeds[0] == ["flowOn", "0", "\\Start", "0.040", "aoFlow", f"{scale:.6f}"]
    assert speeds[1] == ["flowOff", "0", "0.040", "aoFlow", "0"]
    first = next(v for k, v in st if k == "triggl")
    assert first[:3] == ["p2", "vBead120", "gunOn"] and first[3:5] == ["\\T2", "flowOn"]
    assert "TriggL p2, vBead120, gunOn \\T2:=flowOn, z1, tGun \\WObj:=wPanel;" in text
    # configuration monitoring off: the read-back carries no configuration
    off_prog = abb.run(robot_paths, abb.params(conf_off=True), ctx)
    assert not any(c.text for cfgs in off_prog.readback_config.values() for c in cfgs)
