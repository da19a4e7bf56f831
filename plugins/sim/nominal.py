"""The design (nominal) seams of a spec, in the *part* frame, and the part frame itself.

Part frame (mm): the undeformed panel frame with its origin moved to the panel's
x = 0 edge: ``part x = panel x + L/2`` (L = ``skin.length_mm``), y and z as in the
panel frame (y across the stringers, z out of the skin). The design skin's centre
(part (L/2, 0, 0)) lies on the plane z = 0 with normal +z. So
``panel_from_part`` is a translation by (-L/2, 0, 0) and the truth's
``tracker_from_part = tracker_from_panel @ panel_from_part``.

The design is the spec without its deformation: no sag, no twist, no per-stringer
bow or shift, while the designed skin shape (flat, hoop and axial radii) stays.
The deformations are defined so that the design is where the panel would be
without them (bow and sag vanish at both ends x = ±L/2, twist is antisymmetric
about the centre section), so the distance of a true seam from its nominal one is
the deformation there. Design stringers are those with ``in_nominal``; the scanned
panel has those with ``present``. Seam ids are the truth's
(``s<index in spec.stringers>-<side>-<kind>``), so a missing stringer's seams are
in the nominal and not in the truth, an extra one's the other way round.

File ``<stem>.nominal.csv``: header ``seam,x,y,z,kind,wall_mm,flange_mm,height_mm``,
one row per point, part frame, mm, 5 decimals (trailing zeros dropped), ``kind`` the
seam's ``web``/``step`` (placement evidence, see the nominal plugin's ``_files``);
each seam's rows are contiguous and ordered along +x, points at most 1 mm apart (the truth seam's x
stations, subdivided where the 3-D spacing would exceed 1 mm). ``wall_mm``,
``flange_mm``, ``height_mm``: the design cross-section seen from the seam
(``design_sections``), on each seam's first row (empty on the others); last, the
``skin-edge`` rows (kind ``edge``): the design skin's outline (``design_outline``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gluekit_plugins.nominal._evidence import envelope_of_outline, section_numbers
from gluekit_plugins.sim.geometry import Corner, PanelShape, outline_of, seams_of, stringer_xs
from gluekit_plugins.sim.spec import PanelSpec
from scipy.spatial import cKDTree

from gluekit.api import FloatArray, make_transform

MAX_STEP_MM = 1.0
OUTLINE_STEP_MM = 50.0


def panel_from_part(spec: PanelSpec) -> FloatArray:
    """4×4 mapping part-frame coordinates into the panel frame (a shift of -L/2 along x)."""
    return make_transform(np.eye(3), (-spec.skin.length_mm / 2.0, 0.0, 0.0))


def design_spec(spec: PanelSpec) -> PanelSpec:
    """``spec`` without deformation (sag, twist, bow, shift); stringers as designed."""
    skin = spec.skin.model_copy(update={"sag_mm": 0.0, "twist_rad": 0.0})
    strs = tuple(
        s.model_copy(update={"bow_mm": 0.0, "shift_mm": 0.0, "present": s.in_nominal})
        for s in spec.stringers
    )
    return spec.model_copy(update={"skin": skin, "stringers": strs})


def nominal_seams(spec: PanelSpec) -> tuple[Corner, ...]:
    """The design seams of ``spec`` in the *panel* frame (see ``panel_from_part``)."""
    design = design_spec(spec)
    shape = PanelShape(design)
    out: list[Corner] = []
    for i, s in enumerate(design.stringers):
        if not s.present:
            continue
        xs = stringer_xs(design, i)
        corners = seams_of(i, shape.outlines[i], shape.centres[i], xs, shape)
        step = max(float(np.linalg.norm(np.diff(c.points, axis=0), axis=1).max()) for c in corners)
        if step > MAX_STEP_MM:
            fine = int(np.ceil(step / MAX_STEP_MM))
            xs = np.interp(np.arange((len(xs) - 1) * fine + 1) / fine, np.arange(len(xs)), xs)
            corners = seams_of(i, shape.outlines[i], shape.centres[i], xs, shape)
        out += corners
    return tuple(out)


def design_sections(spec: PanelSpec) -> dict[str, tuple[float, float, float]]:
    """Per design seam id: its cross-section (wall_mm, flange_mm, height_mm) as the
    nominal plugin defines them (``_evidence.section_numbers`` of the unfilleted design
    outline's upper envelope seen from that seam; flange NaN when it never rises)."""
    out = {}
    for c in nominal_seams(spec):
        o = outline_of(spec.stringers[int(c.stringer[1:])], fillets=False)
        env = envelope_of_outline(o.vw, 0 if c.side == "left" else -1)
        out[c.id] = section_numbers(env)
    return out


def design_outline(spec: PanelSpec, step_mm: float = OUTLINE_STEP_MM) -> FloatArray:
    """(K, 3) the design skin's edge, part frame, mm: a closed polygon (not repeating its
    first vertex), along x = 0 … L at the low y edge, then across, back, across."""
    shape = PanelShape(design_spec(spec))
    length = spec.skin.length_mm
    half = length / 2.0

    def xs(a: float, b: float) -> FloatArray:
        return np.linspace(a, b, max(2, int(np.ceil(abs(b - a) / step_mm)) + 1))

    ys = xs(shape.y_lo, shape.y_hi)
    sides = [
        shape.frame_at(xs(-half, half), shape.y_lo)[0],
        np.concatenate([shape.frame_at(np.array([half]), y)[0] for y in ys]),
        shape.frame_at(xs(half, -half), shape.y_hi)[0],
        np.concatenate([shape.frame_at(np.array([-half]), y)[0] for y in ys[::-1]]),
    ]
    pts = np.concatenate([side[:-1] for side in sides])
    return pts + np.array([half, 0.0, 0.0])


def nominal_csv(spec: PanelSpec) -> str:
    """The ``<stem>.nominal.csv`` text (module docstring), part frame, mm."""
    shift = spec.skin.length_mm / 2.0
    lines = ["seam,x,y,z,kind,wall_mm,flange_mm,height_mm"]
    sections = design_sections(spec)
    for c in nominal_seams(spec):
        p = c.points + np.array([shift, 0.0, 0.0])
        rows = [f"{c.id},{_mm(x)},{_mm(y)},{_mm(z)},{c.kind}," for x, y, z in p]
        rows[0] += ",".join(_number(v) for v in sections[c.id])
        lines += [r if k == 0 else r + ",," for k, r in enumerate(rows)]
    lines += [f"skin-edge,{_mm(x)},{_mm(y)},{_mm(z)},edge,,," for x, y, z in design_outline(spec)]
    return "\n".join(lines) + "\n"


def _mm(v: float) -> str:
    """A coordinate rounded to 5 decimals, without trailing zeros (``-80``, ``0.8982``)."""
    text = f"{v:.5f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _number(v: float) -> str:
    """A section number with 3 decimals, empty when unknown (NaN)."""
    return f"{v:.3f}" if np.isfinite(v) else ""


def nominal_summary(spec: PanelSpec, truth_seams: tuple[Corner, ...]) -> dict[str, Any]:
    """The truth's ``nominal`` section: file, ids, missing/unexpected seams, true deviations.

    ``deviation``: per seam in both, the distance (mm) of each true seam point from
    the nominal polyline (placed by the true ``tracker_from_part``): mean and max.
    """
    nominal = {c.id: c for c in nominal_seams(spec)}
    truth = {c.id: c for c in truth_seams}
    deviation = []
    for sid, c in truth.items():
        if sid in nominal:
            d = distance_to_polyline(c.points, nominal[sid].points)
            mean, worst = round(float(d.mean()), 6), round(float(d.max()), 6)
            deviation.append({"id": sid, "mean_mm": mean, "max_mm": worst})
    return {
        "file": f"{spec.name}.nominal.csv",
        "frame": "part",
        "seams": list(nominal),
        "missing": [sid for sid in nominal if sid not in truth],
        "unexpected": [sid for sid in truth if sid not in nominal],
        "deviation": deviation,
    }


def distance_to_polyline(points: FloatArray, line: FloatArray) -> FloatArray:
    """(N,) distance (mm) of each point from the polyline ``line`` (M, 3), M >= 2."""
    _, k = cKDTree(line).query(points)
    best = np.full(len(points), np.inf)
    for seg in (np.clip(k - 1, 0, len(line) - 2), np.clip(k, 0, len(line) - 2)):
        a, b = line[seg], line[seg + 1]
        ab = b - a
        t = np.clip(np.sum((points - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - a - t[:, None] * ab, axis=1))
    return best
