"""The linear track as the extended axis: FANUC E1 in P[], KUKA E1 in E6POS, ABB eax_a.

Each post writes every pose's track reading; the clean-room parsers (not the posts' own
read-back) find it again beside the pose, and the post's read-back (what the reach check
verifies) gives the same. A coordinated track takes world-frame poses; an uncoordinated
one the poses in the frame the track carries.
"""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from gluekit_plugins.posts.abb_rapid import plugin as abb
from gluekit_plugins.posts.fanuc_ls import plugin as fanuc
from gluekit_plugins.posts.kuka_krl import plugin as kuka
from gluekit_testkit.parsers import check_ls_layout, parse_krl, parse_ls, parse_rapid

from gluekit.api import StageError, TrackSpec, bead_indices, cut_part

from ._check import assert_poses_equal

AXIS = np.array([0.6, 0.8, 0.0])  # the base moves along this world direction


def _track(coordinated: bool, external_axis: int = 1) -> TrackSpec:
    return TrackSpec(
        axis=AXIS,
        range_mm=(-200.0, 3000.0),
        max_speed_mm_s=1000.0,
        zero_mm=100.0,
        coordinated=coordinated,
        motion="stops",
        external_axis=external_axis,
    )


def _on_track(robot_paths, ctx, track: TrackSpec):
    """The paths at readings 250.5, 1300.25 and -150 mm, and the context with the track."""
    readings = (250.5, 1300.25, -150.0)
    paths = [
        replace(p, track_mm=np.full(len(p.s_mm), e))
        for p, e in zip(robot_paths, readings, strict=True)
    ]
    ctx.cell = SimpleNamespace(robot=SimpleNamespace(track=track))
    return paths, readings


def _written(paths, readings, track: TrackSpec) -> list[np.ndarray]:
    """Poses as the program must hold them: world, or carriage frame when uncoordinated."""
    if track.coordinated:
        return [np.asarray(p.poses) for p in paths]
    out = []
    for p, e in zip(paths, readings, strict=True):
        carriage_from_world = np.linalg.inv(track.world_from_carriage(np.array([e]))[0])
        out.append(np.einsum("ij,mjk->mik", carriage_from_world, p.poses))
    return out


def _check_readback(prog, paths, readings) -> None:
    for p, e in zip(paths, readings, strict=True):
        assert_poses_equal(prog.readback[p.key], p.poses, f"readback {p.key}")
        assert np.allclose(prog.readback_track[p.key], e, atol=5e-4)


@pytest.mark.parametrize("coordinated", [True, False])
def test_fanuc_writes_e1_in_every_position(robot_paths, ctx, coordinated) -> None:
    track = _track(coordinated)
    paths, readings = _on_track(robot_paths, ctx, track)
    prog = fanuc.run(paths, fanuc.params(), ctx)
    text = prog.files[f"{prog.name}.LS"]
    assert check_ls_layout(text) == []
    assert "\tE1=   250.500  mm\r\n};" in text  # the validator's layout: after R, own line
    lst = parse_ls(text)
    moves = [v for k, v in lst.statements if k in ("jmove", "lmove")]
    assert len(moves) == sum(len(p.s_mm) for p in paths)
    n = 0
    for p, e, want in zip(paths, readings, _written(paths, readings, track), strict=True):
        names = [str(i) for i in range(n + 1, n + len(p.s_mm) + 1)]
        n += len(p.s_mm)
        got = np.array([lst.positions[k] for k in names])
        assert_poses_equal(got, want, p.key)
        assert all(lst.external[k] == {"E1": pytest.approx(e, abs=5e-4)} for k in names)
    _check_readback(prog, paths, readings)


@pytest.mark.parametrize("coordinated", [True, False])
def test_kuka_writes_e1_in_every_e6pos(robot_paths, ctx, coordinated) -> None:
    track = _track(coordinated)
    paths, readings = _on_track(robot_paths, ctx, track)
    prog = kuka.run(paths, kuka.params(), ctx)
    lst = parse_krl(prog.files[f"{prog.name}.src"], prog.files[f"{prog.name}.dat"])
    n = 1
    for p, e, want in zip(paths, readings, _written(paths, readings, track), strict=True):
        names = [f"XP{i}" for i in range(n, n + len(p.s_mm))]
        n += len(p.s_mm)
        assert_poses_equal(np.array([lst.positions[k] for k in names]), want, p.key)
        for k in names:
            ext = lst.external[k]
            assert ext["E1"] == pytest.approx(e, abs=5e-4)
            assert [ext[f"E{i}"] for i in range(2, 7)] == [0.0] * 5
    _check_readback(prog, paths, readings)
    # the track's PTP speed (it moves between stretches in the PTPs) is set, before any move
    kinds = [k for k, _ in lst.statements]
    sets = [v for k, v in lst.statements if k == "assign" and v[0] == "$VEL_EXTAX[1]"]
    assert sets == [["$VEL_EXTAX[1]", "30"]]
    assert kinds.index("ptp") > next(i for i, (k, v) in enumerate(lst.statements) if v == sets[0])


@pytest.mark.parametrize(("coordinated", "axis"), [(True, 1), (False, 2)])
def test_abb_writes_the_track_in_the_robtargets_extjoint(
    robot_paths, ctx, coordinated, axis
) -> None:
    track = _track(coordinated, external_axis=axis)
    paths, readings = _on_track(robot_paths, ctx, track)
    prog = abb.run(paths, abb.params(), ctx)
    text = prog.files[f"{prog.name}.mod"]
    lst = parse_rapid(text)
    name = "eax_a" if axis == 1 else "eax_b"
    n = 1
    for p, e, want in zip(paths, readings, _written(paths, readings, track), strict=True):
        names = [f"p{i}" for i in range(n, n + len(p.s_mm))]
        n += len(p.s_mm)
        assert_poses_equal(np.array([lst.positions[k] for k in names]), want, p.key)
        assert all(lst.external[k] == {name: pytest.approx(e, abs=5e-4)} for k in names)
    _check_readback(prog, paths, readings)
    if axis != 1:
        return  # the outside checker once is enough (it is slow)
    rapidchecker = pytest.importorskip("rapidchecker.cli", reason="rapidchecker did not install")
    import warnings

    bead = bead_indices(paths[0])  # a short part: the checker takes ~0.1 s per robtarget
    short = cut_part(paths[0], int(bead[0]), int(bead[20]), 1)
    module = abb.run([replace(short, track_mm=np.full(len(short.s_mm), 250.5))], abb.params(), ctx)
    module = module.files
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        assert [str(e) for e in rapidchecker.check_file(next(iter(module.values())))] == []


def test_posts_refuse_a_track_cell_path_without_a_track_position(robot_paths, ctx) -> None:
    _on_track(robot_paths, ctx, _track(True))
    for post in (fanuc, kuka, abb):
        with pytest.raises(StageError, match="no track position was planned"):
            post.run(robot_paths, post.params(), ctx)
    out_of_travel = [replace(p, track_mm=np.full(len(p.s_mm), 3500.0)) for p in robot_paths]
    with pytest.raises(StageError, match="outside the travel"):
        fanuc.run(out_of_travel, fanuc.params(), ctx)


@pytest.mark.parametrize("post", ["fanuc", "kuka", "abb"])
def test_a_track_moving_with_the_arm_is_written_pose_by_pose(robot_paths, ctx, post) -> None:
    """Coordinated motion: the reading changes at every pose (a ramp along each seam); each
    post writes each pose's own reading beside it, world-frame poses, and the clean-room
    parser finds the ramp again pose for pose."""
    track = replace(_track(True), motion="continuous")
    ramps = [
        np.linspace(e, e + 400.0 * (k + 1), len(p.s_mm))
        for k, (p, e) in enumerate(zip(robot_paths, (250.5, 1300.25, -150.0), strict=True))
    ]
    paths = [replace(p, track_mm=r) for p, r in zip(robot_paths, ramps, strict=True)]
    ctx.cell = SimpleNamespace(robot=SimpleNamespace(track=track))
    plugin = {"fanuc": fanuc, "kuka": kuka, "abb": abb}[post]
    prog = plugin.run(paths, plugin.params(), ctx)
    if post == "fanuc":
        lst, name, axis = parse_ls(prog.files[f"{prog.name}.LS"]), "{}", "E1"
    elif post == "kuka":
        files = prog.files
        lst, name, axis = (
            parse_krl(files[f"{prog.name}.src"], files[f"{prog.name}.dat"]),
            "XP{}",
            "E1",
        )
    else:
        lst, name, axis = parse_rapid(prog.files[f"{prog.name}.mod"]), "p{}", "eax_a"
    n = 1
    for p, ramp in zip(paths, ramps, strict=True):
        here = [name.format(i) for i in range(n, n + len(p.s_mm))]
        n += len(p.s_mm)
        got = np.array([lst.external[k][axis] for k in here])
        np.testing.assert_allclose(got, ramp, atol=5e-4)
        assert_poses_equal(np.array([lst.positions[k] for k in here]), p.poses, p.key)
        assert np.ptp(got) > 300.0
    for p, ramp in zip(paths, ramps, strict=True):
        assert_poses_equal(prog.readback[p.key], p.poses, f"readback {p.key}")
        np.testing.assert_allclose(prog.readback_track[p.key], ramp, atol=5e-4)


def _module(prog) -> str:
    return prog.files[f"{prog.name}.mod"]


@pytest.mark.parametrize("motion", ["stops", "continuous"])
def test_abb_moves_carry_the_tracks_top_speed_as_v_leax(robot_paths, ctx, motion) -> None:
    """Every move of a track cell's module — the MoveJ between stretches, where the track
    travels from one stretch's reading to the next, and the linear moves along which it
    moves with the arm — names a speeddata whose v_leax (linear external axes, mm/s) is the
    track's top speed: the controller slows the move rather than drive the track faster.
    Without a track, the predefined speeds' 5000 mm/s stays."""
    track = replace(_track(True), motion=motion, max_speed_mm_s=750.0)
    ramps = [
        np.linspace(e, e + (300.0 if motion == "continuous" else 0.0), len(p.s_mm))
        for p, e in zip(robot_paths, (250.5, 1300.25, -150.0), strict=True)
    ]
    paths = [replace(p, track_mm=r) for p, r in zip(robot_paths, ramps, strict=True)]
    ctx.cell = SimpleNamespace(robot=SimpleNamespace(track=track))
    lst = parse_rapid(_module(abb.run(paths, abb.params(), ctx)))
    speeds = {k: [float(v) for v in f[2].split(",")] for k, f in lst.pos_frames.items()}
    used = [v[1] for k, v in lst.statements if k in ("movej", "movel", "triggl")]
    assert len(used) == sum(len(p.s_mm) for p in paths)
    assert {speeds[name][2] for name in used} == {750.0}
    assert speeds[next(v[1] for k, v in lst.statements if k == "movej")][0] == 500.0
    ctx.cell = None
    plain = parse_rapid(_module(abb.run(robot_paths, abb.params(), ctx)))
    plain_speeds = [f[2] for n, f in plain.pos_frames.items() if plain.attrs[n] == "speeddata"]
    assert plain_speeds and {float(v.split(",")[2]) for v in plain_speeds} == {5000.0}
    assert all(v[1] == "v500" for k, v in plain.statements if k == "movej")
    ctx.cell = SimpleNamespace(robot=SimpleNamespace(track=track))
    with pytest.raises(StageError, match="predefined speeddata"):
        abb.run(paths, abb.params(air_speed="vMine"), ctx)
