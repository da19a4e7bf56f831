"""Every gluekit/, plugins/ and testkit/ subfolder is a listed package; plugins import as
gluekit_plugins."""

from __future__ import annotations

import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_plugin_subpackages_are_listed() -> None:
    conf = tomllib.loads((REPO / "pyproject.toml").read_text())
    listed = set(conf["tool"]["setuptools"]["packages"])
    found = {
        "gluekit_plugins." + ".".join(p.parent.relative_to(REPO / "plugins").parts)
        for p in (REPO / "plugins").rglob("__init__.py")
    }
    found |= {
        ".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "gluekit").rglob("__init__.py")
    }
    found |= {
        "gluekit_testkit." + ".".join(p.parent.relative_to(REPO / "testkit").parts)
        for p in (REPO / "testkit").rglob("__init__.py")
    }
    found = {f.rstrip(".") for f in found}
    assert found <= listed, f"add to pyproject packages: {sorted(found - listed)}"


def test_no_bare_plugins_module() -> None:
    import importlib.util

    assert importlib.util.find_spec("gluekit_plugins") is not None
    spec = importlib.util.find_spec("plugins")
    assert spec is None or "site-packages" not in str(spec.origin)


def test_no_benchmark_or_top_level_script_shadows_the_standard_library() -> None:
    """A script's folder comes first on sys.path: ``benchmarks/inspect.py`` broke numpy's
    ``import inspect`` for every benchmark."""
    import sys

    for folder in ("benchmarks",):
        names = {p.stem for p in (REPO / folder).glob("*.py")}
        assert not names & set(sys.stdlib_module_names), sorted(
            names & set(sys.stdlib_module_names)
        )
