"""The release gate: only a released scan's program reaches the controller (FTP on loopback).

A held or failed scan keeps its programs for review, marked not for production, and
result.json says why nothing was sent; a failed upload fails the scan for a retry.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from gluekit.batch import run_batch
from gluekit.errors import RecipeError
from gluekit.recipe import load_cell
from gluekit.release import UNMARKED_SUFFIX

from .conftest import read_result, stepped_scan, write_cell, write_recipe

REPO = Path(__file__).resolve().parents[3]


def _ftp_cell(tmp_path: Path, port: int) -> Path:
    upload = f"upload: {{plugin: ftp, host: 127.0.0.1, port: {port}, enabled: true, remote_dir: /}}"
    return write_cell(tmp_path / "ftp_cell.yaml", extra=upload + "\n")


def test_held_scan_sends_nothing_and_released_one_arrives(
    tmp_path: Path, recipe: Path, controller: tuple[int, Path]
) -> None:
    port, root = controller
    strict = write_recipe(tmp_path / "recipes" / "strict.yaml", name="strict", min_poses=10_000)
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "good.ply", seed=1)
    stepped_scan(scans / "held.ply", seed=2)
    (scans / "held.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {strict}\n")
    cell = _ftp_cell(tmp_path, port)
    s = run_batch(scans, out, recipe, cell, progress=False, recipes_dirs=[strict.parent])
    assert s.counts == {"released": 1, "held": 1}
    assert sorted(p.name for p in root.iterdir()) == ["GOOD.txt"]
    good, held = read_result(out, "good"), read_result(out, "held")
    assert good["upload"]["sent"] is True and good["programs"][0]["released"] is True
    assert held["upload"]["sent"] is False and "held" in held["upload"]["reason"]
    (entry,) = held["programs"]
    assert entry["released"] is False
    # the local text post has no marker of its own: its files cannot pass for production
    assert entry["path"] == f"programs/HELD.txt{UNMARKED_SUFFIX}"
    assert not (out / "held" / "programs" / "HELD.txt").exists()
    assert (out / "held" / entry["path"]).is_file()
    assert "only released programs are uploaded" in (out / "held" / "log.txt").read_text()
    assert not any(st["stage"] == "upload" for st in held["stages"])


def test_failed_upload_fails_the_scan_for_a_retry(tmp_path: Path, recipe: Path) -> None:
    import socket

    with socket.socket() as sock:  # a port where no controller listens
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "p.ply")
    s = run_batch(scans, out, recipe, _ftp_cell(tmp_path, port), progress=False)
    assert s.counts == {"failed": 1}
    res = read_result(out, "p")
    assert res["retry"] is True and "not delivered" in res["reasons"][0]
    assert res["upload"]["sent"] is False and res["upload"]["reason"].startswith("failed")
    assert [p["released"] for p in res["programs"]] == [False]
    assert sorted(p.name for p in (out / "p" / "programs").iterdir()) == [f"P.txt{UNMARKED_SUFFIX}"]
    assert {"log.txt", "result.json"} <= set(res["outputs"])


def test_cell_without_calibration_is_held_unless_it_says_none(tmp_path: Path, recipe: Path) -> None:
    cell = write_cell(tmp_path / "c.yaml")
    text = cell.read_text().replace("calibration: none\n", "")
    cell.write_text(text)
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "p.ply")
    s = run_batch(scans, out, recipe, cell, progress=False)
    assert s.counts == {"held": 1}
    reasons = " ".join(read_result(out, "p")["reasons"])
    assert "no robot_from_tracker calibration" in reasons
    assert "no flange_from_tcp calibration" in reasons


def _calibration_copy(tmp_path: Path, **changes: object) -> Path:
    data = yaml.safe_load((REPO / "samples/calibration/robot_from_tracker.yaml").read_text())
    data.update(changes)
    path = tmp_path / "rft.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _cell_with(tmp_path: Path, rft: Path, limits: str = "") -> Path:
    tcp = REPO / "samples/calibration/flange_from_tcp.yaml"
    cell = write_cell(tmp_path / "cal_cell.yaml")
    block = f"calibration:\n  robot_from_tracker: {rft}\n  flange_from_tcp: {tcp}\n{limits}"
    cell.write_text(cell.read_text().replace("calibration: none\n", block))
    return cell


@pytest.mark.parametrize(
    ("changes", "limits", "expected"),
    [
        ({"rms_mm": 0.35}, "", "rms 0.3500 mm exceeds the cell's limit 0.1 mm"),
        ({"residuals_mm": [0.01, 0.6]}, "", "residual of input 2 is 0.6000 mm"),
        ({"rms_mm": None}, "", "no rms_mm"),
        ({"valid": False}, "", "marked invalid"),
        ({"date": "2020-01-01T00:00:00Z"}, "  limits: {max_age_days: 30}\n", "days ago"),
        ({"date": "2999-01-01T00:00:00Z"}, "", "in the future"),
        ({"rms_mm": 0.05}, "  limits: {tracker_max_rms_mm: 0.04}\n", "limit 0.04 mm"),
    ],
)
def test_calibration_outside_the_cells_limits_is_refused(
    tmp_path: Path, changes: dict, limits: str, expected: str
) -> None:
    cell = _cell_with(tmp_path, _calibration_copy(tmp_path, **changes), limits)
    with pytest.raises(RecipeError) as err:
        load_cell(cell)
    (problem,) = err.value.problems
    assert problem.key_path == "calibration.robot_from_tracker" and problem.line > 0
    assert expected in problem.text and "rft.yaml" in problem.text


def test_calibration_within_limits_is_read_with_its_numbers(tmp_path: Path) -> None:
    cell = load_cell(_cell_with(tmp_path, _calibration_copy(tmp_path)))
    assert cell.missing_calibration() == []
    meta = cell.calibration["meta"]["robot_from_tracker"]
    assert meta["rms_mm"] == pytest.approx(0.009, abs=0.002) and meta["date"].startswith("20")
    assert np.allclose(cell.calibration["robot_from_tracker"][3], [0, 0, 0, 1])


def test_a_program_name_taken_by_another_scan_holds_the_scan(
    tmp_path: Path, recipe: Path, cell: Path
) -> None:
    """`panel-a` and `panel_a` are two scans but one program name, PANEL_A, on the cell."""
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "panel-a.ply", seed=1)
    stepped_scan(scans / "panel_a.ply", seed=2)
    s = run_batch(scans, out, recipe, cell, progress=False)
    assert s.counts == {"released": 1, "held": 1}
    held = next(r for r in s.rows if r["status"] == "held")
    assert "program name PANEL_A is already taken" in held["reasons"][0]
    # a later batch elsewhere: the ledger remembers which scan owns PANEL_A on this cell
    later = tmp_path / "later"
    stepped_scan(later / "panel_a.ply", seed=3)
    again = run_batch(later, out, recipe, cell, progress=False)
    assert again.counts == {"held": 1}, again.rows[0]["reasons"]
    # the owner itself is redone freely
    again = run_batch(scans, out, recipe, cell, progress=False, force=True)
    owner = next(r for r in again.rows if r["status"] == "released")
    assert owner["rel"] == next(r["rel"] for r in s.rows if r["status"] == "released")


def test_fanuc_cell_out_of_reach_uploads_nothing_and_marks_the_program(
    tmp_path: Path, controller: tuple[int, Path]
) -> None:
    """Issue 14's case: the sample FANUC cell 10 m from the panel, FTP upload enabled."""
    port, root = controller
    cell = tmp_path / "far.yaml"
    text = (REPO / "recipes/cells/fanuc-m900ia.yaml").read_text()
    text = text.replace("../../samples/", f"{REPO}/samples/")
    text = text.replace(
        "world_from_base: null", "world_from_base: [[1,0,0,10000],[0,1,0,0],[0,0,1,0],[0,0,0,1]]"
    )
    text = text.replace(
        "upload: {plugin: ftp, host: 127.0.0.1, enabled: false}",
        f"upload: {{plugin: ftp, host: 127.0.0.1, port: {port}, enabled: true, remote_dir: /}}",
    )
    cell.write_text(text)
    scans, out = tmp_path / "scans", tmp_path / "out"
    scans.mkdir()
    (scans / "z-flat.ply").write_bytes((REPO / "samples/panels/z-flat.ply").read_bytes())
    s = run_batch(scans, out, REPO / "recipes/z-stringer.yaml", cell, progress=False)
    (row,) = s.rows
    assert row["status"] == "held" and "out of reach" in " ".join(row["reasons"])
    assert list(root.iterdir()) == []
    (entry,) = read_result(out, "z-flat")["programs"]
    assert entry["released"] is False and entry["path"] == "programs/Z_FLAT.LS"
    listing = (out / "z-flat" / entry["path"]).read_text()
    mn = listing.split("/MN")[1].splitlines()
    assert "!NOT FOR PRODUCTION" in mn[1], mn[1]  # FANUC comments are 20 characters at most
    assert "!held:" in mn[2] and "out" in mn[3], mn[2:4]
