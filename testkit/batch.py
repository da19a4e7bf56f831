"""A known-answer batch: stepped-plane scans, a recipe and a text-post cell that use only
the built-in filters and the test plugins in ``batch_plugins/`` (loaded through the
recipe's ``plugin_paths``). Used by ``tests/core/batch`` and ``benchmarks/batch.py --synthetic``.
"""

from __future__ import annotations

import json
from pathlib import Path

from gluekit_testkit.scans import plane_with_step, write_ply

#: The known-answer plugins, one folder for every user (the registry refuses two
#: plugins of one name from different files).
LOCAL_PLUGINS = Path(__file__).resolve().parent / "batch_plugins"
STEP_X_MM = 50.0

RECIPE = """gluekit: 1
name: {name}
plugin_paths: [{plugins}]
filters: [{{plugin: voxel_grid, size_mm: 1.0}}]
extract: {{plugin: {extract}}}
fit: {{plugin: t_line_fit}}
frames: {{plugin: t_frames, step_mm: 5.0}}
process: {{plugin: t_speed}}
checks: [{{plugin: t_min_poses, min_poses: {min_poses}}}]
# the known-answer line fit is rough (noisy stepped plane): its tolerance, not the default
acceptance: {{max_fit_residual_mm: 10.0}}
"""
CELL = """gluekit: 1
name: text-cell
robot: {{model: test_robot}}
post: {{plugin: t_text}}
calibration: none
plugin_paths: [{plugins}]
{extra}"""


def write_recipe(
    path: Path,
    name: str = "step-panel",
    extract: str = "t_step_line",
    min_poses: int = 3,
    extra: str = "",
) -> Path:
    """A recipe file using the local known-answer plugins."""
    path.parent.mkdir(parents=True, exist_ok=True)
    text = RECIPE.format(
        name=name, plugins=json.dumps(str(LOCAL_PLUGINS)), extract=extract, min_poses=min_poses
    )
    path.write_text(text + extra)
    return path


def write_cell(path: Path, extra: str = "") -> Path:
    """A cell with the local text post-processor and, on purpose, no calibration."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(CELL.format(plugins=json.dumps(str(LOCAL_PLUGINS)), extra=extra))
    return path


def stepped_scan(path: Path, seed: int = 0, n: int = 6000, shift_y_mm: float = 0.0) -> Path:
    """A stepped plane scan (corner at x = 50, z = 0, mm) as binary PLY."""
    path.parent.mkdir(parents=True, exist_ok=True)
    pts = plane_with_step(n=n, seed=seed)
    pts[:, 1] += shift_y_mm
    return write_ply(path, pts)
