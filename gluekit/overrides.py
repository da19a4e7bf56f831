"""``--set stage.param=value`` overrides of recipe parameters.

``filters.1.size_mm=0.3`` (list stage by index) or ``filters.voxel_grid.size_mm=0.3``
(by plugin name); ``extract.min_wall_mm=3`` for single stages. Values parse as YAML
through the bounded loader (``gluekit.yamlpos``: no tags, no alias bombs); messages
name the key and at most a short excerpt of the value.
"""

from __future__ import annotations

import difflib
from typing import Any

from gluekit.errors import Problem, RecipeError, excerpt
from gluekit.stages import RENAMED_KEYS, STAGE_KEYS
from gluekit.yamlpos import parse_yaml


def _suggest(name: str) -> str:
    close = difflib.get_close_matches(str(name), list(STAGE_KEYS), n=1, cutoff=0.6)
    return f" (did you mean `{close[0]}`?)" if close else ""


def parse_override(item: str) -> tuple[list[str], Any] | Problem:
    """``stage.param=value`` → (key parts, value parsed as YAML), or the Problem with it.

    The value goes through the same bounded loader as files (no tags, no alias
    bombs); the message names the key and at most a short excerpt of the value.
    """
    key, sep, value = item.partition("=")
    parts = key.strip().split(".")
    if not sep or len(parts) < 2 or not all(parts):
        return Problem(
            "--set", 0, 0, excerpt(key), f"expected stage.param=value, got {excerpt(item)!r}"
        )
    try:
        parsed, _ = parse_yaml(value, f"--set {excerpt(key)}")
    except RecipeError as err:
        text = "; ".join(p.text for p in err.problems)
        return Problem("--set", 0, 0, excerpt(key), f"value {excerpt(value)!r}: {text}")
    return parts, parsed


def check_overrides(overrides: list[str]) -> list[Problem]:
    """Problems with the form of ``--set`` items (no recipe needed)."""
    return [p for item in overrides if isinstance(p := parse_override(item), Problem)]


def _target(data: dict[str, Any], parts: list[str], key: str) -> tuple[Any, list[str]] | Problem:
    """The mapping to set ``parts[-1]`` in, or the Problem saying there is none."""
    parts = [RENAMED_KEYS.get(parts[0], parts[0]), *parts[1:]]
    target: Any = data.get(parts[0])
    rest = parts[1:]
    if isinstance(target, list):
        sel = rest[0]
        match = [s for s in target if isinstance(s, dict) and s.get("plugin") == sel]
        if sel.isdigit() and int(sel) < len(target):
            target = target[int(sel)]
        elif len(match) == 1:
            target = match[0]
        else:
            return Problem(
                "--set",
                0,
                0,
                key,
                f"no single stage {excerpt(sel)!r} in {parts[0]}: give its index or plugin name",
            )
        rest = rest[1:]
    if not isinstance(target, dict) or len(rest) != 1:
        return Problem(
            "--set",
            0,
            0,
            key,
            f"no stage {excerpt(parts[0])!r} in the recipe "
            f"to set a parameter on{_suggest(parts[0])}",
        )
    return target, rest


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> list[Problem]:
    """Apply ``stage.param=value`` (``filters.1.size_mm=0.3`` or
    ``filters.voxel_grid.size_mm=0.3``) in place; values parse as YAML."""
    problems = []
    for item in overrides:
        parsed = parse_override(item)
        if isinstance(parsed, Problem):
            problems.append(parsed)
            continue
        parts, value = parsed
        found = _target(data, parts, excerpt(item.partition("=")[0].strip()))
        if isinstance(found, Problem):
            problems.append(found)
            continue
        target, rest = found
        target[rest[0]] = value
    return problems
