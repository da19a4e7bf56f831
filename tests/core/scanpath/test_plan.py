"""Scan passes against known geometry: the simulator's own scanner poses and design normals."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.sim import PanelSpec
from gluekit_plugins.sim.geometry import PanelShape
from gluekit_plugins.sim.nominal import design_spec, nominal_seams, panel_from_part
from gluekit_plugins.sim.scanner import pass_rays
from gluekit_plugins.sim.spec import ScannerSpec, SkinSpec, StringerSpec
from scipy.spatial import cKDTree

from gluekit.geometry.transforms import apply_transform
from gluekit.scanpath_model import ScannerBlock
from gluekit.scanpath_plan import MERGE_MM, pass_poses, plan_lanes
from gluekit.types import NominalLayout, NominalSeam

BLOCK = ScannerBlock(flange_from_scanner=np.eye(4).tolist())


def _design(spec: PanelSpec) -> NominalLayout:
    """The spec's design seams in the part frame, as ``gluekit simulate`` writes them."""
    part_from_panel = np.linalg.inv(panel_from_part(spec))
    seams = [
        NominalSeam(c.id, apply_transform(part_from_panel, c.points)) for c in nominal_seams(spec)
    ]
    return NominalLayout("design", tuple(seams))


def _flat(n: int = 2) -> PanelSpec:
    return PanelSpec(skin=SkinSpec(length_mm=200.0), stringers=(StringerSpec(),) * n)


def test_every_seam_gets_one_centred_pass_per_tilt_with_run_in_and_out() -> None:
    layout = _design(_flat())
    lanes = plan_lanes(layout, BLOCK)
    assert sorted(s for lane in lanes for s in lane.seams) == sorted(s.id for s in layout.seams)
    for lane in lanes:
        (seam,) = [s for s in layout.seams if s.id in lane.seams]
        assert lane.cross_mm == ((0.0, 0.0),)
        assert lane.roles[0] == "lead_in" and lane.roles[-1] == "lead_out"
        x = lane.points[:, 0]
        assert x[0] == pytest.approx(seam.points[0, 0] - BLOCK.overlap_mm)
        assert x[-1] == pytest.approx(seam.points[-1, 0] + BLOCK.overlap_mm)
        np.testing.assert_allclose(
            lane.points[:, 1:], np.broadcast_to(seam.points[0, 1:], (len(x), 2)), atol=1e-9
        )


@pytest.mark.parametrize("tilt", [-30.0, 30.0, 12.5])
@pytest.mark.parametrize("direction", [1, -1])
def test_poses_put_the_scanner_where_the_simulator_does(tilt: float, direction: int) -> None:
    """Scanner origin and view axis equal ``sim.scanner.pass_rays`` aimed at the seam."""
    spec = _flat(1)
    layout = _design(spec)
    lane = plan_lanes(layout, BLOCK)[0]
    poses = pass_poses(lane, tilt, direction, BLOCK)
    panel = np.einsum("ij,mjk->mik", panel_from_part(spec), poses)
    origins = panel[:, :3, 3] - BLOCK.stand_off_mm * panel[:, :3, 2]
    shape = PanelShape(design_spec(spec))
    sc = ScannerSpec(standoff_mm=BLOCK.stand_off_mm, aim_height_mm=BLOCK.aim_height_mm)
    y = float(panel[0, 1, 3])
    sim_o, _, view, travel = pass_rays(shape, panel[:, 0, 3], y, np.radians(tilt), sc)
    np.testing.assert_allclose(origins, sim_o, atol=1e-6)
    np.testing.assert_allclose(panel[:, :3, 2], view, atol=1e-9)
    np.testing.assert_allclose(panel[:, :3, 0], travel, atol=1e-9)  # same way both ways
    assert np.all(np.diff(panel[:, 0, 3]) * direction > 0)  # it travels that way


def test_seams_of_a_thin_web_share_a_pass_and_others_do_not() -> None:
    x = np.array([[0.0, 0, 0], [300.0, 0, 0]])
    seams = [
        NominalSeam("a", x + np.array([0, 0, 0])),
        NominalSeam("b", x + np.array([0, MERGE_MM - 1.0, 0])),
        NominalSeam("c", x + np.array([0, 30.0, 0])),
        NominalSeam("d", x + np.array([400.0, 30.0, 0])),  # end to end with c: one line
    ]
    lanes = plan_lanes(NominalLayout("f", tuple(seams)), BLOCK)
    assert sorted(tuple(sorted(lane.seams)) for lane in lanes) == [("a", "b"), ("c", "d")]
    ab = next(lane for lane in lanes if "a" in lane.seams)
    np.testing.assert_allclose(ab.points[:, 1], (MERGE_MM - 1.0) / 2, atol=1e-9)
    assert sorted(ab.cross_mm) == [(-2.0, -2.0), (2.0, 2.0)]


def test_fitted_skin_normals_on_a_curved_design_are_within_one_and_a_half_degrees() -> None:
    spec = PanelSpec(
        skin=SkinSpec(shape="cylinder", hoop_radius_mm=800.0, length_mm=300.0),
        stringers=(StringerSpec(),) * 4,
    )
    layout = _design(spec)
    shape = PanelShape(design_spec(spec))
    xs, ys = np.meshgrid(np.linspace(-170, 170, 69), np.linspace(-400, 400, 801))
    surf, nrm = shape.surface(xs.ravel(), ys.ravel())
    tree = cKDTree(surf)
    worst = 0.0
    for lane in plan_lanes(layout, BLOCK):
        panel = apply_transform(panel_from_part(spec), lane.points)
        _, i = tree.query(panel)
        cos = np.clip(np.sum(lane.normals * nrm[i], axis=1), -1, 1)
        worst = max(worst, float(np.degrees(np.arccos(cos)).max()))
    assert worst < 1.5  # a plane alone is 2.4° off at the outer seams (R 800 mm)


def test_normals_in_the_design_file_are_used() -> None:
    x = np.array([[0.0, 0, 0], [300.0, 0, 0]])
    tilted = np.array([0.0, np.sin(0.3), np.cos(0.3)])
    seam = NominalSeam(
        "a", x, skin_normals=np.tile(tilted, (2, 1)), wall_normals=np.tile([0, 1.0, 0], (2, 1))
    )
    (lane,) = plan_lanes(NominalLayout("f", (seam,)), BLOCK)
    np.testing.assert_allclose(
        lane.normals, np.broadcast_to(tilted, lane.normals.shape), atol=1e-12
    )


def test_an_overlap_that_leaves_no_stripe_is_refused() -> None:
    block = BLOCK.model_copy(update={"overlap_mm": 60.0})
    with pytest.raises(ValueError, match="overlap_mm 60"):
        plan_lanes(_design(_flat(1)), block)
