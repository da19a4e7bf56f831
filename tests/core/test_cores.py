"""gluekit.cores.fork_map: the results, messages and errors of one loop, over forked children."""

from __future__ import annotations

import logging
import os
import threading
import warnings
from typing import Any

import pytest

from gluekit import cores
from gluekit.plugin import RunContext


@pytest.fixture
def two_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fork as on a machine with (at least) two usable cores, whatever this one has."""
    if "fork" not in cores.mp.get_all_start_methods():
        pytest.skip("no fork on this platform")
    monkeypatch.setattr(cores, "usable_cores", lambda: 2)


def _work(item: int, ctx: RunContext | None) -> tuple[int, int]:
    """(item², the pid that computed it), with a warning message for odd items."""
    if ctx is not None and item % 2:
        ctx.warn(f"item {item} is odd")
    return item * item, os.getpid()


#: set by a forked child once it has done an item; the parent's items wait for it, so the
#: test does not depend on how fast a child starts (the parent could otherwise take every
#: item of a quick map before the child runs: both processes would not be seen working)
_A_CHILD_WORKED: Any = None
_PARENT = 0


def _work_beside_a_child(item: int, ctx: RunContext | None) -> tuple[int, int]:
    """``_work``, the parent's items only once a child has done one."""
    if os.getpid() != _PARENT:
        _A_CHILD_WORKED.set()
    else:
        _A_CHILD_WORKED.wait(timeout=60.0)
    return _work(item, ctx)


def _ordered_map_in_this_process(conn: Any) -> None:
    """Send fork_map's output of ``_work_beside_a_child`` over 40 items here, as on two cores."""
    global _A_CHILD_WORKED, _PARENT
    _A_CHILD_WORKED, _PARENT = cores.mp.get_context("fork").Event(), os.getpid()
    cores.usable_cores = lambda: 2
    records: list[logging.LogRecord] = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = records.append  # type: ignore[method-assign]
    logging.getLogger("gluekit").addHandler(handler)
    ctx = RunContext(stage="check[0]:reach")
    out = cores.fork_map(_work_beside_a_child, list(range(40)), ctx)
    conn.send(
        {
            "values": [v for v, _ in out],
            "pids": {pid for _, pid in out},
            "messages": [(m.text, m.level, m.stage) for m in ctx.messages],
            "logged": [r.getMessage() for r in records],
        }
    )


def test_results_and_messages_in_item_order() -> None:
    """In a fresh interpreter, not a daemon (a pool's worker is one): the test process may
    hold other threads (an earlier test's Dask loop), where fork_map rightly runs serially."""
    if "fork" not in cores.mp.get_all_start_methods():
        pytest.skip("no fork on this platform")
    spawn = cores.mp.get_context("spawn")
    mine, theirs = spawn.Pipe()
    proc = spawn.Process(target=_ordered_map_in_this_process, args=(theirs,), daemon=False)
    proc.start()
    try:
        assert mine.poll(120.0), "the fresh process sent nothing in 120 s"
        got = mine.recv()
    finally:
        proc.join(10.0)
        proc.kill()
    items = list(range(40))
    assert got["values"] == [i * i for i in items]
    assert len(got["pids"]) == 2  # both processes took items
    expected = [f"item {i} is odd" for i in items if i % 2]
    assert got["messages"] == [(t, "warning", "check[0]:reach") for t in expected]
    assert got["logged"] == [f"[check[0]:reach] {t}" for t in expected]  # ctx.logger


def test_serial_without_fork_safety(two_cores: None) -> None:
    """Another Python thread running: no child (its locks would be copied held)."""
    before = cores.fork_workers()  # 1 already when an earlier test left a thread running
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert cores.fork_workers() == 1
        out = cores.fork_map(_work, [1, 2, 3])
    finally:
        stop.set()
        other.join()
    assert {pid for _, pid in out} == {os.getpid()}
    assert cores.fork_workers() == before


def _fails_in_child(item: int, ctx: object) -> int:
    if item == 3:
        raise ValueError(f"item {item} cannot be done (pid {os.getpid()})")
    return item


def test_an_item_raising_in_a_child_raises_here(two_cores: None) -> None:
    with pytest.raises(ValueError, match=f"item 3 cannot be done \\(pid {os.getpid()}\\)"):
        cores.fork_map(_fails_in_child, list(range(8)))


def _warns(item: int, ctx: object) -> int:
    warnings.warn(f"careful with {item}", RuntimeWarning, stacklevel=1)
    return item


def test_a_childs_python_warnings_are_issued_here(two_cores: None) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert cores.fork_map(_warns, list(range(6))) == list(range(6))
    assert sorted(str(w.message) for w in caught) == [f"careful with {i}" for i in range(6)]
