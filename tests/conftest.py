"""Shared fixtures: small synthetic scans written to a session temp folder, and a loopback
FTP server standing in for a robot controller (``controller``)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from gluekit_testkit.scans import plane_with_step, write_ply
from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=50)
settings.register_profile("dev", deadline=None, max_examples=50)
settings.load_profile("ci")

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def sample_ply(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("scans")
    return write_ply(folder / "panel-a.ply", plane_with_step())


@pytest.fixture
def controller(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[int, Path]]:
    """An FTP server on loopback standing in for the controller: (port, its folder)."""
    import threading
    import warnings

    with warnings.catch_warnings():  # pyftpdlib imports the deprecated asyncore/asynchat
        warnings.simplefilter("ignore", DeprecationWarning)
        pytest.importorskip("pyftpdlib")
        from pyftpdlib.authorizers import DummyAuthorizer
        from pyftpdlib.handlers import FTPHandler
        from pyftpdlib.servers import FTPServer

    root = tmp_path / "controller"
    root.mkdir()
    auth = DummyAuthorizer()
    auth.add_user("robot", "pw", str(root), perm="elradfmw")
    handler = type("Handler", (FTPHandler,), {"authorizer": auth})
    server = FTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, kwargs={"timeout": 0.05}, daemon=True)
    thread.start()
    monkeypatch.setenv("GLUEKIT_FTP_USER", "robot")
    monkeypatch.setenv("GLUEKIT_FTP_PASSWORD", "pw")
    yield server.socket.getsockname()[1], root
    server.close_all()
    thread.join(5)
