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
@pytest.mark.parametrize("n_cells", [1, 2])
def test_sigkill_mid_batch_then_restart(
    tmp_path: Path, recipe: Path, cell: Path, n_cells: int
) -> None:
    """Killed and restarted, every (scan, cell) pair is done exactly once."""
    scans, out = tmp_path / "scans", tmp_path / "out"
    for i in range(N_SCANS):
        stepped_scan(scans / f"p{i:02d}.ply", seed=i, n=60000)
    cells = [cell]
    if n_cells == 2:
        other = tmp_path / "cells" / "second.yaml"
        other.write_text(cell.read_text().replace("name: text-cell", "name: second-cell"))
        cells.append(other)
    cmd = [sys.executable, "-m", "gluekit.cli", "batch", str(scans), "--recipe", str(recipe)]
    cmd += [arg for c in cells for arg in ("--cell", str(c))]
    cmd += ["-o", str(out), "--jobs", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while _recorded(out / "ledger.sqlite") < 3 and time.monotonic() < deadline:
        assert proc.poll() is None, "the batch ended before it could be killed"
        time.sleep(0.02)
    workers = _children(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    first = _recorded(out / "ledger.sqlite")
    assert 3 <= first < N_SCANS * n_cells
    for _ in range(100):  # the workers die with the batch (no orphan keeps writing)
        if not any(_alive(w) for w in workers):
            break
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers)

    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"{N_SCANS * n_cells} released" in done.stdout
    db = sqlite3.connect(out / "ledger.sqlite")
    per_pair = {
        (r, c): n
        for r, c, n in db.execute("SELECT rel_path, cell, COUNT(*) FROM runs GROUP BY 1, 2")
    }
    db.close()
    names = ["text-cell", "second-cell"][:n_cells]
    expected = {(f"p{i:02d}.ply", c): 1 for i in range(N_SCANS) for c in names}
    assert per_pair == expected  # none lost or redone
    assert not list(out.rglob(".staging-*")) and not list(out.rglob(".tmp-*"))
    for i in range(N_SCANS):
        for c in names:
            folder = out / f"p{i:02d}" / (c if n_cells > 1 else "")
            result = json.loads((folder / "result.json").read_text())
            assert validate_result(result) == []
            assert_seam_on_corner(result)
            program = folder / "programs" / f"P{i:02d}.txt"
            assert program.read_bytes().endswith(b"END\r\n")
