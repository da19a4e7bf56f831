"""Test-only loader: reads a scan while "the copy is still running" (it grows the file)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gluekit.api import Cloud, InputError, NoParams, Plugin, RunContext


def growing(path: Path, params: NoParams, ctx: RunContext) -> Cloud:
    """A 100 × 100 mm grid; appends a byte to ``path`` as a copy in progress would."""
    with Path(path).open("ab") as fh:
        fh.write(b"\0")
    g = np.linspace(0.0, 100.0, 30)
    xx, yy = np.meshgrid(g, g)
    return Cloud(np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)]))


def growing_bad(path: Path, params: NoParams, ctx: RunContext) -> Cloud:
    """Grows ``path`` and then fails the way a half-copied file does."""
    with Path(path).open("ab") as fh:
        fh.write(b"\0")
    raise InputError(f"{path}: truncated: expected 96000 bytes of vertex data, found 500")


plugins = [
    Plugin(
        "loader",
        "t_growing",
        "test: file grows while read",
        NoParams,
        growing,
        suffixes=(),
    ),
    Plugin("loader", "t_growing_bad", "test: grows, then fails", NoParams, growing_bad),
]
