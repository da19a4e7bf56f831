"""One nightly batch for a plant with several cells (issue 21): a cell per scan, several
cells per scan, each (scan, cell) with its own status, upload, ledger row and resume."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest

from gluekit.batch import run_batch
from gluekit.cli import main
from gluekit.result import validate_result

from .conftest import read_result, stepped_scan, write_cell

REPO = Path(__file__).resolve().parents[3]


def _named_cell(path: Path, name: str) -> Path:
    cell = write_cell(path)
    cell.write_text(cell.read_text().replace("name: text-cell", f"name: {name}"))
    return cell


def _pairs(ledger: Path) -> dict[tuple[str, str], int]:
    db = sqlite3.connect(ledger)
    try:
        rows = db.execute("SELECT rel_path, cell, COUNT(*) FROM runs GROUP BY rel_path, cell")
        return {(r, c): n for r, c, n in rows}
    finally:
        db.close()


def test_cells_per_scan_from_sidecars_rules_and_the_command_line(
    tmp_path: Path, recipe: Path
) -> None:
    a, b = _named_cell(tmp_path / "a.yaml", "line-a"), _named_cell(tmp_path / "b.yaml", "line-b")
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "plain.ply", seed=1)  # --cell: both lines
    stepped_scan(scans / "side.ply", seed=2)  # sidecar: line-b only
    (scans / "side.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {recipe}\ncell: {b}\n")
    stepped_scan(scans / "ruled" / "r.ply", seed=3)  # rule: line-a only
    (scans / "batch.yaml").write_text(
        f"gluekit: 1\nrecipes:\n  - {{glob: 'ruled/*', recipe: {recipe}, cells: [{a}]}}\n"
    )
    s = run_batch(scans, out, recipe, [a, b], progress=False, recipes_dirs=[tmp_path])
    dirs = sorted(r["dir"] for r in s.rows)
    assert dirs == ["plain/line-a", "plain/line-b", "r", "side"], dirs
    assert s.counts == {"released": 4}
    assert read_result(out / "plain", "line-a")["cell"]["name"] == "line-a"
    assert read_result(out, "side")["cell"]["name"] == "line-b"
    assert read_result(out, "r")["cell"]["name"] == "line-a"
    both = [read_result(out / "plain", c) for c in ("line-a", "line-b")]
    assert all(validate_result(r) == [] and r["scan_id"] == "plain" for r in both)
    # the scan's front (load → frames) ran once: the same seams in both cells' results
    assert both[0]["seams"] == both[1]["seams"]
    assert (out / "plain" / "line-a" / "programs" / "PLAIN.txt").is_file()
    assert _pairs(out / "ledger.sqlite") == {
        ("plain.ply", "line-a"): 1,
        ("plain.ply", "line-b"): 1,
        ("side.ply", "line-b"): 1,
        ("ruled/r.ply", "line-a"): 1,
    }
    log = (out / "batch.log").read_text()  # a scan with two cells: each line names its cell
    assert "released  plain [line-a]" in log and "released  plain [line-b]" in log
    assert "released  side" in log and "released  side [" not in log  # one cell: no tag
    again = run_batch(scans, out, recipe, [a, b], progress=False, recipes_dirs=[tmp_path])
    assert again.unchanged == 4 and again.counts == {"released": 4}
    index = json.loads((out / "batch.json").read_text())
    assert {row["dir"] for row in index["scans"]} == set(dirs)


def test_a_cell_named_in_the_drop_folder_may_not_add_plugin_folders(
    tmp_path: Path, recipe: Path, cell: Path
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "p.ply")
    (scans / "evil.yaml").write_text(write_cell(tmp_path / "x.yaml").read_text())
    (scans / "p.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {recipe}\ncell: evil.yaml\n")
    s = run_batch(scans, out, recipe, cell, progress=False, recipes_dirs=[recipe.parent])
    (row,) = s.rows
    assert row["status"] == "failed" and "evil.yaml" in row["reasons"][0]
    assert "plugin_paths: not allowed here" in row["reasons"][0]


def test_two_cells_with_one_name_are_refused_up_front(
    tmp_path: Path, recipe: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a, b = write_cell(tmp_path / "a.yaml"), write_cell(tmp_path / "b.yaml")
    scans = tmp_path / "scans"
    stepped_scan(scans / "p.ply")
    args = ["batch", str(scans), "--recipe", str(recipe), "--cell", str(a), "--cell", str(b)]
    assert main([*args, "-o", str(tmp_path / "out")]) == 2
    assert "cell name 'text-cell' is also the name of" in capsys.readouterr().err


def _sample_cell(tmp_path: Path, name: str, port: int, remote: str, far: bool) -> Path:
    text = (REPO / "recipes" / "cells" / f"{name}.yaml").read_text()
    text = text.replace("../../samples/", f"{REPO}/samples/")
    if far:
        text = text.replace(
            "world_from_base: null",
            "world_from_base: [[1,0,0,10000],[0,1,0,0],[0,0,1,0],[0,0,0,1]]",
        )
    upload = f"upload: {{plugin: ftp, host: 127.0.0.1, port: {port}, enabled: true, "
    upload += f"remote_dir: /{remote}}}"
    lines = [upload if ln.startswith("upload:") else ln for ln in text.splitlines()]
    path = tmp_path / f"{name}.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.slow
def test_one_scan_released_for_one_cell_and_held_for_the_other(
    tmp_path: Path, controller: tuple[int, Path]
) -> None:
    port, root = controller
    for sub in ("fanuc", "kuka"):  # one folder per controller on the one FTP server
        (root / sub).mkdir()
    fanuc = _sample_cell(tmp_path, "fanuc-m900ia", port, "fanuc", far=False)
    kuka = _sample_cell(tmp_path, "kuka-kr240", port, "kuka", far=True)  # 10 m away
    scans, out = tmp_path / "scans", tmp_path / "out"
    scans.mkdir()
    (scans / "z-flat.ply").write_bytes((REPO / "samples/panels/z-flat.ply").read_bytes())
    s = run_batch(scans, out, REPO / "recipes/z-stringer.yaml", [fanuc, kuka], progress=False)
    by = {r["cell_name"]: r for r in s.rows}
    assert by["fanuc-m900ia"]["status"] == "released", by["fanuc-m900ia"]["reasons"]
    assert by["kuka-kr240"]["status"] == "held"
    assert "out of reach" in " ".join(by["kuka-kr240"]["reasons"])
    assert sorted(p.name for p in (root / "fanuc").iterdir()) == ["Z_FLAT.LS"]
    assert list((root / "kuka").iterdir()) == []  # the held cell's program never left
    kuka_result = read_result(out / "z-flat", "kuka-kr240")
    assert kuka_result["upload"]["sent"] is False
    assert [p["released"] for p in kuka_result["programs"]] == [False, False]
    fanuc_seams = read_result(out / "z-flat", "fanuc-m900ia")["seams"]
    assert [x["id"] for x in fanuc_seams] == [x["id"] for x in kuka_result["seams"]]
