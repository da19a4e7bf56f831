"""The bead's toes refined on the scan points themselves (plan frame, mm).

The profile bins place a toe to within about a bin; where the bead's flank rises
steeply (a bead laid off the corner faces the view point almost edge-on) that is
not enough. Here each toe is found again from the after-scan points near it, in the
coordinates of its face: x along the face from the corner, h the height above it
(less the bare surface's own height there, from the before-scan when there is one).
The flank's points with ``H_LO_MM`` ≤ h ≤ ``H_FLANK_MM`` (or, when fewer than three or
all at one height, the ``N_FIT`` lowest bead points up to ``H_HI_MM``: a sparse scan)
are fitted by a line x(h) and followed down to h = 0 (x as a function of h stays well
posed on a steep
flank as on a shallow one). The toe lies between the last point seen on the bare
surface and the first one on the bead: the fit is held to that interval (so a flank
seen at grazing incidence, which returns no points, puts the toe where the bare
surface was last seen); without a fit it is midway, or, across a hole in the data longer
than ``HOLE_MM`` (a steep flank hidden from the scanner), where the bare surface was
last seen. Points of the station and
its two neighbours take part, within
``OUTWARD_MM`` / ``INWARD_MM`` of the bin estimate; a station without any keeps it.
"""

from __future__ import annotations

import numpy as np
from gluekit_plugins.inspect._stations import Assigned, Sections
from numpy.typing import NDArray

from gluekit.api import FloatArray

H_LO_MM = 0.1
H_FLANK_MM = 0.8
H_HI_MM = 2.0
N_FIT = 6
#: Between the last bare and the first bead point, more than this is a hole in the data.
HOLE_MM = 0.5
#: A fit needs its points' heights to spread by this much (standard deviation, mm).
SPREAD_MM = 0.08
INWARD_MM = 2.0
OUTWARD_MM = 0.6
#: A flange's top is looked for this far behind the wall plane at most (mm).
BEHIND_EDGE_MM = 1.5


def face_coords(sec: Sections, a: Assigned) -> dict[str, FloatArray]:
    """Per point: x and h on the skin and on the wall (mm from the corner), and its station."""
    px, py = a.x - sec.view_mm, a.y  # from the corner, in the section's axes
    out = {}
    for name, along, normal in (
        ("skin", sec.e_skin, sec.n_skin),
        ("wall", sec.e_wall, sec.n_wall),
    ):
        for key, axis in (("x", along), ("h", normal)):
            ax = sec.to_2d(axis)  # (M, 2)
            out[f"{key}_{name}"] = px * ax[a.station, 0] + py * ax[a.station, 1]
    out["station"] = a.station
    return out


def _end(toe: FloatArray, far_end: bool) -> tuple[NDArray[np.bool_], FloatArray, FloatArray]:
    """(on the skin?, |position| on its face, inward sign along the face) of each toe.

    ``far_end``: the run's skin-side end (toe1), whose bead lies at smaller signed
    positions; else the wall-side end (toe0), bead at larger ones.
    """
    skin = toe > 0 if far_end else toe >= 0
    inward = np.where(skin, -1.0, 1.0) if far_end else np.where(skin, 1.0, -1.0)
    return skin, np.abs(toe), inward


def _bare_height(
    coords: dict[str, FloatArray],
    station: NDArray[np.int64],
    skin: NDArray[np.bool_],
    at: FloatArray,
) -> FloatArray:
    """Median height of the before-scan within ±1 mm of ``at`` on each toe's face (M,)."""
    m = len(at)
    x = np.where(skin[station], coords["x_skin"], coords["x_wall"])
    h = np.where(skin[station], coords["h_skin"], coords["h_wall"])
    use = np.isfinite(at[station]) & (np.abs(x - at[station]) <= 1.0) & (np.abs(h) <= 0.5)
    out = np.zeros(m)
    if not use.any():
        return out
    st, hv = station[use], h[use]
    order = np.lexsort((hv, st))
    st, hv = st[order], hv[order]
    starts = np.flatnonzero(np.r_[True, st[1:] != st[:-1]])
    counts = np.diff(np.r_[starts, len(st)])
    out[st[starts]] = hv[starts + counts // 2]
    return out


def _gather(
    sec: Sections,
    ca: dict[str, FloatArray],
    skin: NDArray[np.bool_],
    at: FloatArray,
    inward: FloatArray,
    bare: FloatArray,
) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
    """(station, rel, h) of the points near each toe: rel = inward distance from the bin
    estimate along the toe's face, h the height above the bare surface."""
    m = len(sec)
    station = ca["station"]
    # only points near a toe of their own station take part (a cheap first cut), and of
    # those only the ones some station of the three can pick: along its toe's face
    # within the window of its estimate (bounds per station and face)
    own_skin = np.where(skin[station], ca["x_skin"], ca["x_wall"])
    close = np.abs(own_skin - at[station]) <= INWARD_MM + OUTWARD_MM + 1.0
    near = np.zeros(len(station), bool)
    for face, on in (("x_skin", skin), ("x_wall", ~skin)):
        lo, hi = _window(at, on, max(INWARD_MM, OUTWARD_MM))
        x = ca[face]
        near |= (x >= lo[station]) & (x <= hi[station])
    close &= near
    ca = {k: v[close] for k, v in ca.items()}
    station = ca["station"]
    out: list[tuple[NDArray[np.int64], FloatArray, FloatArray]] = []
    for shift in (-1, 0, 1):
        t = np.clip(station + shift, 0, m - 1)
        on_skin = skin[t]
        x = np.where(on_skin, ca["x_skin"], ca["x_wall"])
        h = np.where(on_skin, ca["h_skin"], ca["h_wall"]) - bare[t]
        other = np.where(on_skin, ca["h_wall"], ca["h_skin"])
        rel = (x - at[t]) * inward[t]
        pick = (station + shift == t) & np.isfinite(rel)
        pick &= (rel >= -OUTWARD_MM) & (rel <= INWARD_MM) & (h < other) & (h <= H_HI_MM)
        out.append((t[pick], rel[pick], h[pick]))
    return tuple(np.concatenate(parts) for parts in zip(*out, strict=True))  # type: ignore[return-value]


def _window(at: FloatArray, on: NDArray[np.bool_], half_mm: float) -> tuple[FloatArray, FloatArray]:
    """Per station (M,) the lowest and highest ``at ∓ half_mm`` over it and its two
    neighbours whose toe lies on the face ``on`` (inf, −inf where none does)."""
    ok = on & np.isfinite(at)
    lo = np.where(ok, at - half_mm, np.inf)
    hi = np.where(ok, at + half_mm, -np.inf)
    pad_lo = np.r_[np.inf, lo, np.inf]
    pad_hi = np.r_[-np.inf, hi, -np.inf]
    lo = np.minimum(np.minimum(pad_lo[:-2], pad_lo[1:-1]), pad_lo[2:])
    hi = np.maximum(np.maximum(pad_hi[:-2], pad_hi[1:-1]), pad_hi[2:])
    return lo, hi


def refine(
    sec: Sections,
    after: dict[str, FloatArray],
    before: dict[str, FloatArray] | None,
    toe: FloatArray,
    far_end: bool,
) -> FloatArray:
    """Toes (M,) refined on the points (see the module docstring); NaN stays NaN.

    ``after``, ``before``: the scans' points in face coordinates (``face_coords``).
    """
    m = len(sec)
    skin, at, inward = _end(toe, far_end)
    at = np.where(np.isfinite(toe), at, np.nan)
    bare = np.zeros(m)
    if before is not None:
        bare = _bare_height(before, before["station"], skin, at)
    st, rel, h = _gather(sec, after, skin, at, inward, bare)
    bead = h >= H_LO_MM
    first_bead = np.full(m, np.inf)
    np.minimum.at(first_bead, st[bead], rel[bead])
    flat = ~bead & (rel <= first_bead[st])
    last_bare = np.full(m, -np.inf)
    np.maximum.at(last_bare, st[flat], rel[flat])
    flank = bead & (h <= H_FLANK_MM)
    enough = (np.bincount(st[flank], minlength=m) >= 3) & (
        _spread(st[flank], h[flank], m) >= SPREAD_MM
    )
    # elsewhere the N_FIT lowest bead points of the station
    need = np.flatnonzero(bead & ~enough[st])
    order = need[np.lexsort((h[need], st[need]))]
    lowest = np.zeros(len(st), bool)
    lowest[order] = _rank(st[order]) < N_FIT
    sel = np.where(enough[st], flank, lowest)
    n, sh, sx, shh, shx = (
        np.bincount(st[sel], v, minlength=m)
        for v in (np.ones(sel.sum()), h[sel], rel[sel], h[sel] ** 2, h[sel] * rel[sel])
    )
    den = n * shh - sh * sh
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (n * shx - sh * sx) / den
        r0 = (sx - slope * sh) / n
    fit = (n >= 3) & (den > (SPREAD_MM * n) ** 2) & (slope > 0) & np.isfinite(r0)
    both = np.isfinite(last_bare) & np.isfinite(first_bead)
    with np.errstate(invalid="ignore"):
        mid = np.where(both, 0.5 * (last_bare + first_bead), np.fmax(last_bare, -OUTWARD_MM))
    est = np.where(fit, r0, np.where(np.isfinite(first_bead) & ~both, first_bead, mid))
    hole = both & ~fit & (first_bead - last_bare > HOLE_MM)  # flank unseen: where bare ends
    est = np.where(hole, last_bare, est)
    known = np.isfinite(est) & np.isfinite(at)
    est = np.clip(est, last_bare, first_bead)
    x = np.maximum(at + np.where(known, est, 0.0) * inward, 0.0)
    return np.where(known, np.where(skin, 1.0, -1.0) * x, toe)


def _spread(station: NDArray[np.int64], h: FloatArray, m: int) -> FloatArray:
    """Standard deviation of ``h`` per station (M,); 0 where there is none."""
    n = np.bincount(station, minlength=m)
    s1, s2 = np.bincount(station, h, minlength=m), np.bincount(station, h * h, minlength=m)
    with np.errstate(invalid="ignore", divide="ignore"):
        var = s2 / n - (s1 / n) ** 2
    return np.sqrt(np.clip(np.nan_to_num(var), 0.0, None))


def _rank(groups: NDArray[np.int64]) -> NDArray[np.int64]:
    """Position of each element within its run of equal, sorted ``groups``."""
    starts = np.r_[True, groups[1:] != groups[:-1]]
    idx = np.arange(len(groups))
    return idx - np.maximum.accumulate(np.where(starts, idx, 0))


def face_tops(
    sec: Sections, c: dict[str, FloatArray], behind_mm: float = 0.3, count: int = 3
) -> FloatArray:
    """Height (M,) at which each station's wall ends, mm; inf where it does not end
    within the section (a tall web).

    A step's face ends at the flange's edge, and the flange's top runs on behind the
    wall plane from there: the ``count``-th lowest point above the skin lying more
    than ``behind_mm`` behind the wall plane marks the edge, if no point on the wall
    plane lies higher (a web's far face is behind the plane too, at every height, but
    the web's near face goes on above it). Points of the station and its neighbours.
    """
    m = len(sec)
    station = c["station"]
    up = (c["x_wall"] > behind_mm) & (c["h_skin"] > behind_mm)
    behind = up & (c["h_wall"] < -behind_mm) & (c["h_wall"] > -BEHIND_EDGE_MM)
    on_wall = up & (np.abs(c["h_wall"]) <= behind_mm)
    top = _kth_lowest(station[behind], c["x_wall"][behind], m, count)
    wall_max = np.full(m, -np.inf)
    for shift in (-1, 0, 1):
        st = station[on_wall] + shift
        ok = (st >= 0) & (st < m)
        np.maximum.at(wall_max, st[ok], c["x_wall"][on_wall][ok])
    return np.where(wall_max <= top + 2 * behind_mm, top, np.inf)


def _kth_lowest(station: NDArray[np.int64], x: FloatArray, m: int, k: int) -> FloatArray:
    """Per station (M,) the k-th lowest of ``x`` over the station and its neighbours."""
    st = np.concatenate([station + d for d in (-1, 0, 1)])
    xs = np.tile(x, 3)
    ok = (st >= 0) & (st < m)
    st, xs = st[ok], xs[ok]
    out = np.full(m, np.inf)
    if st.size == 0:
        return out
    order = np.lexsort((xs, st))
    st, xs = st[order], xs[order]
    starts = np.flatnonzero(np.r_[True, st[1:] != st[:-1]])
    counts = np.diff(np.r_[starts, len(st)])
    enough = counts >= k
    out[st[starts[enough]]] = xs[starts[enough] + k - 1]
    return out
