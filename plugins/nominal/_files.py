"""Nominal seam files (CSV or JSON) and ``tracker_from_part`` files: read and validate.

Every problem is one ``ValueError`` line ``FILE:LINE: what is wrong`` (JSON adds the
key path, e.g. ``seams[2].points[7]``), so ``gluekit check`` can print it under the
recipe key that named the file.

CSV (``*.csv``): a header, then one row per point, part frame, mm::

    seam,x,y,z[,skin_nx,skin_ny,skin_nz,wall_nx,wall_ny,wall_nz][,kind][,wall_mm,flange_mm,height_mm]

Columns in any order; the normal groups are optional, each all or nothing (unit
vectors into the air: out of the skin, out of the stringer's face). ``kind``
(optional) is the seam's kind as the extractor labels it, ``step`` (a foot
flange's edge) or ``web`` (a wall standing on the skin), the same on every row of
a seam; it lets auto placement tell apart layouts that positions and normals
alone leave symmetric. A seam's rows are contiguous and ordered along it. Blank
lines are skipped.

Optional evidence for auto placement (what the seams alone do not carry):

* columns ``wall_mm,flange_mm,height_mm``: the seam's design cross-section as seen
  from above, inward across the stringer from the seam (``NominalSeam``): the height
  at the seam (a foot flange's thickness at a step, the web's height at a web), how
  far inward it stays at that height before rising (a foot's or heel's width), the
  stringer's highest point; given on one or more rows of a seam (e.g. its first), the
  others empty or the same; empty on all where unknown (``flange_mm`` also when the
  section never rises); each in [0, 1000) mm.
* rows whose ``kind`` is ``edge`` (needs the ``kind`` column): the skin's outline,
  one closed polygon in order (the last vertex joins the first), at least 3
  points, contiguous, one id (e.g. ``skin-edge``); only x, y, z are read (other
  fields may be empty).

JSON (``*.json``)::

    {"frame": "part", "units": "mm",
     "seams": [{"id": "s01-left-step", "points": [[x, y, z], ...],
                "skin_normal": [nx, ny, nz], "wall_normal": [[nx, ny, nz], ...],
                "kind": "step", "wall_mm": 3.2, "flange_mm": 12.0, "height_mm": 19.6}],
     "outline": [[x, y, z], ...]}

``skin_normal`` / ``wall_normal`` are optional: one vector for the whole seam or one
per point; ``kind``, ``wall_mm``, ``flange_mm``, ``height_mm`` (optional, null:
unknown) as the CSV columns; ``outline`` (optional) the skin's edge as the CSV's
``edge`` rows.

Checks: known columns/keys; numbers finite; normals of unit length (±10 %, then
normalised); ids non-empty and unique, a CSV seam's rows contiguous; at least 2
distinct points and ``MIN_SEAM_MM`` per seam; the whole design spanning at least
``MIN_SPAN_MM`` (metres written as mm fail both). Repeated consecutive points are
dropped. Points may be any distance apart (straight runs need only their ends).
"""

from __future__ import annotations

import csv
import json
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gluekit.api import NominalLayout, NominalSeam, read_placement_file

MIN_SEAM_MM = 5.0
MIN_SPAN_MM = 20.0
REQUIRED = ("seam", "x", "y", "z")
SKIN = ("skin_nx", "skin_ny", "skin_nz")
WALL = ("wall_nx", "wall_ny", "wall_nz")
KIND = "kind"
KINDS = ("web", "step")
EDGE = "edge"
SECTION = ("wall_mm", "flange_mm", "height_mm")
MAX_SECTION_MM = 1000.0
COLUMNS_TEXT = "seam,x,y,z then optionally " + ",".join((*SKIN, *WALL, KIND, *SECTION))


def resolve(path: str, base_dir: Any) -> Path:
    """``path`` made absolute against ``base_dir`` (the recipe's folder) or the CWD."""
    p = Path(path).expanduser()
    if not p.is_absolute():
        p = Path(base_dir) / p if base_dir else Path.cwd() / p
    return p.resolve()


def load_layout(path: Path) -> NominalLayout:
    """Read and validate a nominal file (cached while the file is unchanged)."""
    try:
        st = path.stat()
    except OSError as err:
        raise ValueError(f"{path}: cannot read the nominal file: {err.strerror}") from err
    return _load_layout(str(path), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=8)
def _load_layout(path: str, mtime_ns: int, size: int) -> NominalLayout:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{p}: cannot read the nominal file: {err}") from err
    if p.suffix.lower() == ".json":
        at = _JsonWhere(p, text)
        seams, outline = _json_seams(at)
        _check_sizes(seams, lambda i: at.prefix(("seams", i)))
    elif p.suffix.lower() == ".csv":
        seams, outline = _csv_seams(p, text)
        _check_sizes(seams, lambda i: f"{p}:{seams[i].line}: ")
    else:
        raise ValueError(f"{p}: unknown nominal file type {p.suffix!r}; expected .csv or .json")
    return NominalLayout(file=str(p), seams=tuple(seams), outline=outline)


def _outline(pts: np.ndarray) -> np.ndarray:
    """The outline with repeated points dropped; ValueError unless it is a polygon
    of at least 3 points spanning ``MIN_SPAN_MM``."""
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9
    out = pts[keep]
    if len(out) < 3:
        raise ValueError(f"the outline has {len(out)} distinct point(s): at least 3 needed")
    span = float(np.linalg.norm(out.max(axis=0) - out.min(axis=0)))
    if span < MIN_SPAN_MM:
        raise ValueError(
            f"the outline spans only {span:.3g} mm: coordinates in metres? "
            f"The file must be in mm (at least {MIN_SPAN_MM:g} mm)"
        )
    return out


def _section_value(value: Any, name: str) -> float:
    """A cross-section number (mm, in [0, ``MAX_SECTION_MM``)); None/empty: NaN."""
    if value is None or (isinstance(value, str) and not value.strip()):
        return float("nan")
    if isinstance(value, bool):
        raise ValueError(f"{name}: {value!r} is not a number")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: {value!r} is not a number") from None
    if not (np.isfinite(v) and 0.0 <= v < MAX_SECTION_MM):
        raise ValueError(f"{name} is {value!r}: expected mm in [0, {MAX_SECTION_MM:g})")
    return v


def _check_sizes(seams: list[NominalSeam], where: Any) -> None:
    """Metres-for-mm and too-short seams, the whole design first; ``where(i)`` locates seam i."""
    allp = np.concatenate([s.points for s in seams])
    span = float(np.linalg.norm(allp.max(axis=0) - allp.min(axis=0)))
    if span < MIN_SPAN_MM:
        raise ValueError(
            f"{where(0)}the design spans only {span:.3g} mm: coordinates in metres? "
            f"The file must be in mm (at least {MIN_SPAN_MM:g} mm)"
        )
    for i, s in enumerate(seams):
        if s.length_mm < MIN_SEAM_MM:
            raise ValueError(
                f"{where(i)}seam {s.id!r} is {s.length_mm:.3g} mm long, shorter than "
                f"{MIN_SEAM_MM:g} mm (coordinates in metres? the file must be in mm)"
            )


def _seam(
    sid: str,
    line: int,
    pts: Any,
    skin: Any,
    wall: Any,
    kind: Any = None,
    section: tuple[float, float, float] = (np.nan, np.nan, np.nan),
) -> NominalSeam:
    """A seam with repeated consecutive points dropped; ValueError unless 2 points are left."""
    p = np.asarray(pts, dtype=float)
    keep = np.ones(len(p), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9
    if keep.sum() < 2:
        raise ValueError(f"seam {sid!r} has {int(keep.sum())} distinct point(s): at least 2 needed")
    pick = [None if a is None else np.asarray(a, dtype=float)[keep] for a in (skin, wall)]
    pick = [None if a is None else a / np.linalg.norm(a, axis=1, keepdims=True) for a in pick]
    wall_mm, flange_mm, height_mm = section
    return NominalSeam(
        id=sid,
        points=p[keep],
        skin_normals=pick[0],
        wall_normals=pick[1],
        line=line,
        kind=kind,
        wall_mm=wall_mm,
        flange_mm=flange_mm,
        height_mm=height_mm,
    )


def _kind(value: Any, sid: str) -> str:
    """A seam kind (``web`` or ``step``, any case); ValueError otherwise."""
    text = value.strip().lower() if isinstance(value, str) else value
    if text not in KINDS:
        raise ValueError(f"seam {sid!r}: kind {value!r}; expected web or step")
    return str(text)


def _unit(vec: list[float], what: str) -> list[float]:
    """``vec`` scaled to unit length; ValueError unless its length is 1 ± 10 %."""
    n = float(np.linalg.norm(vec))
    if not 0.9 <= n <= 1.1:
        raise ValueError(f"{what} has length {n:.3g}: expected a unit vector")
    return [v / n for v in vec]


# ---------------------------------------------------------------- CSV


def _csv_header(path: Path, header: list[str]) -> dict[str, int]:
    cols = [h.strip().lower() for h in header]
    known = (*REQUIRED, *SKIN, *WALL, KIND, *SECTION)
    for c in cols:
        if c not in known:
            raise ValueError(f"{path}:1: unknown column {c!r}; expected {COLUMNS_TEXT}")
        if cols.count(c) > 1:
            raise ValueError(f"{path}:1: column {c!r} appears twice")
    for group in (REQUIRED, SKIN, WALL):
        have = [c for c in group if c in cols]
        if group is REQUIRED or have:
            lost = [c for c in group if c not in cols]
            if lost:
                raise ValueError(
                    f"{path}:1: missing column(s) {','.join(lost)}; expected {COLUMNS_TEXT}"
                )
    return {c: i for i, c in enumerate(cols)}


def _csv_rows(path: Path, text: str) -> tuple[dict[str, int], list[tuple[int, list[str]]]]:
    rows = [
        (i + 1, r) for i, r in enumerate(csv.reader(text.splitlines())) if any(f.strip() for f in r)
    ]
    if not rows:
        raise ValueError(f"{path}:1: empty file; expected a header {COLUMNS_TEXT}")
    if rows[0][0] != 1:
        raise ValueError(f"{path}:1: the header must be the first line; expected {COLUMNS_TEXT}")
    cols = _csv_header(path, rows[0][1])
    if len(rows) == 1:
        raise ValueError(f"{path}:1: no seam rows after the header")
    return cols, rows[1:]


def _csv_numbers(path: Path, rows: list[tuple[int, list[str]]], cols: dict[str, int]) -> np.ndarray:
    """(N, 3, 6 or 9) floats of the rows: x, y, z, then skin and wall normals if given.

    Vectorised; a row that fails is found again one by one for its line number.
    """
    names = [c for c in ("x", "y", "z", *SKIN, *WALL) if c in cols]
    for line, row in rows:
        if len(row) != len(cols):
            raise ValueError(f"{path}:{line}: expected {len(cols)} fields, got {len(row)}")
    idx = [cols[n] for n in names]
    try:
        vals = np.array([[r[k] for k in idx] for _, r in rows], dtype=float)
    except ValueError:
        for line, row in rows:
            for name, k in zip(names, idx, strict=True):
                try:
                    float(row[k])
                except ValueError:
                    raise ValueError(
                        f"{path}:{line}: {name}: {row[k].strip()!r} is not a number"
                    ) from None
        raise
    bad = ~np.isfinite(vals)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        line, row = rows[r]
        raise ValueError(
            f"{path}:{line}: {names[c]} is {row[idx[c]].strip()!r}: every value must be finite"
        )
    for k, what in ((3, "the skin normal"), (6, "the wall normal")):
        if vals.shape[1] > k:
            _check_units(path, rows, vals[:, k : k + 3], what)
    return vals


def _check_units(
    path: Path, rows: list[tuple[int, list[str]]], vecs: np.ndarray, what: str
) -> None:
    """ValueError naming the first row whose vector is not of unit length (± 10 %)."""
    n = np.linalg.norm(vecs, axis=1)
    bad = np.flatnonzero((n < 0.9) | (n > 1.1))
    if bad.size:
        raise ValueError(
            f"{path}:{rows[bad[0]][0]}: {what} has length {n[bad[0]]:.3g}: expected a unit vector"
        )


def _csv_edge(
    path: Path, rows: list[tuple[int, list[str]]], cols: dict[str, int]
) -> tuple[list[tuple[int, list[str]]], np.ndarray | None]:
    """The seam rows and the outline of the ``edge`` rows (None without any)."""
    if KIND not in cols:
        return rows, None
    k = cols[KIND]
    edge = [
        i for i, (_, r) in enumerate(rows) if len(r) == len(cols) and r[k].strip().lower() == EDGE
    ]
    if not edge:
        return rows, None
    line = rows[edge[0]][0]
    if edge != list(range(edge[0], edge[0] + len(edge))):
        gap = next(rows[i][0] for i in range(edge[0], edge[-1]) if i not in edge)
        raise ValueError(
            f"{path}:{gap}: the outline's (kind edge) rows are not contiguous (from line "
            f"{line}): one outline, its rows together"
        )
    ids = {rows[i][1][cols["seam"]].strip() for i in edge}
    if len(ids) > 1:
        raise ValueError(f"{path}:{line}: edge rows with ids {sorted(ids)}: one outline, one id")
    pts = []
    for i in edge:
        ln, r = rows[i]
        try:
            xyz = [float(r[cols[c]]) for c in ("x", "y", "z")]
        except ValueError:
            raise ValueError(f"{path}:{ln}: outline point x,y,z must be numbers") from None
        if not all(np.isfinite(xyz)):
            raise ValueError(f"{path}:{ln}: outline point x,y,z must be finite")
        pts.append(xyz)
    try:
        outline = _outline(np.array(pts))
    except ValueError as err:
        raise ValueError(f"{path}:{line}: {err}") from None
    return [r for i, r in enumerate(rows) if i not in set(edge)], outline


def _csv_section(
    path: Path, rows: list[tuple[int, list[str]]], cols: dict[str, int], sid: str
) -> tuple[float, float, float]:
    """The seam's cross-section columns (NaN where absent or empty on every row); rows
    that give one must agree."""
    out = []
    for name in SECTION:
        first = float("nan")
        for line, row in rows if name in cols else []:
            try:
                v = _section_value(row[cols[name]], name)
            except ValueError as err:
                raise ValueError(f"{path}:{line}: seam {sid!r}: {err}") from None
            if np.isnan(v):
                continue
            if not np.isnan(first) and v != first:
                raise ValueError(
                    f"{path}:{line}: seam {sid!r}: {name} {v:g} after {first:g}: one value per seam"
                )
            first = v
        out.append(first)
    return (out[0], out[1], out[2])


def _csv_seams(path: Path, text: str) -> tuple[list[NominalSeam], np.ndarray | None]:
    cols, rows = _csv_rows(path, text)
    rows, outline = _csv_edge(path, rows, cols)
    if not rows:
        raise ValueError(f"{path}:1: no seam rows, only the outline")
    vals = _csv_numbers(path, rows, cols)
    ids = [r[cols["seam"]].strip() for _, r in rows]
    blocks: dict[str, tuple[int, int]] = {}  # id → (first row, end row) in rows
    start = 0
    for k in range(1, len(ids) + 1):
        if k < len(ids) and ids[k] == ids[start]:
            continue
        sid, line = ids[start], rows[start][0]
        if not sid:
            raise ValueError(f"{path}:{line}: empty seam id")
        if sid in blocks:
            first, end = blocks[sid]
            raise ValueError(
                f"{path}:{line}: rows of seam {sid!r} are not contiguous (lines "
                f"{rows[first][0]}-{rows[end - 1][0]} before): a seam's rows must be together, "
                "or its id is a duplicate"
            )
        blocks[sid] = (start, k)
        start = k
    has_skin, has_wall = SKIN[0] in cols, WALL[0] in cols
    out = []
    for sid, (a, b) in blocks.items():
        v = vals[a:b]
        skin = v[:, 3:6] if has_skin else None
        wall = v[:, 6:9] if has_skin and has_wall else (v[:, 3:6] if has_wall else None)
        kind = _csv_kind(path, rows[a:b], cols, sid) if KIND in cols else None
        section = _csv_section(path, rows[a:b], cols, sid)
        try:
            out.append(_seam(sid, rows[a][0], v[:, :3], skin, wall, kind, section))
        except ValueError as err:
            raise ValueError(f"{path}:{rows[a][0]}: {err}") from None
    return out, outline


def _csv_kind(path: Path, rows: list[tuple[int, list[str]]], cols: dict[str, int], sid: str) -> str:
    """The seam's ``kind`` column: web or step, the same on every row of the seam."""
    first = None
    for line, row in rows:
        try:
            kind = _kind(row[cols[KIND]], sid)
        except ValueError as err:
            raise ValueError(f"{path}:{line}: {err}") from None
        if first is not None and kind != first:
            raise ValueError(
                f"{path}:{line}: seam {sid!r}: kind {kind!r} after {first!r}: one kind per seam"
            )
        first = kind
    return str(first)


# ---------------------------------------------------------------- JSON


class _JsonWhere:
    """Lines of key paths in a JSON text, found only when an error needs one."""

    def __init__(self, path: Path, text: str) -> None:
        self.path, self.text = path, text

    def fail(self, keys: tuple[str | int, ...], problem: str) -> ValueError:
        return ValueError(f"{self.prefix(keys)}{problem}")

    def prefix(self, keys: tuple[str | int, ...]) -> str:
        """``FILE:LINE: seams[2].points: `` (no line when the text cannot be composed)."""
        where = "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in keys).lstrip(".")
        line = self._line(keys)
        loc = f"{self.path}:{line}" if line else str(self.path)
        return f"{loc}: {where + ': ' if where else ''}"

    def _line(self, keys: tuple[str | int, ...]) -> int:
        try:  # JSON is YAML flow style: the composed nodes carry line marks
            loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
            node = yaml.compose(self.text, Loader=loader)
        except yaml.YAMLError:
            return 0
        for k in keys:
            if isinstance(node, yaml.MappingNode):
                node = next((v for kn, v in node.value if kn.value == k), node)
            elif isinstance(node, yaml.SequenceNode) and isinstance(k, int) and k < len(node.value):
                node = node.value[k]
        return int(node.start_mark.line) + 1 if node is not None else 0


def _json_seams(at: _JsonWhere) -> tuple[list[NominalSeam], np.ndarray | None]:
    try:
        data = json.loads(at.text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{at.path}:{err.lineno}: not valid JSON: {err.msg}") from None
    if not isinstance(data, dict):
        raise at.fail((), 'expected an object {"frame": "part", "units": "mm", "seams": [...]}')
    for key in data:
        if key not in ("frame", "units", "seams", "outline"):
            raise at.fail((key,), "unknown key; expected frame, units, seams, outline")
    if data.get("frame", "part") != "part":
        raise at.fail(("frame",), f"{data['frame']!r}: the design must be in the part frame")
    if data.get("units", "mm") != "mm":
        raise at.fail(("units",), f"{data['units']!r}: the design must be in mm")
    seams = data.get("seams")
    if not isinstance(seams, list) or not seams:
        raise at.fail(("seams",), "expected a non-empty list of seams")
    out, first = [], {}
    for i, entry in enumerate(seams):
        seam = _json_seam(at, i, entry)
        if seam.id in first:
            raise at.fail(
                ("seams", i, "id"), f"duplicate seam id {seam.id!r} (also seams[{first[seam.id]}])"
            )
        first[seam.id] = i
        out.append(seam)
    outline = None
    if data.get("outline") is not None:
        pts = _json_vectors(at, ("outline",), data["outline"], None, unit=False)
        try:
            outline = _outline(pts)
        except ValueError as err:
            raise at.fail(("outline",), str(err)) from None
    return out, outline


def _json_vectors(
    at: _JsonWhere, keys: tuple[str | int, ...], value: Any, n: int | None, unit: bool
) -> np.ndarray:
    """(n, 3) from one [x, y, z] (repeated; normals only) or n of them (any number: None)."""
    rows = [value] if unit and _is_triple(value) else value
    if not isinstance(rows, list) or not rows:
        raise at.fail(keys, "expected a list of [x, y, z]")
    out = []
    for k, row in enumerate(rows):
        if not _is_triple(row):
            raise at.fail((*keys, k), f"expected [x, y, z] numbers, got {row!r}")
        vals = [float(v) for v in row]
        if not all(np.isfinite(vals)):
            raise at.fail((*keys, k), f"{row!r}: every value must be finite")
        if unit:
            try:
                vals = _unit(vals, "the normal")
            except ValueError as err:
                raise at.fail((*keys, k), str(err)) from None
        out.append(vals)
    if unit and len(out) == 1:
        out = out * n
    if n is not None and len(out) != n:
        raise at.fail(keys, f"{len(out)} vectors for {n} points: give one, or one per point")
    return np.array(out)


def _is_triple(v: Any) -> bool:
    return (
        isinstance(v, list)
        and len(v) == 3
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
    )


def _json_seam(at: _JsonWhere, i: int, entry: Any) -> NominalSeam:
    keys: tuple[str | int, ...] = ("seams", i)
    if not isinstance(entry, dict):
        raise at.fail(keys, 'expected {"id": ..., "points": [[x, y, z], ...]}')
    for key in entry:
        if key not in ("id", "points", "skin_normal", "wall_normal", KIND, *SECTION):
            raise at.fail(
                (*keys, key),
                "unknown key; expected id, points, skin_normal, wall_normal, kind, "
                + ", ".join(SECTION),
            )
    sid = entry.get("id")
    if not isinstance(sid, str) or not sid.strip():
        raise at.fail((*keys, "id"), f"expected a non-empty text id, got {sid!r}")
    if "points" not in entry:
        raise at.fail(keys, "no points")
    pts = _json_vectors(at, (*keys, "points"), entry["points"], None, unit=False)
    normals = [
        None
        if entry.get(k) is None
        else _json_vectors(at, (*keys, k), entry[k], len(pts), unit=True)
        for k in ("skin_normal", "wall_normal")
    ]
    kind = None
    if entry.get(KIND) is not None:
        try:
            kind = _kind(entry[KIND], sid.strip())
        except ValueError as err:
            raise at.fail((*keys, KIND), str(err)) from None
    section = []
    for name in SECTION:
        try:
            section.append(_section_value(entry.get(name), name))
        except ValueError as err:
            raise at.fail((*keys, name), str(err)) from None
    try:
        return _seam(
            sid.strip(), 0, pts, normals[0], normals[1], kind, (section[0], section[1], section[2])
        )
    except ValueError as err:
        raise at.fail(keys, str(err)) from None


# ---------------------------------------------------------------- tracker_from_part


def load_tracker_from_part(path: Path) -> np.ndarray:
    """Read a ``kind: tracker_from_part`` YAML file: its rigid 4×4 (mm), part → scan.

    The core's reader (``gluekit.api.read_placement_file``, which the cell loader uses
    for a cell's ``calibration.tracker_from_part`` too): ``FILE:LINE: why`` on bad
    content, the rotation re-orthonormalised.
    """
    return read_placement_file(path, "tracker_from_part")
