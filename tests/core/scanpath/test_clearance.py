"""Scanner-to-panel clearance of a scan program against closed-form geometry.

On a flat design the lowest point of the housing box (front face at the optical origin,
half-width w along the stripe) of a pass tilted by t, aimed ``a`` above the skin from
stand-off s, is ``a + s cos t - w |sin t|`` above the skin; over the design it must clear
the keep-out layer ``keep_out_mm`` more.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial import cKDTree

from gluekit.cli import main as gluekit_main
from gluekit.scanpath_clear import (
    KEEP_OUT_MARGIN_MM,
    body_samples,
    clearance_reasons,
    pass_clearances,
)
from gluekit.scanpath_model import ScannerBlock, ScanPathFile
from gluekit.scanpath_plan import pass_poses, plan_lanes
from gluekit.types import NominalLayout, NominalSeam

REPO = Path(__file__).resolve().parents[3]
RECIPE = REPO / "recipes" / "z-stringer.yaml"
FANUC = REPO / "recipes" / "cells" / "fanuc-m900ia.yaml"


def _flat_design(ys: tuple[float, ...] = (-300.0, -150.0, 0.0, 150.0, 300.0)) -> NominalLayout:
    x = np.linspace(0.0, 300.0, 31)
    seams = [
        NominalSeam(f"s{i}", np.c_[x, np.full_like(x, y), np.zeros_like(x)])
        for i, y in enumerate(ys)
    ]
    return NominalLayout("flat", tuple(seams))


def _lowest(block: ScannerBlock, tilt_deg: float) -> float:
    t = math.radians(tilt_deg)
    half = block.body_mm[1][1]  # symmetric stripe-wise half-width
    return block.aim_height_mm + block.stand_off_mm * math.cos(t) - half * abs(math.sin(t))


def _passes(
    layout: NominalLayout, block: ScannerBlock
) -> list[tuple[str, float, np.ndarray, tuple]]:
    out = []
    for lane in plan_lanes(layout, block):
        for tilt in block.tilt_deg:
            roles = tuple(lane.roles)
            out.append(
                (f"{lane.seams[0]}@{tilt:+g}", tilt, pass_poses(lane, tilt, 1, block), roles)
            )
    return out


def test_body_samples_cover_the_box_surface() -> None:
    box = ((-50.0, 50.0), (-70.0, 70.0), (-130.0, 0.0))
    pts = body_samples(box)
    lo, hi = np.array([b[0] for b in box]), np.array([b[1] for b in box])
    assert np.all(pts >= lo - 1e-9) and np.all(pts <= hi + 1e-9)
    assert np.all(np.any(np.isclose(pts, lo) | np.isclose(pts, hi), axis=1))  # surface only
    corners = np.array(np.meshgrid(*box, indexing="ij")).reshape(3, -1).T
    assert all(np.any(np.all(np.isclose(pts, c), axis=1)) for c in corners)
    # every point of each face within half a grid step (10 mm) of a sample
    face = np.c_[
        np.random.default_rng(0).uniform(-50, 50, 200),
        np.full(200, 70.0),
        np.random.default_rng(1).uniform(-130, 0, 200),
    ]
    assert cKDTree(pts).query(face)[0].max() <= 0.5 * np.sqrt(2) * 10.0 + 1e-9


@pytest.mark.parametrize("keep_out", [0.0, 50.0])
def test_clearance_over_the_design_is_the_closed_form(keep_out: float) -> None:
    layout = _flat_design()
    block = ScannerBlock(flange_from_scanner=np.eye(4).tolist(), keep_out_mm=keep_out)
    passes = _passes(layout, block)
    found = pass_clearances([(p, t, poses) for p, t, poses, _ in passes], layout, block)
    for c in found:
        if c.pass_id.startswith("s2@"):  # the middle seam: the body stays over the design
            expect = _lowest(block, c.tilt_deg) - keep_out
            assert float(c.per_pose_mm.min()) == pytest.approx(expect, abs=0.01), c.pass_id
            assert c.too_close == ()
    assert clearance_reasons(found, {p: r for p, _, _, r in passes}, block) == []


def test_a_steep_tilt_brings_the_body_onto_the_panel_and_is_named() -> None:
    layout = _flat_design()
    block = ScannerBlock(flange_from_scanner=np.eye(4).tolist(), tilt_deg=(-30.0, 70.0))
    assert _lowest(block, 70.0) - block.keep_out_mm < block.clearance_mm  # -54.5 mm: inside
    assert _lowest(block, -30.0) - block.keep_out_mm >= block.clearance_mm  # 54.9 mm: clear
    passes = _passes(layout, block)
    found = pass_clearances([(p, t, poses) for p, t, poses, _ in passes], layout, block)
    close = {c.pass_id for c in found if c.too_close}
    assert close == {p for p, t, _, _ in passes if t == 70.0}
    middle = next(c for c in found if c.pass_id == "s2@+70")
    bead = [
        i for i, r in enumerate(passes[[p for p, *_ in passes].index("s2@+70")][3]) if r == "bead"
    ]
    assert set(bead) <= set(middle.too_close)
    assert float(middle.per_pose_mm.min()) == pytest.approx(_lowest(block, 70.0) - 50.0, abs=0.01)
    reasons = clearance_reasons(found, {p: r for p, _, _, r in passes}, block)
    assert len(reasons) == 5 and all("(tilt +70°)" in r for r in reasons)
    assert any(r.startswith("scanner clearance: pass s2@+70 (tilt +70°): ") for r in reasons)


def test_off_the_design_only_the_skin_counts() -> None:
    """A lone seam: its keep-out band is KEEP_OUT_MARGIN_MM wide; a pass tilted 30° has its
    body 75+ mm to the side, over bare skin, so only the skin height counts there."""
    layout = _flat_design((0.0,))
    block = ScannerBlock(flange_from_scanner=np.eye(4).tolist(), keep_out_mm=400.0)
    passes = _passes(layout, block)
    found = pass_clearances([(p, t, poses) for p, t, poses, _ in passes], layout, block)
    lateral = block.stand_off_mm * math.sin(math.radians(30.0)) - block.body_mm[1][1] * math.cos(
        math.radians(30.0)
    )
    assert lateral < KEEP_OUT_MARGIN_MM  # part of the body is over the band: keep-out counts
    assert all(c.too_close for c in found)
    block = ScannerBlock(
        flange_from_scanner=np.eye(4).tolist(),
        keep_out_mm=400.0,
        body_mm=((-50, 50), (-30, 30), (-130, 0)),
    )
    found = pass_clearances([(p, t, poses) for p, t, poses, _ in passes], layout, block)
    assert all(not c.too_close for c in found)  # a narrow body stays beside the band
    for c in found:
        assert float(c.per_pose_mm.min()) == pytest.approx(_lowest(block, c.tilt_deg), abs=0.01)


def _cell(tmp_path: Path, **scanner: object) -> Path:
    data = yaml.safe_load(FANUC.read_text(encoding="utf-8"))
    for key, value in data["calibration"].items():
        data["calibration"][key] = str((FANUC.parent / value).resolve())
    data["scanner"].update(scanner)
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def test_sample_program_records_its_clearance_and_a_tall_fixture_holds_it(tmp_path: Path) -> None:
    """The z-flat design with the sample cell: passes tilted towards the other stringer
    keep the closed form's 54.9 mm over the keep-out layer, those tilted off the panel
    104.9 mm over the skin; a 120 mm keep-out holds the inward passes, naming them."""
    out = tmp_path / "ok"
    assert gluekit_main(["scanpath", str(RECIPE), "--cell", str(FANUC), "-o", str(out)]) == 0
    sp = ScanPathFile.read(out / "scanpath.json")
    block = ScannerBlock(flange_from_scanner=np.eye(4).tolist())
    low = _lowest(block, 30.0)
    assert sp.clearance is not None and sp.clearance.passed
    assert sorted(set(sp.clearance.per_pass_min_mm.values())) == pytest.approx(
        [low - 50.0, low], abs=0.01
    )
    tall = _cell(tmp_path, keep_out_mm=120.0)
    out = tmp_path / "tall"
    assert gluekit_main(["scanpath", str(RECIPE), "--cell", str(tall), "-o", str(out)]) == 1
    sp = ScanPathFile.read(out / "scanpath.json")
    inward = {p for p, v in sp.clearance.per_pass_min_mm.items() if v < 0}
    assert len(inward) == 4 and set(sp.clearance.too_close) == inward
    assert sp.status == "held" and not sp.clearance.passed
    held = [r for r in sp.reasons if r.startswith("scanner clearance: pass ")]
    assert sorted(r.split()[3] for r in held) == sorted(inward)
    (entry,) = sp.programs
    assert not entry.released
    assert "NOT FOR PRODUCTION" in (out / entry.path).read_text(encoding="utf-8")
