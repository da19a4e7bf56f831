"""PLY loader: ASCII and binary (little/big endian) vertex data, read without Python loops.

Recognised vertex properties: x, y, z (required; any scalar type, float64
after loading), nx, ny, nz (normals), red, green, blue (colours, 0–255 →
0–1), intensity / scalar_intensity. Every other scalar property is kept in
``Cloud.extra``. Elements before ``vertex`` are skipped when they have only
scalar properties. Points with NaN or infinite coordinates are dropped with a
warning. Units: the file's, which the recipe states (mm by default).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gluekit_plugins.loaders._files import check_scan_file

from gluekit.api import Cloud, InputError, NoParams, Plugin, RunContext

_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
#: Longest header read (comments can make a valid header long: 75 KB is seen in practice).
MAX_HEADER_BYTES = 16 << 20


def _read_header(path: Path) -> bytes:
    """The header bytes up to and including the ``end_header`` line."""
    with path.open("rb") as fh:
        magic = fh.read(4)
        if magic[:3] != b"ply" or magic[3:] not in (b"\n", b"\r"):
            raise InputError(f"{path}: not a PLY file (it does not start with 'ply')")
        out = bytearray(magic)
        while len(out) <= MAX_HEADER_BYTES:
            line = fh.readline(1 << 16)
            if not line:
                raise InputError(f"{path}: PLY header without 'end_header' (file ends first)")
            out += line
            if line.strip() == b"end_header":
                return bytes(out)
    raise InputError(f"{path}: PLY header longer than {MAX_HEADER_BYTES >> 20} MB: refused")


def _parse_header(path: Path, raw: bytes) -> tuple[str, list[tuple[str, int, list]], int]:
    """Return (format, [(element, count, [(prop, type)])], header length in bytes)."""
    header_len = len(raw)
    lines = raw.decode("ascii", errors="replace").splitlines()[:-1]  # without end_header
    fmt, elements = "", []
    for num, line in enumerate(lines, start=1):
        words = line.split()
        if not words or words[0] in ("ply", "comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1] if len(words) > 1 else ""
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and elements and len(words) > 1:
            if words[1] == "list":
                elements[-1][2].append((words[-1], "list"))
            elif len(words) == 3 and words[1] in _TYPES:
                elements[-1][2].append((words[2], _TYPES[words[1]]))
            else:
                raise InputError(
                    f"{path}: header line {num}: unknown property type in {line[:60]!r}"
                )
        else:
            raise InputError(f"{path}: header line {num}: cannot parse {line[:60]!r}")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(
            f"{path}: unknown PLY format {fmt[:40]!r}; expected ascii or binary_*_endian"
        )
    return fmt, elements, header_len


def read_ply(path: Path) -> dict[str, np.ndarray]:
    """Read the vertex element of a PLY file: property name → (N,) array."""
    path = Path(path)
    check_scan_file(path, "PLY")
    try:
        head = _read_header(path)
    except OSError as err:
        raise InputError(f"{path}: cannot read: {err.strerror}") from err
    fmt, elements, header_len = _parse_header(path, head)
    names = [e[0] for e in elements]
    if "vertex" not in names:
        raise InputError(f"{path}: no 'vertex' element in the PLY header")
    vi = names.index("vertex")
    count, props = elements[vi][1], elements[vi][2]
    if any(t == "list" for _, t in props):
        raise InputError(f"{path}: list properties in the vertex element are not supported")
    for axis in "xyz":
        if axis not in [p for p, _ in props]:
            raise InputError(f"{path}: the vertex element has no property {axis!r}")
    if fmt == "ascii":
        return _read_ascii(path, header_len, elements, vi)
    endian = "<" if fmt == "binary_little_endian" else ">"
    offset = header_len
    for name, n, eprops in elements[:vi]:
        if any(t == "list" for _, t in eprops):
            raise InputError(f"{path}: element {name!r} with list properties precedes 'vertex'")
        offset += n * int(np.dtype([(p, endian + t) for p, t in eprops]).itemsize)
    dtype = np.dtype([(p, endian + t) for p, t in props])
    need = offset + count * dtype.itemsize
    size = path.stat().st_size
    if size < need:
        have = max(0, (size - offset) // dtype.itemsize)
        raise InputError(
            f"{path}: truncated: header declares {count} vertices "
            f"({need} bytes), the file has {size} bytes (~{have} vertices)"
        )
    data = np.fromfile(path, dtype=dtype, count=count, offset=offset)
    return {p: data[p] for p, _ in props}


def _read_ascii(path: Path, header_len: int, elements: list, vi: int) -> dict[str, np.ndarray]:
    body = path.read_bytes()[header_len:]
    skip = sum(n for _, n, _ in elements[:vi])
    count, props = elements[vi][1], elements[vi][2]
    lines = body.split(b"\n", skip + count)
    if len(lines) < skip + count:
        raise InputError(
            f"{path}: truncated: header declares {count} vertices, "
            f"found {max(0, len(lines) - skip)} lines"
        )
    block = b" ".join(lines[skip : skip + count])
    try:
        values = np.array(block.split(), dtype=np.float64)
    except ValueError as err:
        raise InputError(f"{path}: vertex data is not numeric: {err}") from err
    if values.size != count * len(props):
        raise InputError(
            f"{path}: expected {count} vertices x {len(props)} values, got {values.size} values"
        )
    table = values.reshape(count, len(props))
    return {p: table[:, i] for i, (p, _) in enumerate(props)}


def cloud_from_properties(props: dict[str, np.ndarray], frame: str = "scan") -> Cloud:
    """Build a Cloud from PLY vertex properties (finite points only)."""
    pts = np.empty((len(props["x"]), 3))  # float64, filled column by column: one pass
    for k, axis in enumerate("xyz"):
        pts[:, k] = props[axis]
    normals = colors = intensity = None
    used = {"x", "y", "z"}
    if {"nx", "ny", "nz"} <= props.keys():
        normals = np.column_stack([props["nx"], props["ny"], props["nz"]])
        used |= {"nx", "ny", "nz"}
    if {"red", "green", "blue"} <= props.keys():
        colors = np.column_stack([props["red"], props["green"], props["blue"]]) / 255.0
        used |= {"red", "green", "blue"}
    for key in ("intensity", "scalar_intensity"):
        if key in props:
            intensity, used = props[key], used | {key}
            break
    extra = {k: np.asarray(v) for k, v in props.items() if k not in used}
    return Cloud(pts, frame=frame, normals=normals, colors=colors, intensity=intensity, extra=extra)


def run(path: Path, params: NoParams, ctx: RunContext) -> Cloud:
    """Load a PLY scan into a Cloud in the scan frame."""
    props = read_ply(Path(path))
    finite = np.isfinite(props["x"])  # per column: no (N, 3) temporaries
    finite &= np.isfinite(props["y"])
    finite &= np.isfinite(props["z"])
    bad = int((~finite).sum())
    if bad:
        if bad == finite.size:
            raise InputError(f"{path}: all {bad} points have NaN or infinite coordinates")
        ctx.warn(f"{path}: dropped {bad} of {finite.size} points with NaN/inf coordinates")
        props = {k: v[finite] for k, v in props.items()}
    if len(props["x"]) == 0:
        raise InputError(f"{path}: the cloud is empty (0 vertices)")
    return cloud_from_properties(props)


plugin = Plugin(
    kind="loader",
    name="ply",
    summary="PLY scans, ASCII or binary, float32/float64, extra properties kept",
    params=NoParams,
    run=run,
    example={},
    suffixes=(".ply",),
)
