"""The 3-D view in the page: meshcat's viewer replaying the recorded scene, plus an
overlay of our own (labels in the scene, layer toggles instead of meshcat's control
tree, a camera that frames the panel, wheel zoom only after a click) and a PNG
snapshot of the view for print.

The viewer runs in an ``<iframe srcdoc>``; it posts each snapshot to the page
(``postMessage``, which works from ``file://``), which shows it only in print. A
snapshot is taken once the panel is framed and again after every change of view,
so the printed picture is the view on screen.
"""

from __future__ import annotations

import json
from itertools import product

import numpy as np

from ._offline_window import static_page
from ._scene import View

#: Layer name in the scene → (toggle text, on at load). Guides hold scale, axes, base.
LAYERS = {
    "cloud": ("scan points", True),
    "seams": ("seams", True),
    "labels": ("seam names", True),
    "nominal": ("design seams (nominal)", True),
    "path": ("tool path", True),
    "air": ("approach / retract", True),
    "frames": ("tool frames", False),
    "gun": ("gun on / off", True),
    "failed": ("failed poses", True),
    "guides": ("scale, axes, robot base", True),
}
#: Camera: tilt from the panel normal towards its near long edge, and vertical field of view.
TILT_DEG, FOV_DEG = 35.0, 35.0

_CSS = """
body{font:12px system-ui,sans-serif}
.dg.ac{display:none}
#gk-labels{position:absolute;left:0;top:0;width:100%;height:100%;pointer-events:none;
overflow:hidden}
#gk-labels span{position:absolute;left:0;top:0;white-space:nowrap;font-weight:600;
padding:0 3px;border-radius:3px;transform-origin:0 0}
#gk-labels .seam{background:rgba(255,255,255,.85);border:1px solid #1e8e3e;color:#0d5f26}
#gk-labels .seam.bad{border-color:#c5221f;color:#a50e0e}
#gk-labels .nominal{background:rgba(255,255,255,.75);border:1px dashed #5f6368;color:#3c4043;
font-weight:500;font-style:italic}
#gk-labels .nominal.bad{border-color:#c5221f;color:#c5221f;font-weight:700}
#gk-labels .guide,#gk-labels .axis{color:#202124}
#gk-labels .ax{color:#c5221f}#gk-labels .ay{color:#188038}#gk-labels .az{color:#1a4fd6}
#gk-labels .base{color:#7b1fa2}
#gk-layers{position:absolute;left:6px;top:6px;background:rgba(255,255,255,.9);
border:1px solid #ccc;border-radius:4px;padding:4px 8px}
#gk-layers label{display:block;cursor:pointer}
#gk-layers b{display:block;margin-bottom:2px}
#gk-hint{position:absolute;left:6px;bottom:6px;background:rgba(255,255,255,.85);
padding:2px 6px;border-radius:3px;color:#3c4043}
#gk-reset{margin-top:4px;font-size:11px}
"""

_JS = r"""
(function () {
  var v = viewer, THREE = MeshCat.THREE, pane = document.getElementById("meshcat-pane");
  var moved = false, layerOn = {}, snapTimer = null;
  v.gui.domElement.style.display = "none";
  v.scene_tree.find(["meshcat", "gluekit", "seams"]).object.traverse(function (o) {
    o.renderOrder = 10;
  });
  var nominal = v.scene_tree.find(["meshcat", "gluekit", "nominal"]).object;
  if (nominal) { nominal.traverse(function (o) { o.renderOrder = 11; }); }
  var root = v.scene_tree.find(["meshcat"]).object;
  function toWorld(p) {   /* meshcat's z-up frame (where the scene is drawn) → three's world */
    root.updateMatrixWorld(true);
    return new THREE.Vector3(p[0], p[1], p[2]).applyMatrix4(root.matrixWorld);
  }
  function frame() {
    /* Put the camera on the air side, tilted towards the near edge, at the distance where
       the panel and its guides just fill the view (projected extent, a few iterations);
       it orbits about the panel's centre, 0 (see _guides.Placement). */
    var cam = v.camera, t = GK.tilt * Math.PI / 180, d = 2 * GK.radius;
    var pts = GK.fit.map(toWorld);
    cam.fov = GK.fov;
    for (var it = 0; it < 8; it++) {
      var at = toWorld([0, -d * Math.sin(t), d * Math.cos(t)]);
      cam.position.copy(cam.parent.worldToLocal(at));
      v.controls.target.copy(cam.parent.worldToLocal(toWorld([0, 0, 0])));
      cam.near = Math.max(d / 200, 1e-4); cam.far = 50 * d;
      cam.updateProjectionMatrix(); v.controls.update(); v.scene.updateMatrixWorld(true);
      var m = 1e-6;
      pts.forEach(function (p) {
        var q = p.clone().project(cam);
        m = Math.max(m, Math.abs(q.x), Math.abs(q.y));
      });
      d *= m / 0.9;
    }
    v.set_dirty();
  }
  var box = document.createElement("div"); box.id = "gk-labels";
  pane.parentElement.appendChild(box);
  GK.labels.forEach(function (l) {
    l.el = document.createElement("span"); l.el.textContent = l.t; l.el.className = l.c;
    l.v = toWorld(l.p); box.appendChild(l.el);
  });
  function project(l, w, h) {
    var p = l.v.clone().project(v.camera);
    if (!layerOn[l.layer] || p.z > 1 || p.z < -1) { return null; }
    return [(p.x + 1) / 2 * w, (1 - p.y) / 2 * h];
  }
  function place() {
    var w = pane.clientWidth, h = pane.clientHeight;
    GK.labels.forEach(function (l) {
      var q = project(l, w, h);
      l.el.style.display = q ? "" : "none";
      if (q) { l.el.style.transform = "translate(" + (q[0] + 4) + "px," + (q[1] - 18) + "px)"; }
    });
    requestAnimationFrame(place);
  }
  var panel = document.createElement("div"); panel.id = "gk-layers";
  panel.innerHTML = "<b>Layers</b>";
  GK.layers.forEach(function (ly) {
    layerOn[ly.key] = ly.on;
    var lab = document.createElement("label"), cb = document.createElement("input");
    cb.type = "checkbox"; cb.checked = ly.on; cb.setAttribute("data-layer", ly.key);
    lab.appendChild(cb); lab.appendChild(document.createTextNode(" " + ly.label));
    panel.appendChild(lab);
    function apply() {
      layerOn[ly.key] = cb.checked;
      ly.paths.forEach(function (p) { v.set_property(p, "visible", cb.checked); });
      v.set_dirty(); snapSoon();
    }
    cb.addEventListener("change", apply);
    if (!ly.on) { ly.paths.forEach(function (p) { v.set_property(p, "visible", false); }); }
  });
  var reset = document.createElement("button"); reset.id = "gk-reset";
  reset.textContent = "frame the panel";
  reset.addEventListener("click", function () { moved = false; frame(); snapSoon(); });
  panel.appendChild(reset);
  pane.parentElement.appendChild(panel);
  var hint = document.createElement("div"); hint.id = "gk-hint";
  var idle = "drag: orbit \u00b7 right-drag: pan \u00b7 click the view, then the wheel zooms";
  hint.textContent = idle; pane.parentElement.appendChild(hint);
  v.controls.enableZoom = false;
  v.renderer.domElement.addEventListener("pointerdown", function () {
    v.controls.enableZoom = true;
    hint.textContent = "wheel: zoom (leave the view to scroll the page)";
  });
  pane.addEventListener("pointerleave", function () {
    v.controls.enableZoom = false; hint.textContent = idle;
  });
  v.controls.addEventListener("end", function () { moved = true; snapSoon(); });
  window.addEventListener("resize", function () { if (!moved) { frame(); } snapSoon(); });
  function snapshot() {
    v.render();
    var src = v.renderer.domElement, k = src.width / Math.max(pane.clientWidth, 1);
    var c = document.createElement("canvas"); c.width = src.width; c.height = src.height;
    var g = c.getContext("2d");
    g.fillStyle = GK.background; g.fillRect(0, 0, c.width, c.height); g.drawImage(src, 0, 0);
    g.font = "600 " + Math.round(12 * k) + "px sans-serif"; g.textBaseline = "top";
    GK.labels.forEach(function (l) {
      var q = project(l, pane.clientWidth, pane.clientHeight);
      if (!q) { return; }
      var x = (q[0] + 4) * k, y = (q[1] - 18) * k, w = g.measureText(l.t).width;
      g.fillStyle = "rgba(255,255,255,0.85)"; g.fillRect(x - 2 * k, y, w + 4 * k, 15 * k);
      g.fillStyle = getComputedStyle(l.el).color; g.fillText(l.t, x, y + 1.5 * k);
    });
    parent.postMessage({gluekit: "snapshot", png: c.toDataURL("image/png")}, "*");
  }
  function snapSoon() { clearTimeout(snapTimer); snapTimer = setTimeout(snapshot, 400); }
  requestAnimationFrame(function () {
    v.set_3d_pane_size(); frame();
    requestAnimationFrame(function () { place(); snapSoon(); });
  });
})();
"""


def fit_points(view: View) -> list[list[float]]:
    """What the camera keeps in view (view frame, m): the panel box's corners and the
    guides' labels (scale bar, axes, robot base)."""
    (x0, y0, z0), (x1, y1, z1) = view.box_m
    corners = [list(p) for p in product((x0, x1), (y0, y1), (z0, z1))]
    return corners + [lb["p"] for lb in view.labels if lb["layer"] == "guides"]


def static_view(view: View) -> str:
    """The viewer page for the iframe: meshcat, the replay, then our overlay."""
    paths = {k: [p] for k, p in view.layers.items()}
    if any(lb["layer"] == "labels" for lb in view.labels):
        paths["labels"] = []
    order = [*LAYERS, *sorted(set(paths) - set(LAYERS))]
    layers = [
        {
            "key": k,
            "label": LAYERS.get(k, (k, True))[0],
            "on": LAYERS.get(k, (k, True))[1],
            "paths": paths[k],
        }
        for k in order
        if k in paths
    ]
    data = {
        "labels": view.labels,
        "layers": layers,
        "radius": float(0.5 * np.linalg.norm(view.box_m[1] - view.box_m[0])),
        "fit": fit_points(view),
        "tilt": TILT_DEG,
        "fov": FOV_DEG,
        "background": "rgb(245,245,245)",
    }
    blob = json.dumps(data).replace("</", "<\\/")
    return static_page(view.blobs, extra_css=_CSS, extra_js=f"var GK = {blob};\n{_JS}")
