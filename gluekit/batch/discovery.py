"""Finding the scans under a batch folder without ever crashing or hanging on what is there.

A scan is a regular file whose suffix some loader reads (``.ply``, ``.bag``, ``.e57``,
...) or a ROS 2 bag folder (a folder holding ``metadata.yaml``). The walk uses
``os.scandir`` and never follows symlinked folders (so a symlink loop cannot make it
go round), never opens anything but to probe a candidate without blocking, and turns
every oddity into a ``Skip(rel, reason)`` instead of an exception:

- a symlink loop, a dangling symlink, a symlink to a file outside the folder;
- a FIFO, socket or device with a scan suffix (reading one would hang or never end);
- a file or folder this process cannot read;
- a hidden name with a scan suffix (``.x.ply``, ``..ply``: names starting with ``.``
  are temporary or private files) and a name with no usable scan id in it (``-.ply``).

Hidden folders (``.git``, ``.staging-*``) and the output folder are left out silently,
as are files whose suffix no loader reads.
"""

from __future__ import annotations

import errno
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

from gluekit.files import file_kind
from gluekit.sanitize import safe_id, scan_stem

BAG_MARKER = "metadata.yaml"


@dataclass(frozen=True)
class Skip:
    """A path under the batch folder that looked like a scan but is not read, and why."""

    rel: str
    reason: str


@dataclass
class Found:
    """What a walk found: scans (sorted) and skipped paths (sorted by path)."""

    scans: list[Path] = field(default_factory=list)
    skipped: list[Skip] = field(default_factory=list)


def _link_problem(path: Path, root: Path) -> tuple[str, os.stat_result | None]:
    """Why a symlink is not read (or "") and its target's stat when it has one."""
    try:
        st = path.stat()
    except OSError as err:
        if err.errno == errno.ELOOP:
            return "symlink loop: not read", None
        if err.errno == errno.ENOENT:
            return "dangling symlink (its target does not exist): not read", None
        return f"symlink that cannot be followed ({err.strerror}): not read", None
    target = Path(os.path.realpath(path))
    if not target.is_relative_to(root):
        return f"symlink to {target}, outside the scan folder: not read", st
    return "", st


def _probe(path: Path) -> str:
    """ "" when ``path`` can be opened for reading (without blocking), else why not."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as err:
        return f"cannot read it: {err.strerror}"
    os.close(fd)
    return ""


class _Walk:
    def __init__(self, root: Path, suffixes: set[str], exclude: Path | None) -> None:
        self.root = Path(os.path.realpath(root))
        self.top = Path(root)
        self.suffixes = suffixes
        self.exclude = Path(os.path.realpath(exclude)) if exclude is not None else None
        self.found = Found()

    def rel(self, path: Path) -> str:
        return path.relative_to(self.top).as_posix()

    def skip(self, path: Path, reason: str) -> None:
        self.found.skipped.append(Skip(self.rel(path), reason))

    def is_scan_name(self, name: str) -> bool:
        return Path(name).suffix.lower() in self.suffixes

    def run(self) -> Found:
        todo = [self.top]
        while todo:
            self.folder(todo.pop(), todo)
        self.found.scans.sort()
        self.found.skipped.sort(key=lambda s: s.rel)
        return self.found

    def folder(self, folder: Path, todo: list[Path]) -> None:
        try:
            with os.scandir(folder) as it:
                entries = sorted(it, key=lambda e: e.name)
        except OSError as err:
            self.skip(folder, f"cannot list the folder: {err.strerror}")
            return
        if folder != self.top and any(e.name == BAG_MARKER for e in entries):
            self.candidate(folder, is_dir=True)
            return
        for entry in entries:
            self.entry(Path(entry.path), entry, todo)

    def entry(self, path: Path, entry: os.DirEntry, todo: list[Path]) -> None:
        scan_like = self.is_scan_name(entry.name)
        try:
            is_link = entry.is_symlink()
            is_dir = not is_link and entry.is_dir(follow_symlinks=False)
        except OSError as err:
            if scan_like:
                self.skip(path, f"cannot read it: {err.strerror}")
            return
        if is_dir:
            real = Path(os.path.realpath(path))
            if not entry.name.startswith(".") and real != self.exclude:
                todo.append(path)
            return
        if entry.name.startswith("."):
            if scan_like:
                self.skip(path, "hidden name (it starts with '.'): not read")
            return
        if is_link:
            why, st = _link_problem(path, self.root)
            if why and (scan_like or st is None):
                self.skip(path, why)
            if why or st is None or stat.S_ISDIR(st.st_mode) or not scan_like:
                return  # symlinked folders are not followed
        elif not scan_like:
            return
        self.candidate(path, is_dir=False)

    def candidate(self, path: Path, is_dir: bool) -> None:
        if not safe_id(scan_stem(path), fallback=""):
            self.skip(path, "no usable scan id in the name (letters or digits needed): not read")
            return
        if not is_dir:
            try:
                mode = path.stat().st_mode
            except OSError as err:
                self.skip(path, f"cannot read it: {err.strerror}")
                return
            if not stat.S_ISREG(mode):
                self.skip(path, f"{file_kind(mode)}, not a regular file: not read")
                return
        why = _probe(path)
        if why:
            self.skip(path, why)
            return
        self.found.scans.append(path)


def walk(folder: Path, suffixes: set[str], exclude: Path | None = None) -> Found:
    """Scans and skipped paths under ``folder`` (module docstring); never raises for content.

    suffixes : lower-case file suffixes loaders read (``{".ply", ".bag"}``).
    exclude : a folder left out (the batch's output folder).
    """
    return _Walk(Path(folder), suffixes, exclude).run()
