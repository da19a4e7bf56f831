"""Registration: a moved after-scan is brought back by ICP; another panel, or a residual
over the recipe's limit, stops the inspection with one clear line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.inspect.bead_profile import BeadProfileParams, run
from gluekit_plugins.loaders import ply
from gluekit_plugins.sim import PanelSpec, StringerSpec, simulate_panel

from gluekit.api import Cloud, InspectionJob, RunContext, StageError, apply_transform
from gluekit.geometry.transforms import make_transform, rotation_about
from gluekit.inspection.cli import main
from gluekit.inspection.inputs import plan_curves, planned, read_plan
from gluekit.inspection.run import inspect_scan

from ._inspect_pair import Pair, copy_plan, load, write_scan


def _job(pair: Pair, after: np.ndarray) -> InspectionJob:
    plan, _ = read_plan(pair.plan)
    area, volume = planned(plan)
    before = ply.run(pair.before, ply.plugin.params(), RunContext())
    return InspectionJob(Cloud(after), tuple(plan_curves(plan)), before, area, volume)


def _moved(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points moved by 0.3° and 1.2 mm about their centre; the move (4 × 4)."""
    c = points.mean(axis=0)
    rot = rotation_about(np.array([0.2, 1.0, 0.4]), np.deg2rad(0.3))
    move = make_transform(rot, c - rot @ c + np.array([1.2, -0.5, 0.3]))
    return apply_transform(move, points), move


def test_a_moved_after_scan_is_refined_onto_the_plan(pair: Pair, inspected: dict) -> None:
    after = ply.run(pair.after, ply.plugin.params(), RunContext()).points
    moved, move = _moved(after)
    got = run(_job(pair, moved), BeadProfileParams(), RunContext(scan_path=pair.after))
    reg = got.registration
    assert reg.moved and reg.reference == "before" and reg.rms_mm < 0.05
    probe = after[:: max(1, len(after) // 500)]
    back = apply_transform(reg.plan_from_after, apply_transform(move, probe))
    assert np.abs(back - probe).max() < 0.05  # mm: the move undone
    before = {(d["kind"], round(d["s0_mm"])) for s in inspected["seams"] for d in s["defects"]}
    for seam in got.seams:
        for d in seam.defects:
            near = [b for b in before if b[0] == d.kind and abs(b[1] - d.s0_mm) <= 2.0]
            assert near, (d.kind, d.s0_mm, before)


def test_an_unmoved_after_scan_is_not_moved(inspected: dict) -> None:
    reg = inspected["registration"]
    assert not reg["moved"] and reg["overlap"] > 0.9 and reg["limit_mm"] == 0.1
    assert np.allclose(reg["plan_from_after"], np.eye(4))


def test_an_after_scan_of_another_panel_is_refused(pair: Pair, tmp_path: Path) -> None:
    t_stringer = StringerSpec(profile="t", bow_mm=-1.0).model_dump()
    spec = PanelSpec.model_validate({**pair_spec_dict(), "stringers": [t_stringer], "seal": {}})
    other = write_scan(tmp_path / "other-after.ply", simulate_panel(spec, sealed=True).points)
    plan = copy_plan(pair, tmp_path)
    assert main([str(other), "--plan", str(plan)]) == 1
    result = load(plan.parent / "inspection.json")
    assert result["status"] == "failed" and len(result["reasons"]) == 1
    why = result["reasons"][0]
    assert str(other) in why and "another panel" in why and "\n" not in why
    assert result["programs"] == [] and result["seams"] == []


def test_a_residual_over_the_limit_fails_the_inspection(pair: Pair, tmp_path: Path) -> None:
    plan = copy_plan(pair, tmp_path)
    result = inspect_scan(pair.after, plan, overrides=["inspect.registration_limit_mm=0.005"])
    assert result["status"] == "failed"
    assert "exceeds the limit 0.005 mm" in result["reasons"][0]


def test_without_a_before_scan_the_faces_are_the_reference(pair: Pair) -> None:
    params = BeadProfileParams(bare_surface="faces")
    after = ply.run(pair.after, ply.plugin.params(), RunContext()).points
    got = run(_job(pair, after), params, RunContext())
    assert got.registration.reference == "faces" and not got.registration.moved
    assert got.registration.rms_mm < 0.05
    moved, _ = _moved(after)
    with pytest.raises(StageError, match="plan's fitted faces"):
        run(_job(pair, moved), params, RunContext(scan_path=pair.after))


def pair_spec_dict() -> dict:
    from ._inspect_pair import pair_spec

    return pair_spec().model_dump(mode="json")
