"""The CPU cores this process may run on, for the stages that split their work.

One home for the rule: the process's affinity mask (``taskset``, a container's CPU
set), not the machine's core count, where the platform tells it.
"""

from __future__ import annotations

import os


def usable_cores() -> int:
    """The CPU cores this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)
