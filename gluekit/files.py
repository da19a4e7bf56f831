"""Reading input files safely: what a path is, and the sha256 that names its bytes.

One home for the scan and recipe fingerprints that result.json, the ledger's resume and
the inspection's plan check compare (``sha256_file``, ``scan_fingerprint``), and for the
regular-file rule (a FIFO, socket or device is never read: ``file_kind`` names it).
"""

from __future__ import annotations

import hashlib
import os
import stat
from pathlib import Path

from gluekit.errors import InputError


def sha256_file(path: Path) -> str:
    """Hex sha256 of a regular file's bytes.

    InputError for a FIFO, socket or device (opened without blocking, so a FIFO
    never hangs the caller); OSError when it cannot be opened.
    """
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise InputError(f"{path}: not a regular file ({file_kind(mode)}); not read")
        h = hashlib.sha256()
        while block := os.read(fd, 1 << 20):
            h.update(block)
    finally:
        os.close(fd)
    return h.hexdigest()


def file_kind(mode: int) -> str:
    """What ``st_mode`` says a file is, for messages: ``FIFO``, ``socket``, ..."""
    kinds = (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
    )
    return next((name for test, name in kinds if test(mode)), "not a regular file")


def scan_fingerprint(scan: Path) -> str:
    """sha256 of a scan file or bag folder."""
    return sha256_file(scan) if scan.is_file() else _sha256_dir(scan)


def _sha256_dir(folder: Path) -> str:
    """sha256 over a folder's files (names and bytes), e.g. a ROS 2 bag."""
    if not folder.exists():
        raise InputError(f"{folder}: no such file or folder")
    h = hashlib.sha256()
    for f in sorted(p for p in folder.rglob("*") if p.is_file()):
        h.update(f.relative_to(folder).as_posix().encode())
        h.update(sha256_file(f).encode())
    return h.hexdigest()
