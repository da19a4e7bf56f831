"""The batch ledger: one SQLite file (default ``OUT/ledger.sqlite``) recording every scan run.

Tables::

    scans   rel_path PRIMARY KEY, scan_id UNIQUE       -- ids once given out stay
    runs    id, batch, rel_path, scan_id, scan_sha256, recipe_sha256, cell_sha256,
            gluekit_version, recipe_name, status, reasons (JSON), seams, worst_max_mm,
            seconds, started, finished (ISO 8601 UTC), retry (1: redo next time)
    batches id, started, finished, folder, out, counts (JSON)

WAL mode, one writer (the batch's parent process); workers never open it.
Each run is one committed transaction, so a batch killed at any moment
leaves every finished run recorded and no half-recorded one.

"Done" means a run with the same scan, recipe and cell hashes and the same
gluekit version ended released, held or failed (not a transient failure
such as a full disk or a lost worker, which is marked ``retry``).
"""

from __future__ import annotations

import contextlib
import json
import math
import sqlite3
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

_SCHEMA = """
CREATE TABLE IF NOT EXISTS scans (
    rel_path TEXT PRIMARY KEY,
    scan_id TEXT NOT NULL UNIQUE COLLATE NOCASE
);
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    batch INTEGER,
    rel_path TEXT NOT NULL,
    scan_id TEXT NOT NULL,
    scan_sha256 TEXT,
    recipe_sha256 TEXT,
    cell_sha256 TEXT,
    gluekit_version TEXT,
    recipe_name TEXT,
    status TEXT NOT NULL,
    reasons TEXT,
    seams INTEGER,
    worst_max_mm REAL,
    seconds REAL,
    started TEXT,
    finished TEXT,
    retry INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS runs_by_path ON runs (rel_path, id);
CREATE INDEX IF NOT EXISTS runs_by_recipe ON runs (recipe_name, id);
CREATE TABLE IF NOT EXISTS batches (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    started TEXT, finished TEXT, folder TEXT, out TEXT, counts TEXT
);
"""


def utc_now() -> str:
    """The current time as ISO 8601 UTC with milliseconds, e.g. ``2026-12-13T02:00:00.123Z``."""
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def worst_max_mm(result: dict[str, Any]) -> float | None:
    """Largest ``seams[].fit.max_mm`` of a result dict, None without fitted seams."""
    vals = [
        float(v)
        for s in result.get("seams") or []
        if (v := (s.get("fit") or {}).get("max_mm")) is not None and math.isfinite(float(v))
    ]
    return max(vals) if vals else None


class Ledger:
    """The ledger of one output folder. Use as a context manager, or call ``close``."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        self.db.row_factory = sqlite3.Row
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.executescript(_SCHEMA)
        self.batch: int | None = None

    def __enter__(self) -> Ledger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the database."""
        with contextlib.suppress(sqlite3.Error):
            self.db.close()

    def known_ids(self) -> dict[str, str]:
        """Relative scan path → the id it was given before."""
        return {r["rel_path"]: r["scan_id"] for r in self.db.execute("SELECT * FROM scans")}

    def remember_ids(self, ids: dict[str, str]) -> None:
        """Record relative path → id for paths not yet known (one transaction)."""
        known = self.known_ids()
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            for rel, sid in ids.items():
                if known.get(rel) != sid:
                    self.db.execute(
                        "INSERT OR REPLACE INTO scans (rel_path, scan_id) VALUES (?, ?)", (rel, sid)
                    )

    def begin_batch(self, folder: Path, out: Path) -> int:
        """Open a batch record; returns its id."""
        cur = self.db.execute(
            "INSERT INTO batches (started, folder, out) VALUES (?, ?, ?)",
            (utc_now(), str(folder), str(out)),
        )
        self.batch = int(cur.lastrowid or 0)
        return self.batch

    def end_batch(self, counts: dict[str, int]) -> None:
        """Close the current batch record with its counts."""
        self.db.execute(
            "UPDATE batches SET finished = ?, counts = ? WHERE id = ?",
            (utc_now(), json.dumps(counts, sort_keys=True), self.batch),
        )

    def record(self, rel: str, result: dict[str, Any], started: str, retry: bool = False) -> None:
        """Record one finished scan run (one committed transaction)."""
        cell = result.get("cell") or {}
        versions = result.get("versions") or {}
        self.db.execute(
            "INSERT INTO runs (batch, rel_path, scan_id, scan_sha256, recipe_sha256, "
            "cell_sha256, gluekit_version, recipe_name, status, reasons, seams, worst_max_mm, "
            "seconds, started, finished, retry) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
            (
                self.batch,
                rel,
                result.get("scan_id", ""),
                (result.get("scan") or {}).get("sha256"),
                (result.get("recipe") or {}).get("sha256"),
                cell.get("sha256"),
                versions.get("gluekit"),
                (result.get("recipe") or {}).get("name"),
                result.get("status", "failed"),
                json.dumps(result.get("reasons") or []),
                len(result.get("seams") or []),
                worst_max_mm(result),
                (result.get("timings_s") or {}).get("total"),
                started,
                utc_now(),
                int(retry),
            ),
        )

    def last(self, rel: str) -> sqlite3.Row | None:
        """The latest run of one scan, or None."""
        return self.db.execute(
            "SELECT * FROM runs WHERE rel_path = ? ORDER BY id DESC LIMIT 1", (rel,)
        ).fetchone()

    def done(
        self, rel: str, scan_sha: str, recipe_sha: str, cell_sha: str | None, version: str | None
    ) -> sqlite3.Row | None:
        """The latest run when it was made from exactly these inputs and is final, else None."""
        row = self.last(rel)
        if row is None or row["retry"]:
            return None
        same = (
            row["scan_sha256"] == scan_sha
            and row["recipe_sha256"] == recipe_sha
            and row["cell_sha256"] == cell_sha
            and row["gluekit_version"] == version
        )
        return row if same else None

    def history(self, recipe_name: str, limit: int = 30) -> list[dict[str, Any]]:
        """The last ``limit`` runs of one panel type (recipe name), oldest first.

        Each: ``{date, finished, scan_id, status, worst_deviation_mm, worst_max_mm}``.
        """
        rows = self.db.execute(
            "SELECT * FROM runs WHERE recipe_name = ? AND retry = 0 ORDER BY id DESC LIMIT ?",
            (recipe_name, limit),
        ).fetchall()
        return [
            {
                "date": r["finished"],
                "finished": r["finished"],
                "scan_id": r["scan_id"],
                "status": r["status"],
                "worst_deviation_mm": r["worst_max_mm"],
                "worst_max_mm": r["worst_max_mm"],
            }
            for r in reversed(rows)
        ]

    def runs(self, rel: str | None = None) -> list[sqlite3.Row]:
        """Every run (of one scan), oldest first."""
        if rel is None:
            return self.db.execute("SELECT * FROM runs ORDER BY id").fetchall()
        return self.db.execute(
            "SELECT * FROM runs WHERE rel_path = ? ORDER BY id", (rel,)
        ).fetchall()
