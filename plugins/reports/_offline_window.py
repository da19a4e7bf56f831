"""A meshcat window that records the scene in memory and writes a static page.

``meshcat.Visualizer(window=OfflineWindow())`` (or the lighter
``_meshcat.Visualizer(OfflineWindow())``) accepts every normal call (``set_object``,
``set_transform``, ``set_property``, ``delete``) without starting the zmq/tornado
server; ``static_html()`` then returns one HTML document with meshcat's bundled viewer
inlined that replays the recorded commands synchronously, in order.

Why not the stock ``get_scene``: it needs the server subprocess, and it
replays each command through an asynchronous ``fetch("data:...")`` whose
promises are not strictly ordered (a property may land before its object).
"""

from __future__ import annotations

import base64
from functools import lru_cache
from typing import Any

import numpy as np
import umsgpack

from ._meshcat import VIEWER_JS
from ._meshcat import geometry as g
from ._meshcat import tree as scene_tree


class OfflineWindow:
    """In-memory stand-in for meshcat's ``ViewerWindow`` (same tree rules as the server)."""

    def __init__(self) -> None:
        self.tree = scene_tree.SceneTree()

    def send(self, command: Any) -> None:
        """Record one meshcat command (``SetObject``, ``SetProperty``, ...)."""
        data = command.lower()
        kind = data["type"]
        path = [p for p in data.get("path", "").split("/") if p]
        blob = umsgpack.packb(data)
        if kind == "delete":
            if path:
                parent = scene_tree.find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = scene_tree.SceneTree()
            return
        node = scene_tree.find_node(self.tree, path)
        if kind == "set_object":
            node.object = blob
            node.properties = []
        elif kind == "set_transform":
            node.transform = blob
        elif kind == "set_property":
            node.properties.append(blob)
        elif kind == "set_animation":
            node.animation = blob

    def blobs(self) -> list[bytes]:
        """Recorded commands in replay order: per node object, properties, transform."""
        out: list[bytes] = []
        for node in scene_tree.walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def get_scene(self) -> str:
        """The static page (what ``Visualizer.static_html()`` returns)."""
        return static_page(self.blobs())


@lru_cache(maxsize=1)
def viewer_js() -> str:
    """meshcat's bundled viewer, safe to inline in a ``<script>`` element."""
    return VIEWER_JS.read_text(encoding="utf-8").replace("</script", "<\\/script")


_REPLAY = """
function gkDecode(s) {
  var bin = atob(s), n = bin.length, out = new Uint8Array(n);
  for (var i = 0; i < n; i++) { out[i] = bin.charCodeAt(i); }
  return out;
}
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var gkCommands = [%s];
for (var i = 0; i < gkCommands.length; i++) {
  viewer.handle_command_bytearray(gkDecode(gkCommands[i]));
}
gkCommands = null;
"""

_PAGE = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>gluekit 3-D view</title>
<style>body{margin:0;overflow:hidden}#meshcat-pane{width:100vw;height:100vh;overflow:hidden}
%s</style>
</head><body><div id="meshcat-pane"></div>
<script>%s</script>
<script>%s</script>
<script>%s</script>
</body></html>
"""


def static_page(blobs: list[bytes], extra_css: str = "", extra_js: str = "") -> str:
    """One self-contained HTML document: viewer JS plus an ordered, synchronous replay.

    extra_css, extra_js : added after the replay (the scene is complete when they run;
        ``viewer`` is the MeshCat.Viewer). Callers escape ``</script`` in them.
    """
    items = ",\n".join('"' + base64.b64encode(b).decode("ascii") + '"' for b in blobs)
    return _PAGE % (extra_css, viewer_js(), _REPLAY % items, extra_js)


class ColorPointsGeometry(g.PointsGeometry):
    """``PointsGeometry`` whose uint8 colours are sent as normalised (0..255 → 0..1).

    position : (3, N) float32, metres. color : (3, N) uint8 RGB.
    Why: meshcat packs uint8 with ``normalized: False``, which three.js would
    read as 0..255 intensities; uint8 colours are a quarter of float32 ones.
    """

    def lower(self, object_data: Any) -> dict[str, Any]:
        data = super().lower(object_data)
        col = data["data"]["attributes"].get("color")
        if col is not None and col["type"] == "Uint8Array":
            col["normalized"] = True
        return data


def as_columns(a: np.ndarray, dtype: type) -> np.ndarray:
    """(N, k) rows → (k, N) columns of ``dtype``, Fortran-ordered as meshcat packs them.

    Why: meshcat writes ``x.tobytes("F")``; the transpose of a C-ordered (N, k)
    array is already in that order, so packing needs no second copy.
    """
    return np.ascontiguousarray(a, dtype=dtype).T
