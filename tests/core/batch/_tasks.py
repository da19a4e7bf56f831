"""Module-level task functions for executor tests (spawned workers import them by name)."""

from __future__ import annotations

import os


def square_or_die(x: int) -> int:
    """x², but a task of -1 kills its worker process outright (as a segfault would)."""
    if x == -1:
        os._exit(3)
    return x * x
