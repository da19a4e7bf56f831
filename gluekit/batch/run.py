"""The batch parent's loop: resume check, submit, record, progress, summary, index.

The parent is the ledger's one writer. For each planned scan it decides
skip (no recipe), fail (its recipe does not validate), unchanged (ledger or
``result.json`` shows a final run from the same inputs and every output the
result lists is on disk) or run; runs go to the executor and each finished one
is recorded in the ledger as it arrives, so a batch killed at any moment and
started again redoes only what was not recorded as finished.

Ctrl-C (SIGINT): workers ignore it; the parent stops the executor (running
scans are abandoned), removes every staging folder, closes the batch record
with what finished, and re-raises ``KeyboardInterrupt`` (the CLI prints one
line and exits 130). Scans recorded before are kept; a rerun does the rest.
"""

from __future__ import annotations

import contextlib
import json
import signal
import sqlite3
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

from gluekit import staging
from gluekit.atomic import write_text
from gluekit.batch.config import RecipeBook
from gluekit.batch.executors import Executor
from gluekit.batch.index_page import write_index
from gluekit.batch.inspections import run_inspections
from gluekit.batch.ledger import Ledger, is_retry, utc_now
from gluekit.batch.plan import BatchItem, BatchSummary, Plan, assign_ids, unique_cell_names
from gluekit.batch.worker import CellTask, Task, work, write_failure
from gluekit.errors import GluekitError, RecipeError
from gluekit.files import scan_fingerprint
from gluekit.recipe import Cell, Recipe
from gluekit.registry import Registry
from gluekit.result import versions
from gluekit.sanitize import safe_id

BATCH_LOG = "batch.log"


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore further Ctrl-C while cleaning up (main thread only; elsewhere a no-op)."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _load_result(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _intact(folder: Path, result: dict[str, Any]) -> bool:
    """Whether every file a result lists as written is in its folder."""
    names = [str(n) for n in result.get("outputs") or []]
    return all((folder / n).is_file() for n in names if n and not Path(n).is_absolute())


class BatchRun:
    """State of one batch in the parent process."""

    def __init__(
        self,
        folder: Path,
        out: Path,
        cells: list[Cell],
        book: RecipeBook,
        force: bool,
        registry: Registry,
        ledger: Ledger,
    ) -> None:
        self.folder, self.out, self.cells = folder, out, list(cells)
        self.book, self.overrides, self.force = book, book.overrides, force
        self.registry, self.ledger = registry, ledger
        self.version = versions().get("gluekit")
        self.log: Any = None
        self.progress: bool | None = None
        self.summary = BatchSummary(ledger=ledger.path)
        self._done = 0
        self._total = 0
        self._log_fh: Any = None

    # -- output -------------------------------------------------------------------------

    def say(self, line: str) -> None:
        """One log line: to ``OUT/batch.log``, and to ``log`` unless a bar is drawn."""
        stamp = utc_now()
        if self._log_fh is not None:
            try:
                self._log_fh.write(f"{stamp} {line}\n")
                self._log_fh.flush()
            except OSError:
                self._log_fh = None
        if self.log is not None and not self._bar():
            self.log(line)

    def _bar(self) -> bool:
        return bool(self.progress if self.progress is not None else sys.stderr.isatty())

    def _draw(self, name: str) -> None:
        if not self._bar():
            return
        width, n = 30, max(self._total, 1)
        filled = int(width * self._done / n)
        c = self.summary.counts
        tally = " ".join(f"{k[0]}{c.get(k, 0)}" for k in ("released", "held", "failed"))
        sys.stderr.write(
            f"\r[{'#' * filled}{'.' * (width - filled)}] {self._done}/{self._total} "
            f"{tally} {name[:30]:30}"
        )
        if self._done >= self._total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    def _row(self, row: dict[str, Any]) -> None:
        self.summary.rows.append(row)
        status = str(row.get("status"))
        self.summary.counts[status] = self.summary.counts.get(status, 0) + 1
        self._done += 1
        note = " (unchanged)" if row.get("resumed") else ""
        reasons = "; ".join(str(r).splitlines()[0] for r in row.get("reasons") or [] if r)
        name = row.get("scan_id") or row.get("rel")
        cell = row.get("cell_name") if "/" in str(row.get("dir") or "") else None  # OUT/<id>/<cell>
        where = f"{name} [{cell}]" if cell else str(name)
        self.say(f"{status:9} {where}{note}: {reasons}".rstrip(": "))
        self._draw(str(name))

    # -- decisions ----------------------------------------------------------------------

    def _recipe(self, item: BatchItem) -> Recipe | None:
        got = self.book.get(Path(str(item.recipe_path)), item.pointer)
        return None if isinstance(got, RecipeError) else got

    def _cells_for(self, item: BatchItem) -> list[Cell | None] | RecipeError:
        """The scan's cells: its sidecar's or rule's, else the batch's (None: no cell)."""
        if not item.cells:
            return list(self.cells) or [None]
        cells: list[Cell | None] = []
        for path in item.cells:
            got = self.book.get_cell(path)
            if isinstance(got, RecipeError):
                return got
            cells.append(got)
        try:
            unique_cell_names([c for c in cells if c is not None])
        except RecipeError as err:
            return err
        return cells

    def _unchanged(
        self, item: BatchItem, sid: str, cell: Cell | None, folder: str
    ) -> dict[str, Any] | None:
        """The stored result when a final run of this (scan, cell) from the same inputs is
        intact, else None."""
        recipe = self._recipe(item) if item.recipe_path else None
        if self.force or recipe is None:
            return None
        where = self.out / sid / folder if folder else self.out / sid
        old = _load_result(where / "result.json")
        if old is None or not _intact(where, old):
            return None
        try:
            sha = scan_fingerprint(item.scan)
        except Exception:  # unreadable now: the run will say why
            return None
        if (old.get("scan") or {}).get("sha256") != sha:
            return None
        cell_sha = cell.sha256 if cell else None
        cell_name = cell.name if cell else None
        done = self.ledger.done(item.rel, sha, recipe.sha256, cell_sha, self.version, cell_name)
        if done is not None:
            return old
        same = (
            (old.get("recipe") or {}).get("sha256") == recipe.sha256
            and (old.get("cell") or {}).get("sha256") == cell_sha
            and (old.get("versions") or {}).get("gluekit") == self.version
            and not is_retry(old)
        )
        if same:  # finished and published, but the batch died before recording it
            self._record(item.rel, old, utc_now())
            return old
        return None

    def _record(self, rel: str, result: dict[str, Any], started: str) -> None:
        try:
            self.ledger.record(rel, result, started, retry=is_retry(result))
        except sqlite3.Error as err:  # e.g. the disk is full: the scan is redone next time
            self.say(f"ledger: could not record {result.get('scan_id')}: {err}")

    def _task(self, item: BatchItem, sid: str, pairs: list[CellTask]) -> Task:
        recipe = Path(str(item.recipe_path))
        return Task(  # absolute paths: a worker may run in another working directory
            rel=item.rel,
            scan=str(Path(item.scan).absolute()),
            scan_id=sid,
            recipe=str(recipe.absolute()),
            out=str(Path(self.out).absolute()),
            cells=tuple(pairs),
            overrides=tuple(self.overrides),
            recipe_refuse=self.book.trust_for(recipe).refuse,
            scan_root=str(self.book.trust.scan_root),
            plugin_folders=tuple(str(f) for f in self.registry.folders()),
            pointer=item.pointer,
        )

    def _pair(self, cell: Cell | None, folder: str) -> CellTask:
        if cell is None:
            return CellTask(folder=folder)
        return CellTask(
            path=str(Path(cell.path).absolute()),
            folder=folder,
            refuse=self.book.trust_for(cell.path).refuse,
            name=cell.name,
        )

    # -- the loop -----------------------------------------------------------------------

    def go(self, the_plan: Plan, executor: Executor, inline: bool) -> BatchSummary:
        """Run the batch; returns the summary (index and batch.json written)."""
        t0 = time.perf_counter()
        staging.clean_stale(self.out)
        try:
            self._log_fh = (self.out / BATCH_LOG).open("a", encoding="utf-8")
        except OSError:
            self._log_fh = None
        if self.ledger.recovered:
            self.say(self.ledger.recovered)
            n = self._ledger_call(self.ledger.rebuild, self.out, self.folder)
            self.say(f"ledger: rebuilt from {n or 0} result.json file(s) on disk")
        items, after = the_plan.items, the_plan.inspections
        self._ledger_call(self.ledger.begin_batch, self.folder, self.out)
        every = items + after
        ids = self._ledger_call(assign_ids, every, self.ledger) or assign_ids(every, None)
        self._total = len(every) + len(the_plan.skipped)
        self.say(f"batch: {len(items)} scan(s) under {self.folder} → {self.out}")
        if after:
            self.say(f"batch: {len(after)} after-scan(s) to inspect once the plans are done")
        for skip in the_plan.skipped:
            self._skip_row(None, skip.rel, self.folder / skip.rel, skip.reason)
        fn = partial(work, registry=self.registry) if inline else work
        try:
            tasks, started = self._triage(items, ids)
            tasks = self._name_holds(tasks)
            self.say(f"running {len(tasks)} scan(s) on {executor.workers} worker(s)")
            for task, results, err in executor.run(fn, tasks):
                if err is not None:
                    results = [{**r, "retry": True} for r in self._lost(task, err)]
                for spec, result in zip(task.cells, results, strict=True):
                    row = self._pair_row(task.scan_id, task.rel, spec, result, resumed=False)
                    self._record(task.rel, row, started[task.rel])
                    self._row(row)
            run_inspections(self, after, ids, executor, inline)  # after every plan
        except KeyboardInterrupt:
            self._interrupted(executor)
            raise
        self.summary.seconds = time.perf_counter() - t0
        self._ledger_call(self.ledger.end_batch, self.summary.counts)
        self.summary.index = self._write_index()
        if self._log_fh is not None:
            self._log_fh.close()
        return self.summary

    def _ledger_call(self, fn: Any, *args: Any) -> Any:
        """``fn(*args)``; an sqlite error (full disk) is logged and the batch goes on."""
        try:
            return fn(*args)
        except sqlite3.Error as err:
            self.say(f"ledger: {getattr(fn, '__name__', 'call')} failed: {err}")
            return None

    def _interrupted(self, executor: Executor) -> None:
        """Ctrl-C: stop the workers, remove staging folders, close the batch record."""
        with _sigint_ignored():
            abort = getattr(executor, "abort", None)
            if abort is not None:
                abort()
            staging.clean_stale(self.out)
            counts = {**self.summary.counts, "interrupted": 1}
            self._ledger_call(self.ledger.end_batch, counts)
            self.say(
                f"interrupted: {self._done} of {self._total} scan(s) finished and recorded; "
                "staging folders removed"
            )
            if self._log_fh is not None:
                self._log_fh.close()
                self._log_fh = None

    def _skip_row(self, sid: str | None, rel: str, scan: Path, reason: str) -> None:
        self._row(
            {
                "scan_id": sid,
                "scan": {"path": str(scan)},
                "status": "skipped",
                "reasons": [reason],
                "dir": sid,
                "rel": rel,
            }
        )

    def _pair_row(
        self, sid: str, item_rel: str, spec: CellTask, result: dict[str, Any], resumed: bool
    ) -> dict[str, Any]:
        """An index row for one (scan, cell): the result plus where it lies."""
        folder = f"{sid}/{spec.folder}" if spec.folder else sid
        cell = spec.name or (result.get("cell") or {}).get("name") or ""
        return {**result, "dir": folder, "resumed": resumed, "rel": item_rel, "cell_name": cell}

    def _triage(self, items: list[BatchItem], ids: dict[str, str]) -> tuple[list[Task], dict]:
        tasks: list[Task] = []
        started: dict[str, str] = {}
        for item in items:
            sid = ids[item.rel]
            if item.recipe_path is None:
                self._skip_row(sid, item.rel, item.scan, item.skip_reason)
                continue
            cells = self._cells_for(item)
            got = self.book.get(item.recipe_path, item.pointer)
            if isinstance(cells, RecipeError) or isinstance(got, RecipeError):
                self._fail_item(item, sid, cells, got)
                continue
            folders = [safe_id(c.name) if len(cells) > 1 and c else "" for c in cells]
            todo = []
            for cell, folder in zip(cells, folders, strict=True):
                spec = self._pair(cell, folder)
                old = self._unchanged(item, sid, cell, folder)
                if old is None:
                    todo.append(spec)
                    continue
                self.summary.unchanged += 1
                self._row(self._pair_row(sid, item.rel, spec, old, resumed=True))
            if todo:
                tasks.append(self._task(item, sid, todo))
                started[item.rel] = utc_now()
        return tasks, started

    def _fail_item(self, item: BatchItem, sid: str, cells: Any, recipe: Any) -> None:
        """A scan whose sidecar names a recipe or cell that is not usable fails, alone."""
        what = (
            f"cell: {cells}"
            if isinstance(cells, RecipeError)
            else f"recipe {item.recipe_path}: {recipe}"
        )
        pairs = (
            [CellTask()]
            if isinstance(cells, RecipeError)
            else [self._pair(c, safe_id(c.name) if len(cells) > 1 and c else "") for c in cells]
        )
        task, when = self._task(item, sid, pairs), utc_now()
        for spec in pairs:
            row = self._pair_row(sid, item.rel, spec, write_failure(task, what, cell=spec), False)
            self._record(item.rel, row, when)
            self._row(row)

    def _name_holds(self, tasks: list[Task]) -> list[Task]:
        """Tasks whose program name would replace another scan's on a cell, held (per cell).

        The name each scan's program gets comes from the cell's post
        (``extras["program_name"]``). A name the ledger already records for another
        scan on this cell, or one an earlier task of this batch takes, holds that
        (scan, cell): uploading it would overwrite the other program on the controller.
        """
        owners: dict[str, dict[str, str]] = {}
        out = []
        for task in tasks:
            pairs = []
            for spec in task.cells:
                why = self._name_clash(task, spec, owners)
                pairs.append(replace(spec, holds=(*spec.holds, why)) if why else spec)
            out.append(replace(task, cells=tuple(pairs)))
        return out

    def _name_clash(self, task: Task, spec: CellTask, owners: dict) -> str:
        cell = self.book.get_cell(Path(spec.path)) if spec.path else None
        if not isinstance(cell, Cell):
            return ""
        name_of = self._program_namer(cell)
        if name_of is None:
            return ""
        if cell.name not in owners:
            owners[cell.name] = self._ledger_call(self.ledger.program_owners, cell.name) or {}
        name = name_of(task.scan_id).upper()
        owner = owners[cell.name].setdefault(name, task.rel)
        if owner == task.rel:
            return ""
        return (
            f"program name {name} is already taken on cell {cell.name!r} by scan {owner}: "
            "releasing this one would replace that program on the controller; give the "
            "scan file another name"
        )

    def _program_namer(self, cell: Cell) -> Callable[[str], str] | None:
        try:
            fn = self.registry.get("post", cell.post.plugin).extras.get("program_name")
        except GluekitError:
            return None
        if not callable(fn):
            return None
        params = cell.post.params
        return lambda sid: str(fn(sid, params))

    def _lost(self, task: Task, err: BaseException) -> list[dict[str, Any]]:
        from gluekit.batch.worker import failure_result

        why = (
            f"the worker running this scan was lost ({type(err).__name__}: {err}); "
            "it is redone next time"
        )
        return [failure_result(task, why, "run", spec) for spec in task.cells]

    def _flow_summary(self, rows: list[dict[str, Any]]) -> dict[str, Any]:
        """The index's dispenser trend: each cell's inspections from the ledger."""
        from gluekit.inspection.entries import FLOW_TOLERANCE

        cells = sorted({str((r.get("cell") or {}).get("name") or "") for r in rows} - {""})
        hist = {c: self._ledger_call(self.ledger.flow_history, c) or [] for c in cells}
        return {"flow_history": hist, "flow_tolerance": FLOW_TOLERANCE}

    def _write_index(self) -> Path:
        rows = self.summary.rows
        history: dict[str, list[dict[str, Any]]] = {}
        for row in rows:
            name = (row.get("recipe") or {}).get("name")
            if name and row.get("kind") != "inspect":  # the plans' trend
                if name not in history:
                    history[name] = self._ledger_call(self.ledger.history, str(name)) or []
                row["history"] = history[name]
        counts = self.summary.counts
        data = {
            "schema": "gluekit.batch/1",
            "counts": counts,
            "unchanged": self.summary.unchanged,
            "seconds": round(self.summary.seconds, 3),
            "ledger": str(self.ledger.path),
            "scans": [
                {
                    k: r.get(k)
                    for k in ("scan_id", "status", "reasons", "dir", "rel", "resumed", "kind")
                }
                for r in rows
            ],
        }
        try:
            write_text(self.out / "batch.json", json.dumps(data, indent=1) + "\n")
        except OSError as err:
            self.say(f"could not write batch.json: {err}")
        summary = {
            **{k: counts.get(k, 0) for k in ("released", "held", "failed", "skipped")},
            **{f"inspected {k}": counts[k] for k in ("pass", "rework") if k in counts},
            "batch_time_s": self.summary.seconds,
            "unchanged": self.summary.unchanged,
            "ledger": self.ledger.path.name,
            **self._flow_summary(rows),
        }
        try:
            return write_index(self.out, rows, summary)
        except Exception as err:  # a full disk or a bug in the page: the batch.json stays
            self.say(f"could not write index.html: {type(err).__name__}: {err}")
            return self.out / "batch.json"
