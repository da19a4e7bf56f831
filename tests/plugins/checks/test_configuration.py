"""Solve before the post, verify after it: the configuration the program writes is checked.

A seam solved by the reach check's ``solve`` extra, written by each maker's post
and checked, passes with the checked joints equal to the solved ones. A program
whose written configuration selects other joints (a flipped wrist, another turn),
whose solution moved after the post, or that writes no configuration fails with
``configuration`` at the right pose.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from gluekit_plugins.checks.reach import ReachParams, plugin
from gluekit_plugins.checks.robots import MODELS, straight_flange_from_tcp
from gluekit_plugins.posts import abb_rapid, fanuc_ls, kuka_krl

from gluekit.api import Program, RunContext, ToolPath

DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
ROBOTS = {
    "fanuc_m900ia_260l": fanuc_ls.plugin,
    "kuka_kr240_r2900_2": kuka_krl.plugin,
    "abb_irb6700_200_260": abb_rapid.plugin,
}


def _seam(n: int = 41) -> ToolPath:
    """A straight seam along robot y at (1800, ·, 400) mm, tool down, 5 mm steps."""
    s = np.arange(n) * 5.0
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = DOWN
    poses[:, :3, 3] = np.c_[np.full(n, 1800.0), s - s.mean(), np.full(n, 400.0)]
    return ToolPath("s00", poses, s, ("bead",) * n, frame="robot", speed_mm_s=np.full(n, 200.0))


def _ctx(name: str) -> RunContext:
    return RunContext(calibration={"flange_from_tcp": straight_flange_from_tcp(MODELS[name], 300)})


def _solved(name: str) -> list[ToolPath]:
    return plugin.extras["solve"]([_seam()], ReachParams(model=name), _ctx(name))


def _check(name: str, paths, prog):
    return plugin.run(paths, [prog], ReachParams(model=name), _ctx(name))


def _reread(post, prog: Program, files: dict[str, str]) -> Program:
    """``prog`` with its readback taken from (edited) ``files``, as the post reads them."""
    name = prog.name
    if post is fanuc_ls.plugin:
        back = fanuc_ls.read_back(files, name)
    elif post is kuka_krl.plugin:
        back = kuka_krl.read_back(files[f"{name}.src"], files[f"{name}.dat"])
    else:
        back = abb_rapid.read_back(files[f"{name}.mod"])
    return Program(
        name,
        prog.post,
        files,
        readback={"s00": np.array([p for p, _, _ in back[1]])},
        readback_config={"s00": tuple(c for _, c, _ in back[1])},
    )


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_written_configuration_is_the_solved_one(name: str) -> None:
    paths = _solved(name)
    assert paths[0].joints_deg.shape == (41, 6) and len(paths[0].postures) == 41
    post = ROBOTS[name]
    prog = post.run(paths, post.params(), _ctx(name))
    assert len(prog.readback_config["s00"]) == 41 and all(
        c.text for c in prog.readback_config["s00"]
    )
    rep = _check(name, paths, prog)
    assert rep.passed, rep.failures
    checked = np.asarray(rep.series["seams"]["s00"]["joints_deg"])
    assert np.abs(checked - paths[0].joints_deg).max() < 0.01


def test_joints_on_a_notation_boundary_count_on_either_side() -> None:
    """The seam's middle pose has ABB axis 1 = 0° and axis 6 = 90° exactly (quadrant edges);
    the written pose, rounded, comes back a hair to one side: strictly read (no slack) its
    confdata selects nothing there, within the written pose's rounding it selects the solution."""
    name, post = "abb_irb6700_200_260", abb_rapid.plugin
    paths = _solved(name)
    assert paths[0].joints_deg[20, 0] == pytest.approx(0.0, abs=1e-9)
    prog = post.run(paths, post.params(), _ctx(name))
    strict = plugin.run(paths, [prog], ReachParams(model=name, config_boundary_deg=0.0), _ctx(name))
    assert {f.pose_index for f in strict.failures if f.what == "configuration"} & {19, 20, 21, 22}
    assert _check(name, paths, prog).passed


def test_a_flipped_wrist_in_the_program_is_caught() -> None:
    name, post = "fanuc_m900ia_260l", fanuc_ls.plugin
    paths = _solved(name)
    prog = post.run(paths, post.params(), _ctx(name))
    ((fname, text),) = prog.files.items()
    # P[11] (pose 10) written with the other wrist: same pose, J4/J6 turned by 180°
    bad = re.sub(r"(P\[11\]\{\r\n.*?CONFIG : ')N", r"\1F", text, count=1, flags=re.S)
    assert bad != text
    rep = _check(name, paths, _reread(post, prog, {fname: bad}))
    fails = [f for f in rep.failures if f.what == "configuration"]
    assert [(f.seam_id, f.pose_index) for f in fails] == [("s00", 10)]
    assert fails[0].value > 90.0 and fails[0].limit == 0.01


def test_another_turn_in_the_program_is_caught() -> None:
    name, post = "kuka_kr240_r2900_2", kuka_krl.plugin
    paths = _solved(name)
    prog = post.run(paths, post.params(), _ctx(name))
    dat = prog.files[f"{prog.name}.dat"]
    m = re.search(r"XP21=\{.*?,S (\d+),T (\d+)", dat)
    t_other = int(m.group(2)) ^ 32  # A6 on the other side of 0°: one turn away
    bad = dat.replace(m.group(0), m.group(0)[: -len(m.group(2))] + str(t_other))
    files = {**prog.files, f"{prog.name}.dat": bad}
    rep = _check(name, paths, _reread(post, prog, files))
    fails = [f for f in rep.failures if f.what == "configuration"]
    assert [f.pose_index for f in fails] == [20]
    # A6 ± 360° is within ±350° only on one side: another turn (value 360) or none (inf)
    assert fails[0].value == pytest.approx(360.0, abs=0.01) or np.isinf(fails[0].value)


def test_joints_that_moved_after_the_post_are_caught() -> None:
    name, post = "abb_irb6700_200_260", abb_rapid.plugin
    paths = _solved(name)
    prog = post.run(paths, post.params(), _ctx(name))
    moved = np.array(paths[0].joints_deg)
    moved[5:8, 0] += 0.05  # the checked solution is not what the program was written from
    from dataclasses import replace

    rep = _check(name, [replace(paths[0], joints_deg=moved)], prog)
    fails = [f for f in rep.failures if f.what == "configuration"]
    assert len(fails) == 1 and fails[0].pose_index in (5, 6, 7)
    assert fails[0].value == pytest.approx(0.05, abs=0.002)


def test_a_program_without_configuration_is_held() -> None:
    name = "fanuc_m900ia_260l"
    paths = _solved(name)
    prog = Program("P", "x", {}, readback={"s00": np.asarray(paths[0].poses)})
    rep = _check(name, paths, prog)
    assert [(f.what, f.pose_index) for f in rep.failures] == [("configuration", -1)]
    # ABB with configuration monitoring off: the confdata binds nothing
    name, post = "abb_irb6700_200_260", abb_rapid.plugin
    paths = _solved(name)
    ctx = _ctx(name)
    prog = post.run(paths, post.params(conf_off=True), ctx)
    assert "ConfL \\Off;" in prog.files[f"{prog.name}.mod"]
    assert any("monitoring off" in m.text for m in ctx.messages)
    rep = _check(name, paths, prog)
    assert {f.what for f in rep.failures} == {"configuration"}


def test_kuka_writes_status_and_turn_on_every_point() -> None:
    name, post = "kuka_kr240_r2900_2", kuka_krl.plugin
    path = _solved(name)[0]
    roles = ("approach", *path.roles[1:-1], "retract")
    from dataclasses import replace

    prog = post.run([replace(path, roles=roles)], post.params(), _ctx(name))
    decls = re.findall(r"DECL E6POS (XP\d+)=\{[^}]*\}", prog.files[f"{prog.name}.dat"])
    with_st = re.findall(r"DECL E6POS (XP\d+)=\{[^}]*,S \d+,T \d+,", prog.files[f"{prog.name}.dat"])
    assert decls == with_st and len(decls) == 41
    assert re.search(r"PTP XP1\r\n", prog.files[f"{prog.name}.src"])  # the PTP approach has S/T


def test_solve_without_a_cell_returns_the_paths() -> None:
    ctx = RunContext()
    paths = [_seam()]
    assert plugin.extras["solve"](paths, ReachParams(), ctx) == paths
    assert any("no cell" in m.text for m in ctx.messages)


def test_deprecated_fixed_configuration_options_are_refused() -> None:
    with pytest.raises(ValueError, match="config 'N U T, 0, 0, 0' is no longer used"):
        fanuc_ls.plugin.params(config="N U T, 0, 0, 0")
    with pytest.raises(ValueError, match="no longer used"):
        kuka_krl.plugin.params(status=2)
