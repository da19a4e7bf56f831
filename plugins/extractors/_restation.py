"""Between the two fitting passes: join chains that found one seam, and lay new stations.

Pass 1 fits stations laid along coarse foot-cell chains. Its valid corners are precise
(tens of µm), so chains cut apart by occlusion or sparse sampling are joined when the
end of one, extended as a line, runs through the start of the other (in 3-D, within
``lateral`` mm plus 0.5 % of the gap). Each joined chain then gets a fresh, single set
of stations every ``step`` mm along its valid corners, interpolated between them and
extrapolated linearly ``extend`` mm beyond its ends, where pass 2 looks for more data.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Arr = NDArray[np.float64]
Idx = NDArray[np.int64]


def _axis(p: Arr) -> tuple[Arr, Arr]:
    c = p.mean(0)
    return c, np.linalg.svd(p - c, full_matrices=False)[2][0]


def _end(p: Arr, d: Arr, tail: bool, span: float) -> tuple[Arr, Arr]:
    s = p @ d
    sel = p[s >= s.max() - span] if tail else p[s <= s.min() + span]
    if len(sel) < 3:
        return sel.mean(0), d
    c, u = _axis(sel)
    return c, (u if u @ d > 0 else -u)


def _line_at(s: Arr, f: Arr, at: Arr) -> Arr:
    """(M, D): the least-squares line through the points f (K, D) at positions s (K,),
    evaluated at ``at`` (M,): how stations continue a seam beyond its data."""
    return np.stack([np.polyval(np.polyfit(s, f[:, j], 1), at) for j in range(f.shape[1])], 1)


def _line_dist(p: Arr, c: Arr, u: Arr) -> Arr:
    r = p - c
    return np.linalg.norm(r - np.outer(r @ u, u), axis=1)


def _joined(a: Arr, b: Arr, lateral: float, span: float = 30.0) -> bool:
    """True when corner runs a and b (M, 3) are one seam (collinear continuation)."""
    _, d = _axis(np.concatenate([a, b]))
    if (a @ d).mean() > (b @ d).mean():
        a, b = b, a
    ca, ua = _end(a, d, True, span)
    cb, ub = _end(b, d, False, span)
    if abs(float(ua @ ub)) < np.cos(np.deg2rad(3.0)):
        return False
    gap = max(0.0, float((cb - ca) @ d))
    tol = lateral + 0.005 * gap
    head = b[(b @ d) <= (b @ d).min() + span]
    tail = a[(a @ d) >= (a @ d).max() - span]
    return bool(
        np.median(_line_dist(head, ca, ua)) < tol and np.median(_line_dist(tail, cb, ub)) < tol
    )


def join(corner: Arr, valid: NDArray[np.bool_], chain: Idx, lateral: float = 0.3) -> dict[int, int]:
    """Root chain id of every chain with valid corners (union of joined chains)."""
    ids = [int(c) for c in np.unique(chain[valid]) if np.count_nonzero(valid & (chain == c)) >= 5]
    parent = {c: c for c in ids}

    def root(c: int) -> int:
        while parent[c] != c:
            c = parent[c]
        return c

    runs = {c: corner[valid & (chain == c)] for c in ids}
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            if root(a) != root(b) and _joined(runs[a], runs[b], lateral):
                parent[root(b)] = root(a)
    return {c: root(c) for c in ids}


def restation(
    found_uv: Arr,
    corner: Arr,
    valid: NDArray[np.bool_],
    chain: Idx,
    roots: dict[int, int],
    count: Arr,
    across: Arr,
    step: float,
    extend: float,
) -> tuple[Arr, Idx, Arr, Arr, Arr]:
    """New stations (uv (K, 2), chain (K,), s_mm (K,)), one station set per joined
    chain, with the pass-1 wall-point count (K,) and wall side (``across`` (K, 3), unit,
    towards the wall; held at the ends) interpolated at each."""
    uv_out, ch_out, s_out, n_out, a_out = [], [], [], [], []
    for new_id, r in enumerate(sorted(set(roots.values()))):
        members = [c for c, rc in roots.items() if rc == r]
        sel = valid & np.isin(chain, members)
        c0, d = _axis(corner[sel])
        s = (corner[sel] - c0) @ d
        order = np.argsort(s)
        s, f = s[order], found_uv[sel][order]
        st = np.arange(s[0] - extend, s[-1] + extend + 0.5 * step, step)
        uv = np.stack([np.interp(st, s, f[:, j]) for j in range(2)], 1)
        for end, beyond in ((s < s[0] + 30.0, st < s[0]), (s > s[-1] - 30.0, st > s[-1])):
            if beyond.any() and np.count_nonzero(end) >= 3:
                uv[beyond] = _line_at(s[end], f[end], st[beyond])
        all_sel = np.isin(chain, members)
        s_all = (corner[all_sel] - c0) @ d
        o = np.argsort(s_all)
        n = np.interp(st, s_all[o], count[all_sel][o].astype(float))
        a = across[sel][order]
        a = a * np.where(a @ a.sum(0) < 0.0, -1.0, 1.0)[:, None]  # joined chains agree
        side = np.stack([np.interp(st, s, a[:, j]) for j in range(3)], 1)
        side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-12)
        uv_out.append(uv)
        ch_out.append(np.full(len(st), new_id))
        s_out.append(st - st[0])
        n_out.append(n)
        a_out.append(side)
    if not uv_out:
        return np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros((0, 3))
    return (
        np.concatenate(uv_out),
        np.concatenate(ch_out),
        np.concatenate(s_out),
        np.concatenate(n_out),
        np.concatenate(a_out),
    )


def extension(
    corner_uv: Arr,
    s_mm: Arr,
    valid: NDArray[np.bool_],
    chain: Idx,
    step: float,
    extend: float,
    reach: float = 10.0,
    span: float = 30.0,
) -> tuple[Arr, Idx, Arr, Idx]:
    """Stations beyond the chain ends that pass 2 found valid corners out to (its
    stations ran ``extend`` mm past pass 1's data, and the seam went on further).

    corner_uv : (K, 2) corners in skin (u, v), s_mm : (K,) station positions along their
    chain, sorted within each chain. An end counts when a valid station lies within
    ``reach`` mm of the chain's last station there, with ten in all within ``span``; new
    stations continue the line fitted to those ``span`` mm of valid corners, every
    ``step`` mm for ``extend`` mm. Returns uv (M, 2), group (M,): one id per extended end,
    in station order along it, s (M,), and per group the station whose ``across`` the
    wall side must match (G,)."""
    uv_out, grp_out, s_out, ref = [], [], [], []
    for c in np.unique(chain):
        idx = np.flatnonzero(chain == c)
        good = idx[valid[idx]]
        if len(good) < 10:
            continue
        for sign in (-1.0, 1.0):
            last = s_mm[good].max() if sign > 0 else s_mm[good].min()
            bound = s_mm[idx].max() if sign > 0 else s_mm[idx].min()
            if abs(bound - last) > reach:
                continue
            near = good[np.abs(s_mm[good] - last) <= span]
            if len(near) < 10:
                continue
            new = bound + sign * step * np.arange(1, round(extend / step) + 1)
            new = np.sort(new)
            uv = _line_at(s_mm[near], corner_uv[near], new)
            uv_out.append(uv)
            grp_out.append(np.full(len(new), len(ref)))
            s_out.append(new)
            ref.append(int(near[np.argmin(np.abs(s_mm[near] - last))]))
    if not uv_out:
        return np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64)
    return np.concatenate(uv_out), np.concatenate(grp_out), np.concatenate(s_out), np.array(ref)
