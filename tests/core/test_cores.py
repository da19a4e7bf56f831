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


def _in_a_child() -> bool:
    """Whether this item runs in a forked child (which says so); in the parent, first wait
    until a child has taken an item."""
    if os.getpid() != _PARENT:
        _A_CHILD_WORKED.set()
        return True
    _A_CHILD_WORKED.wait(timeout=60.0)
    return False


def _work_beside_a_child(item: int, ctx: RunContext | None) -> tuple[int, int]:
    """``_work``, the parent's items only once a child has done one."""
    _in_a_child()
    return _work(item, ctx)


def _ordered_map() -> dict[str, Any]:
    """fork_map's output of ``_work_beside_a_child`` over 40 items (see ``_send_from_here``)."""
    records: list[logging.LogRecord] = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = records.append  # type: ignore[method-assign]
    logging.getLogger("gluekit").addHandler(handler)
    ctx = RunContext(stage="check[0]:reach")
    out = cores.fork_map(_work_beside_a_child, list(range(40)), ctx)
    return {
        "values": [v for v, _ in out],
        "pids": {pid for _, pid in out},
        "messages": [(m.text, m.level, m.stage) for m in ctx.messages],
        "logged": [r.getMessage() for r in records],
    }


def _send_from_here(conn: Any, name: str) -> None:
    """Run the module's function ``name`` here (a fresh interpreter), as on two cores, with
    the parent's items waiting for a child's first; send what it returns."""
    global _A_CHILD_WORKED, _PARENT
    _A_CHILD_WORKED, _PARENT = cores.mp.get_context("fork").Event(), os.getpid()
    cores.usable_cores = lambda: 2
    conn.send(globals()[name]())


def _in_a_fresh_process(name: str) -> Any:
    """What ``_send_from_here(name)`` sends, from a fresh interpreter that is not a daemon
    (a pool's worker is one): the test process may hold other threads (an earlier test's
    Dask loop), where fork_map rightly runs serially."""
    if "fork" not in cores.mp.get_all_start_methods():
        pytest.skip("no fork on this platform")
    spawn = cores.mp.get_context("spawn")
    mine, theirs = spawn.Pipe()
    proc = spawn.Process(target=_send_from_here, args=(theirs, name), daemon=False)
    proc.start()
    try:
        assert mine.poll(120.0), "the fresh process sent nothing in 120 s"
        return mine.recv()
    finally:
        proc.join(10.0)
        proc.kill()


def test_results_and_messages_in_item_order() -> None:
    got = _in_a_fresh_process("_ordered_map")
    items = list(range(40))
    assert got["values"] == [i * i for i in items]
    assert len(got["pids"]) == 2  # both processes took items
    expected = [f"item {i} is odd" for i in items if i % 2]
    assert got["messages"] == [(t, "warning", "check[0]:reach") for t in expected]
    assert got["logged"] == [f"[check[0]:reach] {t}" for t in expected]  # ctx.logger


def _failing_children_map() -> dict[str, Any]:
    """Every item a child takes raises there; the parent's items wait for one of them."""

    def fails_in_a_child(item: int, ctx: object) -> tuple[int, int]:
        if _in_a_child():
            raise ValueError(f"item {item} failed in a child")
        return item, os.getpid()

    out = cores.fork_map(fails_in_a_child, list(range(10)))
    return {"out": out, "here": os.getpid(), "child_tried": _A_CHILD_WORKED.is_set()}


def test_a_childs_failed_items_are_done_again_here() -> None:
    got = _in_a_fresh_process("_failing_children_map")
    assert got["child_tried"]
    assert got["out"] == [(i, got["here"]) for i in range(10)]


def _childs_warnings_map() -> dict[str, Any]:
    def warns(item: int, ctx: object) -> int:
        _in_a_child()
        warnings.warn(f"careful with {item} (pid {os.getpid()})", RuntimeWarning, stacklevel=1)
        return item

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = cores.fork_map(warns, list(range(6)))
    return {"out": out, "here": os.getpid(), "warned": [str(w.message) for w in caught]}


def test_a_childs_python_warnings_reach_here() -> None:
    got = _in_a_fresh_process("_childs_warnings_map")
    assert got["out"] == list(range(6))
    assert sorted(w.split(" (pid")[0] for w in got["warned"]) == [
        f"careful with {i}" for i in range(6)
    ]
    assert any(f"(pid {got['here']})" not in w for w in got["warned"])  # some from a child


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
