"""FTP uploader against a real FTP server on loopback (pyftpdlib)."""

from __future__ import annotations

import socket
import threading
import warnings
from pathlib import Path

import pytest
from gluekit_plugins.uploaders.ftp import plugin as ftp

from gluekit.api import Program, RunContext, StageError

with warnings.catch_warnings():  # pyftpdlib imports the deprecated asyncore/asynchat
    warnings.simplefilter("ignore", DeprecationWarning)
    pytest.importorskip("pyftpdlib")
    from pyftpdlib.authorizers import DummyAuthorizer
    from pyftpdlib.handlers import FTPHandler
    from pyftpdlib.servers import ThreadedFTPServer

LS_TEXT = "/PROG  PANEL\r\n/ATTR\r\n/MN\r\n   1:  UFRAME_NUM=1 ;\r\n/POS\r\n/END\r\n"


@pytest.fixture
def server(tmp_path):
    root = tmp_path / "controller"
    (root / "md:").mkdir(parents=True)
    auth = DummyAuthorizer()
    auth.add_user("robot", "s3cret", str(root), perm="elradfmw")
    auth.add_user("reader", "r3ad", str(root), perm="elr")
    handler = type("Handler", (FTPHandler,), {"authorizer": auth, "passive_ports": None})
    srv = ThreadedFTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=srv.serve_forever, kwargs={"timeout": 0.2}, daemon=True)
    thread.start()
    yield srv.socket.getsockname()[1], root / "md:"
    srv.close_all()
    thread.join(5)


@pytest.fixture
def program_file(tmp_path) -> tuple[Program, Path]:
    path = tmp_path / "out" / "PANEL.LS"
    path.parent.mkdir()
    path.write_bytes(LS_TEXT.encode())
    return Program(name="PANEL", post="fanuc_ls", files={"PANEL.LS": LS_TEXT}), path


def _creds(monkeypatch, user, password, home):
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("GLUEKIT_FTP_USER", user)
    monkeypatch.setenv("GLUEKIT_FTP_PASSWORD", password)


def test_upload_binary_keeps_crlf(server, program_file, monkeypatch, tmp_path):
    port, md = server
    _creds(monkeypatch, "robot", "s3cret", tmp_path)
    (md / "PANEL.LS").write_bytes(b"old")
    prog, path = program_file
    ctx = RunContext()
    out = ftp.run(prog, [path], ftp.params(port=port, enabled=True), ctx)
    assert out["dry_run"] is False and out["files"] == ["PANEL.LS"]
    assert out["replies"]["PANEL.LS"].startswith("226")
    assert (md / "PANEL.LS").read_bytes() == LS_TEXT.encode()
    assert all("s3cret" not in m.text for m in ctx.messages)


def test_dry_run_does_not_connect(program_file):
    prog, path = program_file
    out = ftp.run(prog, [path], ftp.params(port=1, enabled=False), RunContext())
    assert out == {
        "dry_run": True,
        "host": "127.0.0.1",
        "remote_dir": "md:",
        "files": ["PANEL.LS"],
        "program": "PANEL",
    }


def test_refused_connection(program_file, monkeypatch, tmp_path):
    _creds(monkeypatch, "robot", "s3cret", tmp_path)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    prog, path = program_file
    with pytest.raises(StageError, match=f"cannot connect to 127.0.0.1:{port}"):
        ftp.run(prog, [path], ftp.params(port=port, enabled=True, timeout_s=2), RunContext())


def test_bad_login_names_user_not_password(server, program_file, monkeypatch, tmp_path):
    port, _ = server
    _creds(monkeypatch, "robot", "wrong-pass", tmp_path)
    prog, path = program_file
    with pytest.raises(StageError, match="login refused") as err:
        ftp.run(prog, [path], ftp.params(port=port, enabled=True), RunContext())
    assert "'robot'" in str(err.value) and "wrong-pass" not in str(err.value)


def test_rejected_file(server, program_file, monkeypatch, tmp_path):
    port, md = server
    _creds(monkeypatch, "reader", "r3ad", tmp_path)
    prog, path = program_file
    with pytest.raises(StageError, match=r"rejected PANEL\.LS"):
        ftp.run(prog, [path], ftp.params(port=port, enabled=True), RunContext())
    assert not (md / "PANEL.LS").exists()


def test_missing_device_and_netrc_credentials(server, program_file, monkeypatch, tmp_path):
    port, md = server
    monkeypatch.delenv("GLUEKIT_FTP_USER", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    netrc = tmp_path / ".netrc"
    netrc.write_text("machine 127.0.0.1 login robot password s3cret\n")
    netrc.chmod(0o600)
    prog, path = program_file
    with pytest.raises(StageError, match="no device/folder 'ud1:'"):
        ftp.run(prog, [path], ftp.params(port=port, enabled=True, remote_dir="ud1:"), RunContext())
    out = ftp.run(prog, [path], ftp.params(port=port, enabled=True), RunContext())
    assert out["user"] == "robot" and (md / "PANEL.LS").read_bytes() == LS_TEXT.encode()
