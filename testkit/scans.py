"""Small synthetic scans for tests and benchmarks: a stepped plane and a minimal PLY
writer (independent of the simulator's, so the loader is tested against a second one);
and ``in_the_sample_cell``, a simulated panel placed where the sample cells' fixture is."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gluekit_plugins.sim import PanelSpec

#: The sample calibration's truth (the tracker behind the sample cells' robot_from_tracker).
SAMPLE_TRUTH = Path(__file__).resolve().parents[1] / "samples" / "calibration" / "truth.json"


def in_the_sample_cell(spec: PanelSpec) -> PanelSpec:
    """``spec`` scanned from the sample cells' tracker (``SAMPLE_TRUTH``), so the panel lies
    on their fixture: in front of the robot, its stringers along robot x, along the track
    cell's travel."""
    truth = json.loads(SAMPLE_TRUTH.read_text())
    fixed = tuple(tuple(row) for row in truth["robot_from_tracker"])
    return spec.model_copy(
        update={"tracker": spec.tracker.model_copy(update={"robot_from_tracker": fixed})}
    )


def write_ply(
    path: Path,
    points: np.ndarray,
    fmt: str = "binary_little_endian",
    dtype: str = "f4",
    extra: dict[str, np.ndarray] | None = None,
) -> Path:
    """A minimal PLY writer for tests (independent of the simulator's)."""
    extra = extra or {}
    names = {"f4": "float", "f8": "double", "u1": "uchar", "i4": "int"}
    props = [("x", dtype), ("y", dtype), ("z", dtype)]
    props += [(k, v.dtype.str[1:]) for k, v in extra.items()]
    header = ["ply", f"format {fmt} 1.0", f"element vertex {len(points)}"]
    header += [f"property {names[t]} {n}" for n, t in props]
    header += ["end_header"]
    head = ("\n".join(header) + "\n").encode()
    if fmt == "ascii":
        cols = [points[:, 0], points[:, 1], points[:, 2], *extra.values()]
        body = "\n".join(" ".join(repr(float(c[i])) for c in cols) for i in range(len(points)))
        path.write_bytes(head + body.encode() + b"\n")
        return path
    end = "<" if fmt == "binary_little_endian" else ">"
    arr = np.zeros(len(points), dtype=[(n, end + t) for n, t in props])
    for i, axis in enumerate("xyz"):
        arr[axis] = points[:, i]
    for k, v in extra.items():
        arr[k] = v
    path.write_bytes(head + arr.tobytes())
    return path


def plane_with_step(n: int = 20000, seed: int = 0) -> np.ndarray:
    """Points on a 100 × 100 mm plane with a 3 mm step, plus a few outliers (mm)."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 100, (n, 3))
    p[:, 2] = np.where(p[:, 0] > 50, 3.0, 0.0) + rng.normal(0, 0.02, n)
    p[:20] += rng.uniform(20, 40, (20, 3))
    return p
