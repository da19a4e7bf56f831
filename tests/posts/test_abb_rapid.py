"""ABB RAPID post: parse the module back with the clean-room grammar."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.posts.abb_rapid import plugin as abb
from scipy.spatial.transform import Rotation

from ._check import assert_poses_equal, planned_triggers, split_by_seam
from .conftest import FLANGE_FROM_TCP
from .parsers import parse_rapid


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
