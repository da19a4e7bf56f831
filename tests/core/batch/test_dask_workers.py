"""A distributed batch on workers in other working directories (issue 17.8).

Two ``dask worker`` processes started in their own empty folders run a batch given
relative paths: tasks carry absolute paths, so the outputs are the same as a local
run. A worker that cannot see the output folder (a mount namespace that hides it,
where the machine allows one) refuses the batch before the first scan.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from gluekit.batch import run_batch
from gluekit.errors import RecipeError

from .conftest import comparable, read_result, stepped_scan

pytestmark = pytest.mark.slow


def _wait_workers(address: str, n: int, timeout_s: float = 60.0) -> None:
    from distributed import Client

    with Client(address, timeout="20s") as client:
        client.wait_for_workers(n, timeout=timeout_s)


@pytest.fixture
def scheduler() -> Iterator[str]:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=0, processes=True, dashboard_address=None, scheduler_port=0
    ) as cluster:
        yield cluster.scheduler_address


def _worker(address: str, cwd: Path, prefix: list[str] | None = None) -> subprocess.Popen:
    cwd.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1"]
    cmd += ["--no-dashboard", "--local-directory", str(cwd)]
    return subprocess.Popen(
        [*(prefix or []), *cmd], cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        p.terminate()
    for p in procs:
        try:
            p.wait(20)
        except subprocess.TimeoutExpired:
            p.kill()


def test_workers_in_other_working_directories_run_a_batch_given_relative_paths(
    tmp_path: Path,
    recipe: Path,
    cell: Path,
    scheduler: str,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    work = tmp_path / "here"
    for i in range(3):
        stepped_scan(work / "scans" / f"p{i}.ply", seed=i)
    local = run_batch(work / "scans", tmp_path / "local", recipe, cell, progress=False)
    procs = [_worker(scheduler, tmp_path / f"w{i}") for i in range(2)]
    try:
        _wait_workers(scheduler, 2)
        monkeypatch.chdir(work)  # the batch's own working directory; the workers have theirs
        s = run_batch(Path("scans"), Path("out"), recipe, cell, scheduler=scheduler, progress=False)
    finally:
        _stop(procs)
    assert s.counts == {"released": 3}
    for row in local.rows:
        sid = row["scan_id"]
        assert comparable(read_result(work / "out", sid)) == comparable(
            read_result(tmp_path / "local", sid)
        )
    assert not list((tmp_path / "w0").rglob("result.json"))  # nothing went astray


def test_a_worker_that_cannot_see_the_output_folder_refuses_the_batch(
    tmp_path: Path, recipe: Path, cell: Path, scheduler: str
) -> None:
    unshare = shutil.which("unshare")
    hidden = tmp_path / "out"
    hidden.mkdir()
    empty = tmp_path / "empty"
    empty.mkdir()
    if unshare is None:
        pytest.skip("needs unshare(1) to give a worker a mount namespace")
    probe = subprocess.run(
        [unshare, "-m", "--propagation", "private", "mount", "--bind", str(empty), str(hidden)],
        capture_output=True,
        check=False,
    )
    if probe.returncode != 0:
        pytest.skip(f"mount namespaces not permitted here: {probe.stderr.decode()[:80]}")
    stepped_scan(tmp_path / "scans" / "p.ply")
    script = f'mount --bind {empty} {hidden} && exec "$@"'
    prefix = [unshare, "-m", "--propagation", "private", "sh", "-c", script, "sh"]
    procs = [_worker(scheduler, tmp_path / "w", prefix)]
    try:
        _wait_workers(scheduler, 1)
        t0 = time.monotonic()
        with pytest.raises(RecipeError) as err:
            run_batch(tmp_path / "scans", hidden, recipe, cell, scheduler=scheduler, progress=False)
    finally:
        _stop(procs)
    text = str(err.value)
    assert "Dask worker tcp://" in text and "cannot read the output folder's probe" in text
    assert "same absolute paths" in text and time.monotonic() - t0 < 60
    assert not (hidden / "p").exists()  # no scan ran
