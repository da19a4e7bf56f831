"""Fault injection: every kind of bad input fails its own scan, clearly, and the batch goes on.

Each case checks the message in the scan's ``result.json``, in ``batch.log``
and in ``index.html``, and that a good scan in the same batch is released.
"""

from __future__ import annotations

import errno
import html
import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

import gluekit.atomic
from gluekit.batch import run_batch
from gluekit.errors import RecipeError

from .conftest import (
    assert_seam_on_corner,
    plane_with_step,
    read_result,
    stepped_scan,
    write_ply,
    write_recipe,
)


def _write_bag(path: Path, topics: dict[str, str]) -> Path:
    """A ROS 1 bag with one message per topic: ``PointCloud2`` (a stepped plane) or ``String``."""
    from gluekit_plugins.sim.rosbag_io import CloudLayout, make_pointcloud2
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    with Writer(path) as writer:
        for topic, kind in topics.items():
            if kind == "cloud":
                msgtype = "sensor_msgs/msg/PointCloud2"
                msg = make_pointcloud2(
                    ts, plane_with_step(2000), {}, CloudLayout(extra={}), 1000, "tracker", True
                )
            else:
                msgtype = "std_msgs/msg/String"
                msg = ts.types[msgtype](data="hello")
            conn = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(conn, 1000, ts.serialize_ros1(msg, msgtype))
    return path


def _sidecar(scan: Path, recipe: Path) -> None:
    scan.with_name(f"{scan.stem}.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {recipe}\n")


def _bad_scans(folder: Path, tmp: Path) -> dict[str, str]:
    """Write the faulty scans; scan id → a phrase its failure must contain."""
    folder.mkdir(parents=True)
    good = stepped_scan(folder / "good.ply")
    data = good.read_bytes()
    (folder / "truncated.ply").write_bytes(data[: len(data) // 2])
    (folder / "corrupt.ply").write_bytes(b"\x00\x13garbage" * 50)
    write_ply(folder / "empty.ply", np.zeros((0, 3)))
    write_ply(folder / "nan.ply", np.full((100, 3), np.nan))
    inf = plane_with_step(3000)
    inf[::2, 1] = np.inf
    write_ply(folder / "inf.ply", inf.copy())
    write_ply(folder / "metres.ply", plane_with_step(3000) / 1000.0)
    flat = plane_with_step(3000)
    flat[:, 2] = 0.0
    write_ply(folder / "noseam.ply", flat)
    _write_bag(folder / "nocloud.bag", {"/chatter": "string"})
    _write_bag(folder / "twotopics.bag", {"/a/points": "cloud", "/b/points": "cloud"})
    for name in ("missingrecipe", "missingplugin", "raises", "refuses"):
        stepped_scan(folder / f"{name}.ply")
    _sidecar(folder / "missingrecipe.ply", tmp / "no" / "such.yaml")
    _sidecar(folder / "missingplugin.ply", write_recipe(tmp / "r_mp.yaml", extract="t_nosuch"))
    _sidecar(folder / "raises.ply", write_recipe(tmp / "r_boom.yaml", extract="t_boom"))
    _sidecar(folder / "refuses.ply", write_recipe(tmp / "r_ref.yaml", extract="t_refuses"))
    return {
        "truncated": "truncated",
        "corrupt": "not a PLY file",
        "empty": "empty",
        "nan": "NaN or infinite",
        "metres": "looks like metres",
        "noseam": "no seam found",
        "nocloud": "no sensor_msgs/PointCloud2 topic",
        "twotopics": "2 PointCloud2 topics",
        "missingrecipe": "such.yaml: cannot read it: No such file or directory",
        "missingplugin": "unknown extractor plugin 't_nosuch'",
        "raises": "plugin raised ZeroDivisionError",
        "refuses": "t_refuses: the scan has no stringer",
    }


def test_each_bad_input_fails_alone_with_a_clear_message(
    tmp_path: Path, recipe: Path, cell: Path
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    expected = _bad_scans(scans, tmp_path)
    summary = run_batch(scans, out, recipe, cell, progress=False, recipes_dirs=[tmp_path])
    by = {r["scan_id"]: r for r in summary.rows}
    assert_seam_on_corner(read_result(out, "good"))
    inf = read_result(out, "inf")  # half the points unusable: dropped with a warning, released
    assert inf["status"] == "released", inf["reasons"]
    assert any("dropped 1500 of 3000" in m["text"] for m in inf["messages"])
    log = (out / "batch.log").read_text()
    index = html.unescape((out / "index.html").read_text())
    for sid, phrase in expected.items():
        assert by[sid]["status"] == "failed", (sid, by[sid]["reasons"])
        result = read_result(out, sid)
        assert result["status"] == "failed"
        assert phrase in result["reasons"][0], (sid, result["reasons"])
        assert any(phrase in m["text"] for m in result["messages"] if m["level"] == "error")
        line = next(ln for ln in log.splitlines() if f" {sid}:" in ln)
        assert "failed" in line and phrase in line, line
        assert phrase in index, sid
    assert summary.counts == {"released": 2, "failed": len(expected)}


def _fail_writes(monkeypatch: pytest.MonkeyPatch, scan_id: str, names: set[str]) -> list[Path]:
    """Make atomic writes of ``names`` for ``scan_id`` raise ENOSPC, as a full disk does."""
    real = gluekit.atomic.open_atomic
    hits: list[Path] = []

    def full(path: Path, *args: object, **kw: object):  # type: ignore[no-untyped-def]
        p = Path(path)
        in_scan = any(part.startswith(f"{scan_id}") or part == scan_id for part in p.parts[-4:])
        if in_scan and (p.name in names or p.parent.name in names):
            hits.append(p)
            raise OSError(errno.ENOSPC, "No space left on device", str(p))
        return real(path, *args, **kw)

    monkeypatch.setattr(gluekit.atomic, "open_atomic", full)
    return hits


@pytest.mark.parametrize("where", ["result.json", "programs"])
def test_full_disk_leaves_nothing_partial_and_is_redone(
    tmp_path: Path, recipe: Path, cell: Path, monkeypatch: pytest.MonkeyPatch, where: str
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "full.ply")
    stepped_scan(scans / "fine.ply", seed=1)
    hits = _fail_writes(monkeypatch, "full", {where})
    summary = run_batch(scans, out, recipe, cell, progress=False)
    assert hits
    by = {r["scan_id"]: r for r in summary.rows}
    assert by["fine"]["status"] == "released"
    assert by["full"]["status"] == "failed"
    assert "No space left on device" in " ".join(by["full"]["reasons"])
    assert not (out / "full").exists()  # nothing partial: no folder at all
    assert not list(out.glob(".staging-*")) and not list(out.rglob(".tmp-*"))
    assert "No space left on device" in (out / "batch.log").read_text()
    db = sqlite3.connect(out / "ledger.sqlite")
    assert db.execute("SELECT retry FROM runs WHERE scan_id = 'full'").fetchall() == [(1,)]
    db.close()
    monkeypatch.undo()  # space again: the next batch redoes only the failed scan
    again = run_batch(scans, out, recipe, cell, progress=False)
    assert again.unchanged == 1
    assert_seam_on_corner(read_result(out, "full"))


def test_full_disk_keeps_the_previous_complete_output(
    tmp_path: Path, recipe: Path, cell: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    scan = stepped_scan(scans / "full.ply")
    run_batch(scans, out, recipe, cell, progress=False)
    before = {p.relative_to(out): p.read_bytes() for p in (out / "full").rglob("*") if p.is_file()}
    stepped_scan(scan, seed=5)  # a new version of the scan, and the disk is full
    _fail_writes(monkeypatch, "full", {"log.txt"})
    summary = run_batch(scans, out, recipe, cell, progress=False)
    assert summary.counts == {"failed": 1}
    after = {p.relative_to(out): p.read_bytes() for p in (out / "full").rglob("*") if p.is_file()}
    assert after == before  # the old folder, complete and untouched


@pytest.mark.parametrize("loader", ["t_growing", "t_growing_bad"])
def test_scan_that_changes_while_read_fails(tmp_path: Path, cell: Path, loader: str) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    recipe = write_recipe(tmp_path / "grow.yaml", extra=f"load: {{plugin: {loader}}}\n")
    stepped_scan(scans / "copying.ply")
    summary = run_batch(scans, out, recipe, cell, progress=False)
    (row,) = summary.rows
    assert row["status"] == "failed"
    assert "changed while it was being read" in row["reasons"][0]
    assert "changed while it was being read" in (out / "batch.log").read_text()
    assert json.loads((out / "copying" / "result.json").read_text())["status"] == "failed"
    again = run_batch(scans, out, recipe, cell, progress=False)  # new bytes: tried again
    assert again.unchanged == 0


def test_scan_gone_and_missing_plugin_folder(tmp_path: Path, recipe: Path, cell: Path) -> None:
    from gluekit.orchestrator import run_scan
    from gluekit.recipe import load_cell, load_recipe

    gone = tmp_path / "gone.ply"
    result = run_scan(gone, load_recipe(recipe), load_cell(cell), tmp_path / "out")
    assert result["status"] == "failed"
    assert f"{gone}: no such file or folder" in result["reasons"][0]
    scans = tmp_path / "scans"
    stepped_scan(scans / "a.ply")
    bad = tmp_path / "bad.yaml"
    bad.write_text(recipe.read_text().replace("plugin_paths: [", "plugin_paths: [nowhere, "))
    with pytest.raises(RecipeError) as info:  # --recipe is checked before the first scan
        run_batch(scans, tmp_path / "out2", bad, cell, progress=False)
    (problem,) = info.value.problems
    assert problem.line == 3 and "plugin folder" in problem.text and "nowhere" in problem.text
    assert not (tmp_path / "out2").exists()


def test_disk_full_from_the_start_fails_cleanly(
    tmp_path: Path, recipe: Path, cell: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import gluekit.staging

    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "a.ply")
    real = gluekit.staging.tempfile.mkdtemp

    def full(*args: object, **kw: object) -> str:
        if str(kw.get("prefix", "")).startswith(".staging-"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(*args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(gluekit.staging.tempfile, "mkdtemp", full)
    s = run_batch(scans, out, recipe, cell, progress=False)
    assert s.counts == {"failed": 1} and "No space left" in s.rows[0]["reasons"][0]
    assert not (out / "a").exists()
