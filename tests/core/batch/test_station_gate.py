"""The release gate with robot stations: every station's program is checked on its own, and
one station whose program was not checked or failed holds the whole scan (nothing uploaded),
naming the station; a scan whose every station program passed is released and uploaded.

The text-post cell at two stations: station a sees the tracker frame as is, station b
120 mm further along y, so the nearest-base split (no reach check: the pose-count check
scores nothing) gives b the last stretch of the 100 mm seam and a the rest.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from gluekit.batch import run_batch
from gluekit.release import station_reasons
from gluekit.types import CheckReport, Program

from .conftest import read_result, stepped_scan, write_cell, write_recipe

REPO = Path(__file__).resolve().parents[3]


def _station_file(tmp_path: Path, name: str, shift_y_mm: float) -> Path:
    data = yaml.safe_load((REPO / "samples/calibration/robot_from_tracker.yaml").read_text())
    t = np.eye(4)
    t[1, 3] = shift_y_mm
    data["robot_from_tracker"] = t.tolist()
    path = tmp_path / f"station_{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _stations_cell(tmp_path: Path, port: int) -> Path:
    a, b = _station_file(tmp_path, "a", 0.0), _station_file(tmp_path, "b", -120.0)
    tcp = REPO / "samples/calibration/flange_from_tcp.yaml"
    upload = f"upload: {{plugin: ftp, host: 127.0.0.1, port: {port}, enabled: true, remote_dir: /}}"
    stations = (
        f"stations:\n  overlap_mm: 10\n  bases:\n"
        f"    - {{name: a, robot_from_tracker: {a}}}\n    - {{name: b, robot_from_tracker: {b}}}\n"
    )
    cell = write_cell(tmp_path / "stations.yaml", extra=upload + "\n" + stations)
    text = cell.read_text().replace(
        "calibration: none\n", f"calibration:\n  flange_from_tcp: {tcp}\n"
    )
    cell.write_text(text)
    return cell


def _run(tmp_path: Path, port: int, min_poses: int | None) -> dict:
    recipe = write_recipe(tmp_path / "recipes" / "r.yaml", min_poses=min_poses or 3)
    if min_poses is None:  # the same recipe without any check
        recipe.write_text(
            recipe.read_text().replace(
                "checks: [{plugin: t_min_poses, min_poses: 3}]", "checks: []"
            )
        )
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "p.ply", seed=4)
    run_batch(scans, out, recipe, _stations_cell(tmp_path, port), progress=False)
    return read_result(out, "p")


def _poses(res: dict) -> dict[str, float]:
    return {c["name"]: c["metrics"]["poses"] for c in res["checks"]}


def test_every_station_passing_releases_and_uploads_each_program(
    tmp_path: Path, controller: tuple[int, Path]
) -> None:
    port, root = controller
    res = _run(tmp_path, port, 3)
    assert res["status"] == "released", res["reasons"]
    assert sorted(_poses(res)) == ["t_min_poses@a", "t_min_poses@b"]
    assert all(c["passed"] for c in res["checks"])
    assert sorted(p.name for p in root.iterdir()) == ["P_A.txt", "P_B.txt"]
    assert res["upload"]["sent"] is True


def test_one_failing_station_holds_the_whole_scan_and_is_named(
    tmp_path: Path, controller: tuple[int, Path]
) -> None:
    port, root = controller
    first = _run(tmp_path / "first", port, 3)  # how many poses each station seals
    counts = _poses(first)
    small, large = sorted(counts.values())
    assert counts["t_min_poses@b"] == small < large  # b seals the shorter stretch
    for p in root.iterdir():
        p.unlink()
    res = _run(tmp_path / "second", port, int(small) + 1)  # only b's program is too short
    assert res["status"] == "held"
    by = {c["name"]: c["passed"] for c in res["checks"]}
    assert by == {"t_min_poses@a": True, "t_min_poses@b": False}
    station = [r for r in res["reasons"] if r.startswith("station ")]
    assert len(station) == 1 and station[0].startswith("station b: its program P_B failed")
    assert list(root.iterdir()) == []  # a's program, which passed, is not sent either
    assert res["upload"]["sent"] is False
    assert all(not p["released"] for p in res["programs"])
    assert {p["name"] for p in res["programs"]} == {"P_A", "P_B"}


def test_station_programs_without_any_check_are_held(
    tmp_path: Path, controller: tuple[int, Path]
) -> None:
    port, root = controller
    res = _run(tmp_path, port, None)
    assert res["status"] == "held"
    station = sorted(r for r in res["reasons"] if r.startswith("station "))
    assert [r.split(":")[0] for r in station] == ["station a", "station b"]
    assert all("was not checked (0 of the recipe's 0 checks" in r for r in station)
    assert list(root.iterdir()) == []


def _program(name: str, station: str | None) -> Program:
    return Program(
        name=name, post="t", files={}, meta={} if station is None else {"station": station}
    )


@pytest.mark.parametrize(
    ("reports", "n", "expected"),
    [
        ([("c@a", True), ("c@b", True)], 1, []),
        ([("c@a", True), ("c@b", False)], 1, ["b failed c@b"]),
        ([("c@a", True)], 1, ["b was not checked (0 of the recipe's 1"]),
        ([("c@a", True), ("d@a", True), ("c@b", True)], 2, ["b was not checked (1 of"]),
        ([("c@a", False), ("c@b", False)], 1, ["a failed c@a", "b failed c@b"]),
    ],
)
def test_station_reasons_per_program(reports, n, expected) -> None:
    checks = [CheckReport(name, passed) for name, passed in reports]
    programs = [_program("P_A", "a"), _program("P_B", "b"), _program("OTHER", None)]
    got = station_reasons(programs, [*checks, None], n)
    assert len(got) == len(expected)
    for why, want in zip(got, expected, strict=True):
        station, rest = want.split(" ", 1)
        assert why.startswith(f"station {station}: its program P_{station.upper()} ")
        assert rest in why
    assert json.dumps(got)  # plain sentences for result.json
