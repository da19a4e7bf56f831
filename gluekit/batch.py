"""Batch: every scan under a folder, each with its recipe, one cell, into one output folder.

Discovery: files with a suffix some loader reads (``.ply``, ``.bag``,
``.e57``, ...) and ROS 2 bag folders (holding ``metadata.yaml``); hidden
files, the output folder and symlinks leading out of the folder are left
out. The recipe of a scan comes from, in order:

1. a sidecar ``<scan-stem>.gluekit.yaml`` next to it: ``{gluekit: 1, recipe: PATH}``;
2. the first ``recipes:`` entry of ``DIR/batch.yaml`` whose glob matches the
   scan's path relative to DIR: ``{gluekit: 1, recipes: [{glob: "z-*", recipe: PATH}],
   cell: PATH}``;
3. ``--recipe``.

A scan none of these names is listed as skipped with the reason. Paths in a
sidecar or batch file resolve relative to that file.

Each scan gets a unique, sanitised id (``gluekit.sanitize``) and runs through
an executor (``gluekit.executors``: in-process, local processes or Dask) into
``OUT/<id>/``, written complete or not at all (``gluekit.staging``). The
batch process alone writes the ledger (``gluekit.ledger``); a scan whose
latest run had the same scan, recipe and cell hashes and gluekit version is
not redone (unless ``force``). One bad scan never stops the batch; a
``RecipeError`` means the batch itself could not run.
"""

from __future__ import annotations

import fcntl
import fnmatch
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from gluekit.errors import Problem, RecipeError
from gluekit.executors import Executor, InlineExecutor, make_executor
from gluekit.ledger import Ledger
from gluekit.recipe import load_cell, sha256_file
from gluekit.registry import Registry, get_registry
from gluekit.sanitize import scan_stem, unique_ids
from gluekit.yamlpos import load_yaml

LEDGER_NAME = "ledger.sqlite"


@dataclass
class BatchItem:
    """One discovered scan and the recipe chosen for it (or why none)."""

    scan: Path
    recipe_path: Path | None = None
    skip_reason: str = ""
    rel: str = ""


@dataclass
class BatchSummary:
    """Counts and rows of a finished batch."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    index: Path | None = None
    ledger: Path | None = None
    unchanged: int = 0

    def slowest(self, n: int = 3) -> list[tuple[str, float]]:
        """The ``n`` scans that took longest in this batch: (scan id, seconds)."""
        runs = [
            (str(r.get("scan_id")), float((r.get("timings_s") or {}).get("total") or 0.0))
            for r in self.rows
            if not r.get("resumed") and r.get("status") != "skipped"
        ]
        return sorted((r for r in runs if r[1] > 0), key=lambda x: -x[1])[:n]


def scan_suffixes(registry: Registry) -> set[str]:
    """File suffixes some installed loader reads."""
    return {sfx for _, extras in registry.loader_extras() for sfx in extras.get("suffixes", ())}


def _hidden(path: Path, folder: Path) -> bool:
    return any(part.startswith(".") for part in path.relative_to(folder).parts)


def discover(folder: Path, registry: Registry, exclude: Path | None = None) -> list[Path]:
    """Scans under ``folder``: loader-readable files and ROS 2 bag folders, sorted.

    Hidden paths (a part starting with ``.``) and everything under ``exclude``
    (the output folder) are left out.
    """
    suffixes = scan_suffixes(registry)
    excluded = exclude.resolve() if exclude is not None else None
    found: list[Path] = []
    bag_dirs = {p.parent for p in folder.rglob("metadata.yaml")}
    for path in sorted(folder.rglob("*")):
        if _hidden(path, folder) or any(d in path.parents for d in bag_dirs):
            continue
        if excluded is not None and (path.resolve() == excluded or excluded in path.parents):
            continue
        if path in bag_dirs or (path.is_file() and path.suffix.lower() in suffixes):
            found.append(path)
    return found


def _pointer(path: Path, key: str) -> Path | None:
    """The path a sidecar names; only ``gluekit`` and ``key`` are allowed in it.

    Why strict: a sidecar sits with the scans, where anyone who drops a scan
    may write; it must not carry anything else (e.g. plugin folders).
    """
    data, marks = load_yaml(path)
    if not isinstance(data, dict) or not isinstance(data.get(key), str):
        raise RecipeError([marks.problem((), f"expected a mapping with {key!r}: PATH")])
    extra = sorted(str(k) for k in data if k not in ("gluekit", key))
    if extra:
        raise RecipeError(
            [marks.problem((extra[0],), f"unknown key(s) {extra}; a sidecar holds only {key!r}")]
        )
    return (path.parent / data[key]).resolve()


def _rules(folder: Path) -> list[tuple[str, Path]]:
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
    return rules


def _choose(scan: Path, folder: Path, rules: list, default: Path | None) -> BatchItem:
    rel = scan.relative_to(folder).as_posix()
    real = scan.resolve()
    if scan.is_symlink() and not real.is_relative_to(folder.resolve()):
        return BatchItem(scan, None, f"symlink to {real}, outside the scan folder: not read", rel)
    stems = dict.fromkeys([scan_stem(scan), scan.stem])  # a bag folder: "x.bag2" or "x"
    sidecar = next((s for n in stems if (s := scan.with_name(f"{n}.gluekit.yaml")).is_file()), None)
    if sidecar is not None:
        try:
            return BatchItem(scan, _pointer(sidecar, "recipe"), "", rel)
        except RecipeError as err:
            return BatchItem(scan, None, f"bad sidecar: {err}", rel)
    match = next(
        (r for g, r in rules if fnmatch.fnmatch(rel, g) or fnmatch.fnmatch(scan.name, g)), None
    )
    recipe = match or default
    reason = (
        ""
        if recipe
        else "no recipe: no sidecar .gluekit.yaml, no batch.yaml rule matches, and no --recipe"
    )
    return BatchItem(scan, recipe, reason, rel)


def plan(
    folder: Path, default_recipe: Path | None, registry: Registry, exclude: Path | None = None
) -> list[BatchItem]:
    """Discover scans and choose each one's recipe (``RecipeError``: bad ``batch.yaml``)."""
    rules = _rules(folder)
    return [_choose(s, folder, rules, default_recipe) for s in discover(folder, registry, exclude)]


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


def _problem(path: Path, text: str) -> RecipeError:
    return RecipeError([Problem(str(path), 0, 0, "", text)])


def check_folder(folder: Path) -> None:
    """``RecipeError`` unless ``folder`` is a folder this process can list."""
    if not folder.is_dir():
        raise _problem(folder, "not a folder of scans (missing or not a directory)")
    try:
        with os.scandir(folder) as entries:
            next(entries, None)
    except OSError as err:
        raise _problem(folder, f"cannot read the folder of scans: {err.strerror}") from err


def lock_output(out: Path) -> IO[str]:
    """Hold ``OUT/.batch.lock`` (``flock``) so no two batches write one output folder."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        fh = (out / ".batch.lock").open("a+", encoding="utf-8")
    except OSError as err:
        raise _problem(out, f"cannot create the output folder: {err.strerror}") from err
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        fh.close()
        raise _problem(out, "another batch is writing to this output folder") from err
    return fh


def run_batch(
    folder: Path,
    out: Path,
    recipe: Path | None = None,
    cell: Path | None = None,
    overrides: list[str] | None = None,
    force: bool = False,
    registry: Registry | None = None,
    log: Any = None,
    jobs: int = 1,
    scheduler: str | None = None,
    ledger_path: Path | None = None,
    executor: Executor | None = None,
    progress: bool | None = None,
) -> BatchSummary:
    """Run every scan under ``folder``; ``RecipeError`` only when the batch itself cannot run.

    jobs, scheduler : local processes, or a Dask scheduler address (see
        ``gluekit.executors``); ``executor`` overrides both.
    ledger_path : the ledger, default ``OUT/ledger.sqlite``.
    progress : draw a progress bar on stderr; default: when stderr is a terminal.
    """
    from gluekit.batch_run import BatchRun

    registry = registry or get_registry()
    folder, out = Path(folder), Path(out)
    check_folder(folder)
    cell_path = batch_cell(folder, cell)
    the_cell = load_cell(cell_path, registry) if cell_path else None
    lock = lock_output(out)
    try:
        items = plan(folder, recipe, registry, exclude=out)
        with Ledger(ledger_path or out / LEDGER_NAME) as ledger:
            ex = executor or make_executor(jobs, scheduler)
            try:
                run = BatchRun(folder, out, the_cell, overrides or [], force, registry, ledger)
                run.log, run.progress = log, progress
                return run.go(items, ex, inline=isinstance(ex, InlineExecutor))
            finally:
                if executor is None:
                    ex.close()
    finally:
        lock.close()


def scan_sha(path: Path) -> str | None:
    """sha256 of a scan file, None for a folder or an unreadable file (the run will say why)."""
    try:
        return sha256_file(path) if path.is_file() else None
    except OSError:
        return None


def assign_ids(items: list[BatchItem], ledger: Ledger) -> dict[str, str]:
    """Unique ids for the batch's scans, keeping ids the ledger gave out before."""
    ids = unique_ids([(i.rel, i.scan) for i in items], ledger.known_ids())
    ledger.remember_ids(ids)
    return ids
