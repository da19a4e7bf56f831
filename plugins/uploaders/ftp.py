"""Upload programs to a FANUC controller's FTP server.

Dry-run unless the cell says ``enabled: true``: the result then lists what
would be sent. One connection per controller for all files; each file is
sent with a binary ``STOR`` (the posts already wrote CRLF, so no newline
translation may happen) into ``remote_dir`` (``md:`` = program memory; an
``.LS`` there needs the controller's ASCII upload/loader option, otherwise
use ``ud1:``/``mc:`` and load from the pendant).

Credentials come from ``GLUEKIT_FTP_USER`` / ``GLUEKIT_FTP_PASSWORD`` or
``~/.netrc`` (by host), else ``anonymous``; never from the cell file and
never logged.
"""

from __future__ import annotations

import contextlib
import ftplib
import netrc
import os
from pathlib import Path

from pydantic import Field

from gluekit.api import Params, Plugin, Program, RunContext, StageError


class FtpParams(Params):
    """Cell options of the FTP uploader."""

    host: str = Field("127.0.0.1", min_length=1, description="Controller address.")
    port: int = Field(21, ge=1, le=65535, description="FTP port.")
    enabled: bool = Field(False, description="Really upload; otherwise a dry run.")
    remote_dir: str = Field("md:", min_length=1, description="Controller device or folder.")
    timeout_s: float = Field(10.0, gt=0.0, le=300.0, description="Connect/reply timeout.")
    passive: bool = Field(True, description="Passive mode data connections.")
    delete_first: bool = Field(True, description="Delete a file of the same name first.")


def _credentials(host: str) -> tuple[str, str, str]:
    """(user, password, where they came from); the password is never logged."""
    user = os.environ.get("GLUEKIT_FTP_USER")
    if user:
        return user, os.environ.get("GLUEKIT_FTP_PASSWORD", ""), "environment"
    try:
        auth = netrc.netrc().authenticators(host)
    except (FileNotFoundError, netrc.NetrcParseError, OSError):
        auth = None
    if auth:
        return auth[0] or "anonymous", auth[2] or "", "~/.netrc"
    return "anonymous", "", "default (anonymous)"


def _connect(prm: FtpParams) -> tuple[ftplib.FTP, str]:
    user, password, source = _credentials(prm.host)
    ftp = ftplib.FTP(timeout=prm.timeout_s)
    where = f"{prm.host}:{prm.port}"
    try:
        ftp.connect(prm.host, prm.port)
    except (TimeoutError, OSError) as err:
        raise StageError(f"upload ftp: cannot connect to {where}: {err}") from err
    try:
        ftp.login(user, password)
    except ftplib.error_perm as err:
        ftp.close()
        raise StageError(
            f"upload ftp: login refused by {where} for user {user!r} "
            f"(credentials from {source}): {err}"
        ) from err
    ftp.set_pasv(prm.passive)
    try:
        ftp.cwd(prm.remote_dir)
    except ftplib.error_perm as err:
        ftp.close()
        raise StageError(
            f"upload ftp: {where} has no device/folder {prm.remote_dir!r}: {err}"
        ) from err
    return ftp, user


def _send(ftp: ftplib.FTP, path: Path, prm: FtpParams) -> str:
    name = path.name
    if prm.delete_first:
        with contextlib.suppress(ftplib.error_perm):  # not there yet
            ftp.delete(name)
    try:
        with path.open("rb") as fh:
            return ftp.storbinary(f"STOR {name}", fh)
    except ftplib.error_perm as err:
        raise StageError(
            f"upload ftp: {prm.host} rejected {name} ({err}); is the program selected, running "
            "or write-protected, or the user without write permission?"
        ) from err
    except (ftplib.error_temp, OSError) as err:
        raise StageError(f"upload ftp: sending {name} to {prm.host} failed: {err}") from err


def run(program: Program, files: list[Path], params: FtpParams, ctx: RunContext) -> dict:
    """Upload ``files`` (the written program) or, disabled, report what would be sent."""
    missing = [str(f) for f in files if not Path(f).is_file()]
    if missing:
        raise StageError(f"upload ftp: program files not found: {missing}")
    names = [Path(f).name for f in files]
    target = f"ftp://{params.host}:{params.port}/{params.remote_dir}"
    if not params.enabled:
        ctx.info(f"upload ftp: dry run; would send {names} to {target}")
        return {
            "dry_run": True,
            "host": params.host,
            "remote_dir": params.remote_dir,
            "files": names,
            "program": program.name,
        }
    ftp, user = _connect(params)
    replies = {}
    try:
        for f in files:
            replies[Path(f).name] = _send(ftp, Path(f), params)
    finally:
        try:
            ftp.quit()
        except (ftplib.Error, OSError):
            ftp.close()
    ctx.info(f"upload ftp: sent {names} to {target} as {user!r}")
    return {
        "dry_run": False,
        "host": params.host,
        "remote_dir": params.remote_dir,
        "files": names,
        "replies": replies,
        "user": user,
        "program": program.name,
    }


plugin = Plugin(
    kind="uploader",
    name="ftp",
    summary="FANUC controller FTP upload (binary STOR into md:), dry-run unless enabled.",
    params=FtpParams,
    run=run,
    example={"host": "127.0.0.1", "enabled": False},
)
