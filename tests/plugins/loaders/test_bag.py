"""The ``bag`` loader: ROS 1 / ROS 2 bags, field layouts, topics, time window, TF."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.loaders import bag, ply
from gluekit_plugins.sim import OutputSpec, PanelSpec, ScannerSpec, simulate_panel
from gluekit_plugins.sim.rosbag_io import CloudLayout, make_pointcloud2, write_bag
from gluekit_plugins.sim.writers import bag_clouds, write_bag_file, write_outputs

from gluekit.api import InputError, RunContext, apply_transform


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> tuple:
    out = tmp_path_factory.mktemp("bagsim")
    spec = PanelSpec.example(profile="hat", skin="cylinder", stringers=2, length_mm=100)
    spec = spec.model_copy(
        update={
            "scanner": ScannerSpec(line_pitch_mm=1.0, point_pitch_mm=0.5),
            "outputs": OutputSpec(lines_per_message=20),
        }
    )
    scan = simulate_panel(spec, seed=4)
    write_outputs(scan, out, ("ply", "bag1", "bag2"))
    sqlite = out / "sqlite.bag2"
    clouds = bag_clouds(scan, 20)
    write_bag(sqlite, clouds, 2, storage="sqlite3")
    return scan, out, sqlite


def _load(path: Path, **kw: object):
    return bag.run(path, bag.BagParams(**kw), RunContext())


def test_ply_and_bags_load_the_same_points(sim: tuple) -> None:
    scan, out, sqlite = sim
    ref = ply.run(out / f"{scan.spec.name}.ply", ply.plugin.params(), RunContext())
    assert np.allclose(ref.points, scan.points, atol=1e-3)
    for path in (out / f"{scan.spec.name}.bag", out / f"{scan.spec.name}.bag2", sqlite):
        cloud = _load(path)
        assert cloud.frame == "scan"
        assert len(cloud) == len(scan.points)
        # float32 metres in the bag vs float32 mm in the PLY: both round to < 0.3 µm
        assert np.abs(cloud.points - ref.points).max() < 1e-3, path
        assert np.allclose(cloud.intensity, scan.intensity, atol=1e-6)


def test_extras_declare_suffixes_and_folders() -> None:
    assert bag.plugin.suffixes == (".bag",) and bag.plugin.reads_dirs
    assert bag.plugin.kind == "loader"
    bag.plugin.params(**bag.plugin.example)


LAYOUTS = {
    "float64": CloudLayout(xyz_dtype="f8"),
    "extra-fields": CloudLayout(extra={"intensity": "f4", "ring": "u2", "t": "f8"}),
    "padding": CloudLayout(pad_bytes=7),
    "big-endian": CloudLayout(
        xyz_dtype="f8", bigendian=True, extra={"intensity": "f4", "ring": "u2"}
    ),
    "reordered": CloudLayout(
        extra={"intensity": "f4", "ring": "u2"}, field_order=("ring", "z", "intensity", "y", "x")
    ),
}


@pytest.mark.parametrize("version", [1, 2])
@pytest.mark.parametrize("name", list(LAYOUTS))
def test_field_layouts(tmp_path: Path, name: str, version: int) -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform(-2000, 2000, (1000, 3))
    extra = {
        "intensity": rng.random(1000),
        "ring": rng.integers(0, 64, 1000),
        "t": rng.random(1000),
    }
    layout = LAYOUTS[name]
    path = write_bag(
        tmp_path / ("b.bag" if version == 1 else "b2"),
        [
            (10, pts[:600], {k: v[:600] for k, v in extra.items()}),
            (20, pts[600:], {k: v[600:] for k, v in extra.items()}),
        ],
        version,
        layout=layout,
    )
    cloud = _load(path)
    tol = 1e-9 if layout.xyz_dtype == "f8" else 2e-4  # float32 metres: ~0.1 µm at 2 m
    assert np.abs(cloud.points - pts).max() < tol
    assert np.allclose(cloud.intensity, extra["intensity"], atol=1e-6)
    if "ring" in layout.extra:
        assert np.array_equal(cloud.extra["ring"], extra["ring"])
    if "t" in layout.extra:
        assert np.array_equal(cloud.extra["t"], extra["t"])


def _write_raw(path: Path, msgs: list[tuple[str, object]]) -> Path:
    """Write prebuilt ROS 2 messages [(topic, msg)] to an mcap bag."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns: dict[str, object] = {}
        for k, (topic, msg) in enumerate(msgs):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msg.__msgtype__, typestore=ts)
            w.write(conns[topic], 1000 + k, ts.serialize_cdr(msg, msg.__msgtype__))
    return path


def _pc2(points: np.ndarray, layout: CloudLayout | None = None):
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    extra = {"intensity": np.ones(len(points))}
    return make_pointcloud2(ts, points, extra, layout or CloudLayout(), 0, "tracker", False)


def test_organised_cloud_with_row_padding_and_nans(tmp_path: Path) -> None:
    import dataclasses

    rng = np.random.default_rng(1)
    pts = rng.uniform(-500, 500, (2, 50, 3))
    pts[1, 3] = np.nan
    msg = _pc2(pts.reshape(-1, 3))
    step = msg.point_step
    rows = msg.data.reshape(2, 50 * step)
    padded = np.concatenate([rows, np.full((2, 12), 0xAB, np.uint8)], axis=1).ravel()
    msg = dataclasses.replace(
        msg, height=2, width=50, row_step=50 * step + 12, data=padded, is_dense=False
    )
    cloud = _load(_write_raw(tmp_path / "org", [("/cloud", msg)]))
    want = pts.reshape(-1, 3)
    want = want[np.all(np.isfinite(want), axis=1)]
    assert len(cloud) == 99
    assert np.abs(cloud.points - want).max() < 1e-4


def test_two_topics_need_a_choice(tmp_path: Path) -> None:
    a, b = np.zeros((5, 3)), np.ones((7, 3))
    path = _write_raw(tmp_path / "two", [("/left/points", _pc2(a)), ("/right/points", _pc2(b))])
    with pytest.raises(InputError, match=r"/left/points.*/right/points"):
        _load(path)
    assert len(_load(path, topic="/right/points")) == 7
    with pytest.raises(InputError, match="no PointCloud2 topic '/nope'"):
        _load(path, topic="/nope")


def test_no_pointcloud2_topic(tmp_path: Path) -> None:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    s = ts.types["std_msgs/msg/String"](data="hi")
    path = _write_raw(tmp_path / "none", [("/chatter", s)])
    with pytest.raises(InputError, match=r"no sensor_msgs/PointCloud2 topic.*/chatter"):
        _load(path)


def test_time_window(sim: tuple) -> None:
    scan, out, _ = sim
    clouds = bag_clouds(scan, 20)
    t0 = clouds[0][0]
    start_s, end_s = 0.3, 1.5
    want = sum(len(p) for t, p, _ in clouds if t0 + start_s * 1e9 <= t < t0 + end_s * 1e9)
    assert 0 < want < len(scan.points)
    for path in (out / f"{scan.spec.name}.bag", out / f"{scan.spec.name}.bag2"):
        assert len(_load(path, start_s=start_s, end_s=end_s)) == want
    with pytest.raises(InputError, match="no PointCloud2 message"):
        _load(out / f"{scan.spec.name}.bag", start_s=1e4)


def test_target_frame_through_tf_static(sim: tuple) -> None:
    scan, out, _ = sim
    rft = np.array(scan.truth["robot_from_tracker"])
    want = apply_transform(rft, scan.points)
    for path in (out / f"{scan.spec.name}.bag", out / f"{scan.spec.name}.bag2"):
        cloud = _load(path, target_frame="robot")
        assert np.abs(cloud.points - want).max() < 2e-3
        assert np.allclose(_load(path, target_frame="tracker").points, scan.points, atol=1e-3)
        with pytest.raises(InputError, match=r"known frames: \['robot', 'tracker'\]"):
            _load(path, target_frame="flange")


def test_units_mm(tmp_path: Path, sim: tuple) -> None:
    scan = sim[0]
    path = write_bag_file(tmp_path / "mm.bag", scan, 1)
    assert np.allclose(_load(path, units="mm").points * 1000.0, _load(path).points)


@pytest.mark.parametrize("kind", ["garbage-file", "missing", "folder-without-metadata"])
def test_unreadable_input_is_an_input_error(tmp_path: Path, kind: str) -> None:
    if kind == "garbage-file":
        path = tmp_path / "x.bag"
        path.write_bytes(b"#ROSBAG V2.0\n" + bytes(range(256)) * 10)
    elif kind == "missing":
        path = tmp_path / "nothing.bag"
    else:
        path = tmp_path / "folder"
        path.mkdir()
    with pytest.raises(InputError, match=str(path.name)):
        _load(path)


def test_file_inside_a_ros2_bag_folder(sim: tuple) -> None:
    scan, out, _ = sim
    inner = next((out / f"{scan.spec.name}.bag2").glob("*.mcap"))
    assert len(_load(inner)) == len(scan.points)


def test_dynamic_tf_uses_the_latest_transform_before_each_message(tmp_path: Path) -> None:
    from gluekit_plugins.sim.rosbag_io import make_tf_message
    from rosbags.typesys import Stores, get_typestore

    from gluekit.api import make_transform

    ts = get_typestore(Stores.ROS2_HUMBLE)
    pts = np.array([[1000.0, 0.0, 0.0], [0.0, 500.0, 250.0]])
    first = make_transform(None, [100.0, 0.0, 0.0])
    second = make_transform(np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]), [0.0, 0.0, 50.0])
    msgs = [
        ("/tf", make_tf_message(ts, {("world", "tracker"): first}, 1_000, False)),
        (
            "/cloud",
            make_pointcloud2(
                ts, pts, {"intensity": np.ones(2)}, CloudLayout(), 2_000, "tracker", False
            ),
        ),
        ("/tf", make_tf_message(ts, {("world", "tracker"): second}, 3_000, False)),
        (
            "/cloud",
            make_pointcloud2(
                ts, pts, {"intensity": np.ones(2)}, CloudLayout(), 4_000, "tracker", False
            ),
        ),
    ]
    cloud = _load(_write_raw(tmp_path / "tf", msgs), target_frame="world")
    want = np.concatenate([apply_transform(first, pts), apply_transform(second, pts)])
    assert np.allclose(cloud.points, want, atol=1e-3)
