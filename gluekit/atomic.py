"""Atomic file output: write to a temporary name in the same folder, fsync, rename.

A crash (or a full disk) mid-write leaves the previous file or nothing,
never half a file. Temporary names start with ``.tmp-`` and are removed on
failure.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO


@contextlib.contextmanager
def open_atomic(path: Path, mode: str = "w", newline: str | None = None) -> Iterator[IO]:
    """Open a temporary file beside ``path``; rename it over ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".tmp-{path.name}.", dir=path.parent)
    os.fchmod(fd, 0o644)  # mkstemp's 0600 would hide outputs from the QA engineer's account
    done = False
    try:
        binary = "b" in mode
        kwargs = {} if binary else {"encoding": "utf-8", "newline": newline}
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        Path(tmp).replace(path)
        done = True
    finally:
        if not done:
            with contextlib.suppress(FileNotFoundError):
                Path(tmp).unlink()


def write_text(path: Path, text: str, newline: str | None = "") -> Path:
    """Write ``text`` atomically; ``newline=""`` keeps line ends as given (CRLF stays CRLF)."""
    with open_atomic(path, "w", newline=newline) as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` atomically."""
    with open_atomic(path, "wb") as fh:
        fh.write(data)
    return Path(path)
