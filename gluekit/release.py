"""The release gate: what of a scan's run may leave its folder for a controller.

Rules (docs/architecture.md, "Release gate"):

- The verdict comes first. Program files are written only after every check has
  run and the scan's status is known.
- A scan that is not ``released`` keeps its program files for review, each marked
  NOT FOR PRODUCTION in its first line (or the first line its language allows a
  comment on) by the post's own ``mark_not_for_production`` — with the status and
  the first reason — and result.json's ``programs[].released`` is false. A post
  without a marker gets its files renamed ``NAME.not-for-production`` instead, so
  no controller loads them by mistake.
- Upload runs only for a released scan, once all its outputs are on disk; otherwise
  result.json's ``upload`` says why nothing was sent. No option uploads a held or
  failed program.
- Robot stations (``stations:``): each station writes its own program, checked on its
  own (reports ``<check>@<station>``). A station program is released only when every
  check of the recipe ran on it and passed (``station_verdict``); one that was not
  checked, or failed, holds the *whole* scan — every station's program — and the
  reason names the station: a panel sealed by only some of its stations is a defect
  (a half-sealed seam), so no station is sent its program unless all can seal theirs.
  The upload refuses again, program by program, before sending anything.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gluekit.atomic import write_text
from gluekit.errors import GluekitError, StageError
from gluekit.plugin import RunContext
from gluekit.registry import Registry
from gluekit.types import CheckReport, Program

#: Suffix of a not-for-production file whose post cannot mark it inside.
UNMARKED_SUFFIX = ".not-for-production"
Marker = Callable[[dict[str, str], str], dict[str, str]]


@dataclass(frozen=True)
class Written:
    """One program file as written: its name in ``programs/`` and what result.json says."""

    name: str
    entry: dict[str, Any]


def _marker(registry: Registry, post: str) -> Marker | None:
    try:
        fn = registry.get("post", post).extras.get("mark_not_for_production")
    except GluekitError:
        return None
    return fn if callable(fn) else None


def not_for_production_note(status: str, reasons: list[str]) -> str:
    """The short text a held or failed program carries in its first line."""
    first = (reasons[0] if reasons else "not checked").splitlines()[0]
    return f"{status}: {first}"[:120]


def program_files(
    program: Program, released: bool, note: str, registry: Registry, ctx: RunContext
) -> dict[str, str]:
    """File name → text to write for ``program``: as posted when released, else marked."""
    if released:
        return dict(program.files)
    marker = _marker(registry, program.post)
    if marker is not None:
        return marker(dict(program.files), note)
    ctx.warn(
        f"post {program.post!r} cannot mark its programs as not for production: "
        f"written as NAME{UNMARKED_SUFFIX} so that no controller loads them"
    )
    return {f"{name}{UNMARKED_SUFFIX}": text for name, text in program.files.items()}


def write_programs(
    programs: list[Program],
    out_dir: Path,
    released: bool,
    note: str,
    registry: Registry,
    ctx: RunContext,
) -> list[Written]:
    """Write every program under ``out_dir/programs/``; result.json entries with them."""
    out: list[Written] = []
    for program in programs:
        files = program_files(program, released, note, registry, ctx)
        for name, text in files.items():
            safe = Path(name).name
            if safe != name or safe.startswith("."):
                raise StageError(f"post {program.post!r} produced an unsafe file name {name!r}")
            write_text(out_dir / "programs" / safe, text)
            source = name.removesuffix(UNMARKED_SUFFIX)
            entry = {
                "path": f"programs/{safe}",
                "name": program.name,
                "post": program.post,
                "lines": program.line_counts.get(source, text.count("\n")),
                "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
                "released": released,
            }
            out.append(Written(safe, entry))
    return out


def upload_record(
    enabled: bool, sent: bool, reason: str, summary: dict[str, Any] | None = None
) -> dict[str, Any]:
    """result.json's ``upload`` section: was anything sent to the controller, and why (not)."""
    return {"enabled": enabled, "sent": sent, "reason": reason, **(summary or {})}


def held_upload(status: str) -> dict[str, Any]:
    """The ``upload`` record of a scan that is not released: nothing sent, and why."""
    return upload_record(
        True, False, f"not sent: the scan is {status}; only released programs are uploaded"
    )


def station_verdict(
    program: Program, checks: list[CheckReport | None], n_checks: int
) -> str | None:
    """Why a station's ``program`` may not be released, None when it may (or when it is
    not a station program: ``program.meta["station"]`` unset).

    Its own checks are the reports named ``<check>@<station>``; all ``n_checks`` of the
    recipe's checks must have run on it and passed.
    """
    station = program.meta.get("station")
    if not station:
        return None
    own = [c for c in checks if c is not None and c.name.endswith(f"@{station}")]
    failed = [c.name for c in own if not c.passed]
    if failed:
        return (
            f"station {station}: its program {program.name} failed {', '.join(failed)}; "
            "every station's program is held, since a panel sealed by only some of its "
            "stations is a defect"
        )
    if n_checks == 0 or len(own) < n_checks:
        return (
            f"station {station}: its program {program.name} was not checked ({len(own)} of "
            f"the recipe's {n_checks} checks ran on it); a station program is released only "
            "once its own checks pass"
        )
    return None


def station_reasons(
    programs: list[Program], checks: list[CheckReport | None], n_checks: int
) -> list[str]:
    """``station_verdict`` of every program: the reasons that hold a scan with stations."""
    return [why for p in programs if (why := station_verdict(p, checks, n_checks)) is not None]
