"""Security: safe YAML, plugin code only from named places, safe ids, escaped index, secrets."""

from __future__ import annotations

import html
import threading
import warnings
from collections.abc import Iterator
from pathlib import Path

import pytest

from gluekit.batch import run_batch
from gluekit.cli import main
from gluekit.sanitize import safe_id, unique_ids

from .conftest import read_result, stepped_scan, write_cell, write_recipe

PASSWORD = "pa55-Zq9-xyzzy-s3cret"
CHROMIUM = Path("/usr/bin/chromium")


def test_yaml_is_loaded_safely(tmp_path: Path, recipe: Path, cell: Path) -> None:
    marker = tmp_path / "PWNED"
    payload = f'!!python/object/apply:os.system ["touch {marker}"]'
    scans = tmp_path / "scans"
    stepped_scan(scans / "a.ply")
    (scans / "a.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {payload}\n")
    stepped_scan(scans / "b.ply")
    evil = write_recipe(tmp_path / "evil.yaml", extra=f"description: {payload}\n")
    (scans / "b.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {evil}\n")
    s = run_batch(scans, tmp_path / "out", recipe, cell, progress=False)
    by = {r["scan_id"]: r for r in s.rows}
    assert by["a"]["status"] == "skipped" and "is not allowed" in by["a"]["reasons"][0]
    assert by["b"]["status"] == "failed" and "is not allowed" in by["b"]["reasons"][0]
    assert not marker.exists()


def test_plugin_code_only_from_entry_points_and_named_folders(
    tmp_path: Path, recipe: Path, cell: Path
) -> None:
    marker = tmp_path / "IMPORTED"
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "a.ply")
    code = f"from pathlib import Path\nPath({str(marker)!r}).write_text('x')\n"
    (scans / "evil.py").write_text(code)
    (scans / "a.gluekit.yaml").write_text(  # a sidecar cannot name plugin folders
        f"gluekit: 1\nrecipe: {recipe}\nplugin_paths: [{scans}]\n"
    )
    stepped_scan(scans / "b.ply")
    s = run_batch(scans, out, recipe, cell, progress=False)
    by = {r["scan_id"]: r for r in s.rows}
    assert by["a"]["status"] == "skipped" and "plugin_paths" in by["a"]["reasons"][0]
    assert by["b"]["status"] == "released"
    assert not marker.exists()


@pytest.mark.parametrize(
    ("name", "ok"),
    [
        ("../../etc/passwd", "etc_passwd"),
        ("-rf", "rf"),
        ("CON", "CON_"),
        ("a b/c\\d", "a_b_c_d"),
        ("..", "scan"),
        ("x" * 300, "x" * 80),
        ("<script>", "script"),
        ("pä nel:1", "p_nel_1"),
    ],
)
def test_safe_id(name: str, ok: str) -> None:
    assert safe_id(name) == ok


def test_unique_ids_are_case_insensitive_and_stable(tmp_path: Path) -> None:
    scans = [
        ("a/p.ply", tmp_path / "a" / "p.ply"),
        ("b/P.ply", tmp_path / "b" / "P.ply"),
        ("q.ply", tmp_path / "q.ply"),
    ]
    ids = unique_ids(scans)
    assert ids["q.ply"] == "q" and len({i.lower() for i in ids.values()}) == 3
    assert unique_ids(scans[::-1]) == ids
    assert unique_ids([*scans, ("0/p.ply", tmp_path / "0" / "p.ply")], ids).items() >= ids.items()


def test_hostile_names_stay_inside_out_and_are_escaped(tmp_path: Path, cell: Path) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    hostile = 'p..&<img src=x onerror="alert(1)">'
    stepped_scan(scans / f"{hostile}.ply")
    boom = write_recipe(tmp_path / "boom.yaml", extract="t_boom")
    s = run_batch(scans, out, boom, cell, progress=False)
    (row,) = s.rows
    sid = row["scan_id"]
    assert sid == safe_id(sid) and (out / sid).parent == out
    assert row["status"] == "failed" and "<b>bold</b>" in row["reasons"][0]
    page = (out / "index.html").read_text()
    assert "<img" not in page and "<b>bold" not in page
    assert html.escape(f"{hostile}.ply") in page and "&lt;b&gt;bold&lt;/b&gt;" in page


@pytest.mark.browser
@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium")
def test_index_with_hostile_text_runs_no_script_in_chromium(tmp_path: Path, cell: Path) -> None:
    sync_api = pytest.importorskip("playwright.sync_api")
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / '<img src=x onerror="document.title=1">.ply')
    run_batch(scans, out, write_recipe(tmp_path / "b.yaml", extract="t_boom"), cell, progress=False)
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
        page = browser.new_page()
        page.goto((out / "index.html").as_uri())
        assert page.title().startswith("gluekit batch ")  # the onerror never ran
        assert page.locator("#scans img").count() == 0 and page.locator("#scans b").count() == 0
        assert 'onerror="document.title=1"' in page.locator("#scans tbody").inner_text()
        browser.close()


@pytest.fixture
def ftp_server(tmp_path: Path) -> Iterator[tuple[int, Path]]:
    pytest.importorskip("pyftpdlib")
    with warnings.catch_warnings():  # pyftpdlib imports asyncore (deprecated in 3.11)
        warnings.simplefilter("ignore", DeprecationWarning)
        from pyftpdlib.authorizers import DummyAuthorizer
        from pyftpdlib.handlers import FTPHandler
        from pyftpdlib.servers import FTPServer

    root = tmp_path / "controller"
    root.mkdir()
    auth = DummyAuthorizer()
    auth.add_user("robot", PASSWORD, str(root), perm="elradfmw")
    handler = type("Handler", (FTPHandler,), {"authorizer": auth, "auth_failed_timeout": 0.05})
    server = FTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, kwargs={"timeout": 0.05}, daemon=True)
    thread.start()
    yield server.socket.getsockname()[1], root
    server.close_all()
    thread.join(5)


def _everything_written(out: Path) -> str:
    return "\n".join(p.read_bytes().decode("latin-1") for p in out.rglob("*") if p.is_file())


@pytest.mark.parametrize("source", ["environment", "netrc"])
def test_upload_credentials_never_reach_outputs(
    tmp_path: Path,
    recipe: Path,
    monkeypatch: pytest.MonkeyPatch,
    ftp_server: tuple[int, Path],
    source: str,
) -> None:
    port, root = ftp_server
    if source == "environment":
        monkeypatch.setenv("GLUEKIT_FTP_USER", "robot")
        monkeypatch.setenv("GLUEKIT_FTP_PASSWORD", PASSWORD)
    else:
        monkeypatch.delenv("GLUEKIT_FTP_USER", raising=False)
        monkeypatch.setenv("HOME", str(tmp_path))
        netrc = tmp_path / ".netrc"
        netrc.write_text(f"machine 127.0.0.1 login robot password {PASSWORD}\n")
        netrc.chmod(0o600)
    upload = (
        f"upload: {{plugin: ftp, host: 127.0.0.1, port: {port}, enabled: true, remote_dir: /}}\n"
    )
    cell = write_cell(tmp_path / "ftp_cell.yaml", extra=upload)
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "up.ply")
    s = run_batch(scans, out, recipe, cell, progress=False)
    assert s.counts == {"released": 1}, s.rows[0]["reasons"]
    assert (root / "UP.txt").read_bytes() == (out / "up" / "programs" / "UP.txt").read_bytes()
    upload = next(st for st in read_result(out, "up")["stages"] if st["stage"] == "upload")
    assert upload["status"] == "ok"
    assert PASSWORD not in _everything_written(out)


def test_wrong_password_and_password_in_cell(
    tmp_path: Path,
    recipe: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    ftp_server: tuple[int, Path],
) -> None:
    port, _ = ftp_server
    wrong = PASSWORD + "-wrong"
    monkeypatch.setenv("GLUEKIT_FTP_USER", "robot")
    monkeypatch.setenv("GLUEKIT_FTP_PASSWORD", wrong)
    upload = (
        f"upload: {{plugin: ftp, host: 127.0.0.1, port: {port}, enabled: true, remote_dir: /}}\n"
    )
    cell = write_cell(tmp_path / "ftp_cell.yaml", extra=upload)
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "up.ply")
    s = run_batch(scans, out, recipe, cell, progress=False)
    assert s.counts == {"failed": 1} and "login refused" in s.rows[0]["reasons"][0]
    assert wrong not in _everything_written(out)
    in_cell = write_cell(
        tmp_path / "pw_cell.yaml", extra=upload.replace("enabled", f"password: {PASSWORD}, enabled")
    )
    code = main(
        [
            "batch",
            str(scans),
            "--recipe",
            str(recipe),
            "--cell",
            str(in_cell),
            "-o",
            str(tmp_path / "out2"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "unknown parameter 'password'" in err and PASSWORD not in err


def test_symlink_out_of_the_scan_folder_is_not_read(
    tmp_path: Path, recipe: Path, cell: Path
) -> None:
    outside = stepped_scan(tmp_path / "elsewhere" / "secret.ply")
    scans = tmp_path / "scans"
    stepped_scan(scans / "inside.ply")
    (scans / "link.ply").symlink_to(outside)
    (scans / "alias.ply").symlink_to(scans / "inside.ply")
    s = run_batch(scans, tmp_path / "out", recipe, cell, progress=False)
    by = {r["scan_id"] or r["rel"]: r for r in s.rows}
    link = by["link.ply"]  # skipped at discovery: no id, no output folder
    assert link["status"] == "skipped" and "outside the scan folder" in link["reasons"][0]
    assert by["alias"]["status"] == "released" and by["inside"]["status"] == "released"
