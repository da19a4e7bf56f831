"""Loader formats come from the distribution's manifest: finding scans imports no loader."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from gluekit.errors import PluginError
from gluekit.registry import GROUP, MANIFEST_GROUP, Registry, get_registry

FAKE_LOADER = """
from gluekit.api import NoParams, Plugin

def run(path, params, ctx):
    raise AssertionError("not run here")

plugin = Plugin(kind="loader", name="fake", summary="x", params=NoParams, run=run,
                suffixes=(".xyz",))
"""


def test_finding_a_batchs_scans_imports_no_loader_module(tmp_path: Path) -> None:
    """In a fresh process (this one has imported loaders already): the batch's walk and
    the pipeline's choice of loader read the manifest, and no loader module is imported."""
    (tmp_path / "a.ply").write_bytes(b"ply\n")
    (tmp_path / "b.e57").write_bytes(b"x")
    (tmp_path / "notes.txt").write_text("x")
    code = f"""
import sys
from pathlib import Path
from gluekit.batch.discovery import walk
from gluekit.batch.plan import scan_suffixes
from gluekit.pipeline import _loader_for
from gluekit.registry import get_registry
reg = get_registry()
found = [p.name for p in walk(Path({str(tmp_path)!r}), scan_suffixes(reg)).scans]
chosen = _loader_for(Path({str(tmp_path / "a.ply")!r}), reg)
print(found, chosen, sorted(m for m in sys.modules if m.startswith("gluekit_plugins.")))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['a.ply', 'b.e57'] ply []"


def test_the_builtin_manifest_agrees_with_every_loader() -> None:
    reg = Registry()
    reg.discover_entry_points()
    from_manifest = reg.loader_formats()
    assert {name for name, _, _ in from_manifest} >= {"ply", "bag", "e57"}
    for name, suffixes, reads_dirs in from_manifest:
        plugin = get_registry().get("loader", name)  # checks it against the manifest
        assert (plugin.suffixes, plugin.reads_dirs) == (suffixes, reads_dirs)


def _fake_dist(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, manifest: str) -> Registry:
    """A loader module and a manifest package on sys.path, registered from entry points."""
    tag = "".join(c if c.isalnum() else "_" for c in tmp_path.name)
    (tmp_path / f"fakeloader_{tag}.py").write_text(FAKE_LOADER)
    pkg = tmp_path / f"fakemanifest_{tag}"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "manifest.yaml").write_text(manifest)
    monkeypatch.syspath_prepend(str(tmp_path))
    ep = EntryPoint(name="loader.fake", value=f"fakeloader_{tag}:plugin", group=GROUP)
    man = EntryPoint(name="fake", value=f"fakemanifest_{tag}:manifest.yaml", group=MANIFEST_GROUP)
    reg = Registry()
    reg.discover_entry_points([ep], [man])
    return reg


def test_a_manifest_that_disagrees_with_its_loader_is_refused_on_import(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    reg = _fake_dist(tmp_path, monkeypatch, "loader.fake: {suffixes: [.abc]}\n")
    assert reg.loader_formats() == [("fake", (".abc",), False)]  # read, not imported
    assert not [m for m in sys.modules if m.startswith("fakeloader_")]
    with pytest.raises(PluginError, match=r"disagrees with its manifest.*\.xyz.*\.abc"):
        reg.get("loader", "fake")


@pytest.mark.parametrize(
    ("manifest", "phrase"),
    [
        ("loader.other: {suffixes: [.xyz]}\n", "no `gluekit.plugins` entry point"),
        ("loader.fake: {suffixes: [xyz]}\n", "suffixes must be a list like"),
        ("loader.fake: {suffix: [.xyz]}\n", "expected a mapping with keys"),
        ("[1, 2]\n", "must map 'kind.name'"),
    ],
)
def test_a_bad_manifest_is_one_plugin_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, manifest: str, phrase: str
) -> None:
    with pytest.raises(PluginError, match="entry point fake = fakemanifest_") as info:
        _fake_dist(tmp_path, monkeypatch, manifest)
    assert phrase in str(info.value)
