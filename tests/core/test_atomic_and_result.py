"""Atomic writes survive a crash mid-write; a run writes a schema-valid result.json."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from gluekit.atomic import write_text
from gluekit.orchestrator import run_scan
from gluekit.recipe import load_recipe
from gluekit.result import validate_result

RECIPE = """\
gluekit: 1
name: filters-only
filters:
  - {plugin: radius_outlier, radius_mm: 2.0, min_neighbors: 3}
  - {plugin: voxel_grid, size_mm: 0.5}
"""


def test_crash_mid_write_leaves_no_partial_file(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    write_text(target, "old\n")
    code = f"""
from gluekit.atomic import open_atomic
with open_atomic({str(target)!r}) as fh:
    fh.write("new partial" * 1000)
    fh.flush()
    __import__("os")._exit(9)
"""
    proc = subprocess.run([sys.executable, "-c", code], check=False)
    assert proc.returncode == 9
    assert target.read_text() == "old\n"


def test_exception_mid_write_cleans_temp(tmp_path: Path) -> None:
    from gluekit.atomic import open_atomic

    target = tmp_path / "x.json"

    def write_then_fail() -> None:
        with open_atomic(target) as fh:
            fh.write("{")
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        write_then_fail()
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_run_writes_valid_result(tmp_path: Path, sample_ply: Path) -> None:
    rpath = tmp_path / "r.yaml"
    rpath.write_text(RECIPE)
    result = run_scan(sample_ply, load_recipe(rpath), None, tmp_path / "out")
    on_disk = json.loads((tmp_path / "out" / "panel-a" / "result.json").read_text())
    assert validate_result(on_disk) == []
    assert on_disk["status"] == "held" and result["status"] == "held"
    assert on_disk["scan"]["points"] == 20000
    assert 0 < on_disk["scan"]["points_filtered"] < 20000
    stages = {s["stage"]: s for s in on_disk["stages"]}
    assert stages["extract"]["status"] == "skipped"
    assert stages["filter[0]:radius_outlier"]["points_out"] < 20000
    assert (tmp_path / "out" / "panel-a" / "log.txt").read_text()


def test_bad_scan_fails_cleanly(tmp_path: Path) -> None:
    rpath = tmp_path / "r.yaml"
    rpath.write_text(RECIPE)
    bad = tmp_path / "broken.ply"
    bad.write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 10\n"
        b"property float x\nproperty float y\nproperty float z\nend_header\n1234"
    )
    result = run_scan(bad, load_recipe(rpath), None, tmp_path / "out")
    assert result["status"] == "failed"
    assert "truncated" in result["reasons"][0] and "broken.ply" in result["reasons"][0]
    assert validate_result(result) == []


def test_metres_scan_is_flagged(tmp_path: Path, sample_ply: Path) -> None:
    from gluekit_testkit.scans import plane_with_step, write_ply

    rpath = tmp_path / "r.yaml"
    rpath.write_text(RECIPE)
    metres = write_ply(tmp_path / "m.ply", plane_with_step() / 1000.0)
    result = run_scan(metres, load_recipe(rpath), None, tmp_path / "out")
    assert result["status"] == "failed" and "looks like metres" in result["reasons"][0]
