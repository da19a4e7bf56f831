"""The demo's job end to end: the sample panels through their recipes with each sample cell.

Checks what a user relies on: z-flat is released and every other sample is held only for
a fault its truth shows (t-double was built without a stringer its design has), the
programs exist and name the cell's post, and the seams in result.json lie on the
simulator's truth corners (scan frame) within the tolerance the bead needs.
"""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from gluekit.batch import run_batch
from gluekit.readme_programs import excerpt, readme_blocks
from gluekit.result import validate_result

REPO = Path(__file__).resolve().parents[1]
PANELS = REPO / "samples" / "panels"
CELLS = {
    "fanuc_ls": "fanuc-m900ia.yaml",
    "kuka_krl": "kuka-kr240.yaml",
    "abb_rapid": "abb-irb6700.yaml",
}
SUFFIXES = {"fanuc_ls": (".ls",), "kuka_krl": (".src", ".dat"), "abb_rapid": (".mod",)}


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


def assert_truly_short(scan_id: str, reason: str, seams: list[dict]) -> None:
    """A design seam said missing really is: its true corner (the simulator's truth, whose
    ids are the design's) is less than the recipe's 0.98 found within 0.5 mm, or the panel
    was built without it (the truth's ``nominal.missing``) and nothing of it was found."""
    seam_id = reason.split()[2]
    stem = scan_id.removesuffix("_bag2")
    truth = json.loads((PANELS / f"{stem}.truth.json").read_text())
    if seam_id not in {t["id"] for t in truth["seams"]}:
        assert seam_id in truth["nominal"]["missing"], (scan_id, reason)
        assert "coverage 0.00 < 0.98" in reason and "(found" not in reason, (scan_id, reason)
        return
    true = densify(np.asarray(next(t["points"] for t in truth["seams"] if t["id"] == seam_id)))
    found = np.vstack([np.asarray(s["points"]) for s in seams])
    recall = float(np.mean(cKDTree(found).query(true)[0] < 0.5))
    assert recall < 0.98, (scan_id, reason, recall)


@pytest.fixture(scope="module", params=sorted(CELLS))
def batch(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory):
    post = request.param
    out = tmp_path_factory.mktemp(f"demo-{post}")
    summary = run_batch(PANELS, out, cell=REPO / "recipes" / "cells" / CELLS[post])
    return post, out, summary


def test_every_sample_passes_its_checks_and_is_held_only_for_real_seam_faults(batch) -> None:
    """Every program passes the cell's check; a sample not released is held by the recipe's
    per-seam acceptance alone, and where that is a seam stopping short of its wall, the seam
    really ends short of the true corner (the simulator's truth)."""
    _, out, summary = batch
    rows = {r["scan_id"]: r for r in summary.rows}
    assert len(rows) == 5
    assert (out / "index.html").is_file()
    for sid, row in rows.items():
        assert all(c["passed"] for c in row["checks"]), (sid, row["reasons"])
        if row["status"] == "released":
            continue
        assert row["status"] == "held", (sid, row["reasons"])
        assert all(r.startswith(("seam ", "nominal seam ")) for r in row["reasons"]), row
        for why in row["reasons"]:
            if why.startswith("nominal seam "):
                assert_truly_short(sid, why, row["seams"])
        truth = truth_points(sid)
        for seam in row["seams"]:
            failed = {c["name"] for c in seam["acceptance"]["criteria"] if not c["passed"]}
            if "end_shortfall" in failed:
                pts = np.asarray(seam["points"])
                tree = cKDTree(truth)
                ahead = []  # 5 mm on beyond each end, along the seam's end direction
                for end, inner in ((pts[0], pts[3]), (pts[-1], pts[-4])):
                    out = (end - inner) / np.linalg.norm(end - inner)
                    ahead.append(tree.query(end + 5.0 * out)[0])
                assert min(ahead) < 0.5, (sid, seam["id"], ahead)  # the true corner goes on
    # z-flat is scanned end to end on every corner: it must go through. The others are held
    # where the extractor truly leaves part of a design seam unfound (checked above).
    assert rows["z-flat"]["status"] == "released", rows["z-flat"]["reasons"]


def test_the_panel_built_without_a_stringer_is_held_naming_its_seams(batch) -> None:
    """t-double's design has two stringers, the panel one (the spec's s01 ``present:
    false``): the scan is held for each of the missing stringer's seams, and for nothing
    else; its program seals only the built stringer's seams."""
    _, _, summary = batch
    row = next(r for r in summary.rows if r["scan_id"] == "t-double")
    truth = json.loads((PANELS / "t-double.truth.json").read_text())
    missing = truth["nominal"]["missing"]
    assert sorted(missing) == ["s01-left-step", "s01-right-step"]
    assert row["status"] == "held"
    assert sorted(row["reasons"]) == sorted(
        f"nominal seam {sid} missing: coverage 0.00 < 0.98" for sid in missing
    )
    assert sorted(row["nominal"]["missing"]) == sorted(missing)
    verdicts = {s["id"]: (s["verdict"], s["found_ids"]) for s in row["nominal"]["seams"]}
    assert {sid: verdicts[sid] for sid in missing} == {sid: ("missing", []) for sid in missing}
    assert sorted(s["id"] for s in row["seams"]) == sorted(t["id"] for t in truth["seams"])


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
    from gluekit_testkit.parsers import parse_krl, parse_ls, parse_rapid

    post, out, summary = batch
    for row in summary.rows:
        folder = out / row["dir"] / "programs"
        result = json.loads((out / row["dir"] / "result.json").read_text())
        checked = int(result["checks"][0]["metrics"]["poses"])
        if post == "fanuc_ls":
            listings = [parse_ls(p.read_bytes().decode()) for p in sorted(folder.glob("*.LS"))]
        elif post == "abb_rapid":
            listings = [parse_rapid(p.read_text()) for p in sorted(folder.glob("*.mod"))]
        else:
            listings = [
                parse_krl(p.read_text(), p.with_suffix(".dat").read_text())
                for p in sorted(folder.glob("*.src"))
            ]
        poses = np.array([pose for lst in listings for pose in lst.positions.values()])
        assert len(poses) == checked, row["scan_id"]
        reach = np.linalg.norm(poses[:, :3, 3], axis=1)
        assert (reach > 1000).all() and (reach < 2900).all(), row["scan_id"]


def test_seam_names_follow_the_datum_rule_and_agree_with_the_truth(batch) -> None:
    """With the robot base as datum the report's names are the panel spec's (issue 18.4);
    with a nominal layout (the sample recipes') they are its ids, the spec's too."""
    _, _, summary = batch
    for row in summary.rows:
        stem = row["scan_id"].removesuffix("_bag2")
        truth = json.loads((PANELS / f"{stem}.truth.json").read_text())
        trees = {t["id"]: cKDTree(densify(np.asarray(t["points"]))) for t in truth["seams"]}
        assert row["naming"]["datum"] in ("robot base", "nominal"), row["naming"]
        assert "s00, s01" in row["naming"]["rule"]
        for seam in row["seams"]:
            pts = np.asarray(seam["points"])[::10]
            nearest = min(trees, key=lambda k: float(np.median(trees[k].query(pts)[0])))
            assert seam["id"] == nearest, (row["scan_id"], seam["id"], nearest)


def test_readme_program_excerpts_are_what_the_demo_writes(batch) -> None:
    """The README's program blocks are cut from z-flat's programs as the demo writes them;
    `make reference` regenerates them (`python -m gluekit.readme_programs`)."""
    post, out, _ = batch
    blocks = readme_blocks((REPO / "README.md").read_text(encoding="utf-8"))
    assert set(blocks) == set(CELLS)
    fresh = excerpt(post, out / "z-flat" / "programs")
    assert blocks[post] == fresh, "run `make reference` to regenerate the README's excerpts"


def test_result_dates_the_cell_file_it_planned_with(batch) -> None:
    """Traceability: the cell file's hash and when it last changed, beside the run's time."""
    post, out, _ = batch
    result = json.loads((out / "z-flat" / "result.json").read_text())
    cell_file = REPO / "recipes" / "cells" / CELLS[post]
    assert result["cell"]["path"] == str(cell_file)
    assert result["cell"]["modified_utc"].startswith(
        dt.datetime.fromtimestamp(cell_file.stat().st_mtime, dt.UTC).strftime("%Y-%m-%dT%H:%M")
    )
    assert result["cell"]["age_days"] >= 0.0
    report = (out / "z-flat" / "report.html").read_text()
    assert "days before the run" in report


def test_index_counts_the_design_seams_found_per_scan(batch) -> None:
    """The index's completeness column (issue 15.6): found/expected from each result's
    nominal section, marked where a design seam was not found in full."""
    _, out, summary = batch
    index = (out / "index.html").read_text()
    assert "design seams found" in index
    for row in summary.rows:
        seams = row["nominal"]["seams"]
        found = sum(s["verdict"] == "found" for s in seams)
        mark = "" if found == len(seams) else "ko"
        assert f'<span class="{mark}">{found}/{len(seams)}</span>' in index, row["scan_id"]
    assert any(s["verdict"] != "found" for r in summary.rows for s in r["nominal"]["seams"])
