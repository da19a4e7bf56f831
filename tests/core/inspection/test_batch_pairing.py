"""The batch pairs an after-scan (``X-after.ply``) with the plan of ``X``: planned first,
inspected next to its plan, one ledger run of kind ``inspect``; resume and ``--force``;
an after-scan without a plan fails alone and is tried again; exit codes as for plans."""

from __future__ import annotations

import json
import shutil
import sqlite3
from pathlib import Path

import pytest

from gluekit.batch import BatchSummary, run_batch
from gluekit.batch.ledger import Ledger
from gluekit.cli import main
from gluekit.errors import RecipeError
from gluekit.files import sha256_file

from ._inspect_pair import CELL, RECIPE, Pair

KUKA = CELL.parent / "kuka-kr240.yaml"


def _runs(out: Path) -> list[dict]:
    db = sqlite3.connect(out / "ledger.sqlite")
    db.row_factory = sqlite3.Row
    rows = [dict(r) for r in db.execute("SELECT * FROM runs ORDER BY id")]
    db.close()
    return rows


def _by_scan(summary: BatchSummary) -> dict[tuple[str, str], dict]:
    """(scan id, cell name) → the batch's row."""
    return {(r["scan_id"], r.get("cell_name") or (r.get("cell") or {}).get("name") or ""): r
            for r in summary.rows}  # fmt: skip


def _batch(scans: Path, out: Path, force: bool = False, cells: tuple = (CELL,)) -> BatchSummary:
    return run_batch(scans, out, RECIPE, list(cells), force=force, progress=False)


def test_plan_then_inspect_resume_force_and_a_missing_plan(pair: Pair, tmp_path: Path) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    scans.mkdir()
    shutil.copy(pair.before, scans / "pair.ply")
    shutil.copy(pair.after, scans / "ghost-after.ply")  # its panel was never planned

    first = _batch(scans, out)
    rows = _by_scan(first)
    assert rows[("pair", "fanuc-m900ia")]["status"] == "released"
    ghost = rows[("ghost-after", "")]
    assert ghost["status"] == "failed" and "no scan ghost.* was planned" in ghost["reasons"][0]
    assert not (out / "ghost-after").exists() and not (out / "ghost").exists()

    shutil.copy(pair.after, scans / "pair-after.ply")  # sealed today: the plan is yesterday's
    second = _batch(scans, out)
    rows = _by_scan(second)
    assert rows[("pair", "fanuc-m900ia")]["resumed"]
    row = rows[("pair-after", "fanuc-m900ia")]
    assert row["status"] == "rework" and row["kind"] == "inspect" and row["dir"] == "pair"
    insp = json.loads((out / "pair" / "inspection.json").read_text())
    plan_sha = sha256_file(out / "pair" / "result.json")
    assert insp["plan"]["sha256"] == plan_sha and insp["after_scan"]["path"].endswith(
        "pair-after.ply"
    )
    assert {d["kind"] for s in insp["seams"] for d in s["defects"]} == {
        "gap", "thin", "offset", "excess"
    }  # fmt: skip
    ledger = [r for r in _runs(out) if r["kind"] == "inspect" and r["rel_path"] == "pair-after.ply"]
    assert len(ledger) == 1 and ledger[0]["plan_sha256"] == plan_sha
    assert ledger[0]["status"] == "rework" and ledger[0]["cell"] == "fanuc-m900ia"
    factor = insp["flow_correction"]["factor"]
    assert ledger[0]["flow_factor"] == pytest.approx(factor)
    with Ledger(out / "ledger.sqlite") as book:
        (trend,) = book.flow_history("fanuc-m900ia")
        assert trend["flow_factor"] == pytest.approx(factor) and trend["scan_id"] == "pair-after"
        assert all(h["status"] == "released" for h in book.history("l-stringer-any"))  # plans only
    ghosts = [r for r in _runs(out) if r["rel_path"] == "ghost-after.ply"]
    assert len(ghosts) == 2 and all(r["retry"] == 1 for r in ghosts)  # tried again each batch
    index = (out / "index.html").read_text()
    assert 'href="pair/inspection.html"' in index and 'data-status="rework"' in index
    assert json.loads((out / "batch.json").read_text())["counts"] == {
        "released": 1, "rework": 1, "failed": 1
    }  # fmt: skip

    stamp = (out / "pair" / "inspection.json").stat().st_mtime_ns
    third = _by_scan(_batch(scans, out))
    assert third[("pair-after", "fanuc-m900ia")]["resumed"]
    assert third[("pair-after", "fanuc-m900ia")]["status"] == "rework"
    assert (out / "pair" / "inspection.json").stat().st_mtime_ns == stamp
    assert len([r for r in _runs(out) if r["rel_path"] == "pair-after.ply"]) == 1

    (scans / "ghost-after.ply").unlink()
    forced = _by_scan(_batch(scans, out, force=True))
    assert not forced[("pair-after", "fanuc-m900ia")]["resumed"]
    insp = json.loads((out / "pair" / "inspection.json").read_text())
    assert insp["plan"]["sha256"] == sha256_file(out / "pair" / "result.json")  # the new plan
    assert len([r for r in _runs(out) if r["rel_path"] == "pair-after.ply"]) == 2


def test_every_cell_plan_is_inspected_and_exit_codes(
    pair: Pair, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    scans.mkdir()
    shutil.copy(pair.before, scans / "pair.ply")
    shutil.copy(pair.after, scans / "pair-after.ply")
    args = ["batch", str(scans), "--recipe", str(RECIPE), "-o", str(out)]
    assert main([*args, "--cell", str(CELL), "--cell", str(KUKA)]) == 1  # rework
    for cell in ("fanuc-m900ia", "kuka-kr240"):
        insp = json.loads((out / "pair" / cell / "inspection.json").read_text())
        assert insp["status"] == "rework" and insp["cell"]["name"] == cell
        assert insp["plan"]["sha256"] == sha256_file(out / "pair" / cell / "result.json")
    said = capsys.readouterr()
    assert "2 rework" in said.out + said.err  # the batch's summary line


def test_inspect_false_plans_after_scans_and_a_bad_key_is_named(tmp_path: Path) -> None:
    from gluekit.batch import before_of
    from gluekit.batch.config import read_batch_file

    (tmp_path / "batch.yaml").write_text("gluekit: 1\ninspect: false\n")
    assert read_batch_file(tmp_path).after_suffix is None
    (tmp_path / "batch.yaml").write_text('gluekit: 1\ninspect: {suffix: "-sealed"}\n')
    assert read_batch_file(tmp_path).after_suffix == "-sealed"
    assert before_of(tmp_path / "a" / "z-1-sealed.ply", tmp_path, "-sealed") == "a/z-1"
    assert before_of(tmp_path / "a" / "z-1-after.ply", tmp_path, "-sealed") is None
    assert before_of(tmp_path / "-sealed.ply", tmp_path, "-sealed") is None  # no panel name
    (tmp_path / "batch.yaml").write_text("gluekit: 1\ninspect:\n  sufix: x\n")
    with pytest.raises(RecipeError) as err:
        read_batch_file(tmp_path)
    assert "batch.yaml:3:" in str(err.value) and "did you mean `suffix`" in str(err.value)


def test_an_old_ledger_gets_the_inspection_columns(tmp_path: Path) -> None:
    path = tmp_path / "ledger.sqlite"
    db = sqlite3.connect(path)
    db.executescript(
        "CREATE TABLE scans (rel_path TEXT PRIMARY KEY, scan_id TEXT NOT NULL UNIQUE);"
        "CREATE TABLE runs (id INTEGER PRIMARY KEY AUTOINCREMENT, batch INTEGER, "
        "rel_path TEXT NOT NULL, scan_id TEXT NOT NULL, scan_sha256 TEXT, recipe_sha256 TEXT, "
        "cell_sha256 TEXT, gluekit_version TEXT, recipe_name TEXT, status TEXT NOT NULL, "
        "reasons TEXT, seams INTEGER, worst_max_mm REAL, seconds REAL, started TEXT, "
        "finished TEXT, retry INTEGER NOT NULL DEFAULT 0);"
        "CREATE TABLE batches (id INTEGER PRIMARY KEY AUTOINCREMENT, started TEXT, "
        "finished TEXT, folder TEXT, out TEXT, counts TEXT);"
        "INSERT INTO runs (rel_path, scan_id, scan_sha256, recipe_sha256, gluekit_version, "
        "recipe_name, status) VALUES ('z.ply', 'z', 'a', 'b', 'v', 'z-stringer', 'released');"
    )
    db.commit()
    db.close()
    with Ledger(path) as book:
        (old,) = book.runs()
        assert old["kind"] == "plan" and old["plan_sha256"] is None and old["cell"] is None
        assert book.done("z.ply", "a", "b", None, "v") is not None
        assert not book.recovered  # migrated, not moved aside


def test_a_sidecar_pairs_an_after_scan_over_the_name_and_a_bad_one_fails_alone(
    pair: Pair, tmp_path: Path
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    (scans / "sealed").mkdir(parents=True)
    shutil.copy(pair.before, scans / "pair.ply")
    # by its name it would be the after-scan of sealed/ghost (never planned); its sidecar
    # pairs it with pair.ply, one folder up, the suffix left out
    shutil.copy(pair.after, scans / "sealed" / "ghost-after.ply")
    (scans / "sealed" / "ghost-after.gluekit.yaml").write_text(
        "gluekit: 1\ninspect: {plan_of: ../pair}\n"
    )
    shutil.copy(pair.after, scans / "bad.ply")  # no suffix: its sidecar makes it an after-scan
    (scans / "bad.gluekit.yaml").write_text("gluekit: 1\ninspect:\n  plan_off: pair.ply\n")

    rows = _by_scan(_batch(scans, out))
    assert rows[("pair", "fanuc-m900ia")]["status"] == "released"
    got = rows[("ghost-after", "fanuc-m900ia")]
    assert got["kind"] == "inspect" and got["dir"] == "pair" and got["status"] == "rework"
    insp = json.loads((out / "pair" / "inspection.json").read_text())
    assert insp["after_scan"]["path"].endswith("sealed/ghost-after.ply")
    assert insp["plan"]["sha256"] == sha256_file(out / "pair" / "result.json")
    assert {d["kind"] for s in insp["seams"] for d in s["defects"]} == {
        "gap", "thin", "offset", "excess"
    }  # fmt: skip
    bad = rows[("bad", "")]
    assert bad["status"] == "failed" and bad["kind"] == "inspect"
    why = bad["reasons"][0]
    assert "bad.gluekit.yaml:3:" in why and "inspect.plan_off" in why and "plan_of" in why
    assert not (out / "bad").exists()  # nothing planned or written for it
    ledger = {r["rel_path"]: r for r in _runs(out) if r["kind"] == "inspect"}
    assert ledger["bad.ply"]["status"] == "failed"
    assert ledger["sealed/ghost-after.ply"]["status"] == "rework"


def test_two_after_scans_of_one_plan_overwrite_nothing(pair: Pair, tmp_path: Path) -> None:
    """One inspected (the first in path order), the other failed naming both; a rerun
    resumes the first and refuses the second again: its inspection.json stays the first's."""
    scans, out = tmp_path / "scans", tmp_path / "out"
    scans.mkdir()
    shutil.copy(pair.before, scans / "pair.ply")
    shutil.copy(pair.after, scans / "pair-after.ply")  # paired by its name
    shutil.copy(pair.after, scans / "rescan.ply")  # paired by its sidecar, with the same plan
    (scans / "rescan.gluekit.yaml").write_text("gluekit: 1\ninspect: {plan_of: pair}\n")

    for rerun in (False, True):
        summary = _batch(scans, out)
        rows = _by_scan(summary)
        first, second = rows[("pair-after", "fanuc-m900ia")], rows[("rescan", "")]
        assert first["status"] == "rework" and first.get("resumed", False) == rerun
        assert second["status"] == "failed" and second["kind"] == "inspect"
        why = second["reasons"][0]
        assert "pair-after.ply and rescan.ply are both after-scans" in why
        assert str(out / "pair" / "result.json") in why
        insp = json.loads((out / "pair" / "inspection.json").read_text())
        assert insp["after_scan"]["path"].endswith("/pair-after.ply")
        assert summary.counts.get("failed") == 1


def _touch(path: Path, text: str = "") -> None:
    """A file: a sidecar's text, or an empty stand-in for a scan (planning never reads it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def test_sidecar_precedence_and_problems_name_the_file_and_key(tmp_path: Path) -> None:
    from gluekit.batch import plan
    from gluekit.registry import get_registry

    scans = tmp_path / "scans"
    recipe = scans.parent / "r.yaml"
    shutil.copy(RECIPE, recipe)
    (scans / "batch.yaml").parent.mkdir(parents=True)
    (scans / "batch.yaml").write_text('gluekit: 1\ninspect: {suffix: "-after"}\n')
    sidecars = {
        # a -after name planned: its sidecar names a recipe
        "planned-after": "gluekit: 1\nrecipe: ../r.yaml\n",
        # no suffix: an after-scan by its sidecar, paired with b/z-1 (suffix kept)
        "sealed": "gluekit: 1\ninspect: {plan_of: b/z-1.ply}\n",
        # the sidecar wins over the name's pairing (x-after → x)
        "x-after": "gluekit: 1\ninspect: {plan_of: b/z-1}\n",
        "outside": "gluekit: 1\ninspect: {plan_of: ../elsewhere/z.ply}\n",
        "itself": "gluekit: 1\ninspect: {plan_of: ./itself}\n",
        "both": "gluekit: 1\nrecipe: ../r.yaml\ninspect: {plan_of: b/z-1.ply}\n",
        "notamap": "gluekit: 1\ninspect: b/z-1.ply\n",
        "typo": "gluekit: 1\ninspectt: {plan_of: b/z-1.ply}\n",  # not an after-scan: skipped
        "typo-after": "gluekit: 1\nrecpie: ../r.yaml\n",  # its name says after-scan: fails
    }
    for stem, text in sidecars.items():
        _touch(scans / f"{stem}.ply")
        _touch(scans / f"{stem}.gluekit.yaml", text)
    _touch(scans / "b" / "z-1.ply")
    _touch(scans / "y-after.ply")  # no sidecar: paired by its name
    got = plan(scans, None, get_registry())
    planned = {i.rel: i for i in got.items}
    after = {i.rel: i for i in got.inspections}
    assert set(planned) == {"planned-after.ply", "typo.ply", "b/z-1.ply"}
    assert planned["planned-after.ply"].recipe_path.resolve() == recipe.resolve()
    assert "inspectt" in planned["typo.ply"].skip_reason  # skipped, as any bad sidecar of a scan
    assert "did you mean `inspect`" in planned["typo.ply"].skip_reason
    assert after["sealed.ply"].before == "b/z-1" and not after["sealed.ply"].skip_reason
    assert after["x-after.ply"].before == "b/z-1" and not after["x-after.ply"].skip_reason
    assert after["y-after.ply"].before == "y" and not after["y-after.ply"].paired_by
    assert after["sealed.ply"].paired_by.endswith("sealed.gluekit.yaml")
    expect = {
        "outside.ply": ("outside.gluekit.yaml", "inspect.plan_of", "outside the batch folder"),
        "itself.ply": ("itself.gluekit.yaml", "inspect.plan_of", "this after-scan itself"),
        "both.ply": ("both.gluekit.yaml:2:", "'recipe' with 'inspect'", "plan's recipe"),
        "notamap.ply": ("notamap.gluekit.yaml:2:", "inspect", "expected {plan_of: SCAN}"),
        "typo-after.ply": ("typo-after.gluekit.yaml:2:", "'recpie'", "did you mean `recipe`"),
    }
    for rel, parts in expect.items():
        why = after[rel].skip_reason
        assert all(p in why for p in parts), (rel, why)
    assert set(after) == {"sealed.ply", "x-after.ply", "y-after.ply", *expect}
