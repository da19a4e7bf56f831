"""The demo's job end to end: the sample panels through their recipes with each sample cell.

Checks what a user relies on: every sample is released, the programs exist and name the
cell's post, and the seams in result.json lie on the simulator's truth corners (scan
frame) within the tolerance the bead needs.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from gluekit.batch import run_batch
from gluekit.result import validate_result

REPO = Path(__file__).resolve().parents[1]
PANELS = REPO / "samples" / "panels"
CELLS = {"fanuc_ls": "fanuc-m900ia.yaml", "kuka_krl": "kuka-kr240.yaml"}
SUFFIXES = {"fanuc_ls": (".ls",), "kuka_krl": (".src", ".dat")}


def densify(polyline: np.ndarray, step_mm: float = 0.02) -> np.ndarray:
    """Points every ``step_mm`` along a polyline, so nearest-point distance ≈ distance to it."""
    seg = np.diff(polyline, axis=0)
    n = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / step_mm).astype(int))
    parts = [
        a + np.outer(np.arange(k) / k, d) for a, d, k in zip(polyline[:-1], seg, n, strict=True)
    ]
    return np.vstack([*parts, polyline[-1:]])


def truth_points(scan_id: str) -> np.ndarray:
    stem = scan_id.removesuffix("_bag2")
    truth = json.loads((PANELS / f"{stem}.truth.json").read_text())
    return np.vstack([densify(np.asarray(s["points"])) for s in truth["seams"]])


@pytest.fixture(scope="module", params=sorted(CELLS))
def batch(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory):
    post = request.param
    out = tmp_path_factory.mktemp(f"demo-{post}")
    summary = run_batch(PANELS, out, cell=REPO / "recipes" / "cells" / CELLS[post])
    return post, out, summary


def test_every_sample_is_released(batch) -> None:
    _, out, summary = batch
    rows = {r["scan_id"]: r for r in summary.rows}
    assert len(rows) == 5
    bad = {k: r.get("reasons") for k, r in rows.items() if r["status"] != "released"}
    assert not bad, bad
    assert (out / "index.html").is_file()


def test_programs_and_reports_written(batch) -> None:
    post, out, summary = batch
    for row in summary.rows:
        folder = out / row["dir"]
        result = json.loads((folder / "result.json").read_text())
        assert validate_result(result) == []
        assert result["cell"]["post"] == post
        names = [p["path"] for p in result["programs"]]
        assert names, row["scan_id"]
        assert all(Path(n).suffix.lower() in SUFFIXES[post] for n in names)
        assert all((folder / n).is_file() for n in names)
        assert (folder / "report.html").stat().st_size > 100_000


def test_one_seam_per_true_corner(batch) -> None:
    _, _, summary = batch
    for row in summary.rows:
        stem = row["scan_id"].removesuffix("_bag2")
        truth = json.loads((PANELS / f"{stem}.truth.json").read_text())
        assert len(row["seams"]) == len(truth["seams"]), row["scan_id"]
        kinds = sorted(s["kind"] for s in row["seams"])
        assert kinds == sorted(s["kind"] for s in truth["seams"]), row["scan_id"]
        for seam in row["seams"]:
            assert seam["process"]["speed_mm_s"] == 100.0  # the bead speed, not air moves


def test_seams_lie_on_the_truth(batch) -> None:
    _, _, summary = batch
    for row in summary.rows:
        truth = truth_points(row["scan_id"])
        found = np.vstack([np.asarray(s["points"]) for s in row["seams"]])
        dist, _ = cKDTree(truth).query(found)
        assert np.sqrt(np.mean(dist**2)) < 0.1, row["scan_id"]
        assert dist.max() < 0.5, row["scan_id"]
        back, _ = cKDTree(found).query(truth)
        assert np.mean(back < 0.5) > 0.95, f"{row['scan_id']}: recall {np.mean(back < 0.5)}"


def test_programs_parse_back_with_the_clean_room_parsers(batch) -> None:
    """Every sample program is valid in its language; its poses match what the check ran.

    The reach check compared the post's own read-back with the plan (≤ 0.01 mm/0.01°,
    else a `readback` failure holds the scan); here an independent parser reads the same
    text and must find the same number of poses, all inside the robot's workspace.
    """
    from posts.parsers import parse_krl, parse_ls

    post, out, summary = batch
    for row in summary.rows:
        folder = out / row["dir"] / "programs"
        result = json.loads((out / row["dir"] / "result.json").read_text())
        checked = int(result["checks"][0]["metrics"]["poses"])
        if post == "fanuc_ls":
            listings = [parse_ls(p.read_bytes().decode()) for p in sorted(folder.glob("*.LS"))]
        else:
            listings = [
                parse_krl(p.read_text(), p.with_suffix(".dat").read_text())
                for p in sorted(folder.glob("*.src"))
            ]
        poses = np.array([pose for lst in listings for pose in lst.positions.values()])
        assert len(poses) == checked, row["scan_id"]
        reach = np.linalg.norm(poses[:, :3, 3], axis=1)
        assert (reach > 1000).all() and (reach < 2900).all(), row["scan_id"]
