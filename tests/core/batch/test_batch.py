"""The batch end to end: known answers, resume, ids, discovery, exit codes, executors."""

from __future__ import annotations

import json
import os
import sqlite3
from pathlib import Path

import pytest

import gluekit.batch.executors
from gluekit.batch import run_batch
from gluekit.cli import main

from .conftest import (
    assert_seam_on_corner,
    comparable,
    read_result,
    stepped_scan,
    write_cell,
    write_recipe,
)


def _runs(out: Path) -> list[sqlite3.Row]:
    db = sqlite3.connect(out / "ledger.sqlite")
    db.row_factory = sqlite3.Row
    try:
        return db.execute("SELECT * FROM runs ORDER BY id").fetchall()
    finally:
        db.close()


def test_known_answer_ledger_and_resume(
    tmp_path: Path, scans: Path, recipe: Path, cell: Path
) -> None:
    out = tmp_path / "out"
    s1 = run_batch(scans, out, recipe, cell, progress=False)
    assert s1.counts == {"released": 4}
    for row in s1.rows:
        assert_seam_on_corner(read_result(out, row["scan_id"]), tol_mm=0.8)
        name = row["scan_id"].upper().replace("-", "_")  # the local post's program name
        assert (out / row["scan_id"] / "programs" / f"{name}.txt").is_file()
    runs = _runs(out)
    assert len(runs) == 4
    r0 = runs[0]
    assert len(r0["scan_sha256"]) == 64 and len(r0["recipe_sha256"]) == 64
    assert r0["cell_sha256"] and r0["gluekit_version"] and r0["status"] == "released"
    assert r0["seams"] == 1 and 0.0 <= r0["worst_max_mm"] < 0.8
    assert r0["started"] <= r0["finished"]

    s2 = run_batch(scans, out, recipe, cell, progress=False)  # nothing changed
    assert s2.unchanged == 4 and s2.counts == {"released": 4}
    assert len(_runs(out)) == 4

    stepped_scan(scans / "day1" / "panel-1.ply", seed=99, shift_y_mm=3.0)  # one scan changed
    s3 = run_batch(scans, out, recipe, cell, progress=False)
    assert s3.unchanged == 3
    assert [r["rel_path"] for r in _runs(out)[4:]] == ["day1/panel-1.ply"]

    write_recipe(recipe, min_poses=4)  # the recipe changed: all redone
    s4 = run_batch(scans, out, recipe, cell, progress=False)
    assert s4.unchanged == 0 and len(_runs(out)) == 9
    s5 = run_batch(scans, out, recipe, cell, force=True, progress=False)
    assert s5.unchanged == 0 and len(_runs(out)) == 13

    index = (out / "index.html").read_text()
    assert "step-panel" in index and "trend" in index  # ledger history reaches the index
    history = s5.rows[0]["history"]
    assert len(history) == 13 and {"date", "status", "worst_deviation_mm"} <= history[0].keys()


def test_same_stem_in_different_folders_never_clobbers(
    tmp_path: Path, recipe: Path, cell: Path
) -> None:
    scans = tmp_path / "scans"
    paths = [scans / "a" / "panel.ply", scans / "b" / "panel.ply", scans / "c" / "PANEL.ply"]
    for i, p in enumerate(paths):
        stepped_scan(p, seed=i)
    out = tmp_path / "out"
    s1 = run_batch(scans, out, recipe, cell, progress=False)
    ids = {r["rel"]: r["scan_id"] for r in s1.rows}
    assert len(set(ids.values())) == 3 and len({i.lower() for i in ids.values()}) == 3
    for rel, sid in ids.items():
        assert read_result(out, sid)["scan"]["path"] == str(scans / rel)
        assert sid.lower().startswith("panel-")
    stepped_scan(scans / "0" / "panel.ply", seed=7)  # sorts first: must not steal an id
    s2 = run_batch(scans, out, recipe, cell, progress=False)
    ids2 = {r["rel"]: r["scan_id"] for r in s2.rows}
    assert {k: ids2[k] for k in ids} == ids and len(set(ids2.values())) == 4
    assert s2.unchanged == 3


def test_discovery_sidecar_batch_file_and_skips(tmp_path: Path, cell: Path) -> None:
    scans = tmp_path / "scans"
    out = scans / "out"  # the output folder inside the scan folder is not rediscovered
    r_side = write_recipe(tmp_path / "r" / "side.yaml", name="side-panel")
    r_glob = write_recipe(tmp_path / "r" / "glob.yaml", name="glob-panel")
    r_default = write_recipe(tmp_path / "r" / "default.yaml", name="default-panel")
    stepped_scan(scans / "s1.ply")
    (scans / "s1.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {r_side}\n")
    stepped_scan(scans / "z" / "zone-7.ply", seed=1)
    stepped_scan(scans / "other.ply", seed=2)
    stepped_scan(scans / ".hidden.ply", seed=3)
    (scans / "batch.yaml").write_text(
        f"gluekit: 1\nrecipes:\n  - {{glob: 'z/zone-*', recipe: {r_glob}}}\ncell: {cell}\n"
    )
    trusted = [tmp_path / "r", tmp_path / "cells"]  # their files may name plugin folders
    s = run_batch(scans, out, None, None, progress=False, recipes_dirs=trusted)
    by = {r["scan_id"]: r for r in s.rows if r["scan_id"]}
    assert set(by) == {"s1", "zone-7", "other"}
    (hidden,) = [r for r in s.rows if not r["scan_id"]]  # listed, with the reason, no id
    assert hidden["rel"] == ".hidden.ply" and "hidden name" in hidden["reasons"][0]
    assert by["s1"]["recipe"]["name"] == "side-panel"
    assert by["zone-7"]["recipe"]["name"] == "glob-panel"
    assert by["zone-7"]["cell"]["name"] == "text-cell"  # the cell from batch.yaml
    assert by["other"]["status"] == "skipped"
    assert "no recipe" in by["other"]["reasons"][0]
    s2 = run_batch(scans, out, r_default, None, force=True, progress=False, recipes_dirs=trusted)
    names = {r["recipe"]["name"] for r in s2.rows if r["scan_id"]}
    assert names == {"side-panel", "glob-panel", "default-panel"}


def test_cli_exit_codes_and_summary(
    tmp_path: Path, scans: Path, recipe: Path, cell: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    args = ["batch", str(scans), "--recipe", str(recipe), "--cell", str(cell), "-o", str(out)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "4 released, 0 held, 0 failed, 0 skipped" in text
    assert "slowest: panel-" in text and f"index: {out / 'index.html'}" in text
    held = write_recipe(tmp_path / "held.yaml", min_poses=1000)
    assert main([*args[:3], str(held), *args[4:]]) == 1
    assert "4 held" in capsys.readouterr().out
    assert main(["batch", str(tmp_path / "missing"), "--recipe", str(recipe)]) == 2
    bad_cell = write_cell(tmp_path / "bad_cell.yaml", extra="robto: {model: x}\n")
    assert main([*args[:5], str(bad_cell), "-o", str(out)]) == 2
    assert "robto" in capsys.readouterr().err
    assert main([*args, "--jobs", "0"]) == 2


def test_unreadable_folder_and_no_scheduler_exit_2(
    tmp_path: Path,
    recipe: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    folder = tmp_path / "scans"
    stepped_scan(folder / "a.ply")
    args = ["batch", str(folder), "--recipe", str(recipe), "-o", str(tmp_path / "out")]
    pytest.importorskip("distributed")
    monkeypatch.setattr(gluekit.batch.executors, "DASK_CONNECT_TIMEOUT_S", 1.0)
    assert main([*args, "--scheduler", "tcp://127.0.0.1:9"]) == 2  # nothing listens there
    assert "could not run" in capsys.readouterr().err

    def refuse(path: object) -> None:
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(os, "scandir", refuse)
    assert main(args) == 2
    assert "cannot read the folder of scans: Permission denied" in capsys.readouterr().err


def _outputs(out: Path, rows: list[dict]) -> dict[str, dict]:
    got = {}
    for r in rows:
        res = read_result(out, r["scan_id"])
        prog = sorted((out / r["scan_id"] / "programs").glob("*"))
        got[r["rel"]] = {**comparable(res), "program": [p.read_bytes() for p in prog]}
    return got


def test_jobs_2_gives_identical_outputs(
    tmp_path: Path, scans: Path, recipe: Path, cell: Path
) -> None:
    s1 = run_batch(scans, tmp_path / "o1", recipe, cell, progress=False)
    s2 = run_batch(scans, tmp_path / "o2", recipe, cell, jobs=2, progress=False)
    assert s2.counts == {"released": 4}
    assert _outputs(tmp_path / "o1", s1.rows) == _outputs(tmp_path / "o2", s2.rows)
    assert json.loads((tmp_path / "o2" / "batch.json").read_text())["counts"] == s2.counts


@pytest.mark.slow
def test_dask_local_cluster_gives_identical_outputs(
    tmp_path: Path, scans: Path, recipe: Path, cell: Path
) -> None:
    distributed = pytest.importorskip("distributed")
    s1 = run_batch(scans, tmp_path / "o1", recipe, cell, progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        s2 = run_batch(
            scans,
            tmp_path / "o2",
            recipe,
            cell,
            scheduler=cluster.scheduler_address,
            progress=False,
        )
    assert s2.counts == {"released": 4}
    assert _outputs(tmp_path / "o1", s1.rows) == _outputs(tmp_path / "o2", s2.rows)
