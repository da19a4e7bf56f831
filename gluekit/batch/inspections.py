"""Batch inspections: each after-scan measured against its panel's plan (issue 16).

Pairing (``gluekit.batch.plan``): the after-scan's sidecar ``<stem>.gluekit.yaml``,
``{gluekit: 1, inspect: {plan_of: SCAN}}``, names the panel's bare scan (relative to
the sidecar, inside DIR, its suffix optional); without a sidecar, the name does
(``gluekit.batch.before_of``; the suffix is ``batch.yaml``'s ``inspect:``, ``-after`` by
default): ``DIR/a/z-12-after.ply`` is the sealed panel whose bare scan is
``DIR/a/z-12.<any suffix>``. The sidecar wins over the name. A bad sidecar (unknown key,
``plan_of`` outside DIR or naming the after-scan itself) fails that inspection alone,
with the sidecar's file, line and key. Its plans are that scan's ``OUT/<id>/result.json``
(one cell) or every ``OUT/<id>/<cell>/result.json`` (several cells), planned by this
batch or an earlier one into the same OUT (the id is this batch's or the ledger's).
After-scans are never planned.

Inspections run once every plan of the batch has finished, on the same executor. Each
writes ``inspection.json``, ``inspection.html`` and ``rework/`` next to its plan
(``gluekit.inspection``; the plan's recipe and cell, the batch's ``--set``), and is
one ledger run (kind ``inspect``) per (after-scan, plan): ``rel_path``/``scan_id``
are the after-scan's, ``plan_sha256`` the plan result.json's, ``flow_factor`` the
suggested flow correction of the plan's cell. Statuses ``pass``, ``rework``,
``failed``; the batch exits 0 only when every row is ``released`` or ``pass``. Two
after-scans of one plan in one batch (a sidecar and a name, say) would write the same
``inspection.json``: the first (in path order) is inspected, the other fails naming both,
so no inspection is overwritten within a batch; a later batch's inspection of the same
plan replaces it on disk (the ledger keeps every run).

Resume: an inspection is unchanged when its inspection.json and every output it
lists are on disk and were made from the same after-scan (sha256), the same plan
(sha256 of its result.json: a re-planned panel is inspected again), the same recipe
file (sha256) and gluekit version; ``--force`` redoes it (a changed ``--set`` needs
``--force``). An after-scan whose plan is missing (no scan of that name planned into
OUT, or no result.json) fails alone, writes nothing, and is marked ``retry`` so the
next batch tries again; so do runs lost with their worker.
"""

from __future__ import annotations

import traceback
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gluekit.batch.ledger import utc_now
from gluekit.batch.plan import bare_rel
from gluekit.errors import GluekitError
from gluekit.files import sha256_file
from gluekit.registry import Registry, get_registry
from gluekit.result import versions

if TYPE_CHECKING:
    from gluekit.batch.executors import Executor
    from gluekit.batch.plan import BatchItem
    from gluekit.batch.run import BatchRun

INSPECTION_FILE = "inspection.json"
#: inspection.json fields an index/ledger row keeps as they are.
_KEPT = (
    "status",
    "reasons",
    "recipe",
    "cell",
    "versions",
    "seams",
    "programs",
    "timings_s",
    "outputs",
    "messages",
    "flow_correction",
)


@dataclass(frozen=True)
class InspectTask:
    """One after-scan and the plans (absolute result.json paths) to inspect it against."""

    rel: str
    scan: str
    scan_id: str
    out: str
    plans: tuple[str, ...]
    overrides: tuple[str, ...] = ()
    plugin_folders: tuple[str, ...] = ()


def find_plans(out: Path, plan_id: str) -> list[Path]:
    """A scan's plans in OUT: ``OUT/<id>/result.json``, else each ``OUT/<id>/<cell>/``'s."""
    folder = Path(out) / plan_id
    if folder.is_symlink() or not folder.is_dir():
        return []
    if (folder / "result.json").is_file():
        return [folder / "result.json"]
    return sorted(
        c / "result.json"
        for c in folder.iterdir()
        if not c.name.startswith(".") and not c.is_symlink() and (c / "result.json").is_file()
    )


def plan_id(item: BatchItem, ids: dict[str, str], known: dict[str, str]) -> str | None:
    """The id of the scan ``item`` was sealed after: this batch's, else the ledger's."""
    for table in (ids, known):
        for rel, sid in sorted(table.items()):
            if rel != item.rel and bare_rel(rel) == item.before:
                return sid
    return None


def failure_row(task: InspectTask, why: str, plan: str = "", retry: bool = False) -> dict:
    """A ``failed`` inspection row (nothing written on disk)."""
    return {
        "kind": "inspect",
        "scan_id": task.scan_id,
        "status": "failed",
        "reasons": [why],
        "messages": [{"level": "error", "stage": "inspect", "text": why}],
        "scan": {"path": task.scan, "sha256": None},
        "plan": plan,
        "plan_sha256": None,
        "recipe": None,
        "cell": None,
        "versions": versions(),
        "timings_s": {"total": 0.0},
        "seams": [],
        "programs": [],
        "outputs": [],
        "retry": retry,
    }


def inspection_row(task: InspectTask, plan: Path, insp: dict[str, Any]) -> dict[str, Any]:
    """The ledger/index row of one finished inspection (``dir``: its folder in OUT)."""
    return {
        **{k: insp.get(k) for k in _KEPT},
        "kind": "inspect",
        "scan_id": task.scan_id,
        "plan_id": insp.get("scan_id"),
        "scan": {"path": task.scan, "sha256": (insp.get("after_scan") or {}).get("sha256")},
        "plan": str(plan),
        "plan_sha256": (insp.get("plan") or {}).get("sha256"),
        "dir": plan.parent.relative_to(Path(task.out)).as_posix(),
    }


def inspect_work(task: InspectTask, registry: Registry | None = None) -> list[dict[str, Any]]:
    """Inspect one after-scan against each of its plans (worker side); never raises."""
    from gluekit.inspection.run import inspect_scan

    registry = registry or get_registry()
    try:
        for folder in task.plugin_folders:
            registry.add_folder(Path(folder))
    except (OSError, GluekitError) as err:
        return [failure_row(task, f"plugin folders: {err}", p) for p in task.plans]
    rows = []
    for plan in map(Path, task.plans):
        try:
            insp = inspect_scan(
                Path(task.scan), plan, Path(task.out), overrides=list(task.overrides),
                registry=registry,
            )  # fmt: skip
        except (OSError, GluekitError) as err:  # bad usage: this pair fails, the batch goes on
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            rows.append(failure_row(task, f"{plan}: {first}", str(plan), isinstance(err, OSError)))
            continue
        except Exception as err:  # a bug in gluekit: this pair fails, the batch goes on
            why = f"internal error {type(err).__name__}: {err}\n{traceback.format_exc(limit=5)}"
            rows.append(failure_row(task, why, str(plan)))
            continue
        rows.append(inspection_row(task, plan, insp))
    return rows


def _load(path: Path) -> dict[str, Any] | None:
    from gluekit.batch.run import _load_result

    return _load_result(path)


def _unchanged(run: BatchRun, task: InspectTask, plan: Path) -> dict[str, Any] | None:
    """The row of an intact inspection of this plan from the same inputs, else None."""
    from gluekit.batch.run import _intact
    from gluekit.files import scan_fingerprint

    insp = None if run.force else _load(plan.parent / INSPECTION_FILE)
    if insp is None or not _intact(plan.parent, insp):
        return None
    recipe = insp.get("recipe") or {}
    try:
        same = (
            (insp.get("after_scan") or {}).get("sha256") == scan_fingerprint(Path(task.scan))
            and (insp.get("plan") or {}).get("sha256") == sha256_file(plan)
            and recipe.get("sha256") == sha256_file(Path(str(recipe.get("path"))))
            and (insp.get("versions") or {}).get("gluekit") == run.version
        )
    except Exception:  # unreadable now: the run will say why
        return None
    if not same:
        return None
    row = inspection_row(task, plan, insp)
    last = run._ledger_call(run.ledger.last, task.rel, (row.get("cell") or {}).get("name"))
    recorded = last is not None and last["kind"] == "inspect" and not last["retry"]
    if not recorded or last["plan_sha256"] != row["plan_sha256"]:
        run._record(task.rel, row, utc_now())  # finished and written, never recorded
    return row


def run_inspections(
    run: BatchRun, items: list[BatchItem], ids: dict[str, str], executor: Executor, inline: bool
) -> None:
    """Inspect the batch's after-scans (after its plans); record and list every row."""
    known = run._ledger_call(run.ledger.known_ids) or {}
    tasks, started = [], {}
    claimed: dict[str, str] = {}  # plan result.json → the after-scan (rel) inspecting it
    for item in items:
        task = InspectTask(
            rel=item.rel,
            scan=str(Path(item.scan).absolute()),
            scan_id=ids[item.rel],
            out=str(Path(run.out).absolute()),
            plans=(),
            overrides=tuple(run.overrides),
            plugin_folders=tuple(str(f) for f in run.registry.folders()),
        )
        if item.skip_reason:  # its sidecar is bad: this inspection fails, the batch goes on
            _failed(run, item, failure_row(task, item.skip_reason))
            continue
        pid = plan_id(item, ids, known)
        plans = find_plans(Path(task.out), pid) if pid else []
        if not plans:
            _missing(run, task, item, pid)
            continue
        taken = next((p for p in plans if str(p) in claimed), None)
        if taken is not None:
            why = _claimed(item, claimed[str(taken)], taken)
            _failed(run, item, failure_row(task, why, str(taken)))
            continue
        claimed.update((str(p), item.rel) for p in plans)
        todo = []
        for plan in plans:
            old = _unchanged(run, task, plan)
            if old is None:
                todo.append(str(plan))
            else:
                run.summary.unchanged += 1
                run._row({**old, "rel": item.rel, "resumed": True})
        if todo:
            tasks.append(InspectTask(**{**vars(task), "plans": tuple(todo)}))
            started[item.rel] = utc_now()
    if tasks:
        run.say(f"inspecting {len(tasks)} after-scan(s) on {executor.workers} worker(s)")
    fn = partial(inspect_work, registry=run.registry) if inline else inspect_work
    for task, rows, err in executor.run(fn, tasks):
        if err is not None:
            why = f"the worker inspecting this scan was lost ({type(err).__name__}: {err})"
            rows = [failure_row(task, why, p, retry=True) for p in task.plans]
        for row in rows:
            row = {**row, "rel": task.rel, "resumed": False}
            run._record(task.rel, row, started[task.rel])
            run._row(row)


def _claimed(item: BatchItem, other: str, plan: Path) -> str:
    """Why a second after-scan of one plan in one batch is not inspected."""
    return (
        f"{other} and {item.rel} are both after-scans of the plan {plan}: a plan has one "
        f"inspection.json, so only {other} was inspected in this batch; keep one "
        f"after-scan per panel in the folder (the latest), or inspect the other in the "
        f"next batch"
    )


def _missing(run: BatchRun, task: InspectTask, item: BatchItem, pid: str | None) -> None:
    """An after-scan without a plan: a failed row (retried next batch), nothing written."""
    if pid is None:
        why = (
            f"no plan to inspect against: no scan {item.before}.* was planned into "
            f"{run.out} (by this batch or an earlier one)"
        )
    else:
        why = f"no plan to inspect against: {Path(run.out) / pid}/result.json is missing"
    if item.paired_by:
        why += f" (paired by its sidecar {item.paired_by})"
    _failed(run, item, failure_row(task, why, retry=True))


def _failed(run: BatchRun, item: BatchItem, row: dict[str, Any]) -> None:
    """Record and list an inspection that failed before it ran (nothing written)."""
    row = {**row, "rel": item.rel, "resumed": False}
    run._record(item.rel, row, utc_now())
    run._row(row)
