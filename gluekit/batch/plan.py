"""Batch: every scan under a folder, each with its recipe, one cell, into one output folder.

Discovery (``gluekit.batch.discovery``): files with a suffix some loader reads (``.ply``,
``.bag``, ``.e57``, ...) and ROS 2 bag folders (holding ``metadata.yaml``); the output
folder and hidden folders are left out; symlink loops, dangling links, links out of
the folder, FIFOs, sockets, unreadable files and hidden or id-less names are listed
as ``skipped NAME: reason``. The recipe of a scan comes from, in order:

1. a sidecar ``<scan-stem>.gluekit.yaml`` next to it: ``{gluekit: 1, recipe: PATH}``;
2. the first ``recipes:`` entry of ``DIR/batch.yaml`` whose glob matches the
   scan's path relative to DIR: ``{gluekit: 1, recipes: [{glob: "z-*", recipe: PATH}],
   cell: PATH}``;
3. ``--recipe``.

A scan none of these names is listed as skipped with the reason. After-scans are not
planned but inspected (``gluekit.batch.inspections``); which scan's plans each is paired
with comes from, in order:

1. its sidecar: ``{gluekit: 1, inspect: {plan_of: SCAN}}`` (SCAN relative to the sidecar,
   inside DIR; a sidecar naming a recipe instead plans the scan, whatever its name);
2. its name: it ends in ``batch.yaml``'s ``inspect:`` suffix (``-after`` by default)
   and pairs with the scan of that name without the suffix (``before_of``).

A bad sidecar of an after-scan fails that inspection alone. Paths in a sidecar or
batch file resolve relative to that file (``gluekit.batch.config``). Before the first
scan, the batch validates what it can (exit 2 on a problem): the output and scan
folders do not overlap, ``--set``, the cell, ``--recipe``, ``batch.yaml`` and every
recipe its rules name. A recipe named by a sidecar that does not validate fails that
scan only. Which of those files may name plugin folders: ``gluekit.trust``.

Each scan gets a unique, sanitised id (``gluekit.sanitize``) and runs through
an executor (``gluekit.batch.executors``: in-process, local processes or Dask) into
``OUT/<id>/``, written complete or not at all (``gluekit.staging``). The
batch process alone writes the ledger (``gluekit.batch.ledger``); a scan whose
latest run had the same scan, recipe and cell hashes and gluekit version is
not redone (unless ``force``). One bad scan never stops the batch; a
``RecipeError`` means the batch itself could not run.
"""

from __future__ import annotations

import fcntl
import fnmatch
import os
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import IO, Any

from gluekit.batch.config import (
    BatchFile,
    RecipeBook,
    Sidecar,
    SidecarError,
    read_batch_file,
    read_sidecar,
)
from gluekit.batch.discovery import Skip, walk
from gluekit.batch.ledger import Ledger
from gluekit.errors import GluekitError, Problem, RecipeError
from gluekit.files import sha256_file
from gluekit.overrides import check_overrides
from gluekit.recipe import Cell
from gluekit.registry import Registry
from gluekit.sanitize import safe_id, scan_stem, unique_ids
from gluekit.trust import BatchTrust, is_under, real

LEDGER_NAME = "ledger.sqlite"


@dataclass
class BatchItem:
    """One discovered scan and the recipe chosen for it (or why none)."""

    scan: Path
    recipe_path: Path | None = None
    skip_reason: str = ""
    rel: str = ""
    pointer: bool = False  # the recipe is named by a sidecar (checked when loaded)
    cells: tuple[Path, ...] = ()  # the scan's own cells (sidecar or rule); () = the batch's
    before: str = ""  # an after-scan: the rel path of its panel's scan, without suffix
    paired_by: str = ""  # an after-scan: its sidecar's path, or "" (the name's suffix)


@dataclass
class Plan:
    """The batch's scans (with their recipes) and the paths discovery skipped."""

    items: list[BatchItem] = field(default_factory=list)
    skipped: list[Skip] = field(default_factory=list)
    inspections: list[BatchItem] = field(default_factory=list)  # after-scans to inspect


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
    return {sfx for _, suffixes, _ in registry.loader_formats() for sfx in suffixes}


def sidecar_of(scan: Path) -> Path | None:
    """The scan's sidecar ``<stem>.gluekit.yaml`` next to it, if there is one."""
    stems = dict.fromkeys([scan_stem(scan), scan.stem])  # a bag folder: "x.bag2" or "x"
    return next((s for n in stems if (s := scan.with_name(f"{n}.gluekit.yaml")).is_file()), None)


def _from_sidecar(scan: Path, folder: Path, path: Path, suffix: str | None) -> BatchItem:
    """The scan as its sidecar says: to plan (``recipe``), or an after-scan (``inspect``;
    ``skip_reason`` set when its sidecar is bad: that inspection fails)."""
    rel = scan.relative_to(folder).as_posix()
    try:
        side = read_sidecar(path)
    except SidecarError as err:
        why = f"bad sidecar: {err}"
        if err.after or before_of(scan, folder, suffix) is not None:
            return BatchItem(scan, None, why, rel, paired_by=str(path))
        return BatchItem(scan, None, why, rel)
    if side.plan_of is None:
        return BatchItem(scan, side.recipe, "", rel, pointer=True, cells=side.cells)
    panel = _panel_rel(side.plan_of, folder)
    why = _plan_of_problem(side, panel, scan, folder)
    return BatchItem(scan, rel=rel, skip_reason=why, before=panel, paired_by=str(path))


def bare_rel(rel: str) -> str:
    """A scan's rel path without its suffix: ``a/z-12.ply`` → ``a/z-12`` (how a panel's
    scan is named by its after-scans: whatever format it was written in)."""
    p = PurePosixPath(rel)
    return p.with_suffix("").as_posix() if p.suffix else rel


def _panel_rel(plan_of: Path, folder: Path) -> str:
    """The rel path (without suffix) of the scan ``plan_of`` names; "" outside ``folder``."""
    rel = Path(os.path.relpath(plan_of, os.path.normpath(folder.absolute())))
    if not rel.parts or rel.parts[0] == ".." or rel.is_absolute():
        return ""
    return bare_rel(rel.as_posix())


def _plan_of_problem(side: Sidecar, panel: str, scan: Path, folder: Path) -> str:
    """Why a sidecar's ``plan_of`` (``panel``: its ``_panel_rel``) cannot be paired with,
    or ""."""
    where = f"bad sidecar: {side.path}: inspect.plan_of"
    if not panel:
        return f"{where}: {side.plan_of} lies outside the batch folder {folder}"
    if panel == bare_rel(scan.relative_to(folder).as_posix()):
        return f"{where}: names this after-scan itself, not the panel's bare scan"
    return ""


def _choose(scan: Path, folder: Path, rules: tuple, default: Path | None) -> BatchItem:
    rel = scan.relative_to(folder).as_posix()
    match = next(
        (r for r in rules if fnmatch.fnmatch(rel, r.glob) or fnmatch.fnmatch(scan.name, r.glob)),
        None,
    )
    recipe = match.recipe if match else default
    reason = (
        ""
        if recipe
        else "no recipe: no sidecar .gluekit.yaml, no batch.yaml rule matches, and no --recipe"
    )
    return BatchItem(scan, recipe, reason, rel, cells=match.cells if match else ())


def plan(
    folder: Path,
    default_recipe: Path | None,
    registry: Registry,
    exclude: Path | None = None,
    batch_file: BatchFile | None = None,
) -> Plan:
    """Discover scans and choose each one's recipe (``RecipeError``: bad ``batch.yaml``)."""
    config = batch_file if batch_file is not None else read_batch_file(folder)
    found = walk(folder, scan_suffixes(registry), exclude)
    items, after = [], []
    for scan in found.scans:
        sidecar = sidecar_of(scan)
        if sidecar is not None:  # the sidecar wins over batch.yaml
            item = _from_sidecar(scan, folder, sidecar, config.after_suffix)
            (after if item.paired_by else items).append(item)
            continue
        before = before_of(scan, folder, config.after_suffix)
        if before is None:
            items.append(_choose(scan, folder, config.rules, default_recipe))
        else:
            after.append(BatchItem(scan, rel=scan.relative_to(folder).as_posix(), before=before))
    return Plan(items, found.skipped, after)


def before_of(scan: Path, folder: Path, suffix: str | None) -> str | None:
    """An after-scan's panel: the rel path (without suffix) of the scan it was sealed
    after, when ``scan``'s stem ends in ``suffix`` (``gluekit.batch.inspections``), else None."""
    if not suffix:
        return None
    for stem in dict.fromkeys([scan_stem(scan), scan.stem]):  # a bag folder: "x.bag2" or "x"
        if stem.endswith(suffix) and len(stem) > len(suffix):
            return scan.relative_to(folder).with_name(stem[: -len(suffix)]).as_posix()
    return None


def batch_cells(folder: Path, cells: list[Path], batch_file: BatchFile | None = None) -> list[Path]:
    """The batch's own cells: ``--cell`` (repeatable), else the batch file's."""
    if cells:
        return list(cells)
    return list((batch_file if batch_file is not None else read_batch_file(folder)).cells)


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


def check_paths(folder: Path, out: Path, ledger: Path | None, inputs: list[Path | None]) -> None:
    """RecipeError when outputs and inputs would overwrite each other.

    Refused: OUT is the scan folder, or holds it (publishing ``OUT/<id>`` could
    replace a scan folder); OUT is a file; an input file (recipe, cell, recipes
    folder) inside OUT; the ledger is one of the inputs or a folder. OUT inside the
    scan folder is fine: discovery leaves it out.
    """
    problems: list[Problem] = []

    def refuse(path: Path, text: str) -> None:
        problems.append(Problem(str(path), 0, 0, "", text))

    if out.exists() and not out.is_dir():
        refuse(out, "the output folder exists and is not a folder")
    elif real(out) == real(folder):
        refuse(
            out,
            "the output folder is the scan folder; give another -o "
            "(outputs would be mixed into the scans)",
        )
    elif is_under(folder, out):
        refuse(
            folder,
            f"the scan folder lies inside the output folder {out}; give an -o "
            "outside it (publishing a scan's folder could replace it)",
        )
    for path in inputs:
        if path is not None and is_under(path, out):
            refuse(path, f"an input inside the output folder {out}: refused")
    if ledger is not None:
        if ledger.is_dir():
            refuse(ledger, "the ledger must be a file, this is a folder")
        for path in inputs:
            if path is not None and real(path) == real(ledger):
                refuse(ledger, f"the ledger would overwrite the input {path}")
    if problems:
        raise RecipeError(problems)


def _validate(
    folder: Path,
    out: Path,
    recipe: Path | None,
    cells: list[Path],
    overrides: list[str],
    registry: Registry,
    recipes_dirs: list[Path],
    ledger_path: Path | None,
) -> tuple[BatchFile, RecipeBook, list[Cell]]:
    """Everything checked before the first scan (module docstring); RecipeError: exit 2."""
    check_folder(folder)
    bad = check_overrides(overrides)
    if bad:
        raise RecipeError(bad)
    config = read_batch_file(folder)
    cell_paths = batch_cells(folder, cells, config)
    rule_recipes = [r for r, _ in config.where]
    rule_cells = [c for c, _ in config.cell_lines]
    inputs = [recipe, *cell_paths, *recipes_dirs, *rule_recipes, *rule_cells]
    check_paths(folder, out, ledger_path, inputs)
    for d in recipes_dirs:
        if not d.is_dir():
            raise _problem(d, "--recipes-dir: not a folder")
    trust = BatchTrust.build(folder, [recipe, *cells], recipes_dirs)
    book = RecipeBook(registry, overrides, trust)
    the_cells = _require_cells(book, cell_paths, config)
    named = [(recipe, None)] if recipe is not None else []
    for path, line in sorted(config.where, key=lambda w: not trust.trusted(w[0])):
        why = f"this rule's recipe {str(path)!r} has the problems above"
        named.append((path, Problem(str(config.path), line, 1, "recipes", why)))
    book.require(named)
    return config, book, the_cells


def _require_cells(book: RecipeBook, default: list[Path], config: BatchFile) -> list[Cell]:
    """Load the batch's cells and every rule's; RecipeError with all their problems."""
    problems: list[Problem] = []
    named = [(p, None) for p in default] + [
        (
            c,
            Problem(
                str(config.path), line, 1, "cells", f"the cell {str(c)!r} has the problems above"
            ),
        )
        for c, line in config.cell_lines
    ]
    loaded: dict[Path, Cell] = {}
    for path, why in named:
        got = book.get_cell(path)
        if isinstance(got, RecipeError):
            problems += got.problems + ([why] if why is not None else [])
        else:
            loaded[path] = got
    if problems:
        raise RecipeError(problems)
    cells = [loaded[p] for p in default]
    unique_cell_names(cells)
    return cells


def unique_cell_names(cells: list[Cell]) -> None:
    """RecipeError when two cells of one scan share a name (their folders would clash)."""
    seen: dict[str, Cell] = {}
    for cell in cells:
        other = seen.setdefault(safe_id(cell.name), cell)
        if other is not cell:
            raise _problem(
                cell.path,
                f"cell name {cell.name!r} is also the name of {other.path}: a scan's cells "
                "need different names (each gets its own output folder)",
            )


def scan_sha(path: Path) -> str | None:
    """sha256 of a scan file, None for a folder or an unreadable file (the run will say why)."""
    try:
        return sha256_file(path) if path.is_file() else None
    except (OSError, GluekitError):
        return None


def assign_ids(items: list[BatchItem], ledger: Ledger | None) -> dict[str, str]:
    """Unique ids for the batch's scans, keeping ids the ledger gave out before."""
    ids = unique_ids([(i.rel, i.scan) for i in items], ledger.known_ids() if ledger else None)
    if ledger is not None:
        ledger.remember_ids(ids)
    return ids
