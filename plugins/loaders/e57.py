"""Loader ``e57``: ASTM E57 files (PolyWorks / tracker software exports) via pye57.

All scans in the file are merged; each scan's pose (rotation + translation,
``world_from_scan``) is applied, so the cloud is in the file's common frame
(frame ``scan``). Cartesian or spherical coordinates; points flagged invalid
are dropped. E57 stores metres, so ``units="m"`` (default) scales to mm.

libE57 reports a damaged file with a multi-line C++ debug dump, in its
exception text and sometimes straight to file descriptor 2. The loader keeps
the first line of the exception, and redirects fd 2 to a temporary file around
every libE57 call: what it printed becomes one warning of the scan (or part of
the error), never raw text on the batch's stderr.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
from gluekit_plugins.loaders._files import check_scan_file
from numpy.typing import NDArray
from pydantic import Field

from gluekit.api import Cloud, FloatArray, InputError, Params, Plugin, RunContext


class E57Params(Params):
    """Parameters of the ``e57`` loader."""

    units: Literal["m", "mm"] = Field("m", description="Length unit of the file (E57: metres).")
    apply_pose: bool = Field(True, description="Apply each scan's pose (merge in one frame).")


def _xyz(data: dict[str, NDArray[Any]]) -> FloatArray:
    if all(f"cartesian{a}" in data for a in "XYZ"):
        xyz = np.stack(  # cast while stacking: one copy of the points, not two
            [data[f"cartesian{a}"] for a in "XYZ"], axis=1, dtype=float, casting="unsafe"
        )
        bad = data.get("cartesianInvalidState")
    elif all(k in data for k in ("sphericalRange", "sphericalAzimuth", "sphericalElevation")):
        r = data["sphericalRange"].astype(float)
        az = data["sphericalAzimuth"].astype(float)
        el = data["sphericalElevation"].astype(float)
        xyz = np.stack(
            [r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)], axis=1
        )
        bad = data.get("sphericalInvalidState")
    else:
        raise ValueError(f"no cartesian or spherical coordinates; fields {sorted(data)}")
    keep = np.all(np.isfinite(xyz), axis=1)
    if bad is not None:
        keep &= np.asarray(bad) == 0
    return np.where(keep[:, None], xyz, np.nan)


def _scan(e57: Any, index: int, params: E57Params) -> tuple[FloatArray, FloatArray | None]:
    data = e57.read_scan_raw(index)
    xyz = _xyz(data)
    if params.apply_pose:
        header = e57.get_header(index)
        xyz = xyz @ np.asarray(header.rotation_matrix, float).T + np.asarray(
            header.translation, float
        )
    inten = data.get("intensity")
    keep = np.all(np.isfinite(xyz), axis=1)
    return xyz[keep], None if inten is None else np.asarray(inten, float)[keep]


def first_line(err: BaseException) -> str:
    """The first non-empty line of an exception's text, without libE57's ``****`` banner."""
    lines = [ln.strip(" *") for ln in str(err).splitlines()]
    return next((ln for ln in lines if ln), type(err).__name__)[:200]


@contextlib.contextmanager
def _fd2_captured(sink: list[str]) -> Iterator[None]:
    """Redirect file descriptor 2 (C++ ``std::cerr``) to a temporary file; its text → ``sink``."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read(1 << 16).decode("utf-8", errors="replace")
            sink.extend(ln.strip(" *") for ln in text.splitlines() if ln.strip(" *"))


def _read_all(path: Path, params: E57Params) -> list[tuple[FloatArray, FloatArray | None]]:
    import pye57

    try:
        e57 = pye57.E57(str(path))
    except Exception as err:  # libE57 raises its own exception types
        raise InputError(f"{path}: not a readable E57 file: {first_line(err)}") from err
    try:
        if e57.scan_count == 0:
            raise InputError(f"{path}: the E57 file holds no scans")
        return [_scan(e57, i, params) for i in range(e57.scan_count)]
    except InputError:
        raise
    except Exception as err:  # damaged binary sections surface as libE57 errors
        raise InputError(f"{path}: cannot read E57 scan data: {first_line(err)}") from err
    finally:
        e57.close()


def run(path: Path, params: E57Params, ctx: RunContext) -> Cloud:
    """Read every scan of an E57 file into one ``Cloud`` (mm, frame ``scan``)."""
    path = Path(path)
    check_scan_file(path, "E57")
    printed: list[str] = []
    try:
        with _fd2_captured(printed):
            parts = _read_all(path, params)
    except InputError as err:
        extra = f" (libE57: {printed[0][:120]})" if printed else ""
        raise InputError(f"{err}{extra}") from err
    if printed:
        ctx.warn(f"{path}: libE57 printed {len(printed)} line(s): {printed[0][:120]}")
    scale = 1000.0 if params.units == "m" else 1.0
    points = np.concatenate([p for p, _ in parts])
    if scale != 1.0:
        points *= scale  # in place: no second copy of the cloud
    inten = None
    if all(i is not None for _, i in parts):
        inten = np.concatenate([i for _, i in parts])
    elif any(i is not None for _, i in parts):
        ctx.warn(f"{path}: intensity missing from some scans; dropped")
    return Cloud(points=points, frame="scan", intensity=inten)


plugin = Plugin(
    kind="loader",
    name="e57",
    summary="E57 scans (all merged, each scan's pose applied) → one cloud",
    params=E57Params,
    run=run,
    example={"units": "m"},
    needs=("pye57",),
    suffixes=(".e57",),
)
