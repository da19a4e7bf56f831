"""One set of paths, the cell decides the post: FANUC and KUKA (and ABB) programs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from gluekit_plugins.frames.bisector import plugin as bisector
from gluekit_plugins.posts.abb_rapid import plugin as abb
from gluekit_plugins.posts.fanuc_ls import plugin as fanuc
from gluekit_plugins.posts.kuka_krl import plugin as kuka
from gluekit_plugins.process.bead import plugin as bead
from gluekit_plugins.uploaders.ftp import plugin as ftp
from gluekit_testkit.parsers import parse_krl, parse_ls, parse_rapid

from ._check import assert_poses_equal

CELLS = Path(__file__).resolve().parents[3] / "recipes" / "cells"
POSTS = {"fanuc_ls": fanuc, "kuka_krl": kuka, "abb_rapid": abb}


def _cell(name: str) -> dict:
    return yaml.safe_load((CELLS / name).read_text())


def _post_of(cell: dict):
    opts = dict(cell["post"])
    post = POSTS[opts.pop("plugin")]
    return post, post.params.model_validate(opts)


@pytest.mark.parametrize("name", ["fanuc-m900ia.yaml", "kuka-kr240.yaml", "abb-irb6700.yaml"])
def test_sample_cells_validate(name):
    cell = _cell(name)
    assert cell["gluekit"] == 1 and cell["name"] == name[:-5]
    _post_of(cell)
    # one tracker calibration for the cell; the TCP file is in the maker's flange convention
    tcp = "flange_from_tcp_kuka.yaml" if name.startswith("kuka") else "flange_from_tcp.yaml"
    assert cell["calibration"] == {
        "robot_from_tracker": "../../samples/calibration/robot_from_tracker.yaml",
        "flange_from_tcp": f"../../samples/calibration/{tcp}",
    }
    if cell.get("upload"):
        opts = dict(cell["upload"])
        assert opts.pop("plugin") == "ftp"
        assert ftp.params.model_validate(opts).enabled is False


def test_swapping_the_cell_swaps_the_post(curves, ctx):
    paths = bead.run(bisector.run(curves, bisector.params(), ctx), bead.params(), ctx)
    programs = {}
    for name in ("fanuc-m900ia.yaml", "kuka-kr240.yaml", "abb-irb6700.yaml"):
        post, params = _post_of(_cell(name))
        programs[post.name] = post.run(paths, params, ctx)
    f, k, a = programs["fanuc_ls"], programs["kuka_krl"], programs["abb_rapid"]
    assert set(f.files) == {"PANEL_07_A.LS"}
    assert set(k.files) == {"panel_07_A.src", "panel_07_A.dat"}
    assert set(a.files) == {"panel_07_A.mod"}
    ls = parse_ls(f.files["PANEL_07_A.LS"])
    krl = parse_krl(k.files["panel_07_A.src"], k.files["panel_07_A.dat"])
    rapid = parse_rapid(a.files["panel_07_A.mod"])
    n = sum(len(p.roles) for p in paths)
    assert len(ls.positions) == len(krl.positions) == len(rapid.positions) == n
    # the same first pose in all three languages
    first = paths[0].poses[0][None]
    for pose in (ls.positions["1"], krl.positions["XP1"], rapid.positions["p1"]):
        assert_poses_equal(pose[None], first, "first pose")
    for prog in programs.values():
        for p in paths:
            assert np.asarray(prog.readback[p.seam_id]).shape == p.poses.shape
