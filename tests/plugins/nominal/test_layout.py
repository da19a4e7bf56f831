"""nominal.layout on synthetic found seams: placement, matching, coverage, verdict."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.nominal.layout import NominalParams, plugin

from gluekit.api import NominalReport, RunContext, apply_transform, rotation_angle_deg
from gluekit.registry import get_registry
from tests.plugins.nominal._synth import (
    Deform,
    Design,
    found_curves,
    layout,
    random_rigid,
    write_csv,
)

# Uneven centres and profiles: no rigid motion maps this design onto itself.
ASYM = Design(
    centres=(-320.0, -160.0, 10.0, 150.0, 330.0),
    offsets=((3.0, 24.0), (12.0, 12.0), (3.0, 24.0), (20.0, 20.0), (6.0, 30.0)),
    length_mm=900.0,
    hoop_radius_mm=2500.0,
)
EVEN = Design(centres=(-300.0, -150.0, 0.0, 150.0, 300.0), offsets=((10.0, 10.0),) * 5)


def _params(tmp_path: Path, design: Design, normals: bool = True, **kw: object) -> NominalParams:
    path = write_csv(tmp_path / "design.csv", layout(design, normals, step_mm=2.0))
    return NominalParams.model_validate({"seams": str(path), **kw})


def _placement_file(tmp_path: Path, tracker_from_part: np.ndarray) -> str:
    path = tmp_path / "fixture.yaml"
    doc = {
        "gluekit": 1,
        "kind": "tracker_from_part",
        "tracker_from_part": tracker_from_part.tolist(),
    }
    path.write_text(json.dumps(doc))
    return str(path)


def _run(params: NominalParams, curves: list, ctx: RunContext | None = None) -> NominalReport:
    return plugin.run(curves, params, ctx or RunContext())


def _by_id(report: NominalReport) -> dict:
    return {s.id: s for s in report.seams}


def test_plugin_is_registered_as_its_own_kind() -> None:
    assert get_registry().get("nominal", "layout") is plugin


def test_given_placement_reports_the_known_displacement(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    tracker_from_part = random_rigid(rng)
    flat = Design(ASYM.centres, ASYM.offsets, ASYM.length_mm)
    deform = Deform(bow_mm=(3.0,), shift_mm=(0.0, 2.0))  # s00 bowed 3 mm, s01 moved 2 mm
    curves, truth = found_curves(flat, deform, tracker_from_part)
    params = _params(tmp_path, flat, tracker_from_part=_placement_file(tmp_path, tracker_from_part))
    report = _run(params, curves)
    assert report.registration == "given" and not report.reasons
    assert np.allclose(report.tracker_from_part, tracker_from_part, atol=1e-9)
    assert report.assignment == truth
    seams = _by_id(report)
    for sid in ("s01-right", "s01-left"):
        assert seams[sid].deviation_mean_mm == pytest.approx(2.0, abs=1e-6)
        assert seams[sid].deviation_max_mm == pytest.approx(2.0, abs=1e-6)
    bowed = seams["s00-left"]
    assert bowed.deviation_max_mm == pytest.approx(3.0, abs=1e-3)
    assert bowed.deviation_mean_mm == pytest.approx(3.0 * 2.0 / math.pi, abs=5e-3)
    expect = 3.0 * np.sin(np.pi * bowed.s_mm / flat.length_mm)
    assert np.abs(bowed.deviation_along_mm - expect).max() < 2e-3
    assert np.diff(bowed.s_mm).max() <= 5.0 + 1e-9
    assert seams["s02-left"].deviation_max_mm < 1e-6
    assert all(s.coverage == pytest.approx(1.0, abs=1e-9) for s in report.seams)
    nominal = {s.id: s for s in params.layout.seams}
    at_start = apply_transform(tracker_from_part, nominal["s03-right"].points[:1])
    assert np.allclose(seams["s03-right"].points[0], at_start[0], atol=1e-9)


@pytest.mark.parametrize("normals", [True, False])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_auto_placement_names_every_seam_in_a_random_frame(
    tmp_path: Path, seed: int, normals: bool
) -> None:
    rng = np.random.default_rng(seed)
    tracker_from_part = random_rigid(rng)  # any rotation, up to 3 m away
    bows = tuple(rng.uniform(-5.0, 5.0, len(ASYM.centres)))
    deform = Deform(bow_mm=bows, shift_mm=(0.0, 0.0, 4.0), sag_mm=5.0, twist_mm=1.5)
    curves, truth = found_curves(ASYM, deform, tracker_from_part)
    report = _run(_params(tmp_path, ASYM, normals), curves)
    assert report.registration == "auto" and not report.reasons, report.reasons
    assert report.assignment == truth
    assert report.missing == () and report.unexpected == ()
    # a rigid fit to a deformed panel: close to the true placement, not equal
    rel = np.linalg.inv(tracker_from_part) @ report.tracker_from_part  # part → part
    assert rotation_angle_deg(tracker_from_part, report.tracker_from_part) < 0.5
    assert np.linalg.norm(apply_transform(rel, [[450.0, 0.0, 0.0]])[0] - [450.0, 0, 0]) < 5.0
    assert 0.5 < report.registration_rms_mm < 5.0


@pytest.mark.parametrize("normals", [True, False])
def test_auto_placement_with_a_missing_and_an_extra_stringer(tmp_path: Path, normals: bool) -> None:
    rng = np.random.default_rng(11)
    params = _params(tmp_path, ASYM, normals)
    deform = Deform(bow_mm=(2.0, -4.0, 5.0, -1.0, 3.0), sag_mm=-4.0, drop=("s02-right", "s02-left"))
    curves, truth = found_curves(ASYM, deform, random_rigid(rng))
    report = _run(params, curves)
    assert report.assignment == truth
    assert report.missing == ("s02-right", "s02-left")
    assert report.reasons == (
        "nominal seam s02-right missing: coverage 0.00 < 0.98",
        "nominal seam s02-left missing: coverage 0.00 < 0.98",
    )
    assert {e.id for e in report.expected} == {"s02-right", "s02-left"}
    extra = Deform(bow_mm=(2.0, -4.0), extra_centres=(520.0,))
    curves, truth = found_curves(ASYM, extra, random_rigid(rng))
    ctx = RunContext()
    report = _run(params, curves, ctx)
    named = {f: t for f, t in truth.items() if not t.startswith("x")}
    assert report.assignment == named and not report.reasons
    assert set(report.unexpected) == set(truth) - set(named)
    assert sum("matches no nominal seam" in m.text for m in ctx.messages) == 2


def test_unexpected_hold_and_max_deviation_hold_the_scan(tmp_path: Path) -> None:
    tracker_from_part = random_rigid(np.random.default_rng(5))
    deform = Deform(bow_mm=(0.0, 3.0), extra_centres=(520.0,))
    curves, truth = found_curves(ASYM, deform, tracker_from_part)
    params = _params(tmp_path, ASYM, unexpected="hold", max_deviation_mm=2.5)
    report = _run(params, curves)
    extra = sorted(f for f, t in truth.items() if t.startswith("x"))
    assert sorted(report.unexpected) == extra
    assert {f"found seam {f} matches no nominal seam (unexpected: hold)" for f in extra} <= set(
        report.reasons
    )
    deviating = [r for r in report.reasons if "deviates" in r]
    assert len(deviating) == 2 and all(
        "s01-" in r and "> max_deviation_mm 2.50" in r for r in deviating
    )


def test_evenly_spaced_stringers_with_the_end_one_missing_are_refused(tmp_path: Path) -> None:
    tracker_from_part = random_rigid(np.random.default_rng(3))
    deform = Deform(bow_mm=(1.0, -2.0, 1.5, 2.0), sag_mm=2.0, drop=("s04-right", "s04-left"))
    curves, _ = found_curves(EVEN, deform, tracker_from_part)
    report = _run(_params(tmp_path, EVEN, normals=False), curves)
    assert report.tracker_from_part is None and report.assignment == {}
    (reason,) = report.reasons
    assert reason.startswith("auto placement ambiguous: ") and "tracker_from_part" in reason
    assert report.missing == () and all(math.isnan(s.coverage) for s in report.seams)
    # the fixture's placement settles it: exactly the end stringer is missing
    given = _params(
        tmp_path,
        EVEN,
        normals=False,
        tracker_from_part=_placement_file(tmp_path, tracker_from_part),
    )
    assert _run(given, curves).missing == ("s04-right", "s04-left")


def test_a_design_symmetric_under_a_turn_is_refused_even_with_normals(tmp_path: Path) -> None:
    curves, _ = found_curves(
        EVEN, Deform(bow_mm=(1.0, -1.0)), random_rigid(np.random.default_rng(4))
    )
    report = _run(_params(tmp_path, EVEN), curves)
    (reason,) = report.reasons
    assert "the design is symmetric: turned 180° about the skin normal" in reason


def test_a_half_found_seam_is_half_covered_and_expected(tmp_path: Path) -> None:
    tracker_from_part = random_rigid(np.random.default_rng(9))
    half = ASYM.length_mm / 2.0
    deform = Deform(bow_mm=(1.0, 2.0), keep={"s01-left": (0.0, half)})
    curves, _ = found_curves(ASYM, deform, tracker_from_part)
    for given in (False, True):
        extra = {"tracker_from_part": _placement_file(tmp_path, tracker_from_part)} if given else {}
        report = _run(_params(tmp_path, ASYM, **extra), curves)
        seam = _by_id(report)["s01-left"]
        assert seam.coverage == pytest.approx(0.5, abs=0.01)
        assert report.missing == ("s01-left",)
        assert report.reasons[0].startswith("nominal seam s01-left missing: coverage 0.50 < 0.98")
        (exp,) = report.expected
        assert exp.id == "s01-left" and np.allclose(
            exp.uncovered_s_mm, [[half, seam.length_mm]], atol=3.0
        )
        assert np.isnan(seam.deviation_along_mm[-1]) and np.isfinite(seam.deviation_along_mm[0])
        assert np.diff(exp.s_mm).max() <= 1.0 + 1e-9 and exp.wall_normals is not None
        nominal = {s.id: s for s in _params(tmp_path, ASYM).layout.seams}["s01-left"]
        placed = apply_transform(report.tracker_from_part, nominal.points[-1:])
        assert np.linalg.norm(exp.points[-1] - placed[0]) < (1e-6 if given else 5.0)


def test_nothing_found_makes_every_seam_missing(tmp_path: Path) -> None:
    report = _run(_params(tmp_path, ASYM), [])
    ids = [s.id for s in ASYM_LAYOUT.seams]
    assert report.missing == tuple(ids) and all(s.coverage == 0.0 for s in report.seams)
    assert report.reasons[0] == "auto placement impossible: no seams were found"
    assert len(report.reasons) == 1 + len(ids)
    fixture = _placement_file(tmp_path, np.eye(4))
    given = _run(_params(tmp_path, ASYM, tracker_from_part=fixture), [])
    assert given.missing == tuple(ids) and len(given.reasons) == len(ids)
    assert given.expected and all(e.uncovered_s_mm.shape == (1, 2) for e in given.expected)


ASYM_LAYOUT = layout(ASYM)


def test_symmetry_extra_tells_which_designs_auto_cannot_name(tmp_path: Path) -> None:
    symmetry = plugin.extras["symmetry"]
    assert "the design is symmetric" in symmetry(_params(tmp_path, EVEN))
    assert "the design is symmetric" in symmetry(_params(tmp_path, EVEN, normals=False))
    assert symmetry(_params(tmp_path, ASYM)) == ""


def test_a_seam_two_design_seams_fit_alike_is_left_unnamed(tmp_path: Path) -> None:
    # s01: a web standing on the skin, its two seams 3 mm apart; only one found, bowed
    design = Design(ASYM.centres, ((3.0, 24.0), (1.5, 1.5), *ASYM.offsets[2:]), 900.0)
    deform = Deform(bow_mm=(0.0, 3.0), drop=("s01-left",))  # bowed onto the other seam
    curves, truth = found_curves(design, deform, random_rigid(np.random.default_rng(2)))
    fid = next(f for f, t in truth.items() if t == "s01-right")
    report = _run(_params(tmp_path, design, normals=False), curves)
    assert fid not in report.assignment and fid in report.unexpected
    (doubt,) = [r for r in report.reasons if r.startswith(f"found seam {fid} ")]
    assert "not assigned" in doubt and "wall normals in the nominal file would tell" in doubt
    named = _run(_params(tmp_path, design), curves)  # the normals tell the two sides apart
    assert named.assignment[fid] == "s01-right"
    assert not [r for r in named.reasons if "not assigned" in r]


# Evenly spaced Z-like stringers without a heel: the web on the right, the foot's edge
# on the left, both 10 mm from the centre. Positions and normals map onto themselves
# turned 180° about the skin normal; the seam kinds do not (a web onto a step).
Z_EVEN = Design(EVEN.centres, EVEN.offsets, kinds=("web", "step"))
Z_DEFORM = Deform(bow_mm=(3.0, -2.0, 4.0, -5.0, 1.0), shift_mm=(0.0, 3.0), sag_mm=4.0, twist_mm=1.0)
symmetry = plugin.extras["symmetry"]


def _kinds_params(tmp_path: Path, design: Design, kinds: bool, **kw: object) -> NominalParams:
    lay = layout(design, True, step_mm=2.0, kinds=kinds)
    path = write_csv(tmp_path / f"design-{kinds}.csv", lay)
    return NominalParams.model_validate({"seams": str(path), **kw})


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_seam_kinds_place_a_layout_positions_leave_symmetric(tmp_path: Path, seed: int) -> None:
    tracker_from_part = random_rigid(np.random.default_rng(seed))
    curves, truth = found_curves(Z_EVEN, Z_DEFORM, tracker_from_part)
    without = _kinds_params(tmp_path, Z_EVEN, kinds=False)
    (reason,) = _run(without, curves).reasons
    assert "the design is symmetric" in reason and "kind column" in reason
    assert "the design is symmetric" in symmetry(without)
    with_kinds = _kinds_params(tmp_path, Z_EVEN, kinds=True)
    assert symmetry(with_kinds) == ""
    report = _run(with_kinds, curves)
    assert not report.reasons, report.reasons
    assert report.assignment == truth
    assert rotation_angle_deg(tracker_from_part, report.tracker_from_part) < 0.5
    # two webs the extractor took for steps: the other three still tell the turn apart
    some = replace(Z_DEFORM, as_step=("s00-right", "s03-right"))
    curves, truth = found_curves(Z_EVEN, some, tracker_from_part)
    report = _run(with_kinds, curves)
    assert not report.reasons and report.assignment == truth


def test_webs_all_called_steps_leave_the_turn_open_and_are_refused(tmp_path: Path) -> None:
    webs = tuple(f"s{i:02d}-right" for i in range(5))
    deform = replace(Z_DEFORM, as_step=webs)
    curves, _ = found_curves(Z_EVEN, deform, random_rigid(np.random.default_rng(24)))
    report = _run(_kinds_params(tmp_path, Z_EVEN, kinds=True), curves)
    assert report.tracker_from_part is None and report.assignment == {}
    (reason,) = report.reasons
    assert reason.startswith("auto placement ambiguous: ") and "turned 180°" in reason
    assert "give tracker_from_part (the fixture's placement" in reason


def test_a_layout_symmetric_in_kinds_too_is_refused_with_what_settles_it(tmp_path: Path) -> None:
    t_even = Design(EVEN.centres, EVEN.offsets, kinds=("step", "step"))  # T-like: feet both sides
    tracker_from_part = random_rigid(np.random.default_rng(25))
    curves, truth = found_curves(t_even, Z_DEFORM, tracker_from_part)
    params = _kinds_params(tmp_path, t_even, kinds=True)
    assert "the design is symmetric" in symmetry(params)
    report = _run(params, curves)
    (reason,) = report.reasons
    assert "the design is symmetric: turned 180° about the skin normal" in reason
    assert "no scan can tell them apart: give tracker_from_part (the fixture's placement" in reason
    assert "kind column" not in reason  # the file has kinds: they do not help here
    fixture = _placement_file(tmp_path, tracker_from_part)
    given = _kinds_params(tmp_path, t_even, kinds=True, tracker_from_part=fixture)
    assert _run(given, curves).assignment == truth


def test_an_extra_stringer_like_the_designed_one_is_refused(tmp_path: Path) -> None:
    # one designed stringer, two built alike, their webs not found: either step is the
    # designed one (a shift of one pitch), so naming one would be a guess
    one = Design((0.0,), ((10.0, 25.0),), kinds=("web", "step"))
    deform = Deform(bow_mm=(2.0,), extra_centres=(160.0,), drop=("s00-right", "x00-right"))
    curves, _ = found_curves(one, deform, random_rigid(np.random.default_rng(26)))
    report = _run(_kinds_params(tmp_path, one, kinds=True), curves)
    assert report.tracker_from_part is None and report.assignment == {}
    (reason,) = report.reasons
    assert reason.startswith("auto placement ambiguous: ") and "give tracker_from_part" in reason
