"""Executors, staging recovery, ledger and progress in isolation."""

from __future__ import annotations

from pathlib import Path

import pytest

from gluekit.batch import lock_output, run_batch
from gluekit.batch.executors import InlineExecutor, ProcessExecutor
from gluekit.batch.ledger import Ledger
from gluekit.cli import main
from gluekit.staging import clean_stale, new_stage, publish

from ._tasks import square_or_die


def test_process_executor_survives_a_dying_worker() -> None:
    ex = ProcessExecutor(2)
    try:
        got = {t: (r, e) for t, r, e in ex.run(square_or_die, [1, 2, -1, 3, 4])}
    finally:
        ex.close()
    assert {t: r for t, (r, e) in got.items() if e is None} == {1: 1, 2: 4, 3: 9, 4: 16}
    assert got[-1][0] is None and got[-1][1] is not None
    assert list(InlineExecutor().run(square_or_die, [2, 3])) == [(2, 4, None), (3, 9, None)]


def _folder(path: Path, text: str) -> Path:
    path.mkdir(parents=True)
    (path / "result.json").write_text(text)
    return path


def test_clean_stale_recovers_every_kill_point(tmp_path: Path) -> None:
    out = tmp_path / "out"
    # killed between the two renames of publish: the new folder is complete, put it in place
    stage = new_stage(out, "a")
    (stage / "result.json").write_text("new")
    _folder(stage.parent / ".previous", "old")
    # killed between the renames while the new one is incomplete: the old one comes back
    stage_b = new_stage(out, "b")
    (stage_b / "log.txt").write_text("half")
    _folder(stage_b.parent / ".previous", "old-b")
    # killed mid-run with the old output in place: the old one stays, the stage goes
    _folder(out / "c", "old-c")
    (new_stage(out, "c") / "log.txt").write_text("half")
    assert len(clean_stale(out)) == 3
    assert (out / "a" / "result.json").read_text() == "new"
    assert (out / "b" / "result.json").read_text() == "old-b"
    assert (out / "c" / "result.json").read_text() == "old-c"
    assert sorted(p.name for p in out.iterdir()) == ["a", "b", "c"]
    stage = new_stage(out, "c")
    (stage / "result.json").write_text("newer")
    publish(stage, out / "c")
    assert (out / "c" / "result.json").read_text() == "newer"
    assert sorted(p.name for p in out.iterdir()) == ["a", "b", "c"]


def test_ledger_done_needs_identical_inputs_and_a_final_status(tmp_path: Path) -> None:
    result = {
        "scan_id": "p",
        "status": "held",
        "scan": {"sha256": "s"},
        "recipe": {"sha256": "r", "name": "zed"},
        "cell": {"sha256": "c"},
        "versions": {"gluekit": "1"},
        "seams": [{"fit": {"max_mm": 0.2}}, {"fit": {"max_mm": 0.5}}, {"fit": None}],
        "timings_s": {"total": 1.5},
    }
    with Ledger(tmp_path / "l.sqlite") as led:
        led.begin_batch(tmp_path, tmp_path)
        led.record("p.ply", result, started="t0")
        assert led.done("p.ply", "s", "r", "c", "1") is not None
        for args in (
            ("x", "r", "c", "1"),
            ("s", "x", "c", "1"),
            ("s", "r", None, "1"),
            ("s", "r", "c", "2"),
        ):
            assert led.done("p.ply", *args) is None
        led.record("p.ply", {**result, "status": "failed"}, started="t1", retry=True)
        assert led.done("p.ply", "s", "r", "c", "1") is None  # a transient failure: redo
        (h,) = led.history("zed")
        assert h["worst_deviation_mm"] == 0.5 and h["status"] == "held"
        assert led.db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_progress_bar_on_a_terminal_and_lock(
    tmp_path: Path, scans: Path, recipe: Path, cell: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines: list[str] = []
    run_batch(scans, tmp_path / "out", recipe, cell, log=lines.append, progress=True)
    err = capsys.readouterr().err
    assert "] 4/4 r4 h0 f0" in err and "#" * 30 in err
    assert lines == []  # a bar instead of log lines
    run_batch(scans, tmp_path / "out", recipe, cell, log=lines.append, progress=False)
    assert sum("(unchanged)" in ln for ln in lines) == 4
    held = lock_output(tmp_path / "out")
    try:
        args = ["batch", str(scans), "--recipe", str(recipe), "-o", str(tmp_path / "out")]
        assert main(args) == 2
        assert "another batch is writing" in capsys.readouterr().err
    finally:
        held.close()


def test_bag_folder_sidecar_by_either_stem(tmp_path: Path, recipe: Path) -> None:
    from gluekit.batch import plan
    from gluekit.registry import get_registry

    folder = tmp_path / "scans"
    for name in ("a.bag2", "b.bag2"):
        (folder / name).mkdir(parents=True)
        (folder / name / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (folder / "a.bag2.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {recipe}\n")
    (folder / "b.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {recipe}\n")
    items = plan(folder, None, get_registry()).items
    assert [(i.rel, i.recipe_path) for i in items] == [("a.bag2", recipe), ("b.bag2", recipe)]
