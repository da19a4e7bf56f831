"""The CPU cores this process may run on, and a map over them for independent items.

One home for the rule: the process's affinity mask (``taskset``, a container's CPU
set), not the machine's core count, where the platform tells it; and for when a stage
may fork to use them (``fork_workers``).
"""

from __future__ import annotations

import gc
import logging
import multiprocessing as mp
import os
import threading
import warnings
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")

#: The logger of the copies of a context that forked items run with: their messages are
#: replayed, in item order, on the caller's context (the log is written once, in order).
_QUIET = logging.getLogger("gluekit.cores.quiet")
_QUIET.addHandler(logging.NullHandler())
_QUIET.propagate = False


def usable_cores() -> int:
    """The CPU cores this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def fork_workers(limit: int | None = None) -> int:
    """Processes a stage may split its work over (``usable_cores``, at most ``limit``);
    1 where forking is not safe: a platform without fork, a daemon process (Dask's
    workers: no children) or one with another Python thread running (its locks would be
    copied held)."""
    safe = "fork" in mp.get_all_start_methods() and not mp.current_process().daemon
    if not safe or threading.active_count() != 1:
        return 1
    return usable_cores() if limit is None else max(1, min(limit, usable_cores()))


def fork_map(fn: Callable[[T, Any], R], items: Sequence[T], ctx: Any = None) -> list[R]:
    """``[fn(item, ctx) for item in items]`` on this process and forked children
    (``fork_workers``), each taking the next item not yet taken, so uneven items balance.

    For items that are independent and cost tens of milliseconds or more (a child shares
    the process's memory copy-on-write; its results come back pickled when it is done).
    ``ctx`` (a ``RunContext`` or None; anything else runs serially): every item gets a
    copy that collects its messages, recorded on ``ctx`` (and logged) in item order once
    all are done, as one loop would; Python warnings of a child's items are re-issued
    here. An item that raises in a child (or a child that dies) is computed again here,
    so its error is raised in this process. Serial where forking is unsafe or there are
    fewer than two items.
    """
    from gluekit.plugin import RunContext

    items = list(items)
    n = min(fork_workers(), len(items))
    if n < 2 or (ctx is not None and not isinstance(ctx, RunContext)):
        return [fn(item, ctx) for item in items]
    fork = mp.get_context("fork")
    lock, taken = fork.Lock(), fork.RawValue("l", 0)

    def claim() -> int | None:
        with lock:
            i = taken.value
            if i >= len(items):
                return None
            taken.value = i + 1
        return i

    def one(i: int) -> tuple[Any, list[Any]]:
        sub = None if ctx is None else replace(ctx, messages=[], logger=_QUIET)
        return fn(items[i], sub), ([] if sub is None else sub.messages)

    gc.freeze()  # the children's collections leave the objects as they are: no page copies
    try:
        children = [_start_child(fork, claim, one) for _ in range(n - 1)]
    finally:
        gc.unfreeze()
    done: dict[int, tuple[Any, list[Any]]] = {}
    try:
        while (i := claim()) is not None:
            done[i] = one(i)
    except BaseException:
        for child, _ in children:
            child.kill()
        raise
    finally:
        for child, conn in children:
            for i, out, caught in _receive(conn):
                done[i] = out
                for message, category, filename, lineno in caught:
                    warnings.warn_explicit(message, category, filename, lineno)
            child.join()
    results = []
    for i in range(len(items)):
        value, messages = done[i] if i in done else one(i)  # a failed child's item
        for m in messages:
            ctx.messages.append(m)
            ctx.logger.log(logging.getLevelName(m.level.upper()), "[%s] %s", m.stage, m.text)
        results.append(value)
    return results


def _start_child(fork: Any, claim: Callable[[], int | None], one: Callable) -> tuple[Any, Any]:
    """A forked child running ``one`` on the items it claims: (process, receiving pipe)."""
    mine, theirs = fork.Pipe(duplex=False)
    child = fork.Process(target=_child, args=(claim, one, theirs), daemon=True)
    child.start()
    theirs.close()
    return child, mine


def _child(claim: Callable[[], int | None], one: Callable, conn: Any) -> None:
    """In a forked child: ``one`` on each item it claims, until none is left or one
    raises (the parent computes that one itself); then sends [(index, result, warnings)]
    (all at once: a full pipe must not stop it while the parent is still busy)."""
    out = []
    try:
        while (i := claim()) is not None:
            with warnings.catch_warnings(record=True) as caught:
                value = one(i)
            out.append((i, value, [(w.message, w.category, w.filename, w.lineno) for w in caught]))
    except BaseException:  # the parent redoes the item and raises its error
        pass  # (or is interrupted too): a child says nothing itself
    finally:
        try:
            conn.send(out)
        finally:
            conn.close()


def _receive(conn: Any) -> list[tuple[int, Any, list[Any]]]:
    """What a child sent before it closed its pipe ([] when it died first)."""
    try:
        return conn.recv()
    except (EOFError, OSError):
        return []
    finally:
        conn.close()
