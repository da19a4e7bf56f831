"""Decode ``sensor_msgs/msg/PointCloud2`` messages with numpy views (no per-point Python).

Handles any field layout: float32/float64 or integer fields in any order,
extra fields, padding (``point_step`` larger than the fields), row padding
(``row_step`` larger than ``width * point_step``), ``count > 1`` fields and
big-endian data. Points with a non-finite coordinate are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gluekit.api import FloatArray

DATATYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


class PointCloud2Error(ValueError):
    """A PointCloud2 message whose layout cannot be decoded."""


@dataclass
class Decoded:
    """One decoded message.

    xyz : (N, 3) float64 in the message's units. fields : other fields, (N,) or (N, k) float64.
    colors : (N, 3) float64 RGB in [0, 1] from a packed ``rgb``/``rgba`` field, or None.
    """

    xyz: FloatArray
    fields: dict[str, FloatArray] = field(default_factory=dict)
    colors: FloatArray | None = None


def point_dtype(fields: list[Any], point_step: int, bigendian: bool) -> np.dtype:
    """Structured dtype of one point from PointFields (name, offset, datatype, count)."""
    end = ">" if bigendian else "<"
    names, formats, offsets = [], [], []
    for f in fields:
        if not f.name or f.name in names:
            continue
        if f.datatype not in DATATYPES:
            raise PointCloud2Error(f"field {f.name!r} has unknown datatype {f.datatype}")
        base = np.dtype(end + DATATYPES[f.datatype])
        count = max(int(f.count), 1)
        fmt = base if count == 1 else np.dtype((base, (count,)))
        if f.offset + fmt.itemsize > point_step:
            raise PointCloud2Error(
                f"field {f.name!r} (offset {f.offset}, {fmt.itemsize} bytes) overruns "
                f"point_step {point_step}"
            )
        names.append(f.name)
        formats.append(fmt)
        offsets.append(int(f.offset))
    return np.dtype(
        {"names": names, "formats": formats, "offsets": offsets, "itemsize": point_step}
    )


def _records(msg: Any) -> NDArray[Any]:
    dt = point_dtype(list(msg.fields), int(msg.point_step), bool(msg.is_bigendian))
    data = np.asarray(msg.data, dtype=np.uint8).ravel()
    height, width = int(msg.height), int(msg.width)
    row_bytes = width * int(msg.point_step)
    row_step = int(msg.row_step) or row_bytes
    if row_step < row_bytes or data.size < (height - 1) * row_step + row_bytes:
        raise PointCloud2Error(
            f"data has {data.size} bytes; {height} rows × {width} points need "
            f"row_step {row_step} ≥ {row_bytes}"
        )
    if height * width == 0:
        return np.zeros(0, dtype=dt)
    if row_step != row_bytes or data.size != height * row_bytes:
        rows = np.lib.stride_tricks.as_strided(data, (height, row_bytes), (row_step, 1))
        data = np.ascontiguousarray(rows).ravel()
    return data.view(dt)


def unpack_rgb(values: NDArray[Any]) -> FloatArray:
    """(N,) packed rgb (float32 bit pattern or uint32, 0x00RRGGBB) → (N, 3) in [0, 1]."""
    bits = np.ascontiguousarray(values).astype(values.dtype.newbyteorder("=")).view(np.uint32)
    rgb = np.stack([(bits >> 16) & 255, (bits >> 8) & 255, bits & 255], axis=1)
    return rgb.astype(float) / 255.0


def decode_pointcloud2(msg: Any) -> Decoded:
    """Decode one PointCloud2 message into float64 arrays (see ``Decoded``)."""
    rec = _records(msg)
    names = rec.dtype.names or ()
    missing = [n for n in "xyz" if n not in names]
    if missing:
        raise PointCloud2Error(f"no {missing} field(s); fields are {list(names)}")
    xyz = np.stack([rec[n] for n in "xyz"], axis=1, dtype=float, casting="unsafe")  # one copy
    keep = np.all(np.isfinite(xyz), axis=1)
    out = Decoded(xyz=xyz[keep])
    for name in names:
        if name in ("x", "y", "z"):
            continue
        if name in ("rgb", "rgba") and rec.dtype[name].itemsize == 4:
            out.colors = unpack_rgb(rec[name][keep])
            continue
        out.fields[name] = rec[name][keep].astype(float)
    return out
