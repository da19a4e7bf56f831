"""``result.json`` (schema ``gluekit.result/1``): the contract reports, the batch index
and downstream tools read.

Top-level keys::

    schema      "gluekit.result/1"
    scan_id     the output folder's name
    status      "released" | "held" | "failed"
    reasons     short texts saying why the scan is not released (empty when released)
    messages    [{level: info|warning|error, stage, text}]
    scan        {path, sha256, points, points_filtered, units}
    recipe      {name, path, sha256, overrides}
    cell        {name, path, sha256, post} or null
    calibration {robot_from_tracker: {path, sha256, rms_mm, residuals_mm}, ...} or {}
    versions    {package: version}
    seams       [{id, kind, stringer, side, frame: "scan", points: [[x, y, z], ...],
                  length_mm, fit: {rms_mm, max_mm, coverage, gaps_bridged} | null,
                  gaps_mm: [[s0, s1], ...], process: {speed_mm_s, volume_ml, time_s} | null}]
    programs    [{path, post, lines}]  (path relative to the scan's folder)
    checks      [{name, passed, metrics, failures: [{what, seam_id, pose_index, s_mm,
                  value, limit}]}]
    stages      [{stage, plugin, status: ok|failed|skipped, seconds, points_in, points_out}]
    timings_s   {stage: seconds, "total": seconds}
    outputs     file names written in the scan's folder

``seams[].points`` are samples at most 1 mm apart along the fitted curve, in
the input scan's own coordinates (mm).
"""

from __future__ import annotations

import json
import math
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from gluekit.atomic import write_text

SCHEMA = "gluekit.result/1"
STATUSES = ("released", "held", "failed")
REQUIRED = {
    "schema": str,
    "scan_id": str,
    "status": str,
    "reasons": list,
    "messages": list,
    "scan": dict,
    "recipe": dict,
    "versions": dict,
    "seams": list,
    "programs": list,
    "checks": list,
    "stages": list,
    "timings_s": dict,
}
_PACKAGES = (
    "gluekit",
    "numpy",
    "scipy",
    "open3d-cpu",
    "open3d",
    "pin",
    "casadi",
    "rosbags",
    "meshcat",
    "pydantic",
)


def versions() -> dict[str, str]:
    """Installed versions of gluekit and the libraries it runs on."""
    out = {}
    for name in _PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            continue
    return out


def _clean(value: Any) -> Any:
    """JSON-safe copy: numpy to lists, NaN/inf to None."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, np.generic):
        return _clean(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def validate_result(data: dict[str, Any]) -> list[str]:
    """Problems with a result dict against the schema (empty list: valid)."""
    problems = [f"missing key {k!r}" for k in REQUIRED if k not in data]
    problems += [
        f"{k}: expected {t.__name__}"
        for k, t in REQUIRED.items()
        if k in data and not isinstance(data[k], t)
    ]
    if data.get("schema") != SCHEMA:
        problems.append(f"schema: expected {SCHEMA!r}, got {data.get('schema')!r}")
    if data.get("status") not in STATUSES:
        problems.append(f"status: expected one of {STATUSES}, got {data.get('status')!r}")
    for i, seam in enumerate(data.get("seams") or []):
        for key in ("id", "kind", "frame", "points", "length_mm", "fit"):
            if key not in seam:
                problems.append(f"seams[{i}]: missing key {key!r}")
        pts = np.asarray(seam.get("points") or [], dtype=float).reshape(-1, 3)
        if len(pts) > 1 and np.linalg.norm(np.diff(pts, axis=0), axis=1).max() > 1.0 + 1e-6:
            problems.append(f"seams[{i}].points: samples more than 1 mm apart")
    for i, msg in enumerate(data.get("messages") or []):
        if set(msg) != {"level", "stage", "text"}:
            problems.append(f"messages[{i}]: expected keys level, stage, text")
    return problems


def write_result(path: Path, data: dict[str, Any]) -> Path:
    """Write result.json atomically (sorted keys, NaN as null)."""
    return write_text(path, json.dumps(_clean(data), indent=1, allow_nan=False) + "\n")
