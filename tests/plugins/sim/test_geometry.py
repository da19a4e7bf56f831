"""Panel geometry: profiles, seam kinds and truth corners lying on the mesh."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
from gluekit_plugins.sim import PanelSpec, SkinSpec, StringerSpec
from gluekit_plugins.sim.geometry import build_panel, outline_of
from gluekit_plugins.sim.profiles import PROFILES
from gluekit_plugins.sim.scanner import make_scene


def _outline(profile: str, **kw: float) -> object:
    return outline_of(StringerSpec(profile=profile, **kw))  # type: ignore[arg-type]


@pytest.mark.parametrize("profile", PROFILES)
def test_default_profiles_have_a_step_on_each_side(profile: str) -> None:
    o = _outline(profile, thickness_mm=2.5)
    for side in ("left", "right"):
        height, kind = o.end_wall(side)
        assert kind == "step"
        assert height == pytest.approx(2.5)
    assert o.vw[0, 0] > 0 > o.vw[-1, 0]
    assert o.vw[0, 1] == 0 and o.vw[-1, 1] == 0
    assert o.concave().sum() >= 1


@pytest.mark.parametrize(
    ("profile", "kw", "kinds"),
    [
        ("z", {"heel_mm": 0.0}, {"left": ("step", 2.0), "right": ("web", 26.0)}),
        ("l", {"heel_mm": 0.0}, {"left": ("step", 2.0), "right": ("web", 28.0)}),
        ("hat", {"foot_width_mm": 0.0}, {"left": ("web", 28.0), "right": ("web", 28.0)}),
        ("l", {"heel_mm": 0.0, "mirror": True}, {"left": ("web", 28.0), "right": ("step", 2.0)}),
    ],
)
def test_web_seam_variants(profile: str, kw: dict, kinds: dict) -> None:
    o = _outline(profile, **kw)
    for side, (kind, height) in kinds.items():
        assert o.end_wall(side) == (pytest.approx(height), kind)


def test_z_internal_corners() -> None:
    o = _outline("z")
    labels = [lab for lab, c in zip(o.labels, o.concave(), strict=True) if c]
    assert labels == ["foot-web", "web-top", "heel-web"]


def _spec(profile: str, shape: str) -> PanelSpec:
    strs = (
        StringerSpec(profile=profile, bow_mm=2.0),  # type: ignore[arg-type]
        StringerSpec(profile=profile, bow_mm=-1.5, heel_mm=0.0, foot_width_mm=0.0)  # type: ignore[arg-type]
        if profile in ("l", "hat")
        else StringerSpec(profile=profile, mirror=True),  # type: ignore[arg-type]
    )
    skin = SkinSpec(shape=shape, length_mm=200, sag_mm=2.0, twist_rad=0.01, hoop_radius_mm=1500)  # type: ignore[arg-type]
    return PanelSpec(skin=skin, stringers=strs)


@pytest.mark.parametrize(
    ("profile", "shape"),
    [("z", "flat"), ("hat", "cylinder"), ("t", "double"), ("l", "double"), ("j", "cylinder")],
)
def test_truth_corners_lie_on_the_mesh(profile: str, shape: str) -> None:
    _, mesh = build_panel(_spec(profile, shape))
    scene = make_scene(mesh.vertices, mesh.triangles)
    corners = mesh.seams + mesh.internal
    assert len(mesh.seams) == 4
    for c in corners:
        d = scene.compute_distance(o3d.core.Tensor(c.points.astype(np.float32))).numpy()
        assert d.max() < 1e-3, c.id
        # mid-segment points of the polyline also lie on the mesh (edges, not just vertices)
        mid = 0.5 * (c.points[1:] + c.points[:-1])
        d = scene.compute_distance(o3d.core.Tensor(mid.astype(np.float32))).numpy()
        assert d.max() < 2e-3, c.id
        step = np.linalg.norm(np.diff(c.points, axis=0), axis=1)
        assert step.max() <= 1.0
        assert np.ptp(c.points[:, 0]) > 190


def test_seam_ids_kinds_and_bow() -> None:
    spec = _spec("l", "flat").model_copy(update={"skin": SkinSpec(length_mm=200)})
    shape, mesh = build_panel(spec)
    ids = [c.id for c in mesh.seams]
    assert ids == ["s00-right-step", "s00-left-step", "s01-right-web", "s01-left-step"]
    left = next(c for c in mesh.seams if c.id == "s00-left-step")
    mid = left.points[len(left.points) // 2]
    # flat skin: lateral position = centre + foot edge + bow (2 mm at mid-length)
    o = shape.outlines[0]
    bow = 2.0 * np.cos(np.pi * mid[0] / 200.0)
    assert bow > 1.99
    assert mid[1] == pytest.approx(shape.centres[0] + o.vw[0, 0] + bow, abs=1e-6)
    assert left.points[0][1] == pytest.approx(shape.centres[0] + o.vw[0, 0], abs=1e-6)
    web = next(c for c in mesh.seams if c.kind == "web")
    assert web.wall_height_mm >= 10


def test_cylinder_skin_follows_the_hoop_radius() -> None:
    spec = PanelSpec(skin=SkinSpec(shape="cylinder", hoop_radius_mm=1800, length_mm=100))
    _, mesh = build_panel(spec)
    skin = mesh.vertices[: len(mesh.vertices) // 2]  # the skin grid comes first, > half
    skin = skin[np.abs(skin[:, 2]) < 5]
    r = np.hypot(skin[:, 1], skin[:, 2] + 1800)
    assert np.allclose(r, 1800, atol=1e-6)


@pytest.mark.parametrize("profile", ["z", "t"])
def test_fillets_round_the_sealed_corners_but_truth_stays_sharp(profile: str) -> None:
    r = 0.6
    plain = PanelSpec(skin=SkinSpec(length_mm=60), stringers=(StringerSpec(profile=profile),))  # type: ignore[arg-type]
    filleted = plain.model_copy(
        update={"stringers": (StringerSpec(profile=profile, fillet_radius_mm=r),)}  # type: ignore[arg-type]
    )
    _, m0 = build_panel(plain)
    _, m1 = build_panel(filleted)
    assert [c.id for c in m1.internal] == [c.id for c in m0.internal]
    scene = make_scene(m1.vertices, m1.triangles)
    for a, b in zip(m0.seams, m1.seams, strict=True):
        assert np.allclose(a.points, b.points)  # truth: the faces' intersection
        # a ray down the corner's bisector meets the arc r (sqrt(2) - 1) before the corner
        bis = np.array([0.0, 1.0 if b.side == "left" else -1.0, 1.0]) / np.sqrt(2)
        inner = b.points[1:-1]  # rays at the panel's very ends graze the mesh boundary
        rays = np.hstack([inner + 5.0 * bis, np.broadcast_to(-bis, inner.shape)])
        t = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
        assert np.allclose(5.0 - t, r * (np.sqrt(2) - 1), atol=5e-3), b.id


def test_too_large_fillet_is_refused() -> None:
    with pytest.raises(ValueError, match="fillet radius"):
        _outline("t", thickness_mm=2.0, fillet_radius_mm=1.9)
