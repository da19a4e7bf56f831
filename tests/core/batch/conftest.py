"""Batch test fixtures: the known-answer batch of ``gluekit_testkit.batch`` (stepped-plane
scans, a recipe and a text-post cell on the test plugins in ``testkit/batch_plugins/``),
re-exported here for the batch tests, plus what only they need.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from gluekit_testkit.batch import (  # noqa: F401 (re-exported to the batch tests)
    LOCAL_PLUGINS,
    STEP_X_MM,
    stepped_scan,
    write_cell,
    write_recipe,
)
from gluekit_testkit.scans import plane_with_step, write_ply  # noqa: F401 (re-exported)


def comparable(result: dict) -> dict:
    """A result.json without what legitimately differs between runs: timings, paths."""
    drop = {"timings_s", "stages", "scan", "recipe", "cell", "calibration", "run"}
    out = {k: v for k, v in result.items() if k not in drop}
    out["scan_sha256"] = result["scan"]["sha256"]
    out["recipe_sha256"] = result["recipe"]["sha256"]
    out["messages"] = sorted(m["text"] for m in result["messages"])
    return out


def read_result(out: Path, scan_id: str) -> dict:
    return json.loads((out / scan_id / "result.json").read_text())


@pytest.fixture
def recipe(tmp_path: Path) -> Path:
    return write_recipe(tmp_path / "recipes" / "step.yaml")


@pytest.fixture
def cell(tmp_path: Path) -> Path:
    return write_cell(tmp_path / "cells" / "text.yaml")


@pytest.fixture
def scans(tmp_path: Path) -> Path:
    """Four good scans in two folders."""
    folder = tmp_path / "scans"
    for i in range(4):
        stepped_scan(folder / f"day{i % 2}" / f"panel-{i}.ply", seed=i)
    return folder


def assert_seam_on_corner(result: dict, tol_mm: float = 1.0) -> None:
    """The result's one seam lies on the step corner x = 50, z = 0 (mm)."""
    assert result["status"] == "released", result["reasons"]
    (seam,) = result["seams"]
    pts = np.asarray(seam["points"])
    assert len(pts) > 10
    assert np.abs(pts[:, 0] - STEP_X_MM).max() < tol_mm
    assert np.abs(pts[:, 2]).max() < tol_mm
    assert seam["length_mm"] > 80.0
