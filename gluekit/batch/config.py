"""The batch's own configuration: ``batch.yaml``, sidecars, and every recipe they name,
validated before the first scan is read.

``DIR/batch.yaml``::

    gluekit: 1
    description: ...            # optional
    recipes:                    # first matching rule wins
      - {glob: "z-*", recipe: recipes/z.yaml}
      - {glob: "line-a/*", recipe: recipes/z.yaml, cell: cells/kuka.yaml}
      - {glob: "spare/*", recipe: recipes/z.yaml, cells: [cells/fanuc.yaml, cells/kuka.yaml]}
    cell: cells/fanuc.yaml      # optional (or cells: [...]); --cell wins
    inspect: {suffix: "-after"} # optional; the default. `inspect: false`: plan them all

An after-scan is a scan whose name (file stem, or bag folder name) ends in the
``inspect:`` suffix, ``-after`` by default: ``z-12-after.ply`` is the sealed panel
``z-12`` (any suffix), and the batch inspects it against that scan's plan instead of
planning it (``gluekit.batch.inspections``).

A sidecar ``<scan-stem>.gluekit.yaml`` next to a scan says what to do with it, and wins
over ``batch.yaml`` (its rules and its ``inspect:`` suffix). Either it plans the scan::

    gluekit: 1
    recipe: ../recipes/z.yaml   # and optionally cell: PATH or cells: [PATH, ...]

or it makes the scan an after-scan and pairs it with the panel's bare scan, whose plans
(this batch's or an earlier one's in the same OUT) it is inspected against::

    gluekit: 1
    inspect: {plan_of: ../bare/z-12.ply}   # the suffix may be left out: ../bare/z-12

``plan_of`` lies inside the batch folder; it need not exist any more when an earlier
batch planned it (the ledger keeps its id). An after-scan is inspected with its plan's
recipe and cell, so ``inspect:`` goes with no ``recipe``/``cell``/``cells``. Nothing else
is allowed: an unknown key is refused naming the file, line and key. The cells of a
scan: its sidecar's, else its rule's, else ``--cell`` (repeatable), else
``batch.yaml``'s. A cell named from inside the scan folder is trusted like a recipe
named from there: it may not add plugin folders. Paths resolve relative to the file that
names them. Every pointer is checked by
``gluekit.trust.check_pointer`` (regular .yaml/.yml file, ≤ 1 MB, first key
``gluekit: 1``); ``batch.yaml`` and sidecars themselves too.

A problem in ``batch.yaml`` (unknown key: "did you mean"; a rule's recipe that does not
validate) stops the batch before any scan (exit 2): it is the batch's configuration.
A sidecar's problem concerns its scan only: a scan to plan is skipped with the reason, an
after-scan (its sidecar has an ``inspect:`` key, or its name the suffix) fails alone.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gluekit.errors import Problem, RecipeError, excerpt
from gluekit.recipe import Cell, Recipe, load_cell, load_recipe, suggest
from gluekit.registry import Registry
from gluekit.trust import BatchTrust, Trust, check_pointer
from gluekit.yamlpos import Marks, load_yaml

BATCH_FILE = "batch.yaml"
BATCH_KEYS = ("gluekit", "description", "recipes", "cell", "cells", "inspect")
INSPECT_KEYS = ("suffix",)
#: What ends an after-scan's name by default (``z-12-after.ply`` inspects ``z-12``).
AFTER_SUFFIX = "-after"
RULE_KEYS = ("glob", "recipe", "cell", "cells")
SIDECAR_KEYS = ("gluekit", "recipe", "cell", "cells", "inspect")
SIDECAR_INSPECT_KEYS = ("plan_of",)


@dataclass(frozen=True)
class Rule:
    """One ``recipes:`` rule: scans matching ``glob`` get ``recipe`` (and ``cells``, if any)."""

    glob: str
    recipe: Path
    cells: tuple[Path, ...] = ()


@dataclass(frozen=True)
class BatchFile:
    """A validated ``batch.yaml``: its rules and the cells it names."""

    path: Path | None = None
    rules: tuple[Rule, ...] = ()
    cells: tuple[Path, ...] = ()
    where: tuple[tuple[Path, int], ...] = ()  # (recipe path, line of the rule naming it)
    cell_lines: tuple[tuple[Path, int], ...] = ()  # (cell path, line naming it)
    after_suffix: str | None = AFTER_SUFFIX  # None: `inspect: false`, every scan is planned

    @property
    def cell(self) -> Path | None:
        """The first of the batch file's cells (None: it names none)."""
        return self.cells[0] if self.cells else None


def _unknown(data: dict[str, Any], allowed: tuple[str, ...], path: tuple, marks: Marks) -> list:
    return [
        marks.problem(
            (*path, key),
            f"unknown key {excerpt(key)!r}{suggest(str(key), list(allowed))}; "
            f"expected one of: {', '.join(allowed)}",
        )
        for key in data
        if key not in allowed
    ]


def _pointed(base: Path, raw: Any, what: str, marks: Marks, at: tuple) -> Path | Problem:
    """The checked target of a ``recipe:``/``cell:`` value, or the Problem with it."""
    if not isinstance(raw, str) or not raw.strip():
        return marks.problem(at, f"expected the path of a {what} file, got {excerpt(repr(raw))}")
    try:
        return check_pointer(base / raw, what)
    except RecipeError as err:
        return marks.problem(at, "; ".join(str(p) for p in err.problems))


def _cells(
    base: Path, data: dict[str, Any], marks: Marks, at: tuple
) -> tuple[tuple[Path, ...], list[Problem]]:
    """The cells a mapping names under ``cell:`` or ``cells:`` (not both), checked."""
    if "cell" in data and "cells" in data:
        return (), [marks.problem((*at, "cells"), "give either cell: or cells:, not both")]
    if data.get("cell") is not None:
        raw, key = [data["cell"]], "cell"
    elif data.get("cells") is not None:
        raw, key = data["cells"], "cells"
    else:
        return (), []
    if not isinstance(raw, list) or not raw:
        return (), [marks.problem((*at, key), "expected a list of cell files")]
    out, problems = [], []
    for i, item in enumerate(raw):
        where = (*at, key) if key == "cell" else (*at, key, i)
        got = _pointed(base, item, "cell", marks, where)
        if isinstance(got, Problem):
            problems.append(got)
        elif got in out:
            problems.append(marks.problem(where, f"cell {str(got)!r} named twice"))
        else:
            out.append(got)
    return tuple(out), problems


def _after_suffix(data: dict[str, Any], marks: Marks) -> tuple[str | None, list[Problem]]:
    """The ``inspect:`` key: the after-scan suffix, or None for ``inspect: false``."""
    raw = data.get("inspect", {})
    if raw is False:
        return None, []
    if not isinstance(raw, dict):
        return AFTER_SUFFIX, [marks.problem(("inspect",), 'expected {suffix: "-after"} or false')]
    problems = _unknown(raw, INSPECT_KEYS, ("inspect",), marks)
    suffix = raw.get("suffix", AFTER_SUFFIX)
    if not isinstance(suffix, str) or not suffix.strip() or "/" in suffix:
        problems.append(
            marks.problem(
                ("inspect", "suffix"),
                f'expected the text that ends an after-scan\'s name, e.g. "-after"; '
                f"got {excerpt(repr(suffix))}",
            )
        )
        suffix = AFTER_SUFFIX
    return suffix, problems


def read_batch_file(folder: Path) -> BatchFile:
    """``folder/batch.yaml`` validated (module docstring); an empty BatchFile without one."""
    path = Path(folder) / BATCH_FILE
    if not path.is_file() and not path.is_symlink():
        return BatchFile()
    check_pointer(path, "batch file")
    data, marks = load_yaml(path)
    if not isinstance(data, dict):
        raise RecipeError([marks.problem((), "expected a mapping with gluekit: 1 and recipes:")])
    problems = _unknown(data, BATCH_KEYS, (), marks)
    if data.get("gluekit") != 1:
        problems.append(marks.problem(("gluekit",), "expected `gluekit: 1`"))
    raw_rules = data.get("recipes") or []
    if not isinstance(raw_rules, list):
        problems.append(marks.problem(("recipes",), "expected a list of {glob, recipe} rules"))
        raw_rules = []
    rules, where, cell_lines = [], [], []
    for i, rule in enumerate(raw_rules):
        at = ("recipes", i)
        if not isinstance(rule, dict) or not {"glob", "recipe"} <= rule.keys():
            problems.append(marks.problem(at, "expected {glob: PATTERN, recipe: PATH}"))
            continue
        problems += _unknown(rule, RULE_KEYS, at, marks)
        if not isinstance(rule["glob"], str):
            problems.append(marks.problem((*at, "glob"), "expected a glob pattern (text)"))
        target = _pointed(path.parent, rule["recipe"], "recipe", marks, (*at, "recipe"))
        rule_cells, bad = _cells(path.parent, rule, marks, at)
        problems += bad
        if isinstance(target, Problem):
            problems.append(target)
        else:
            rules.append(Rule(str(rule["glob"]), target, rule_cells))
            where.append((target, marks.at((*at, "recipe"))[0]))
            cell_lines += [(c, marks.at(at)[0]) for c in rule_cells]
    cells, bad = _cells(path.parent, data, marks, ())
    problems += bad
    cell_lines += [(c, marks.at(("cells",) if "cells" in data else ("cell",))[0]) for c in cells]
    suffix, bad = _after_suffix(data, marks)
    problems += bad
    if problems:
        raise RecipeError(problems)
    return BatchFile(path, tuple(rules), cells, tuple(where), tuple(cell_lines), suffix)


@dataclass(frozen=True)
class Sidecar:
    """A validated sidecar (module docstring): a scan to plan with ``recipe`` (and
    ``cells``), or an after-scan to inspect against the plans of ``plan_of``."""

    path: Path
    recipe: Path | None = None  # absolute; checked as a pointer when loaded
    cells: tuple[Path, ...] = ()
    plan_of: Path | None = None  # absolute and normalised (not resolved: links stay)


class SidecarError(RecipeError):
    """A sidecar that does not validate; ``after``: it has an ``inspect:`` key (it was
    meant to pair an after-scan, whose inspection then fails)."""

    def __init__(self, problems: list[Problem], after: bool) -> None:
        super().__init__(problems)
        self.after = after


def read_sidecar(path: Path) -> Sidecar:
    """The sidecar at ``path`` validated, its paths resolved (SidecarError: it is bad).

    Why strict: a sidecar sits with the scans, where anyone who drops a scan may
    write; it holds only ``gluekit``, ``recipe`` and ``cell``/``cells``, or ``inspect``
    (never plugin folders). What it names is checked as a pointer when loaded
    (``RecipeBook.get(..., pointer=True)``): a bad one fails its scan.
    """
    try:
        check_pointer(path, "sidecar")
        data, marks = load_yaml(path)
    except RecipeError as err:
        raise SidecarError(err.problems, after=False) from err
    after = isinstance(data, dict) and "inspect" in data
    try:
        if after:
            return _inspect_sidecar(path, data, marks)
        return _recipe_sidecar(path, data, marks)
    except RecipeError as err:
        raise SidecarError(err.problems, after) from err


def _sidecar_extra(data: dict[str, Any], allowed: tuple[str, ...], marks: Marks) -> None:
    extra = sorted(str(k) for k in data if k not in allowed)
    if not extra:
        return
    holds = (
        "'inspect' (an after-scan)"
        if "inspect" in allowed
        else "'recipe' and 'cell'/'cells' (a scan to plan), or 'inspect' (an after-scan)"
    )
    raise RecipeError(
        [
            marks.problem(
                (extra[0],),
                f"unknown key {excerpt(extra[0])!r}{suggest(extra[0], list(SIDECAR_KEYS))}; "
                f"a sidecar holds only {holds}"
                + (
                    " (plugin_paths are never read from the scan folder)"
                    if "plugin_paths" in extra
                    else ""
                ),
            )
        ]
    )


def _recipe_sidecar(path: Path, data: Any, marks: Marks) -> Sidecar:
    expected = "expected a mapping with 'recipe': PATH (or 'inspect':)"
    if not isinstance(data, dict):
        raise RecipeError([marks.problem((), expected)])
    _sidecar_extra(data, ("gluekit", "recipe", "cell", "cells"), marks)
    if not isinstance(data.get("recipe"), str):
        raise RecipeError([marks.problem((), expected)])
    if not data["recipe"].strip():
        raise RecipeError([marks.problem(("recipe",), "expected the path of a recipe file")])
    cells, problems = _cells(path.parent, data, marks, ())
    if problems:
        raise RecipeError(problems)
    return Sidecar(path, (path.parent / data["recipe"]).absolute(), cells)


def _inspect_sidecar(path: Path, data: dict[str, Any], marks: Marks) -> Sidecar:
    both = next((k for k in ("recipe", "cell", "cells") if k in data), None)
    if both is not None:
        raise RecipeError(
            [
                marks.problem(
                    (both,),
                    f"{both!r} with 'inspect': an after-scan is inspected with its plan's "
                    "recipe and cell; give either 'recipe' (plan this scan) or 'inspect'",
                )
            ]
        )
    _sidecar_extra(data, ("gluekit", "inspect"), marks)
    raw = data["inspect"]
    if not isinstance(raw, dict):
        raise RecipeError(
            [marks.problem(("inspect",), "expected {plan_of: SCAN}, the panel's bare scan")]
        )
    problems = _unknown(raw, SIDECAR_INSPECT_KEYS, ("inspect",), marks)
    target = raw.get("plan_of")
    if not isinstance(target, str) or not target.strip():
        problems.append(
            marks.problem(
                ("inspect", "plan_of") if "plan_of" in raw else ("inspect",),
                "expected plan_of: the path of the panel's bare scan (relative to this "
                f"sidecar), got {excerpt(repr(target))}",
            )
        )
    if problems:
        raise RecipeError(problems)
    where = Path(os.path.normpath((path.parent / str(target)).absolute()))
    return Sidecar(path, plan_of=where)


class RecipeBook:
    """The batch's recipes and cell, each loaded once in this process with its trust."""

    def __init__(self, registry: Registry, overrides: list[str], trust: BatchTrust) -> None:
        self.registry, self.overrides, self.trust = registry, list(overrides), trust
        self._loaded: dict[tuple[Path, bool], Recipe | RecipeError] = {}
        self._cells: dict[Path, Cell | RecipeError] = {}

    def trust_for(self, path: Path) -> Trust:
        return self.trust.for_file(path)

    def cell(self, path: Path) -> Cell:
        """A cell the batch's configuration names (RecipeError: the batch cannot run)."""
        got = self.get_cell(path)
        if isinstance(got, RecipeError):
            raise got
        return got

    def get_cell(self, path: Path) -> Cell | RecipeError:
        """The validated cell at ``path`` (checked as a pointer), or why it is not usable."""
        if path not in self._cells:
            try:
                check_pointer(path, "cell")
                self._cells[path] = load_cell(path, self.registry, self.trust_for(path))
            except RecipeError as err:
                self._cells[path] = err
        return self._cells[path]

    def get(self, path: Path, pointer: bool = False) -> Recipe | RecipeError:
        """The validated recipe at ``path``, or the RecipeError saying why it is not usable.

        pointer : named by a sidecar: checked by ``check_pointer`` first.
        """
        key = (path, pointer)
        if key not in self._loaded:
            try:
                if pointer:
                    check_pointer(path, "recipe")
                self._loaded[key] = load_recipe(
                    path, self.overrides, self.registry, self.trust_for(path)
                )
            except RecipeError as err:
                self._loaded[key] = err
        return self._loaded[key]

    def require(self, paths: list[tuple[Path, Problem | None]]) -> None:
        """Load every recipe; RecipeError listing all their problems (and who named each)."""
        problems: list[Problem] = []
        for path, named in paths:
            got = self.get(path)
            if isinstance(got, RecipeError):
                problems += got.problems
                if named is not None:
                    problems.append(named)
        if problems:
            raise RecipeError(problems)
