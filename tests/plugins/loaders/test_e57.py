"""The ``e57`` loader: merged scans with their poses, same points as the PLY."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.loaders import e57, ply
from gluekit_plugins.sim import PanelSpec, ScannerSpec, simulate_panel
from gluekit_plugins.sim.writers import e57_pose, write_outputs

from gluekit.api import InputError, RunContext, apply_transform, invert_transform


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> tuple:
    out = tmp_path_factory.mktemp("e57sim")
    spec = PanelSpec.example(profile="t", skin="double", stringers=2, length_mm=100)
    spec = spec.model_copy(update={"scanner": ScannerSpec(line_pitch_mm=1.0, point_pitch_mm=0.5)})
    scan = simulate_panel(spec, seed=6)
    write_outputs(scan, out, ("ply", "e57"))
    return scan, out / f"{scan.spec.name}.ply", out / f"{scan.spec.name}.e57"


def _load(path: Path, **kw: object):
    return e57.run(path, e57.E57Params(**kw), RunContext())


def test_e57_and_ply_load_the_same_points(sim: tuple) -> None:
    scan, ply_path, e57_path = sim
    ref = ply.run(ply_path, ply.plugin.params(), RunContext())
    cloud = _load(e57_path)
    assert cloud.frame == "scan"
    assert len(cloud) == len(ref) == len(scan.points)
    assert np.abs(cloud.points - ref.points).max() < 1e-3
    assert np.abs(cloud.points - scan.points).max() < 2e-4  # float64 points, pose ~1e-7 rel
    assert np.allclose(cloud.intensity, scan.intensity)


def test_each_scan_pose_is_applied(sim: tuple) -> None:
    scan, _, e57_path = sim
    raw = _load(e57_path, apply_pose=False)
    assert np.abs(raw.points - scan.points).max() > 10.0
    first = scan.pass_index == 0
    local = apply_transform(invert_transform(e57_pose(0)), scan.points[first])
    assert np.allclose(raw.points[: first.sum()], local, atol=1e-6)


def test_invalid_points_are_dropped(tmp_path: Path) -> None:
    import pye57

    rng = np.random.default_rng(2)
    xyz = rng.uniform(-3, 3, (500, 3))
    state = (rng.random(500) < 0.1).astype(np.int8)
    path = tmp_path / "inv.e57"
    f = pye57.E57(str(path), mode="w")
    data = {f"cartesian{a}": xyz[:, k] for k, a in enumerate("XYZ")}
    f.write_scan_raw({**data, "cartesianInvalidState": state}, translation=np.array([1.0, 2, 3]))
    f.close()
    cloud = _load(path)
    assert len(cloud) == int((state == 0).sum()) < 500
    assert np.allclose(cloud.points, (xyz[state == 0] + [1.0, 2.0, 3.0]) * 1000.0, atol=1e-6)
    assert cloud.intensity is None


def test_spherical_coordinates() -> None:
    # pye57 cannot write spherical-only scans, so test the conversion directly
    r, az, el = np.array([2.0, 1.0]), np.array([0.0, np.pi / 2]), np.array([0.0, np.pi / 6])
    xyz = e57._xyz({"sphericalRange": r, "sphericalAzimuth": az, "sphericalElevation": el})
    assert np.allclose(xyz, [[2.0, 0.0, 0.0], [0.0, np.cos(np.pi / 6), 0.5]])


@pytest.mark.parametrize("kind", ["garbage", "missing", "truncated"])
def test_unreadable_input_is_an_input_error(tmp_path: Path, sim: tuple, kind: str) -> None:
    path = tmp_path / "bad.e57"
    if kind == "garbage":
        path.write_bytes(b"not an e57 file" * 100)
    elif kind == "truncated":
        path.write_bytes(sim[2].read_bytes()[:5000])
    with pytest.raises(InputError, match=r"bad\.e57"):
        _load(path)


def test_plugin_declaration() -> None:
    assert e57.plugin.suffixes == (".e57",) and not e57.plugin.reads_dirs
    e57.plugin.params(**e57.plugin.example)
