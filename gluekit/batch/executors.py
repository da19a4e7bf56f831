"""Where the batch's scans run: in-process, local processes, or a Dask cluster.

Every executor runs ``fn(task)`` for each task and yields ``(task, result,
error)`` as runs finish, in completion order; ``error`` is the exception of a
run that could not complete (a worker that died, a lost connection), with
``result`` None. ``fn`` and the tasks must be picklable (module-level
function, plain data), the same for all three, so outputs are identical.

- ``InlineExecutor``: one at a time in this process (``--jobs 1``).
- ``ProcessExecutor``: ``concurrent.futures.ProcessPoolExecutor`` with the
  ``spawn`` start method (no forked locks or open3d state); a pool broken by a
  dying worker is rebuilt and its unfinished tasks resubmitted once. On Linux
  workers die with the parent (``PR_SET_PDEATHSIG``), so a killed batch
  leaves no orphan still writing.
- ``DaskExecutor``: ``distributed.Client(address)`` (imported here, lazily).
  Workers must see the scan and output folders at the same absolute paths (a
  shared file system): tasks carry absolute paths, and before the first scan
  ``check_shared`` has every worker read a probe file the batch writes into the
  output folder and list the scan folder; a worker that cannot refuses the batch
  (exit 2) with its address and what it could not see.

``abort()`` stops what is running, for Ctrl-C: local workers ignore SIGINT
(the batch process alone decides) and are terminated; Dask futures are cancelled.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import secrets
import signal
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Protocol

Outcome = tuple[Any, Any, BaseException | None]
#: Seconds to wait for a Dask scheduler before the batch gives up (exit 2).
DASK_CONNECT_TIMEOUT_S = 20.0


class Executor(Protocol):
    """Runs ``fn(task)`` for every task; yields ``(task, result, error)`` as they finish."""

    workers: int

    def run(self, fn: Callable[[Any], Any], tasks: list[Any]) -> Iterator[Outcome]: ...

    def close(self) -> None: ...

    def abort(self) -> None: ...


class InlineExecutor:
    """Run tasks one after another in this process."""

    workers = 1

    def run(self, fn: Callable[[Any], Any], tasks: list[Any]) -> Iterator[Outcome]:
        """Yield each task's outcome in order; only a bug in ``fn`` propagates."""
        for task in tasks:
            yield task, fn(task), None

    def close(self) -> None:
        """Nothing to release."""

    def abort(self) -> None:
        """Nothing runs beside the caller."""


def _die_with_parent() -> None:
    """Pool initializer: ignore Ctrl-C (the batch decides); on Linux, die with the batch."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    # the batch may have died while this worker was starting, before the line above: the
    # signal is then never sent (prctl(2)), and the worker would run on as an orphan
    parent = multiprocessing.parent_process()
    if parent is not None and os.getppid() != parent.pid:
        os._exit(1)


class ProcessExecutor:
    """Run tasks in ``workers`` spawned local processes."""

    def __init__(self, workers: int) -> None:
        self.workers = max(1, int(workers))
        self._pool: ProcessPoolExecutor | None = None

    def _new_pool(self) -> ProcessPoolExecutor:
        ctx = multiprocessing.get_context("spawn")
        return ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_die_with_parent)

    def run(self, fn: Callable[[Any], Any], tasks: list[Any]) -> Iterator[Outcome]:
        """Yield outcomes as they complete.

        When a worker dies every unfinished task of the pool fails with it, so
        the culprit is unknown: the unfinished tasks are retried together once,
        then one at a time until the one that kills its worker alone is found
        (it yields its error), then the rest go on in parallel.
        """
        queue = list(range(len(tasks)))
        retried = isolate = False
        while queue:
            batch, queue = ([queue[0]], queue[1:]) if isolate else (queue, [])
            broken = []
            for i, result, err in self._round(fn, tasks, batch):
                if isinstance(err, BrokenProcessPool) and len(batch) > 1:
                    broken.append(i)
                else:
                    yield tasks[i], result, err
            if isolate and not broken and batch and self._pool is None:
                isolate, retried = False, False  # the culprit was found: parallel again
            if broken:
                isolate, retried = retried, True
                queue = sorted(broken) + queue

    def _round(
        self, fn: Callable[[Any], Any], tasks: list[Any], batch: list[int]
    ) -> Iterator[tuple[int, Any, BaseException | None]]:
        """Run ``batch`` on the pool; a broken pool is dropped (a new one next round)."""
        self._pool = self._pool or self._new_pool()
        futures: dict[Future, int] = {self._pool.submit(fn, tasks[i]): i for i in batch}
        broken = False
        while futures:
            finished, _ = wait(list(futures), return_when=FIRST_COMPLETED)
            for fut in finished:
                i = futures.pop(fut)
                err = fut.exception()
                broken = broken or isinstance(err, BrokenProcessPool)
                yield i, (None if err is not None else fut.result()), err
        if broken:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        """Shut the pool down."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def abort(self) -> None:
        """Terminate the workers now (their unfinished scans leave only staging folders)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for proc in procs:
            with contextlib.suppress(OSError, AttributeError):
                proc.terminate()
        for proc in procs:
            proc.join(10)
        pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Run tasks on a Dask distributed scheduler at ``address`` (or a given ``Client``)."""

    def __init__(self, address: str | None = None, client: Any = None) -> None:
        from distributed import Client

        self._own = client is None
        self.client = (
            client if client is not None else Client(address, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
        )
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        self._futures: list[Any] = []

    def run(self, fn: Callable[[Any], Any], tasks: list[Any]) -> Iterator[Outcome]:
        """Submit every task (``pure=False``: always run) and yield them as they finish."""
        from distributed import as_completed

        futures = {self.client.submit(fn, t, pure=False, retries=1): i for i, t in enumerate(tasks)}
        self._futures = list(futures)
        for fut in as_completed(list(futures)):
            i = futures[fut]
            try:
                yield tasks[i], fut.result(), None
            except Exception as err:  # a lost worker or connection: report, go on
                yield tasks[i], None, err

    def check_shared(self, folder: Path, out: Path) -> list[str]:
        """Why some worker cannot run this batch (empty: every one sees both folders)."""
        token = secrets.token_hex(8)
        probe = Path(out).absolute() / f".gluekit-probe-{token}"
        probe.write_text(token, encoding="utf-8")
        try:
            seen = self.client.run(_sees, str(Path(folder).absolute()), str(probe), token)
        finally:
            probe.unlink(missing_ok=True)
        return [f"Dask worker {addr}: {why}" for addr, why in sorted(seen.items()) if why]

    def close(self) -> None:
        """Close the client if this executor opened it."""
        if self._own:
            self.client.close()

    def abort(self) -> None:
        """Cancel every submitted task (those running finish on their worker)."""
        with contextlib.suppress(Exception):  # the connection may be gone already
            self.client.cancel(self._futures, force=True)


def _sees(folder: str, probe: str, token: str) -> str:
    """On a worker: "" when it sees the scan folder and the batch's probe file, else why."""
    try:
        if not Path(folder).is_dir():
            return f"cannot see the scan folder {folder}"
        if Path(probe).read_text(encoding="utf-8") != token:
            return f"sees another file at {probe}"
    except OSError as err:
        return f"cannot read the output folder's probe {probe}: {err.strerror or err}"
    return ""


def make_executor(jobs: int = 1, scheduler: str | None = None) -> Executor:
    """The executor for ``--jobs N`` / ``--scheduler ADDRESS``."""
    if scheduler:
        return DaskExecutor(scheduler)
    if jobs <= 1:
        return InlineExecutor()
    return ProcessExecutor(jobs)
