"""Sub-point-spacing corner location: per cross-section, fit the skin and the wall
near the corner (away from any fillet) and intersect them.

Each station has a frame (t along the seam, w across towards the wall, n the skin
normal into the air) and a slab of points within ``window`` mm along t. In station
coordinates (a, b, c) the skin is fitted as ``c = α0 + α1 a + α2 b`` on points beside
the corner, the wall as ``b = β0 + β1 a + β2 c`` on points above the fillet zone;
the corner is their intersection at a = 0. All stations are solved at once from
grouped normal equations (no per-station Python loop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gluekit_plugins.extractors._assemble import running_median
from numpy.typing import NDArray
from scipy.spatial import cKDTree

Arr = NDArray[np.float64]
Idx = NDArray[np.int64]


@dataclass(frozen=True)
class SectionConfig:
    """Geometry of the cross-section fits (mm)."""

    window: float = 1.5
    wall_window: float = 4.0
    max_wall_window: float = 15.0
    skin_width: float = 5.0
    clear: float = 0.5
    top_clear: float = 0.3
    wall_fit_height: float = 4.0
    reach: float = 8.0
    foot_hi: float = 1.0


@dataclass(frozen=True)
class SectionFits:
    """Per-station results. points, skin_normals, wall_normals : (K, 3) scan frame;
    wall_height : (K,) mm; valid : (K,) bool; rms : (K,) mm (worse of the two fits)."""

    points: Arr
    skin_normals: Arr
    wall_normals: Arr
    wall_height: Arr
    valid: NDArray[np.bool_]
    rms: Arr


def frames(origin: Arr, normal: Arr, chain: Idx) -> tuple[Arr, Arr]:
    """Tangent and across directions (K, 3) from station origins, per chain."""
    tan = np.zeros_like(origin)
    for c in np.unique(chain):
        sel = np.flatnonzero(chain == c)
        tan[sel] = np.gradient(origin[sel], axis=0) if len(sel) > 1 else [1.0, 0.0, 0.0]
    tan -= np.sum(tan * normal, 1, keepdims=True) * normal
    norm = np.linalg.norm(tan, axis=1, keepdims=True)
    fallback = np.cross(normal, [0.0, 0.0, 1.0]) + np.cross(normal, [0.0, 1.0, 0.0])
    tan = np.where(norm > 1e-9, tan / np.maximum(norm, 1e-12), fallback)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    return tan, np.cross(normal, tan)


def nearest_station(station_uv: Arr, uv: Arr, reach: float) -> tuple[Idx, Idx]:
    """(point index, station index) of every point within ``reach`` of a station (u, v)."""
    dist, near = cKDTree(station_uv).query(uv, distance_upper_bound=reach, workers=-1)
    pts = np.flatnonzero(np.isfinite(dist))
    return pts, near[pts]


def replicate(pts: Idx, st: Idx, chain: Idx, m: NDArray[np.int64]) -> tuple[Idx, Idx]:
    """Pair each point also with the ``m[i]`` stations on either side along its chain
    (the input pairs come first, in their order)."""
    pi, si = [pts], [st]
    for off in range(1, int(m.max(initial=0)) + 1):
        for sgn in (-1, 1):
            tgt = st + sgn * off
            ok = (m >= off) & (tgt >= 0) & (tgt < len(chain))
            ok[ok] &= chain[tgt[ok]] == chain[st[ok]]
            pi.append(pts[ok])
            si.append(tgt[ok])
    return np.concatenate(pi), np.concatenate(si)


def grouped_lsq(
    g: Idx,
    x: Arr,
    y: Arr,
    w: Arr | None,
    n: int,
    ridge: Arr | None = None,
    prior: Arr | None = None,
) -> tuple[Arr, Arr, Arr, Arr]:
    """Weighted least squares y ≈ x @ coef per group, x : (M, 3), with optional ridge
    terms ``ridge[:, i] * (coef_i - prior[:, i])²``; ``w=None``: unit weights. Returns
    coef (n, 3), weight sums (n,), rms (n,) and the spread (n, 3) (weighted std of each
    column of x)."""
    ata = np.zeros((n, 3, 3))
    atb = np.zeros((n, 3))
    xw = x if w is None else x * w[:, None]
    for i in range(3):
        atb[:, i] = np.bincount(g, xw[:, i] * y, n)
        for j in range(i, 3):
            ata[:, i, j] = ata[:, j, i] = np.bincount(g, xw[:, i] * x[:, j], n)
    cnt = ata[:, 0, 0].copy()
    safe = np.maximum(cnt, 1e-12)
    mean = ata[:, 0, :] / safe[:, None]
    spread = np.sqrt(np.maximum(np.diagonal(ata, axis1=1, axis2=2) / safe[:, None] - mean**2, 0))
    if ridge is not None and prior is not None:
        for i in range(3):
            ata[:, i, i] += ridge[:, i]
            atb[:, i] += ridge[:, i] * prior[:, i]
    ata += np.eye(3) * 1e-9
    coef = np.linalg.solve(ata, atb[..., None])[..., 0]
    res = y - np.sum(x * coef[g], 1)
    rms = np.sqrt(np.bincount(g, res**2 if w is None else w * res**2, n) / safe)
    return coef, cnt, rms, spread


def grouped_rise(g: Idx, v: Arr, gap: float, n: int) -> Arr:
    """Per group, the top of the run of values rising from the lowest one without a step
    larger than ``gap`` (the height of a wall face, ignoring overhangs above it)."""
    out = np.full(n, np.nan)
    if len(g) == 0:
        return out
    order = np.lexsort((v, g))
    gs, vs = g[order], v[order]
    end = np.flatnonzero((np.diff(vs) > gap) | (np.diff(gs) != 0))
    last = np.r_[end, len(gs) - 1]
    first_end = np.full(n, len(gs))
    np.minimum.at(first_end, gs[last], last)
    grp = np.unique(gs)
    out[grp] = vs[first_end[grp]]
    return out


def chain_median(value: Arr, good: NDArray[np.bool_], chain: Idx) -> Arr:
    """Per station, the median of ``value`` over the good stations of its chain (else 0)."""
    out = np.zeros(len(value))
    for c in np.unique(chain):
        sel = chain == c
        ok = sel & good
        out[sel] = float(np.median(value[ok])) if ok.any() else 0.0
    return out


def _chain_running_median(value: Arr, chain: Idx, half: int) -> Arr:
    """Per station, the median of the finite ``value``s within ±``half`` stations along
    its chain (NaN where none)."""
    out = np.full(len(value), np.nan)
    for c in np.unique(chain):
        idx = np.flatnonzero(chain == c)
        out[idx] = running_median(value[idx], half, skip_nan=True)
    return out


def _wall_points(
    abc: Arr, si: Idx, beta: Arr, c0: Arr, top: Arr, tol: Arr, clear: float, pool: Idx
) -> Idx:
    """Indices (ascending) of the points in each station's wall band: ``clear`` to
    ``top`` above the corner height ``c0`` and within ``tol`` of the wall fit ``beta``.
    Only the ``pool`` points (ascending; those at least ``clear`` − 0.5 mm up) are
    tested."""
    a, b, c = abc[pool].T
    s = si[pool]
    dc = c - c0[s]
    ok = (dc >= clear) & (dc <= top[s])
    ok &= np.abs(b - (beta[s, 0] + beta[s, 1] * a + beta[s, 2] * c)) <= tol[s]
    return pool[ok]


def _plane(coef: Arr, g: Idx, x1: Arr, x2: Arr) -> Arr:
    """coef[g, 0] + coef[g, 1] x1 + coef[g, 2] x2 for grouped points."""
    return coef[g, 0] + coef[g, 1] * x1 + coef[g, 2] * x2


def _robust_sigma(g: Idx, res: Arr, rms: Arr, cnt: Arr) -> Arr:
    """Per group, the RMS of the residuals within 2.5× their plain ``rms`` (as
    ``grouped_lsq`` returns it, with the group sizes ``cnt``; inf for empty groups): one
    stray point among a sparse wall's few cannot set the scale. Bincounts only (a
    per-group median costs a sort of every point, each iteration)."""
    r2 = res * res
    keep = r2 <= (2.5 * rms[g]) ** 2
    n = len(rms)
    cnt_k = np.bincount(g[keep], minlength=n).astype(float)
    out = np.sqrt(np.bincount(g[keep], r2[keep], n) / np.maximum(cnt_k, 1.0))
    return np.where(cnt > 0, out, np.inf)


def fit_sections(
    abc: Arr, si: Idx, wall_height: Arr, chain: Idx, cfg: SectionConfig, wall_win: Arr
) -> tuple[Arr, Arr, Arr, Arr, Arr]:
    """Skin and wall fits per station.

    Returns alpha (K, 3), beta (K, 3), corner (K, 3) in station coordinates (a, b, c),
    counts (K, 2) of skin and wall points, rms (K,) mm, and span (K, 2): the along
    range of the wall points (where the corner line is backed by data). The corner is taken at the
    mean along-coordinate of the wall points, so no fit is extrapolated along the seam
    (slabs at seam ends and gap edges are one-sided).
    """
    k = len(wall_height)
    # a station's wall band ends below its wall's top: its own height, unless that is
    # unknown or far above its neighbours' median (then the median). A height lifted
    # where the column's foot went unseen (a dropped stretch leaves only an overhang,
    # e.g. a Z's top flange at 28 mm) would open its band onto the step's top face,
    # whose points fake a steeply leaning wall there (and could set a low step's chain
    # tilt prior: its true band spans too little to pass for that). Only far above: at
    # a seam's end the window holds stations past it, and a plain cap would cut the
    # last walls short.
    med = _chain_running_median(wall_height, chain, 8)
    own = np.isfinite(wall_height) & ~(wall_height > 1.5 * med + 0.5)
    height = np.where(own, wall_height, med)
    top = np.minimum(np.nan_to_num(height, nan=0.0) - cfg.top_clear, cfg.wall_fit_height)
    pre = (abc[:, 1] >= -cfg.skin_width - 1.5) & (abc[:, 1] <= 2.5) & (abc[:, 2] >= -0.6)
    pre &= abc[:, 2] <= top[si] + 0.6
    abc, si = abc[pre], si[pre]
    a, b, c = abc.T
    # skin points lie within the (short) skin slab: fit them from that subset only
    near = np.flatnonzero(np.abs(a) <= cfg.window)
    sa, sb, sc, ssi = a[near], b[near], c[near], si[near]
    b0, c0, a0 = np.zeros(k), np.zeros(k), np.zeros(k)
    alpha = np.zeros((k, 3))
    beta = np.zeros((k, 3))
    tol_s, tol_w = np.full(k, 0.25), np.full(k, 1.5)
    # wall candidates (most points are skin): a valid corner lies within 0.5 mm of the
    # station's skin (``_locate.locate``), its wall points at least ``clear`` above it
    pool = np.flatnonzero(c >= cfg.clear - 0.5)
    xs = np.column_stack([np.ones_like(sa), sa, sb])
    xw = np.column_stack([np.ones_like(a), a, c])
    prior = np.zeros((k, 3))
    ridge = np.zeros((k, 3))
    ns, nw, rs, rw = np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k)
    # From the third iteration on (the wall prior is set after the first), a station
    # whose point selection comes out as last time keeps its fits, and so would select
    # the same points ever after: it is done. Later iterations visit the others only
    # (the same result as iterating every station, in less time).
    skin_sel, wall_sel = np.zeros(len(ssi), bool), np.zeros(len(a), bool)
    cand_s, cand_w = np.arange(len(ssi)), pool
    for it in range(4):
        g = ssi[cand_s]
        cs = alpha[g, 0] + alpha[g, 1] * sa[cand_s] + alpha[g, 2] * sb[cand_s]
        db = sb[cand_s] - b0[g]
        new_s = (db <= -cfg.clear) & (db >= -cfg.skin_width)
        new_s &= np.abs(sc[cand_s] - cs) <= tol_s[g]
        new_w = np.zeros(len(cand_w), bool)
        band = _wall_points(abc, si, beta, c0, top, tol_w, cfg.clear, cand_w)
        new_w[np.searchsorted(cand_w, band)] = True
        upd = np.zeros(k, bool)
        if it <= 1:  # the wall fits' prior is set after the first
            upd[:] = True
        else:
            upd[g[new_s != skin_sel[cand_s]]] = True
            upd[si[cand_w[new_w != wall_sel[cand_w]]]] = True
        skin_sel[cand_s], wall_sel[cand_w] = new_s, new_w
        if not upd.any():
            break
        sk = np.flatnonzero(skin_sel & upd[ssi])
        wl = np.flatnonzero(wall_sel & upd[si])
        fit_a, fit_ns, fit_rs, _ = grouped_lsq(ssi[sk], xs[sk], sc[sk], None, k)
        fit_b, fit_nw, fit_rw, spread = grouped_lsq(si[wl], xw[wl], b[wl], None, k, ridge, prior)
        if it == 0:
            # A wall seen in one or two scan rows cannot give its own tilt: borrow
            # the chain's typical tilt (the median over its stations whose wall band
            # spans 0.3 mm), as informative as 5 points 0.3 mm apart. A low step's
            # band is too short for that (the few that pass hold fillet or noise), so
            # a chain with fewer than 10 takes the face perpendicular to the skin, as
            # a flange's edge is (``edge_bracket`` assumes the same).
            good = (spread[:, 2] >= 0.3) & (fit_nw >= 8)
            n_good = np.bincount(chain[good], minlength=chain.max(initial=0) + 1)[chain]
            prior[:, 2] = np.where(n_good >= 10, chain_median(fit_b[:, 2], good, chain), 0.0)
            ridge[:, 1] = 5.0 * wall_win**2 / 3.0 * 0.1
            ridge[:, 2] = 5.0 * 0.3**2
        alpha[upd], ns[upd], rs[upd] = fit_a[upd], fit_ns[upd], fit_rs[upd]
        beta[upd], nw[upd], rw[upd] = fit_b[upd], fit_nw[upd], fit_rw[upd]
        a0[upd] = (np.bincount(si[wl], a[wl], k) / np.maximum(nw, 1.0))[upd]
        det = 1.0 - beta[:, 2] * alpha[:, 2]
        b0 = (beta[:, 0] + beta[:, 1] * a0 + beta[:, 2] * (alpha[:, 0] + alpha[:, 1] * a0)) / det
        c0 = alpha[:, 0] + alpha[:, 1] * a0 + alpha[:, 2] * b0
        # robust scales (clipped RMS): one stray point among a sparse wall's few
        # cannot hold the tolerance open for itself
        sig_s = _robust_sigma(ssi[sk], sc[sk] - _plane(alpha, ssi[sk], sa[sk], sb[sk]), rs, ns)
        sig_w = _robust_sigma(si[wl], b[wl] - _plane(beta, si[wl], a[wl], c[wl]), rw, nw)
        tol_s[upd] = np.clip(3.5 * sig_s, 0.06, 0.25)[upd]
        tol_w[upd] = np.clip(3.5 * sig_w, 0.08, 1.5)[upd]
        cand_s, cand_w = np.flatnonzero(upd[ssi]), pool[upd[si[pool]]]
    wall = np.flatnonzero(wall_sel)
    a_lo, a_hi = np.full(k, np.inf), np.full(k, -np.inf)
    np.minimum.at(a_lo, si[wall], a[wall])
    np.maximum.at(a_hi, si[wall], a[wall])
    span = np.c_[np.minimum(a_lo, a0), np.maximum(a_hi, a0)]
    return alpha, beta, np.c_[a0, b0, c0], np.c_[ns, nw], np.maximum(rs, rw), span


def _kth_smallest(g: Idx, v: Arr, k: int, n: int) -> Arr:
    """Per group, the k-th smallest value (k = 0: the minimum; inf where fewer)."""
    out = np.full(n, np.inf)
    if len(g) == 0:
        return out
    order = np.lexsort((v, g))
    gs, vs = g[order], v[order]
    grp, start, counts = np.unique(gs, return_index=True, return_counts=True)
    ok = counts > k
    out[grp[ok]] = vs[start[ok] + k]
    return out


def edge_bracket(
    abc: Arr, si: Idx, alpha: Arr, n: int, cfg: SectionConfig, min_skin: int, min_top: int
) -> tuple[Arr, NDArray[np.bool_], Arr]:
    """Where a step's face holds no points (seen too steeply, or shadowed), its foot is
    bracketed by the last skin point and the first raised point across the corner.

    Returns the face position b (n,) mm in station coordinates (wall side +b): the top's
    edge (its second-nearest raised point, so one lifted outlier cannot pull it; the
    skin's last points fall short of the face, often in the flange's shadow), the face
    taken perpendicular to the skin; whether the bracket holds (``min_skin`` skin and
    ``min_top`` raised points, the two sides 0.8 mm apart at most); and the step's
    height (n,) mm, the mean height of the top within 1.5 mm of its edge (the wall-height
    column cannot measure it: it has no points between the fillet and the top), NaN
    where the bracket does not hold."""
    a, b, c = abc.T
    r = c - _plane(alpha, si, a, b)  # height above the station's skin plane
    near = np.abs(b) < 3.0
    skin = near & (np.abs(a) <= cfg.window) & (np.abs(r) <= 0.1)
    # the low side ends where the skin, or a fillet on it, meets the top: the third
    # point from there (one or two lifted outliers cannot close a gap)
    low = near & (np.abs(a) <= cfg.window) & (r >= -0.1) & (r < cfg.foot_hi)
    b_skin = -_kth_smallest(si[low], -b[low], 2, n)
    top = near & (r >= cfg.foot_hi) & (r <= cfg.wall_fit_height + 2.0)
    top &= b >= b_skin[si] - 0.2
    b_top = _kth_smallest(si[top], b[top], 1, n)
    n_skin = np.bincount(si[skin], minlength=n)
    n_top = np.bincount(si[top], minlength=n)
    gap = b_top - b_skin
    ok = (n_skin >= min_skin) & (n_top >= min_top) & (gap > -0.2) & (gap < 0.8)
    edge = top & (b <= b_top[si] + 1.5)
    h_top = np.bincount(si[edge], r[edge], n) / np.maximum(np.bincount(si[edge], minlength=n), 1)
    return np.where(ok, b_top, 0.0), ok, np.where(ok, h_top, np.nan)
