"""A batch killed with SIGKILL mid-run and started again loses, duplicates and corrupts nothing."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gluekit.result import validate_result

from .conftest import assert_seam_on_corner, stepped_scan

N_SCANS = 10


def _recorded(ledger: Path) -> int:
    if not ledger.is_file():
        return 0
    try:
        db = sqlite3.connect(f"file:{ledger}?mode=ro", uri=True, timeout=5)
        try:
            return int(db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
        finally:
            db.close()
    except sqlite3.Error:
        return 0


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc")
def test_sigkill_mid_batch_then_restart(tmp_path: Path, recipe: Path, cell: Path) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    for i in range(N_SCANS):
        stepped_scan(scans / f"p{i:02d}.ply", seed=i, n=60000)
    cmd = [
        sys.executable,
        "-m",
        "gluekit.cli",
        "batch",
        str(scans),
        "--recipe",
        str(recipe),
        "--cell",
        str(cell),
        "-o",
        str(out),
        "--jobs",
        "2",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while _recorded(out / "ledger.sqlite") < 3 and time.monotonic() < deadline:
        assert proc.poll() is None, "the batch ended before it could be killed"
        time.sleep(0.02)
    workers = _children(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    first = _recorded(out / "ledger.sqlite")
    assert 3 <= first < N_SCANS
    for _ in range(100):  # the workers die with the batch (no orphan keeps writing)
        if not any(_alive(w) for w in workers):
            break
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers)

    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"{N_SCANS} released" in done.stdout
    db = sqlite3.connect(out / "ledger.sqlite")
    per_scan = dict(db.execute("SELECT rel_path, COUNT(*) FROM runs GROUP BY rel_path"))
    db.close()
    assert per_scan == {f"p{i:02d}.ply": 1 for i in range(N_SCANS)}  # none lost or redone
    assert not list(out.glob(".staging-*")) and not list(out.rglob(".tmp-*"))
    for i in range(N_SCANS):
        result = json.loads((out / f"p{i:02d}" / "result.json").read_text())
        assert validate_result(result) == []
        assert_seam_on_corner(result)
        assert (out / f"p{i:02d}" / "programs" / f"P{i:02d}.txt").read_bytes().endswith(b"END\r\n")
