"""A scan program carries none of the sealant gun's I/O; a sealing program keeps all of it.

The same reach-checked scan passes of the z-stringer design are posted by each sample
post twice: as scanner passes (``kind`` ``SCAN_PASS``, what ``gluekit scanpath`` writes)
and relabelled as sealing paths. The sealing text must hold the post's dispenser head
and tail (gun off, ready request, wait for ready; gun off, request reset), the scan text
none of it, and apart from those lines (and FANUC's line numbers) the two are the same.
"""

from __future__ import annotations

import logging
import re
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from gluekit.plugin import RunContext
from gluekit.recipe import load_cell, load_recipe
from gluekit.registry import get_registry
from gluekit.scanpath import _flow_off, _kin_checks, _plan, plan_paths
from gluekit.types import SCAN_PASS

REPO = Path(__file__).resolve().parents[3]
RECIPE = REPO / "recipes" / "z-stringer.yaml"
CELLS = REPO / "recipes" / "cells"
SCANNER_TOOL = {
    "fanuc_ls": {"utool": 2},
    "kuka_krl": {"tool": 2},
    "abb_rapid": {"tool_name": "tScan"},
}
CELL_FILES = {
    "fanuc_ls": "fanuc-m900ia.yaml",
    "kuka_krl": "kuka-kr240.yaml",
    "abb_rapid": "abb-irb6700.yaml",
}
#: The dispenser's I/O statements of each sample post with the sample cells' signals.
IO = {
    "fanuc_ls": re.compile(r"^\s*\d+:\s*(DO\[1\]=OFF|DO\[2\]=(ON|OFF)|WAIT DI\[1\]=ON) ;$"),
    "kuka_krl": re.compile(r"^(\$OUT\[\d+\] = (TRUE|FALSE)|WAIT FOR \$IN\[\d+\] == TRUE)$"),
    "abb_rapid": re.compile(r"^\s*(SetDO \w+, [01];|WaitDI \w+, 1;)$"),
}


def _cell(post: str, tmp_path: Path) -> Path:
    """The sample cell of ``post`` with the FANUC cell's scanner and the post's scanner tool."""
    src = CELLS / CELL_FILES[post]
    data = yaml.safe_load(src.read_text(encoding="utf-8"))
    for key, value in (data.get("calibration") or {}).items():
        data["calibration"][key] = str((src.parent / value).resolve())
    scanner = yaml.safe_load((CELLS / "fanuc-m900ia.yaml").read_text(encoding="utf-8"))["scanner"]
    data["scanner"] = {**scanner, "post": SCANNER_TOOL[post]}
    path = tmp_path / f"{post}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def _texts(post: str, tmp_path: Path) -> tuple[str, str]:
    """(scan program text, the same passes posted as sealing paths), all files joined."""
    recipe, cell = load_recipe(RECIPE), load_cell(_cell(post, tmp_path))
    registry = get_registry()
    plan = _plan(recipe, cell)
    paths, _ = plan_paths(plan.lanes, cell.scanner.block, plan.robot_from_part)
    ctx = RunContext(
        scan_id="scan_io",
        scratch_dir=tmp_path,
        out_dir=tmp_path,
        cell=cell,
        calibration={**cell.calibration, "flange_from_tcp": cell.scanner.flange_from_tcp()},
        logger=logging.getLogger("test"),
    )
    for spec, solve in _kin_checks(recipe, registry):
        paths = solve(paths, spec.params, ctx)
    assert all(p.kind == SCAN_PASS for p in paths)
    spec = _flow_off(cell.scanner.post)
    run = registry.get("post", spec.plugin).run
    out = []
    for batch in (paths, [replace(p, kind="step") for p in paths]):
        program = run(batch, spec.params, ctx)
        out.append("\n".join(program.files[k] for k in sorted(program.files)))
    return out[0], out[1]


def _lines(text: str) -> list[str]:
    return text.replace("\r\n", "\n").split("\n")


def _renumbered(post: str, lines: list[str]) -> list[str]:
    """FANUC: without statement numbers and the line count (they shift with removed lines)."""
    if post != "fanuc_ls":
        return lines
    return [re.sub(r"^\s*\d+:", "", t) for t in lines if not t.startswith("LINE_COUNT")]


@pytest.mark.parametrize("post", sorted(IO))
def test_scan_program_omits_the_dispenser_io_and_nothing_else(post: str, tmp_path: Path) -> None:
    scan, seal = _texts(post, tmp_path)
    io = IO[post]
    assert len([t for t in _lines(seal) if io.match(t)]) == 5  # head 3, tail 2
    assert not [t for t in _lines(scan) if io.match(t)]
    kept = [t for t in _lines(seal) if not io.match(t)]
    assert _renumbered(post, _lines(scan)) == _renumbered(post, kept)
