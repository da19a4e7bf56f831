"""Batch: every scan under a folder, each with its recipe, one cell, into one output folder.

Discovery: files with a suffix some loader reads (``.ply``, ``.bag``,
``.e57``, ...) and ROS 2 bag folders (holding ``metadata.yaml``). The recipe
of a scan comes from, in order:

1. a sidecar ``<scan-stem>.gluekit.yaml`` next to it: ``{gluekit: 1, recipe: PATH}``;
2. the first ``recipes:`` entry of ``DIR/batch.yaml`` whose glob matches the
   scan's path relative to DIR: ``{gluekit: 1, recipes: [{glob: "z-*", recipe: PATH}],
   cell: PATH}``;
3. ``--recipe``.

A scan none of these names is listed as skipped with the reason. Paths in a
sidecar or batch file resolve relative to that file. A scan whose
``result.json`` records the same scan, recipe and cell hashes is not redone
(unless ``force``). One bad scan never stops the batch.
"""

from __future__ import annotations

import fnmatch
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gluekit.atomic import write_text
from gluekit.errors import Problem, RecipeError
from gluekit.orchestrator import run_scan, scan_id_for
from gluekit.recipe import Cell, Recipe, load_cell, load_recipe, sha256_file
from gluekit.registry import Registry, get_registry
from gluekit.yamlpos import load_yaml


@dataclass
class BatchItem:
    """One discovered scan and the recipe chosen for it (or why none)."""

    scan: Path
    recipe_path: Path | None = None
    skip_reason: str = ""


@dataclass
class BatchSummary:
    """Counts and rows of a finished batch."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    index: Path | None = None


def scan_suffixes(registry: Registry) -> set[str]:
    """File suffixes some installed loader reads."""
    out: set[str] = set()
    for kind, name in registry.names("loader"):
        try:
            out |= set(registry.get(kind, name).extras.get("suffixes", ()))
        except Exception:  # a broken loader must not hide the others
            continue
    return out


def discover(folder: Path, registry: Registry) -> list[Path]:
    """Scans under ``folder``: loader-readable files and ROS 2 bag folders, sorted."""
    suffixes = scan_suffixes(registry)
    found: list[Path] = []
    bag_dirs = {p.parent for p in folder.rglob("metadata.yaml")}
    for path in sorted(folder.rglob("*")):
        if any(d in path.parents for d in bag_dirs):
            continue
        if path in bag_dirs or (path.is_file() and path.suffix.lower() in suffixes):
            found.append(path)
    return found


def _pointer(path: Path, key: str) -> Path | None:
    data, marks = load_yaml(path)
    if not isinstance(data, dict) or not isinstance(data.get(key), str):
        raise RecipeError([marks.problem((), f"expected a mapping with {key!r}: PATH")])
    return (path.parent / data[key]).resolve()


def plan(folder: Path, default_recipe: Path | None, registry: Registry) -> list[BatchItem]:
    """Discover scans and choose each one's recipe."""
    batch_file = folder / "batch.yaml"
    rules: list[tuple[str, Path]] = []
    if batch_file.is_file():
        data, marks = load_yaml(batch_file)
        for i, rule in enumerate((data or {}).get("recipes") or []):
            if not isinstance(rule, dict) or not {"glob", "recipe"} <= rule.keys():
                raise RecipeError(
                    [marks.problem(("recipes", i), "expected {glob: PATTERN, recipe: PATH}")]
                )
            rules.append((str(rule["glob"]), (batch_file.parent / rule["recipe"]).resolve()))
    items = []
    for scan in discover(folder, registry):
        sidecar = scan.with_name(
            f"{scan_id_for(scan) if scan.is_dir() else scan.stem}.gluekit.yaml"
        )
        rel = scan.relative_to(folder).as_posix()
        if sidecar.is_file():
            items.append(BatchItem(scan, _pointer(sidecar, "recipe")))
            continue
        match = next(
            (r for g, r in rules if fnmatch.fnmatch(rel, g) or fnmatch.fnmatch(scan.name, g)), None
        )
        recipe = match or default_recipe
        reason = (
            ""
            if recipe
            else (
                "no recipe: no sidecar .gluekit.yaml, no batch.yaml rule "
                "matches, and no --recipe given"
            )
        )
        items.append(BatchItem(scan, recipe, reason))
    return items


def batch_cell(folder: Path, cell: Path | None) -> Path | None:
    """The cell for the batch: ``--cell`` or the batch file's ``cell:``."""
    if cell is not None:
        return cell
    batch_file = folder / "batch.yaml"
    if batch_file.is_file():
        data, _ = load_yaml(batch_file)
        if isinstance(data, dict) and data.get("cell"):
            return (batch_file.parent / data["cell"]).resolve()
    return None


def _done(out_dir: Path, scan: Path, recipe: Recipe, cell: Cell | None) -> dict | None:
    """The previous result when it was made from the same inputs, else None."""
    path = out_dir / scan_id_for(scan) / "result.json"
    if not path.is_file() or not scan.is_file():
        return None
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    same = (
        old.get("scan", {}).get("sha256") == sha256_file(scan)
        and old.get("recipe", {}).get("sha256") == recipe.sha256
        and (old.get("cell") or {}).get("sha256") == (cell.sha256 if cell else None)
    )
    return old if same else None


def _progress(i: int, n: int, name: str) -> None:
    if sys.stderr.isatty():
        width = 30
        filled = int(width * i / max(n, 1))
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {i}/{n} {name[:40]:40}")
        sys.stderr.flush()
        if i == n:
            sys.stderr.write("\n")


def run_batch(
    folder: Path,
    out: Path,
    recipe: Path | None = None,
    cell: Path | None = None,
    overrides: list[str] | None = None,
    force: bool = False,
    registry: Registry | None = None,
    log: Any = None,
) -> BatchSummary:
    """Run every scan under ``folder``; RecipeError only for a batch-level problem."""
    registry = registry or get_registry()
    folder = Path(folder)
    if not folder.is_dir():
        raise RecipeError([Problem(str(folder), 0, 0, "", "not a readable folder of scans")])
    cell_path = batch_cell(folder, cell)
    the_cell = load_cell(cell_path, registry) if cell_path else None
    items = plan(folder, recipe, registry)
    recipes: dict[Path, Recipe | RecipeError] = {}
    summary = BatchSummary()
    t0 = time.perf_counter()
    for i, item in enumerate(items, start=1):
        _progress(i - 1, len(items), item.scan.name)
        row = _one(item, out, the_cell, recipes, overrides or [], force, registry)
        summary.rows.append(row)
        if log is not None:
            log(f"{row['status']:9} {row['scan_id']}: {'; '.join(row.get('reasons', []))}")
    _progress(len(items), len(items), "done")
    summary.seconds = time.perf_counter() - t0
    for row in summary.rows:
        summary.counts[row["status"]] = summary.counts.get(row["status"], 0) + 1
    summary.index = _write_index(out, summary)
    return summary


def _one(
    item: BatchItem,
    out: Path,
    cell: Cell | None,
    recipes: dict,
    overrides: list[str],
    force: bool,
    registry: Registry,
) -> dict[str, Any]:
    sid = scan_id_for(item.scan)
    if item.recipe_path is None:
        return {
            "scan_id": sid,
            "scan": {"path": str(item.scan)},
            "status": "skipped",
            "reasons": [item.skip_reason],
        }
    if item.recipe_path not in recipes:
        try:
            recipes[item.recipe_path] = load_recipe(item.recipe_path, overrides, registry)
        except RecipeError as err:
            recipes[item.recipe_path] = err
    recipe = recipes[item.recipe_path]
    if isinstance(recipe, RecipeError):
        return {
            "scan_id": sid,
            "scan": {"path": str(item.scan)},
            "status": "failed",
            "reasons": [f"recipe {item.recipe_path}: {recipe}"],
        }
    old = None if force else _done(out, item.scan, recipe, cell)
    result = old if old is not None else run_scan(item.scan, recipe, cell, out, registry)
    return {**result, "dir": sid, "resumed": old is not None}


def _write_index(out: Path, summary: BatchSummary) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    data = {
        "schema": "gluekit.batch/1",
        "counts": summary.counts,
        "seconds": round(summary.seconds, 3),
        "scans": [
            {k: r.get(k) for k in ("scan_id", "status", "reasons", "dir")} for r in summary.rows
        ],
    }
    write_text(out / "batch.json", json.dumps(data, indent=1) + "\n")
    try:
        from gluekit.index_html import write_index
    except ImportError:
        return out / "batch.json"
    return write_index(out, summary.rows, {"counts": summary.counts, "seconds": summary.seconds})
