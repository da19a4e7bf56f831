"""Safe YAML loading that remembers where every key and value came from.

``load_yaml(path)`` returns ``(data, marks)``: plain Python data (dicts, lists,
scalars; no object construction, only ``yaml.SafeLoader``'s tags) and a
``Marks`` map from key paths like ``("filters", 0, "radius_mm")`` to
1-based (line, column). Missing keys are reported at their parent mapping.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from gluekit.errors import Problem, RecipeError

KeyPath = tuple[str | int, ...]
_PLAIN_TAGS = ("tag:yaml.org,2002:map", "tag:yaml.org,2002:seq")


class Marks:
    """Line/column of each node of one YAML file, by key path."""

    def __init__(self, file: str) -> None:
        self.file = file
        self._pos: dict[KeyPath, tuple[int, int]] = {}

    def set(self, path: KeyPath, node: yaml.Node) -> None:
        self._pos[path] = (node.start_mark.line + 1, node.start_mark.column + 1)

    def at(self, path: KeyPath) -> tuple[int, int]:
        """Position of ``path``, or of its nearest recorded ancestor."""
        p = tuple(path)
        while p and p not in self._pos:
            p = p[:-1]
        return self._pos.get(p, (1, 1))

    def problem(self, path: KeyPath, text: str) -> Problem:
        """A Problem located at ``path``."""
        line, col = self.at(path)
        return Problem(self.file, line, col, format_path(path), text)


def format_path(path: KeyPath) -> str:
    """``("filters", 0, "radius_mm")`` → ``filters[0].radius_mm``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _construct(loader: yaml.SafeLoader, node: yaml.Node, path: KeyPath, marks: Marks) -> Any:
    marks.set(path, node)
    if isinstance(node, yaml.MappingNode | yaml.SequenceNode) and node.tag not in _PLAIN_TAGS:
        line, col = node.start_mark.line + 1, node.start_mark.column + 1
        raise RecipeError(
            [
                Problem(
                    marks.file,
                    line,
                    col,
                    format_path(path),
                    f"YAML syntax: tag {node.tag!r} is not allowed",
                )
            ]
        )
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for key_node, val_node in node.value:
            key = loader.construct_object(key_node, deep=True)
            if key in out:
                line = key_node.start_mark.line + 1
                raise RecipeError(
                    [
                        Problem(
                            marks.file,
                            line,
                            key_node.start_mark.column + 1,
                            format_path((*path, key)),
                            f"duplicate key {key!r}",
                        )
                    ]
                )
            out[key] = _construct(loader, val_node, (*path, key), marks)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_construct(loader, item, (*path, i), marks) for i, item in enumerate(node.value)]
    return loader.construct_object(node, deep=True)


def load_yaml(path: Path) -> tuple[Any, Marks]:
    """Parse ``path`` safely; a syntax error becomes a RecipeError with its position."""
    path = Path(path)
    marks = Marks(str(path))
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise RecipeError(
            [Problem(str(path), 0, 0, "", f"cannot read file: {err.strerror}")]
        ) from err
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None, marks
        return _construct(loader, node, (), marks), marks
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (0, 0)
        raise RecipeError(
            [Problem(str(path), line, col, "", f"YAML syntax: {err.problem}")]
        ) from err
    finally:
        loader.dispose()
