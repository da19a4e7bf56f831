"""Panel geometry: skin and stringers as a triangle mesh, plus the true corners.

Everything here is in the *panel frame* (mm): x along the stringers
(``-L/2 .. L/2``), y across, z out of the skin; origin at the skin centre.

The panel is built flat and then mapped: a flat point (x, y, z) becomes
``S(x, y + d(x, y)) + z n(x, y + d)``, where ``S`` is the skin surface (height
field of curvature, sag and twist), ``n`` its unit normal and ``d`` the lateral
bow displacement. Inside each stringer's footprint ``d`` equals that
stringer's bow, so each cross-section is moved rigidly and stays perpendicular
to the skin; between stringers ``d`` is interpolated (it only slides the skin
within itself). Skin and stringer vertices along each foot edge are computed
from the same flat coordinates, so the sealed corners are exact mesh vertices
(unless the stringer has a corner fillet: then the truth is the sharp
intersection of the two faces, under the fillet).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gluekit_plugins.sim.polygons import triangulate
from gluekit_plugins.sim.profiles import Outline, make_outline
from gluekit_plugins.sim.spec import PanelSpec, StringerSpec
from numpy.typing import NDArray

from gluekit.api import FloatArray

IntArray = NDArray[np.int32]
#: Skin grids larger than this many vertices are mapped in blocks of rows.
SKIN_BLOCK_POINTS = 1 << 20


@dataclass(frozen=True)
class Corner:
    """A true corner line in the panel frame.

    points : (M, 3) float64, mm, panel frame, ordered along +x.
    kind : ``web``/``step`` for seams, ``internal`` for stringer-internal corners.
    """

    id: str
    stringer: str
    side: str
    kind: str
    wall_height_mm: float
    points: FloatArray


@dataclass(frozen=True)
class PanelMesh:
    """Triangle mesh of the panel (panel frame) and its true corners.

    vertices : (V, 3) float64, mm. triangles : (T, 3) int32, outward (air-side) winding.
    """

    vertices: FloatArray
    triangles: IntArray
    seams: tuple[Corner, ...]
    internal: tuple[Corner, ...]


class PanelShape:
    """The skin surface map of one spec: ``S(x, y)``, normals and bow displacement."""

    def __init__(self, spec: PanelSpec) -> None:
        self.spec = spec
        skin = spec.skin
        self.length = skin.length_mm
        self.centres = stringer_centres(spec)
        self.outlines = tuple(outline_of(s) for s in spec.stringers)
        self.y_lo = float(np.min(self.centres) - skin.margin_mm)
        self.y_hi = float(np.max(self.centres) + skin.margin_mm)
        self.width = self.y_hi - self.y_lo
        if skin.shape != "flat" and max(abs(self.y_lo), abs(self.y_hi)) >= skin.hoop_radius_mm:
            raise ValueError("panel wider than its hoop diameter: lower margin or pitch")
        if skin.shape == "double" and self.length / 2 >= skin.axial_radius_mm:
            raise ValueError("panel longer than its axial diameter: raise skin.axial_radius_mm")
        self._bow_knots = self._bow_layout()

    def height(self, x: FloatArray, y: FloatArray) -> FloatArray:
        """Skin height field h(x, y), mm (curvature + sag + twist)."""
        skin = self.spec.skin
        h = np.zeros(np.broadcast(x, y).shape)
        if skin.shape in ("cylinder", "double"):
            r = skin.hoop_radius_mm
            h = h + np.sqrt(r * r - y * y) - r
        if skin.shape == "double":
            r = skin.axial_radius_mm
            h = h + np.sqrt(r * r - x * x) - r
        h = h - skin.sag_mm * np.cos(np.pi * x / self.length) * np.cos(np.pi * y / self.width)
        return h + skin.twist_rad * x * y / self.length

    def surface(self, x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Skin points and unit normals at (x, y); both (..., 3), panel frame."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        eps = 1e-3
        hx = (self.height(x + eps, y) - self.height(x - eps, y)) / (2 * eps)
        hy = (self.height(x, y + eps) - self.height(x, y - eps)) / (2 * eps)
        pts = np.stack(np.broadcast_arrays(x, y, self.height(x, y)), axis=-1)
        nrm = np.stack(np.broadcast_arrays(-hx, -hy, np.ones_like(hx)), axis=-1)
        return pts, nrm / np.linalg.norm(nrm, axis=-1, keepdims=True)

    def frame_at(self, x: FloatArray, y: float) -> tuple[FloatArray, ...]:
        """Nominal skin frame along the line y = const: points, x tangent, y tangent, normal.

        Each (M, 3); the tangents are unit and orthogonal to the normal.
        """
        yy = np.full_like(x, y)
        pts, nrm = self.surface(x, yy)
        tx = self.surface(x + 1e-3, yy)[0] - self.surface(x - 1e-3, yy)[0]
        tx -= nrm * np.sum(tx * nrm, axis=1, keepdims=True)
        tx /= np.linalg.norm(tx, axis=1, keepdims=True)
        ty = np.cross(nrm, tx)
        return pts, tx, ty, nrm

    def _bow_layout(self) -> list[tuple[float, float, int]]:
        spans = []
        for c, o in zip(self.centres, self.outlines, strict=True):
            spans.append((c + o.vw[:, 0].min() - 2.0, c + o.vw[:, 0].max() + 2.0))
        order = np.argsort(self.centres)
        knots: list[tuple[float, float, int]] = []
        for k in order:
            lo, hi = spans[k]
            if knots and lo <= knots[-1][0]:
                raise ValueError(f"stringer s{k:02d} overlaps its neighbour: increase the pitch")
            knots += [(lo, 0.0, int(k)), (hi, 0.0, int(k))]
        return knots

    def bow(self, x: FloatArray, y: FloatArray) -> FloatArray:
        """Lateral displacement d(x, y) (mm): each stringer's bow and shift, interpolated."""
        ky = np.array([k[0] for k in self._bow_knots])
        shape = np.broadcast(x, y).shape
        xb = np.broadcast_to(x, shape).ravel()
        yb = np.broadcast_to(y, shape).ravel()
        amp = np.array([self.spec.stringers[k[2]].bow_mm for k in self._bow_knots])
        shift = np.array([self.spec.stringers[k[2]].shift_mm for k in self._bow_knots])
        cos_x = np.cos(np.pi * xb / self.length)
        idx = np.clip(np.searchsorted(ky, yb) - 1, 0, len(ky) - 2)
        t = np.clip((yb - ky[idx]) / (ky[idx + 1] - ky[idx]), 0.0, 1.0)
        lo, hi = amp[idx] * cos_x, amp[idx + 1] * cos_x
        if np.any(shift):
            lo, hi = lo + shift[idx], hi + shift[idx + 1]
        return (lo * (1 - t) + hi * t).reshape(shape)

    def map(self, flat: FloatArray) -> FloatArray:
        """Map flat panel points (..., 3) to the bent panel (..., 3), mm."""
        x, y, z = flat[..., 0], flat[..., 1], flat[..., 2]
        yb = y + self.bow(x, y)
        pts, nrm = self.surface(x, yb)
        return pts + z[..., None] * nrm


def stringer_centres(spec: PanelSpec) -> FloatArray:
    """(N,) centre-line y of each stringer, mm: given offsets or evenly by pitch."""
    n = len(spec.stringers)
    even = (np.arange(n) - (n - 1) / 2.0) * spec.stringer_pitch_mm
    return np.array(
        [even[i] if s.offset_mm is None else s.offset_mm for i, s in enumerate(spec.stringers)]
    )


def outline_of(s: StringerSpec, *, mirror: bool | None = None, fillets: bool = True) -> Outline:
    """The cross-section outline of stringer ``s`` (mm, profile plane); ``mirror``
    overrides the spec's, ``fillets=False`` leaves the sealant fillets out (the design's
    sharp corners)."""
    return make_outline(
        s.profile,
        s.thickness_mm,
        s.web_height_mm,
        s.foot_width_mm,
        s.top_flange_mm,
        s.heel_mm,
        s.crown_width_mm,
        s.wall_angle_deg,
        s.mirror if mirror is None else mirror,
        s.fillet_radius_mm if fillets else 0.0,
    )


def grid_triangles(nx: int, nk: int, offset: int) -> IntArray:
    """Triangles of an (nx, nk) vertex grid (index j * nk + k), winding (j,k),(j,k+1),(j+1,k)."""
    if (nx * nk + offset) >= 2**31:
        raise ValueError(f"mesh of {nx * nk + offset} vertices is too large for int32 indices")
    a = (np.arange(nx - 1, dtype=np.int32)[:, None] * np.int32(nk)).repeat(nk - 1, axis=1)
    a = (a + np.arange(nk - 1, dtype=np.int32)[None, :]).ravel() + np.int32(offset)
    out = np.zeros((2 * len(a), 3), dtype=np.int32)
    out[: len(a), 0], out[: len(a), 1], out[: len(a), 2] = a, a + 1, a + nk
    out[len(a) :, 0], out[len(a) :, 1], out[len(a) :, 2] = a + nk, a + 1, a + nk + 1
    return out


def panel_xs(spec: PanelSpec) -> FloatArray:
    """(n_x,) x stations of the mesh and the truth (panel frame, mm): -L/2 .. L/2."""
    n_x = int(np.ceil(spec.skin.length_mm / spec.skin.mesh_step_mm)) + 1
    return np.linspace(-spec.skin.length_mm / 2, spec.skin.length_mm / 2, n_x)


def stringer_xs(spec: PanelSpec, i: int) -> FloatArray:
    """x stations (panel frame, mm) of stringer ``i``'s mesh and seams.

    The panel's stations between its run-out ends (``x_start_mm``, ``x_end_mm``,
    measured from the panel's x = 0 edge), with both ends as exact stations: a
    station closer than a quarter step to an end gives way to it, and a midpoint
    keeps the end gaps within one step.
    """
    xs = panel_xs(spec)
    x0, x1 = stringer_span(spec, i)
    if x0 <= xs[0] and x1 >= xs[-1]:
        return xs
    step = float(xs[1] - xs[0])
    inner = xs[(xs > x0 + 0.25 * step) & (xs < x1 - 0.25 * step)]
    out = np.concatenate([[x0], inner, [x1]])
    gaps = np.diff(out)
    mids = 0.5 * (out[:-1] + out[1:])[gaps > step * (1 + 1e-9)]
    return np.sort(np.concatenate([out, mids]))


def stringer_span(spec: PanelSpec, i: int) -> tuple[float, float]:
    """Panel-frame x (mm) where stringer ``i`` starts and ends."""
    half = spec.skin.length_mm / 2.0
    s = spec.stringers[i]
    end = spec.skin.length_mm if s.x_end_mm is None else s.x_end_mm
    return s.x_start_mm - half, end - half


def build_panel(spec: PanelSpec) -> tuple[PanelShape, PanelMesh]:
    """Build the bent panel mesh and its true corners, in the panel frame."""
    shape = PanelShape(spec)
    xs = panel_xs(spec)
    n_x = len(xs)
    built = [i for i, s in enumerate(spec.stringers) if s.present]
    breaks = np.concatenate(
        [shape.centres[i] + shape.outlines[i].vw[[0, -1], 0] for i in built] or [np.zeros(0)]
    )
    ys = np.arange(shape.y_lo, shape.y_hi, spec.skin.skin_step_mm)
    if breaks.size:
        ys = ys[np.min(np.abs(ys[:, None] - breaks[None, :]), axis=1) > 0.3]
    ys = np.unique(np.concatenate([ys, breaks, [shape.y_hi]]))
    # skin grid winding (j,k),(j,k+1),(j+1,k) with k along +y gives -z: flip it
    verts = [_skin_grid(shape, xs, ys)]
    tris = [grid_triangles(n_x, len(ys), 0)[:, [0, 2, 1]]]
    count = verts[0].shape[0]
    seams: list[Corner] = []
    internal: list[Corner] = []
    for i in built:
        c, o = shape.centres[i], shape.outlines[i]
        sx = stringer_xs(spec, i)
        prof = np.stack(
            np.broadcast_arrays(sx[:, None], c + o.vw[None, :, 0], o.vw[None, :, 1]), -1
        )
        pts = shape.map(prof)
        verts.append(pts.reshape(-1, 3))
        tris.append(grid_triangles(len(sx), o.vw.shape[0], count))
        tris += _run_out_caps(o, sx, xs, count)
        count += pts.shape[0] * pts.shape[1]
        seams += seams_of(i, o, c, sx, shape)
        internal += _internal_of(i, o, pts)
    mesh = PanelMesh(np.concatenate(verts), np.concatenate(tris), tuple(seams), tuple(internal))
    return shape, mesh


def _skin_grid(shape: PanelShape, xs: FloatArray, ys: FloatArray) -> FloatArray:
    """(n_x * n_y, 3) bent skin grid vertices, row j = xs[j]; large grids in row blocks.

    Why blocks: mapping a full-size skin at once needs ~8 temporaries of its size.
    """
    rows = len(xs)
    if len(xs) * len(ys) > SKIN_BLOCK_POINTS:
        rows = max(1, SKIN_BLOCK_POINTS // len(ys))
    parts = []
    for a in range(0, len(xs), rows):
        flat = np.stack(np.broadcast_arrays(xs[a : a + rows, None], ys[None, :], 0.0), axis=-1)
        parts.append(shape.map(flat).reshape(-1, 3))
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def _run_out_caps(o: Outline, sx: FloatArray, xs: FloatArray, first: int) -> list[IntArray]:
    """Triangles closing a stringer's section where it ends before the panel's end.

    The cap is the outline closed along the skin, on the ring of vertices at that
    end (ring j starts at vertex ``first + j * K``); its normal points out of the end.
    """
    k = o.vw.shape[0]
    tri = triangulate(o.vw)  # counter-clockwise in (v, w): normal +x
    caps = []
    if sx[0] > xs[0]:
        caps.append((tri[:, ::-1] + first).astype(np.int32))
    if sx[-1] < xs[-1]:
        caps.append((tri + first + (len(sx) - 1) * k).astype(np.int32))
    return caps


def seams_of(i: int, o: Outline, centre: float, xs: FloatArray, shape: PanelShape) -> list[Corner]:
    """The two sealed corners: the skin meets the first face (sharp, under any fillet)."""
    out = []
    for side, k in (("right", 1), ("left", 0)):
        height, kind = o.end_wall(side)
        flat = np.stack(np.broadcast_arrays(xs, centre + o.ends[k, 0], o.ends[k, 1]), axis=-1)
        sid = f"s{i:02d}"
        out.append(Corner(f"{sid}-{side}-{kind}", sid, side, kind, height, shape.map(flat)))
    return out


def _internal_of(i: int, o: Outline, pts: FloatArray) -> list[Corner]:
    out = []
    for k in np.flatnonzero(o.concave()):
        label = o.labels[k] or f"corner{k}"
        sid = f"s{i:02d}"
        height = float(o.vw[k, 1])
        out.append(Corner(f"{sid}-{label}", sid, "", "internal", height, pts[:, k].copy()))
    return out
