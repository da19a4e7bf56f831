"""meshcat's scene description without its live viewer: ``geometry``, ``commands``, the
scene ``tree``, the viewer's script, and ``Visualizer``, the scene calls of
``meshcat.Visualizer`` sent to an offline window (``_offline_window.OfflineWindow``).

Why: ``import meshcat`` runs the package's ``__init__``, which imports its live viewer
(``meshcat.visualizer``: ZeroMQ, Tornado, IPython, PIL) — 0.2-0.3 s of every run's
start-up on this machine, for reports that only write a static page. So the package is
registered here without running its ``__init__`` (when nothing imported it before): its
submodules import as usual, and any other name (``meshcat.Visualizer``, for another
caller in the process) runs the real ``__init__`` on first use.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np


def _bare_package() -> ModuleType:
    """The ``meshcat`` package, registered without running its ``__init__`` if new."""
    if "meshcat" in sys.modules:
        return sys.modules["meshcat"]
    spec = importlib.util.find_spec("meshcat")
    if spec is None or spec.loader is None:
        raise ImportError("meshcat is not installed")
    pkg = importlib.util.module_from_spec(spec)
    loader = spec.loader

    def rest(name: str) -> Any:
        """A submodule on request; any other name: the package's own ``__init__`` first."""
        if name.startswith("__"):
            raise AttributeError(name)
        if importlib.util.find_spec(f"meshcat.{name}") is not None:
            return importlib.import_module(f"meshcat.{name}")
        del pkg.__getattr__
        loader.exec_module(pkg)
        return getattr(pkg, name)

    pkg.__getattr__ = rest  # type: ignore[method-assign]
    sys.modules["meshcat"] = pkg
    return pkg


_PACKAGE = _bare_package()
geometry = importlib.import_module("meshcat.geometry")
commands = importlib.import_module("meshcat.commands")
tree = importlib.import_module("meshcat.servers.tree")
_path = importlib.import_module("meshcat.path")

#: The viewer's script, embedded in the static pages.
VIEWER_JS = Path(str(_PACKAGE.__file__)).parent / "viewer" / "dist" / "main.min.js"


class Visualizer:
    """``meshcat.Visualizer(window=window)``'s scene calls: each sends meshcat's own
    command for its node path to ``window`` (``window.send(command)``)."""

    __slots__ = ("path", "window")

    def __init__(self, window: Any, path: Any = None) -> None:
        self.window = window
        self.path = _path.Path(("meshcat",)) if path is None else path

    def __getitem__(self, name: str) -> Visualizer:
        return Visualizer(self.window, self.path.append(name))

    def set_object(self, geom: Any, material: Any = None) -> None:
        self.window.send(commands.SetObject(geom, material, self.path))

    def set_transform(self, matrix: Any = None) -> None:
        self.window.send(commands.SetTransform(np.eye(4) if matrix is None else matrix, self.path))

    def set_property(self, key: str, value: Any) -> None:
        self.window.send(commands.SetProperty(key, value, self.path))
