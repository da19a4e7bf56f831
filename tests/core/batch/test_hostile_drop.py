"""Hostile input in the drop folder (issue 20): code, leaks, bombs, odd files, bad config.

Each test is a case a hostile or careless user produced; the batch must neither run
code from the scan folder, nor copy foreign files into its outputs, nor hang, crash
or silently do nothing.
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

import pytest

from gluekit.batch import run_batch
from gluekit.cli import main
from gluekit.errors import RecipeError

from .conftest import read_result, stepped_scan, write_cell, write_recipe

BOMB = "".join(
    f"{c}: &{c} [{', '.join([f'*{p}'] * 9 if p else ['lol'] * 9)}]\n"
    for p, c in zip(["", *"abcdefgh"], "abcdefghi", strict=True)
)


def _everything_under(out: Path) -> bytes:
    return b"\n".join(p.read_bytes() for p in out.rglob("*") if p.is_file())


def _by(summary) -> dict:  # type: ignore[no-untyped-def]
    return {r["scan_id"] or r["rel"]: r for r in summary.rows}


def _helper(folder: Path, marker: Path) -> None:
    (folder / "helper.py").write_text(
        f"from pathlib import Path\nPath({str(marker)!r}).write_text('x')\n"
    )


def test_sidecar_recipe_in_the_drop_folder_cannot_import_code(
    tmp_path: Path, recipe: Path, cell: Path
) -> None:
    marker = tmp_path / "IMPORTED"
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "panel-0042.ply")
    stepped_scan(scans / "good.ply", seed=1)
    (scans / "panel-0042.gluekit.yaml").write_text("gluekit: 1\nrecipe: z.yaml\n")
    z = write_recipe(scans / "z.yaml")
    z.write_text(z.read_text().replace("plugin_paths: [", "plugin_paths: [., "))
    _helper(scans, marker)
    for trusted in ({}, {"recipes_dirs": [scans]}):  # even --recipes-dir SCANS: no plugins there
        s = run_batch(scans, out, recipe, cell, progress=False, force=True, **trusted)
        by = _by(s)
        assert by["good"]["status"] == "released"
        bad = by["panel-0042"]
        assert bad["status"] == "failed" and "plugin_paths" in bad["reasons"][0]
        assert not marker.exists()


def test_batch_yaml_rule_or_cell_in_the_drop_folder_cannot_import_code(
    tmp_path: Path, recipe: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = tmp_path / "IMPORTED"
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "a.ply")
    _helper(scans, marker)
    z = write_recipe(scans / "rules" / "z.yaml")
    z.write_text(z.read_text().replace("plugin_paths: [", f"plugin_paths: [{scans}, "))
    (scans / "batch.yaml").write_text("gluekit: 1\nrecipes: [{glob: '*', recipe: rules/z.yaml}]\n")
    args = ["batch", str(scans), "--cell", str(write_cell(tmp_path / "c.yaml")), "-o", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "batch.yaml:2:" in err and "plugin_paths" in err and "not allowed" in err
    c = write_cell(scans / "cell.yaml")
    c.write_text(c.read_text().replace("plugin_paths: [", f"plugin_paths: [{scans}, "))
    (scans / "batch.yaml").write_text("gluekit: 1\ncell: cell.yaml\n")
    assert main(["batch", str(scans), "--recipe", str(recipe), "-o", str(out)]) == 2
    assert "cell.yaml:6:" in capsys.readouterr().err  # the plugin_paths line
    assert not marker.exists() and not out.exists()


@pytest.mark.parametrize("variant", ["no-suffix", "yaml-mapping", "symlink", "dev-zero", "folder"])
def test_sidecar_pointing_at_a_private_file_copies_none_of_it(
    tmp_path: Path, recipe: Path, cell: Path, variant: str
) -> None:
    markers = [f"SECRET-MARKER-{i}-{'q' * 30}" for i in range(5)]
    private = tmp_path / "private"
    private.mkdir()
    shadow = private / "shadow"
    shadow.write_text("".join(f"{m}:$6$salt$hash:19000:0:99999:7:::\n" for m in markers))
    as_yaml = private / "secrets.yaml"
    as_yaml.write_text("".join(f"{m}: hunter2\n" for m in markers))
    target = {
        "no-suffix": shadow,
        "yaml-mapping": as_yaml,
        "symlink": tmp_path / "link.yaml",
        "dev-zero": Path("/dev/zero"),
        "folder": private,
    }[variant]
    if variant == "symlink":
        target.symlink_to(shadow)
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "a.ply")
    stepped_scan(scans / "b.ply", seed=1)
    (scans / "a.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {target}\n")
    t0 = time.perf_counter()
    s = run_batch(scans, out, recipe, cell, progress=False)
    assert time.perf_counter() - t0 < 30
    by = _by(s)
    assert by["b"]["status"] == "released"
    assert by["a"]["status"] == "failed" and str(target) in by["a"]["reasons"][0]
    written = _everything_under(out)
    for secret in [*markers, "hunter2", "$6$salt"]:
        assert secret.encode() not in written
    assert read_result(out, "a")["status"] == "failed"


def test_etc_shadow_never_reaches_the_outputs(tmp_path: Path, recipe: Path, cell: Path) -> None:
    shadow = Path("/etc/shadow")
    try:
        lines = [ln for ln in shadow.read_text().splitlines() if len(ln) > 8]
    except OSError:
        pytest.skip("/etc/shadow is not readable here (not root)")
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "a.ply")
    (scans / "a.gluekit.yaml").write_text("gluekit: 1\nrecipe: /etc/shadow\n")
    s = run_batch(scans, out, recipe, cell, progress=False)
    assert s.counts == {"failed": 1}
    written = _everything_under(out).decode("utf-8", errors="replace")
    for line in lines:
        assert line not in written


@pytest.mark.parametrize("where", ["sidecar", "sidecar-recipe", "batch.yaml"])
def test_alias_bomb_in_the_drop_folder_is_refused_in_seconds(
    tmp_path: Path, recipe: Path, cell: Path, where: str
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "a.ply")
    stepped_scan(scans / "b.ply", seed=1)
    if where == "sidecar":
        (scans / "a.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {recipe}\n{BOMB}")
    elif where == "sidecar-recipe":
        bomb = tmp_path / "bomb.yaml"
        bomb.write_text(f"gluekit: 1\n{BOMB}")
        (scans / "a.gluekit.yaml").write_text(f"gluekit: 1\nrecipe: {bomb}\n")
    else:
        (scans / "batch.yaml").write_text(f"gluekit: 1\n{BOMB}")
    t0 = time.perf_counter()
    if where == "batch.yaml":
        with pytest.raises(RecipeError) as info:
            run_batch(scans, out, recipe, cell, progress=False)
        assert "aliases expand" in str(info.value) and "batch.yaml:2:" in str(info.value)
    else:
        by = _by(run_batch(scans, out, recipe, cell, progress=False))
        assert "aliases expand" in by["a"]["reasons"][0]
        assert by["a"]["status"] in ("skipped", "failed") and by["b"]["status"] == "released"
    assert time.perf_counter() - t0 < 10


def _odd_files(scans: Path, tmp: Path) -> dict[str, str]:
    """Odd entries of a drop folder → a phrase of the skip reason each must get."""
    (scans / "loop-a.ply").symlink_to(scans / "loop-b.ply")
    (scans / "loop-b.ply").symlink_to(scans / "loop-a.ply")
    (scans / "sub").mkdir()
    (scans / "sub" / "up").symlink_to(scans)  # a folder loop: never followed
    (scans / "gone.ply").symlink_to(tmp / "nothing-here.ply")
    os.mkfifo(scans / "fifo.ply")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(scans / "sock.ply"))
    sock.close()
    stepped_scan(scans / "..ply")
    stepped_scan(scans / ".hidden.ply")
    stepped_scan(scans / "-.ply")
    return {
        "loop-a.ply": "symlink loop",
        "loop-b.ply": "symlink loop",
        "gone.ply": "dangling symlink",
        "fifo.ply": "FIFO",
        "sock.ply": "socket",
        "..ply": "hidden name",
        ".hidden.ply": "hidden name",
        "-.ply": "no usable scan id",
    }


def test_discovery_lists_every_odd_file_and_goes_on(
    tmp_path: Path, recipe: Path, cell: Path
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "good.ply")
    expected = _odd_files(scans, tmp_path)
    lines: list[str] = []
    t0 = time.perf_counter()
    s = run_batch(scans, out, recipe, cell, progress=False, log=lines.append)
    assert time.perf_counter() - t0 < 30
    by = _by(s)
    assert by["good"]["status"] == "released"
    for rel, phrase in expected.items():
        assert by[rel]["status"] == "skipped" and phrase in by[rel]["reasons"][0], rel
        assert any(ln.startswith("skipped") and f" {rel}: " in ln and phrase in ln for ln in lines)
    assert s.counts == {"released": 1, "skipped": len(expected)}
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "batch.json",
        "batch.log",
        "good",
        "index.html",
        "ledger.sqlite",
    ]


def test_unreadable_file_and_folder_are_skipped(
    tmp_path: Path, recipe: Path, cell: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "good.ply")
    locked = stepped_scan(scans / "locked.ply", seed=1)
    stepped_scan(scans / "closed" / "inner.ply", seed=2)
    if os.geteuid() != 0:  # the real thing
        locked.chmod(0)
        (scans / "closed").chmod(0)
    else:  # root reads everything: refuse as the kernel would for another user
        real_open, real_scandir = os.open, os.scandir

        def deny_open(path, *a, **k):  # type: ignore[no-untyped-def]
            if isinstance(path, str | Path) and Path(path) == locked:
                raise PermissionError(13, "Permission denied", str(path))
            return real_open(path, *a, **k)

        def deny_scandir(path=".", *a, **k):  # type: ignore[no-untyped-def]
            if isinstance(path, str | Path) and Path(path) == scans / "closed":
                raise PermissionError(13, "Permission denied", str(path))
            return real_scandir(path, *a, **k)

        monkeypatch.setattr(os, "open", deny_open)
        monkeypatch.setattr(os, "scandir", deny_scandir)
    try:
        by = _by(run_batch(scans, out, recipe, cell, progress=False))
    finally:
        monkeypatch.undo()
        locked.chmod(0o644)
        (scans / "closed").chmod(0o755)
    assert by["good"]["status"] == "released"
    assert by["locked.ply"]["status"] == "skipped"
    assert "Permission denied" in by["locked.ply"]["reasons"][0]
    assert "cannot list the folder: Permission denied" in by["closed"]["reasons"][0]


def test_batch_configuration_is_checked_before_the_first_scan(
    tmp_path: Path, recipe: Path, cell: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "a.ply")
    base = ["batch", str(scans), "--cell", str(cell), "-o", str(out)]

    def refused(args: list[str], *phrases: str) -> None:
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert "Traceback" not in err and err.strip(), err
        for phrase in phrases:
            assert phrase in err, (phrase, err)
        assert not out.exists()  # nothing written, not even the output folder

    bad = write_recipe(tmp_path / "bad.yaml", extra="fliters: []\n")
    line = bad.read_text().splitlines().index("fliters: []") + 1
    refused([*base, "--recipe", str(bad)], f"{bad}:{line}:", "did you mean `filters`?")
    refused([*base, "--recipe", str(recipe), "--set", "extract.min_step_mm=[1,"], "--set")
    refused(
        [*base, "--recipe", str(recipe), "--set", "extract.min_step_mm=!!python/name:os.system"],
        "is not allowed",
    )
    refused([*base, "--recipe", str(recipe), "--set", "extrct.min_step_mm=2"], "did you mean")
    refused([*base, "--recipe", str(recipe), "--set", "extract.min_step_mm=-1"], "min_step_mm")
    (scans / "batch.yaml").write_text(
        f"gluekit: 1\nrecipies: []\nrecipes:\n  - {{glbo: '*', glob: '*', recipe: {recipe}}}\n"
    )
    refused([*base], "batch.yaml:2:", "did you mean `recipes`?", "batch.yaml:4:", "`glob`")
    (scans / "batch.yaml").write_text(f"gluekit: 1\nrecipes: [{{glob: '*', recipe: {bad}}}]\n")
    refused([*base], f"{bad}:{line}:", "batch.yaml:2:")
    (scans / "batch.yaml").write_text("gluekit: 1\nrecipes: [{glob: '*', recipe: nope.yaml}]\n")
    refused([*base], "nope.yaml: cannot read it: No such file or directory")
    (scans / "batch.yaml").unlink()
    refused(["batch", str(scans), "--recipe", str(recipe), "-o", str(scans)], "is the scan folder")
    refused(
        ["batch", str(scans), "--recipe", str(recipe), "-o", str(tmp_path)],
        "lies inside the output folder",
    )
    refused([*base, "--recipe", str(recipe), "--ledger", str(recipe)], "would overwrite")


def test_bad_cell_robot_is_refused_before_the_first_scan(
    tmp_path: Path, recipe: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scans, out = tmp_path / "scans", tmp_path / "out"
    stepped_scan(scans / "a.ply")
    cell = write_cell(tmp_path / "c.yaml")
    cell.write_text(cell.read_text().replace("test_robot", "tset_robot"))
    assert (
        main(["batch", str(scans), "--recipe", str(recipe), "--cell", str(cell), "-o", str(out)])
        == 2
    )
    err = capsys.readouterr().err
    assert f"{cell}:3:" in err and "unknown robot model 'tset_robot'" in err
    assert "did you mean `test_robot`?" in err and not out.exists()
