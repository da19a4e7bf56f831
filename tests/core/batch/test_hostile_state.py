"""Hostile state around a batch (issue 20): full disks, damaged ledgers, Ctrl-C, closed
pipes and warnings; the batch neither lies (released without its report) nor crashes."""

from __future__ import annotations

import errno
import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

import gluekit.atomic
from gluekit.batch import run_batch
from gluekit.cli import main

from .conftest import read_result, stepped_scan, write_recipe

GLUEKIT = [sys.executable, "-m", "gluekit.cli"]
REPORT = "reports: [{plugin: t_report, size_kb: %d}]\n"


def _dead_links(out: Path) -> list[str]:
    """Relative links of OUT/index.html that point at no file."""
    page = (out / "index.html").read_text()
    links = [h for h in re.findall(r'href="([^"]+)"', page) if h != "#"]
    return [h for h in links if not (out / h).is_file()]


def _complete(out: Path, sid: str) -> bool:
    result = read_result(out, sid)
    return all((out / sid / name).is_file() for name in result["outputs"])


def _fail_writes(monkeypatch: pytest.MonkeyPatch, scan_id: str, name: str) -> list[Path]:
    """Atomic writes of ``name`` (a file name or ``programs``) for ``scan_id``: ENOSPC."""
    real = gluekit.atomic.open_atomic
    hits: list[Path] = []

    def full(path: Path, *args: object, **kw: object):  # type: ignore[no-untyped-def]
        p = Path(path)
        in_scan = any(part == scan_id for part in p.parts[-3:])
        if in_scan and name in (p.name, p.parent.name):
            hits.append(p)
            raise OSError(errno.ENOSPC, "No space left on device", str(p))
        return real(path, *args, **kw)

    monkeypatch.setattr(gluekit.atomic, "open_atomic", full)
    return hits


@pytest.mark.parametrize("where", ["report.html", "programs", "log.txt", "result.json"])
def test_no_release_without_every_output_and_the_rerun_makes_it(
    tmp_path: Path, cell: Path, monkeypatch: pytest.MonkeyPatch, where: str
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    recipe = write_recipe(tmp_path / "r.yaml", extra=REPORT % 8)
    stepped_scan(scans / "full.ply")
    stepped_scan(scans / "fine.ply", seed=1)
    hits = _fail_writes(monkeypatch, "full", where)
    s = run_batch(scans, out, recipe, cell, progress=False)
    assert hits
    by = {r["scan_id"]: r for r in s.rows}
    assert by["fine"]["status"] == "released" and _complete(out, "fine")
    assert by["full"]["status"] == "failed" and by["full"].get("retry") is True
    assert "No space left on device" in " ".join(by["full"]["reasons"])
    assert not (out / "full").exists() and not list(out.glob(".staging-*"))
    assert _dead_links(out) == [] and 'href="fine/report.html"' in (out / "index.html").read_text()
    monkeypatch.undo()
    again = run_batch(scans, out, recipe, cell, progress=False)
    assert again.unchanged == 1 and again.counts == {"released": 2}
    assert _complete(out, "full") and (out / "full" / "report.html").is_file()


def test_a_report_that_breaks_for_another_reason_holds_back_the_release(
    tmp_path: Path, cell: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    recipe = write_recipe(tmp_path / "r.yaml", extra=REPORT % 4)
    stepped_scan(scans / "a.ply")
    real = gluekit.atomic.open_atomic

    def broken(path: Path, *args: object, **kw: object):  # type: ignore[no-untyped-def]
        if Path(path).name == "report.html":
            raise ValueError("the page template is broken")
        return real(path, *args, **kw)

    monkeypatch.setattr(gluekit.atomic, "open_atomic", broken)
    (row,) = run_batch(scans, out, recipe, cell, progress=False).rows
    assert row["status"] == "failed" and not row.get("retry")
    assert "report[0]:t_report failed" in " ".join(row["reasons"])
    assert read_result(out, "a")["status"] == "failed" and _dead_links(out) == []


def test_batch_level_writes_on_a_full_disk_do_not_stop_the_batch(
    tmp_path: Path, recipe: Path, cell: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "a.ply")
    real = gluekit.atomic.open_atomic

    def full(path: Path, *args: object, **kw: object):  # type: ignore[no-untyped-def]
        if Path(path).name in ("index.html", "batch.json"):
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, *args, **kw)

    monkeypatch.setattr(gluekit.atomic, "open_atomic", full)
    s = run_batch(scans, out, recipe, cell, progress=False)
    assert s.counts == {"released": 1}
    log = (out / "batch.log").read_text()
    assert "could not write batch.json" in log and "could not write index.html" in log


@pytest.fixture
def tiny_tmpfs(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A 3 MB tmpfs at tmp_path/mnt (skipped where mounting is not permitted)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    proc = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mnt)], capture_output=True
    )
    if proc.returncode != 0:
        pytest.skip(f"mount not permitted here: {proc.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_a_real_full_disk_releases_only_complete_scans(
    tmp_path: Path, cell: Path, tiny_tmpfs: Path
) -> None:
    scans, out = tmp_path / "scans", tiny_tmpfs / "out"
    recipe = write_recipe(tmp_path / "r.yaml", extra=REPORT % 1200)  # 2 fit in 3 MB
    for i in range(5):
        stepped_scan(scans / f"p{i}.ply", seed=i)
    s = run_batch(scans, out, recipe, cell, progress=False)
    released = {r["scan_id"] for r in s.rows if r["status"] == "released"}
    failed = {r["scan_id"] for r in s.rows if r["status"] == "failed"}
    assert released and failed and released | failed == {f"p{i}" for i in range(5)}
    for sid in released:
        assert _complete(out, sid) and (out / sid / "report.html").stat().st_size > 1_200_000
    for row in s.rows:
        if row["status"] == "failed":
            assert row.get("retry") is True and "No space left" in " ".join(row["reasons"])
            assert not (out / row["scan_id"]).exists()
    if (out / "index.html").is_file():
        assert _dead_links(out) == []
    subprocess.run(["mount", "-o", "remount,size=60m", str(tiny_tmpfs)], check=True)
    again = run_batch(scans, out, recipe, cell, progress=False)
    assert again.counts == {"released": 5} and again.unchanged == len(released)
    assert all(_complete(out, f"p{i}") for i in range(5)) and _dead_links(out) == []


def _damage(ledger: Path, how: str) -> None:
    if how == "garbage":
        ledger.write_bytes(os.urandom(3000))
    elif how == "truncated":
        data = ledger.read_bytes()
        ledger.write_bytes(data[: len(data) // 2])
    else:  # a valid SQLite file, but not a gluekit ledger
        ledger.unlink()
        db = sqlite3.connect(ledger)
        db.execute("CREATE TABLE runs (x INTEGER)")
        db.commit()
        db.close()


@pytest.mark.parametrize("how", ["garbage", "truncated", "foreign"])
def test_a_damaged_ledger_is_moved_aside_and_rebuilt(
    tmp_path: Path, scans: Path, recipe: Path, cell: Path, how: str
) -> None:
    out = tmp_path / "out"
    for i in range(12):  # enough runs for the ledger to span several pages
        stepped_scan(scans / "more" / f"q{i}.ply", seed=10 + i, n=1500)
    first = run_batch(scans, out, recipe, cell, progress=False)
    n = len(first.rows)
    _damage(out / "ledger.sqlite", how)
    lines: list[str] = []
    again = run_batch(scans, out, recipe, cell, progress=False, log=lines.append)
    assert again.unchanged == n and again.counts == first.counts  # nothing redone
    text = "\n".join(lines)
    assert "was damaged" in text and f"rebuilt from {n} result.json" in text
    (aside,) = out.glob("ledger.sqlite.corrupt-*")
    assert aside.stat().st_size > 0 and aside.name in text
    db = sqlite3.connect(out / "ledger.sqlite")
    try:
        assert db.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == n
    finally:
        db.close()


def _recorded(ledger: Path) -> int:
    try:
        db = sqlite3.connect(f"file:{ledger}?mode=ro", uri=True, timeout=5)
        try:
            return int(db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
        finally:
            db.close()
    except sqlite3.Error:
        return 0


def _slow_batch(tmp_path: Path, cell: Path) -> tuple[Path, Path, Path, Path]:
    """Two quick scans (a*) and two that wait in t_waits until interrupted (b*)."""
    scans, out, started = tmp_path / "scans", tmp_path / "out", tmp_path / "started"
    started.mkdir()
    slow = write_recipe(tmp_path / "slow.yaml", extract="t_waits")
    waits = f"{{plugin: t_waits, marker: {started}, only: 'b*'}}"
    slow.write_text(slow.read_text().replace("{plugin: t_waits}", waits))
    for name in ("a0", "a1"):
        stepped_scan(scans / f"{name}.ply")
    for name in ("b0", "b1"):
        stepped_scan(scans / f"{name}.ply", seed=3)
    return scans, out, started, slow


@pytest.mark.slow
@pytest.mark.parametrize("jobs", [1, 2])
def test_ctrl_c_prints_one_line_cleans_up_and_exits_130(
    tmp_path: Path, cell: Path, jobs: int
) -> None:
    scans, out, started, slow = _slow_batch(tmp_path, cell)
    args = [*GLUEKIT, "batch", str(scans), "--recipe", str(slow), "--cell", str(cell)]
    args += ["-o", str(out), "--jobs", str(jobs)]
    proc = subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    deadline = time.monotonic() + 60

    def ready() -> bool:  # a slow scan is running and both quick ones are recorded
        return bool(list(started.iterdir())) and _recorded(out / "ledger.sqlite") == 2

    while not ready() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert ready(), proc.communicate(timeout=5)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    _, err = proc.communicate(timeout=30)
    text = err.decode()
    assert proc.returncode == 130, text
    assert text.count("\n") == 1 and "interrupted" in text and "Traceback" not in text
    assert not list(out.glob(".staging-*")) and not list(out.rglob(".tmp-*"))
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["a0", "a1"]
    for name in (p.name for p in started.iterdir()):  # the waiting workers are gone
        assert not Path(f"/proc/{name}").exists() or int(name) == proc.pid
    db = sqlite3.connect(out / "ledger.sqlite")
    try:
        runs = db.execute("SELECT scan_id, status FROM runs ORDER BY scan_id").fetchall()
        (counts,) = db.execute("SELECT counts FROM batches").fetchone()
    finally:
        db.close()
    assert runs == [("a0", "released"), ("a1", "released")]
    assert json.loads(counts).get("interrupted") == 1
    assert "interrupted: 2 of 4 scan(s) finished" in (out / "batch.log").read_text()


@pytest.mark.slow
def test_a_closed_stdout_does_not_stop_the_batch(tmp_path: Path, cell: Path) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    recipe = write_recipe(tmp_path / "r.yaml", extract="t_waits")
    recipe.write_text(
        recipe.read_text().replace("{plugin: t_waits}", "{plugin: t_waits, seconds: 0.3}")
    )
    for i in range(4):
        stepped_scan(scans / f"p{i}.ply", seed=i)
    args = [
        *GLUEKIT,
        "batch",
        str(scans),
        "--recipe",
        str(recipe),
        "--cell",
        str(cell),
        "-o",
        str(out),
    ]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stdout.readline().startswith(b"batch: 4 scan(s)")
    proc.stdout.close()  # `| head -1`
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and err.decode() == ""
    done = json.loads((out / "batch.json").read_text())
    assert done["counts"] == {"released": 4}
    assert "batch: 4 scan(s)" in (out / "batch.log").read_text()


def test_numpy_warnings_go_to_the_scan_messages_not_stderr(tmp_path: Path, cell: Path) -> None:
    recipe = write_recipe(tmp_path / "r.yaml", extract="t_warns")
    scan = stepped_scan(tmp_path / "w.ply")
    out = tmp_path / "out"
    args = [
        *GLUEKIT,
        "run",
        str(scan),
        "--recipe",
        str(recipe),
        "--cell",
        str(cell),
        "-o",
        str(out),
    ]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "Warning" not in proc.stderr and proc.stderr == ""
    result = read_result(out, "w")
    (msg,) = [m for m in result["messages"] if "RuntimeWarning" in m["text"]]
    assert msg["level"] == "warning" and msg["stage"] == "extract"
    assert "invalid value encountered in divide" in msg["text"]


def test_cli_on_a_damaged_ledger_exits_normally(
    tmp_path: Path, scans: Path, recipe: Path, cell: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    args = ["batch", str(scans), "--recipe", str(recipe), "--cell", str(cell), "-o", str(out)]
    assert main(args) == 0
    (out / "ledger.sqlite").write_bytes(b"\0" * 4096)
    assert main(args) == 0
    text = capsys.readouterr()
    assert "Traceback" not in text.err and "moved it to ledger.sqlite.corrupt-" in text.out
