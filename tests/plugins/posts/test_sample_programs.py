"""The sample panels with each sample cell, end to end through the orchestrator.

What the programs say is what the check verified: the configuration each
pose is written with — read by the clean-room parsers and the makers' rules
re-implemented in ``gluekit_testkit.parsers.configs`` — selects exactly one of the arm's
inverse-kinematics solutions of the written pose, and that one is the joint
solution the reach check chose before the post and checked after it (within
0.01°). The flow command parses back to F = π r² V / 1000 (scaled by the cell)
at the programmed speed; marked copies stay valid; every RAPID module passes
``rapidchecker``.
"""

from __future__ import annotations

import multiprocessing
import re
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from gluekit_plugins.checks._kin import Arm
from gluekit_plugins.checks.robots import get_model
from gluekit_testkit.parsers import check_ls_layout, parse_krl, parse_ls, parse_rapid
from gluekit_testkit.parsers.configs import SELECTS

from gluekit.registry import get_registry

from ._samples import seam_targets

POSTS = ["fanuc_ls", "kuka_krl", "abb_rapid"]
REASON = "held - check reach failed at 4 place(s): unreachable; joint_limit"
pytestmark = pytest.mark.slow


def _listings(post: str, texts: dict[str, str], main: str) -> dict:
    if post == "fanuc_ls":
        return {n[:-3]: parse_ls(t) for n, t in texts.items() if n.endswith(".LS")}
    if post == "kuka_krl":
        return {main: parse_krl(texts[f"{main}.src"], texts[f"{main}.dat"])}
    return {main: parse_rapid(texts[f"{main}.mod"])}


def _arm(cell) -> Arm:
    flange_from_tcp = np.asarray(cell.calibration["flange_from_tcp"], dtype=float)
    return Arm(get_model(cell.robot.model), flange_from_tcp, np.asarray(cell.robot.world_from_base))


def _only_seam_quality_holds(result: dict) -> bool:
    """Released, or held only by the recipe's per-seam acceptance or its design (a design
    seam not found: ``nominal seam …``), not by a check."""
    if result["status"] == "released":
        return True
    seam_faults = ("seam ", "nominal seam ")
    return result["status"] == "held" and all(r.startswith(seam_faults) for r in result["reasons"])


@pytest.mark.parametrize("post", POSTS)
def test_every_sample_passes_the_check_with_the_solved_configuration(post, sample_runs) -> None:
    for run in sample_runs(post):
        assert _only_seam_quality_holds(run.result), (run.scan_id, run.result["reasons"])
        assert all(c["passed"] for c in run.result["checks"]), run.scan_id
        stages = [s["stage"] for s in run.result["stages"]]
        assert (
            stages.index("solve[0]:reach") < stages.index("post") < stages.index("check[0]:reach")
        )
        noise = [m for m in run.result["messages"] if m["level"] != "info"]
        assert all(m["stage"] in ("acceptance", "nominal") for m in noise), (run.scan_id, noise)
        for path in run.state.paths_robot:
            assert path.joints_deg is not None and len(path.postures) == len(path.roles)


@pytest.mark.parametrize("post", POSTS)
def test_written_configuration_gives_the_checked_joints(post, sample_runs) -> None:
    """Every pose of every sample program: the configuration as written selects the joints
    the check solved (before the post) and evaluated (after it), within 0.01°."""
    for run in sample_runs(post):
        arm, main = _arm(run.cell), run.state.programs[0].name
        seams = seam_targets(post, _listings(post, run.program_texts(), main), main)
        series = run.state.checks[0].series["seams"]
        assert len(seams) == len(run.state.paths_robot)
        worst = 0.0
        for path, written in zip(run.state.paths_robot, seams, strict=True):
            checked = np.asarray(series[path.seam_id]["joints_deg"])
            assert len(written) == len(path.roles) == len(checked)
            for i, (pose, text) in enumerate(written):
                cands = arm.candidates(arm.targets(pose[None])[0])
                q, signs = arm.spec.controller_from_urdf(cands), arm.config(cands)
                picked = [
                    k
                    for k in range(len(q))
                    if SELECTS[post](text, list(q[k]), signs[k, 0] > 0, signs[k, 1] > 0)
                ]
                assert len(picked) == 1, (run.scan_id, path.seam_id, i, text, len(picked))
                got = q[picked[0]]
                err = max(np.abs(got - path.joints_deg[i]).max(), np.abs(got - checked[i]).max())
                worst = max(worst, float(err))
        assert worst <= 0.01, (run.scan_id, worst)


def _flow_fanuc(lst, prm) -> list[tuple[float, float, float]]:
    """Per seam: (command volts at the bead speed, that speed mm/s, command volts after)."""
    seams: list[dict] = []
    for kind, vals in lst.statements:
        if kind == "comment" and vals[0].startswith("!SEAM"):
            seams.append({"volts": [], "speed": None})
        elif kind == "ao_set":
            assert int(vals[0]) == prm["flow_ao"]
            seams[-1]["volts"].append(int(vals[1]) / prm["ao_counts_per_v"])
        elif kind == "lmove" and seams[-1]["speed"] is None:
            seams[-1]["speed"] = float(vals[1].removesuffix("mm/sec"))
    return [(s["volts"][0], s["speed"], s["volts"][-1]) for s in seams]


def _flow_kuka(lst, prm) -> list[tuple[float, float, float]]:
    seams: list[dict] = []
    for kind, vals in lst.statements:
        if kind == "anout_on":
            sig, k, var, sign, c = vals
            assert var == "$VEL_ACT" and lst.signals[sig] == f"$ANOUT[{prm['flow_anout']}]"
            seams.append({"k": float(k), "c": float(c) * (1 if sign == "+" else -1)})
        elif kind == "assign" and vals[0] == "$VEL.CP" and "speed" not in seams[-1]:
            seams[-1]["speed"] = float(vals[1]) * 1000.0
        elif kind == "anout_off":
            seams[-1]["off"] = True
    full = prm["anout_full_scale_v"]
    return [
        (
            (s["k"] * s["speed"] / 1000.0 + s["c"]) * full,
            s["speed"],
            s["c"] * full if s["off"] else None,
        )
        for s in seams
    ]


def _flow_abb(lst, prm) -> list[tuple[float, float, float]]:
    seams: list[dict] = []
    for kind, vals in lst.statements:
        if kind == "triggspeed":
            data, _dist, *rest = vals
            start = rest[0] == "\\Start"
            _lag, ao, scale = rest[1:] if start else rest
            assert ao == prm["flow_ao"] and data == ("flowOn" if start else "flowOff")
            if start:
                seams.append({"scale": float(scale)})
            else:
                seams[-1]["after"] = float(scale)
        elif kind in ("movel", "triggl") and "speed" not in seams[-1]:
            seams[-1]["speed"] = float(vals[1].removeprefix("vBead"))
    return [(s["scale"] * s["speed"], s["speed"], s["after"] * s["speed"]) for s in seams]


FLOW = {"fanuc_ls": _flow_fanuc, "kuka_krl": _flow_kuka, "abb_rapid": _flow_abb}


@pytest.mark.parametrize("post", POSTS)
def test_flow_command_parses_back_to_the_bead_flow(post, sample_runs) -> None:
    """Flow command at the programmed speed = offset + scale · π r² V / 1000, zero after."""
    for run in sample_runs(post):
        prm = run.cell.post.params.model_dump()
        main = run.state.programs[0].name
        (lst,) = _listings(post, run.program_texts(), main).values()
        flows = FLOW[post](lst, prm)
        assert len(flows) == len(run.state.paths_robot)
        offset = prm.get("flow_offset_v", 0.0)  # ABB: in the signal's configuration
        tol = 0.5 / prm["ao_counts_per_v"] if post == "fanuc_ls" else 1e-4
        for path, (volts, speed, after) in zip(run.state.paths_robot, flows, strict=True):
            bead = np.array([r == "bead" for r in path.roles])
            assert speed == pytest.approx(float(np.median(path.speed_mm_s[bead])))
            flow_ml_s = np.pi * path.bead_radius_mm**2 * speed / 1000.0  # the seed's Eq. 1
            assert flow_ml_s == pytest.approx(float(np.max(path.flow_ml_s)), rel=1e-9)
            assert volts == pytest.approx(offset + prm["flow_volts_per_ml_s"] * flow_ml_s, abs=tol)
            assert after == pytest.approx(offset, abs=tol)


@pytest.mark.parametrize("post", POSTS)
def test_marked_programs_stay_valid(post, sample_runs) -> None:
    """Not-for-production copies: first comment says so, same poses and configurations."""
    plugin = get_registry().get("post", post)
    mark = plugin.extras["mark_not_for_production"]
    released = [r for r in sample_runs(post) if r.result["status"] == "released"]
    assert released, "no released sample to mark"
    for run in released[:2]:
        texts, main = run.program_texts(), run.state.programs[0].name
        marked = mark(texts, REASON)
        assert mark(marked, REASON) == marked
        for name, text in marked.items():
            assert _mark_text(post, text).startswith(
                "NOT FOR PRODUCTION: held - check reach failed at 4 place(s): unreachable, joint"
            ), name
            assert text.count("\r\n") == text.count("\n") and text.isascii()
            if post == "fanuc_ls":
                assert check_ls_layout(text) == []
                assert 'COMMENT\t\t= "NOT FOR PROD";' in text
        before = seam_targets(post, _listings(post, texts, main), main)
        after = seam_targets(post, _listings(post, marked, main), main)
        assert [[c for _, c in s] for s in after] == [[c for _, c in s] for s in before]
        for s0, s1 in zip(before, after, strict=True):
            np.testing.assert_array_equal([p for p, _ in s0], [p for p, _ in s1])
        _read_back(post, marked, main)


def _mark_text(post: str, text: str) -> str:
    """The text of the comment lines where the language takes the mark (``posts._marks``)."""
    lines = text.split("\r\n")
    if post == "fanuc_ls":
        at, pattern = lines.index("/MN") + 1, r"^ *\d+:  !(.*) ;$"
    elif post == "kuka_krl":
        at = next(i for i, ln in enumerate(lines) if re.match(r"(DEF|DEFDAT) ", ln)) + 1
        pattern = r"^; (.*)$"
    else:
        at, pattern = 1, r"^  ! (.*)$"
    found = []
    for line in lines[at:]:
        m = re.match(pattern, line)
        if m is None or (found and "SEAM" in m.group(1)):
            break
        found.append(m.group(1))
    return " ".join(found)


def _read_back(post: str, files: dict[str, str], main: str) -> None:
    """The post's own read-back still finds every seam in a marked copy."""
    if post == "fanuc_ls":
        from gluekit_plugins.posts.fanuc_ls import read_back

        seams = read_back(files, main)
    elif post == "kuka_krl":
        from gluekit_plugins.posts.kuka_krl import read_back

        seams = read_back(files[f"{main}.src"], files[f"{main}.dat"])
    else:
        from gluekit_plugins.posts.abb_rapid import read_back

        seams = read_back(files[f"{main}.mod"])
    assert seams and all(cfg.text for poses in seams.values() for _, cfg, _ in poses)


def _rapid_errors(text: str) -> list[str]:
    """rapidchecker's findings on one module (run in a worker process)."""
    import warnings

    from rapidchecker.cli import check_file

    with warnings.catch_warnings():  # 0.1.5 calls pyparsing names deprecated in pyparsing 3.3
        warnings.simplefilter("ignore", DeprecationWarning)
        return [str(e) for e in check_file(text)]


def test_rapidchecker_accepts_every_sample_module(sample_runs) -> None:
    """The outside RAPID checker (PyPI ``rapidchecker``) on every sample module and a marked one.

    It needs ~0.1 s per robtarget declaration, so the modules are checked in two processes.
    """
    pytest.importorskip("rapidchecker.cli", reason="rapidchecker did not install")
    mark = get_registry().get("post", "abb_rapid").extras["mark_not_for_production"]
    modules = {
        f"{r.scan_id}/{n}": t
        for r in sample_runs("abb_rapid")
        for n, t in r.program_texts().items()
    }
    first = next(iter(modules))
    modules[f"{first} (marked)"] = mark({first: modules[first]}, REASON)[first]
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        found = dict(zip(modules, pool.map(_rapid_errors, modules.values()), strict=True))
    assert len(found) == 6 and found == {name: [] for name in modules}
