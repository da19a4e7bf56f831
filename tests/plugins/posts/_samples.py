"""The sample panels through the real orchestrator with a sample cell, state kept (tests only).

``run_samples(post, out)`` runs every scan of ``samples/panels`` with its
batch.yaml recipe and the cell of ``post`` through ``gluekit.orchestrator.run_scan``
(solve step, post, check: what a batch does), with the recipe's report replaced
by ``report.capture``, which keeps each scan's ``ScanState`` (paths with their
joint solution, the programs, the check's joint series).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from gluekit.api import NoParams, Plugin, ScanState
from gluekit.batch import plan
from gluekit.orchestrator import run_scan, scan_id_for
from gluekit.recipe import Cell, StageSpec, load_cell, load_recipe
from gluekit.registry import Registry

REPO = Path(__file__).resolve().parents[3]
PANELS = REPO / "samples" / "panels"
CELLS = {
    "fanuc_ls": "fanuc-m900ia.yaml",
    "kuka_krl": "kuka-kr240.yaml",
    "abb_rapid": "abb-irb6700.yaml",
}
SEAM_MARK = {"fanuc_ls": "!SEAM", "kuka_krl": "; SEAM", "abb_rapid": "! SEAM"}


class _Capture(Registry):
    """The installed plugins plus ``report.capture``, which keeps every scan's state."""

    def __init__(self) -> None:
        super().__init__()
        self.discover_entry_points()
        self.states: dict[str, ScanState] = {}
        self.capture = Plugin(
            kind="report", name="capture", summary="keep the state", params=NoParams, run=self._keep
        )

    def _keep(self, state: ScanState, params: Any, ctx: Any) -> list[str]:
        self.states[ctx.out_dir.name] = state
        return []

    def get(self, kind: str, name: str) -> Plugin:
        return self.capture if (kind, name) == ("report", "capture") else super().get(kind, name)


@dataclass
class SampleRun:
    """One sample scan run with one cell."""

    scan_id: str
    result: dict[str, Any]
    state: ScanState
    cell: Cell
    out: Path

    def program_texts(self) -> dict[str, str]:
        """Written program files by name (as on disk: bytes decoded, CRLF kept)."""
        folder = self.out / "programs"
        return {p.name: p.read_bytes().decode("ascii") for p in sorted(folder.iterdir())}


def run_samples(post: str, out_root: Path) -> list[SampleRun]:
    """Every sample scan through the orchestrator with ``post``'s sample cell."""
    registry = _Capture()
    cell = load_cell(REPO / "recipes" / "cells" / CELLS[post], registry)
    capture = (StageSpec("report", "capture", NoParams()),)
    runs = []
    for item in plan(PANELS, None, registry).items:
        assert item.recipe_path is not None, item.skip_reason
        recipe = replace(load_recipe(item.recipe_path, registry=registry), reports=capture)
        sid = scan_id_for(item.scan)
        result = run_scan(item.scan, recipe, cell, out_root, registry, scan_id=sid)
        runs.append(SampleRun(sid, result, registry.states[sid], cell, out_root / sid))
    return runs


def seam_targets(post: str, listings: dict, main: str) -> list[list[tuple[np.ndarray, str]]]:
    """Per seam, in program order: (pose, configuration text) of every motion, as parsed.

    ``listings``: clean-room parses by program name (FANUC: every LS file,
    CALLs followed; KUKA, ABB: one entry). Poses are in the program's user
    frame (the sample cells' user frames are the robot frame).
    """
    seams: list[list[tuple[np.ndarray, str]]] = []
    moves = {"fanuc_ls": ("jmove", "lmove"), "kuka_krl": ("ptp", "lin")}.get(
        post, ("movej", "movel", "triggl")
    )

    def walk(name: str) -> None:
        lst = listings[name]
        for kind, vals in lst.statements:
            if kind == "call":
                walk(vals[0])
            elif kind == "comment" and vals[0].startswith(SEAM_MARK[post]):
                seams.append([])
            elif kind in moves and vals[0] != "$AXIS_ACT":
                seams[-1].append((lst.positions[vals[0]], lst.configs[vals[0]]))

    walk(main)
    return seams
