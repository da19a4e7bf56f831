"""Both cores for the cross-section fits: stations split into independent groups.

A station's fit depends on its own chain (wall side vote, tilt prior, neighbour
heights) and on the points within ``_sections.REACH_MM`` of it, which go to their
nearest station of *any* chain. So chains are grouped with every chain that passes
within twice that reach of them (``groups``: the two seams of a narrow stringer
compete for the points between them), and the groups fitted apart give bit for bit
the fits of one call (``locate_split``).

Why a forked process and not threads: the fits are many numpy passes over tens of
millions of rows, and enough of them hold the GIL (boolean-mask indexing, bincounts)
that two threads took as long as one (36.4 s and 37.2 s median wall, 22.8 and 21.3 s
CPU, three interleaved runs each on fullsize-2400x8's 39 k stations, load 4.5-6). A
child forked at the fits shares the cloud copy-on-write and sends back only the
stations' fits. It is used where forking is safe: a platform with fork, a process
that is not a daemon (Dask's workers are: no children) and has no other Python
thread; otherwise, and if the child fails, the groups are fitted one after another.
"""

from __future__ import annotations

import multiprocessing as mp
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
from gluekit_plugins.extractors._locate import Located, Scene, locate
from gluekit_plugins.extractors._sections import REACH_MM
from gluekit_plugins.extractors._stations import Stations
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gluekit.api import usable_cores

Idx = NDArray[np.int64]

# chains whose stations come within this of each other fit together: twice the reach
# of a station's points (plus the spacing of the stations compared, every PROBE_STEP-th)
NEAR_MM = 2.0 * REACH_MM
PROBE_STEP = 4
# fewer stations than this are fitted in one call (a thread costs more than it saves)
MIN_SPLIT_STATIONS = 4000


def workers() -> int:
    """Processes for the fits: the cores this process may use (at most 2 are used), 1
    where forking is not safe (module docstring)."""
    safe = "fork" in mp.get_all_start_methods() and not mp.current_process().daemon
    return min(2, usable_cores()) if safe and threading.active_count() == 1 else 1


def groups(stations: Stations, n: int) -> list[Idx]:
    """Up to ``n`` groups of station indices, each a union of whole chains with every
    chain near them (``NEAR_MM``), balanced by station count (largest first)."""
    chain = stations.chain
    ids = np.unique(chain)
    if n <= 1 or len(ids) <= 1:
        return [np.arange(len(chain))]
    probe = np.concatenate([np.flatnonzero(chain == c)[::PROBE_STEP] for c in ids])
    spacing = float(np.max(np.abs(np.diff(stations.s_mm)), initial=0.0, where=np.diff(chain) == 0))
    reach = NEAR_MM + PROBE_STEP * spacing
    pairs = cKDTree(stations.uv[probe]).query_pairs(reach, output_type="ndarray")
    parent = {int(c): int(c) for c in ids}

    def root(c: int) -> int:
        while parent[c] != c:
            parent[c] = parent[parent[c]]
            c = parent[c]
        return c

    a, b = chain[probe[pairs[:, 0]]], chain[probe[pairs[:, 1]]]
    for ca, cb in {(int(x), int(y)) for x, y in zip(a, b, strict=True) if x != y}:
        ra, rb = root(ca), root(cb)
        if ra != rb:
            parent[rb] = ra
    members: dict[int, list[int]] = {}
    for c in ids:
        members.setdefault(root(int(c)), []).append(int(c))
    sizes = {r: int(np.isin(chain, m).sum()) for r, m in members.items()}
    bins: list[list[int]] = [[] for _ in range(n)]
    load = [0] * n
    for r in sorted(members, key=lambda r: -sizes[r]):
        k = int(np.argmin(load))
        bins[k] += members[r]
        load[k] += sizes[r]
    return [np.flatnonzero(np.isin(chain, b)) for b in bins if b]


def locate_split(
    sc: Scene,
    stations: Stations,
    params: Any,
    fraction: float = 1.0,
    points: Any = None,
    fit_with: Callable[..., Located] = locate,
) -> Located:
    """``locate`` (or ``fit_with``, its signature) over ``stations`` in ``workers()``
    processes (``groups``), the stations in their input order. ``points``: (points, q,
    grid) to fit on instead of the scene's (pass 1's thinned cloud)."""
    pts, q, grid = points if points is not None else (sc.points, sc.q, sc.grid)
    n = workers() if len(stations) >= MIN_SPLIT_STATIONS else 1
    parts = groups(stations, n)

    def fit(idx: Idx) -> Located:
        return fit_with(pts, q, sc.skin, stations.take(idx), params, sc.foot_hi_mm, fraction, grid)

    if len(parts) == 1:
        return fit(parts[0])
    running = _start(fit, parts[1:])
    done = [fit(parts[0]), *_collect(fit, running)]
    merged = done[0]
    for more in done[1:]:
        merged = merged.extended(more)
    order = np.argsort(np.concatenate(parts), kind="stable")
    return merged.take(order)


def _start(fit: Callable[[Idx], Located], parts: list[Idx]) -> list[tuple[Any, Any, Idx]]:
    """A forked child fitting each of ``parts`` (``_child``): (process, pipe, part)."""
    fork = mp.get_context("fork")
    running = []
    for idx in parts:
        mine, theirs = fork.Pipe(duplex=False)
        child = fork.Process(target=_child, args=(fit, idx, theirs), daemon=True)
        child.start()
        theirs.close()
        running.append((child, mine, idx))
    return running


def _collect(fit: Callable[[Idx], Located], running: list[tuple[Any, Any, Idx]]) -> list[Located]:
    """The children's fits, in order; a part whose child failed is fitted here."""
    out = []
    for child, conn, idx in running:
        try:
            ok, value = conn.recv()
        except (EOFError, OSError):
            ok, value = False, None
        finally:
            conn.close()
            child.join()
        out.append(value if ok else fit(idx))
    return out


def _child(fit: Callable[[Idx], Located], idx: Idx, conn: Any) -> None:
    """In the forked child: send (True, fits) or (False, error text)."""
    try:
        conn.send((True, fit(idx)))
    except Exception as err:  # any failure: the parent fits the group itself
        conn.send((False, repr(err)))
    finally:
        conn.close()
