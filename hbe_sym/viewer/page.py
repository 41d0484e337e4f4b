"""The viewer page: meshcat's bundled client driven by its own command messages.

The page is one HTML file. It inlines the viewer client that the ``meshcat`` wheel ships
(``meshcat/viewer/dist/main.min.js``: three.js, its orbit controls, dat.gui and msgpack-lite),
then hands it the scene as meshcat command messages, msgpack-encoded as meshcat-python encodes
them (``set_object`` with three.js JSON objects, ``set_transform``, ``set_property``,
``set_animation`` with one clip per animated node), base64 in the page. Bulk numbers (keyframe
times and values) travel as msgpack extension 0x17 (a little-endian Float32Array), which the
client's msgpack decoder turns into typed arrays. Nothing is fetched: the page names no URL.
"""

from __future__ import annotations

import base64
import json
import uuid as _uuid
import importlib.util
from functools import lru_cache
from pathlib import Path

import numpy as np

__all__ = ["Scene", "client_script", "render_page"]

#: msgpack extension code of a Float32Array in meshcat's codec (meshcat/geometry.py, msgpack-lite)
EXT_FLOAT32 = 0x17
#: the root of the scene's paths in meshcat
ROOT = "/meshcat"


def _umsgpack():
    try:
        import umsgpack
    except ImportError:  # pragma: no cover - a dependency of meshcat
        raise ImportError("the viewer needs meshcat's msgpack (u-msgpack-python): pip install 'meshcat>=0.3.2'") from None
    return umsgpack


@lru_cache(maxsize=1)
def client_script() -> str:
    """The text of meshcat's bundled viewer client (``meshcat/viewer/dist/main.min.js``)."""
    # found without importing meshcat (its package imports zmq, tornado and IPython)
    spec = importlib.util.find_spec("meshcat")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("the viewer page inlines meshcat's bundled client: pip install 'meshcat>=0.3.2'")
    ref = Path(list(spec.submodule_search_locations)[0]) / "viewer" / "dist" / "main.min.js"
    if not ref.is_file():
        raise FileNotFoundError(f"{ref}: meshcat's viewer client is missing from the installed meshcat package")
    text = ref.read_text(encoding="utf-8")
    if "</script" in text.lower():  # pragma: no cover - would end the inline script early
        raise ValueError("meshcat's client contains '</script'; it cannot be inlined")
    return text


def _f32(a) -> object:
    """A numpy array as meshcat's Float32Array extension."""
    return _umsgpack().Ext(EXT_FLOAT32, np.ascontiguousarray(a, dtype="<f4").tobytes())


def _uid() -> str:
    return str(_uuid.uuid4())


def _material(color: int, opacity: float = 1.0, kind: str = "MeshLambertMaterial", on_top: bool = False) -> dict:
    """A three.js material; ``on_top``: drawn over everything (arrows inside the body stay seen)."""
    out = {"uuid": _uid(), "type": kind, "color": int(color), "opacity": float(opacity),
           "transparent": bool(opacity < 1.0 or on_top), "side": 2}
    if on_top:
        out.update(depthTest=False, depthWrite=False)
    return out


def _matrix(R=None, p=None, scale=None) -> list:
    """A column-major 4×4 (three.js ``Matrix4.fromArray``) of rotation R, translation p and
    per-axis scale."""
    M = np.eye(4)
    if R is not None:
        M[:3, :3] = R
    if scale is not None:
        M[:3, :3] = M[:3, :3] * np.asarray(scale, float)[None, :]
    if p is not None:
        M[:3, 3] = p
    return [float(x) for x in M.T.ravel()]


def _mesh(geometries: list, material: dict, matrix: list | None = None, render_order: int = 0) -> dict:
    """A three.js JSON object (format 4.5) of one mesh (or a group of meshes)."""
    objs, geos = [], []
    for g, m in geometries:
        g = dict(g, uuid=_uid())
        geos.append(g)
        objs.append({"uuid": _uid(), "type": "Mesh", "geometry": g["uuid"], "material": material["uuid"],
                     "matrix": m if m is not None else _matrix(), "renderOrder": render_order})
    if len(objs) == 1 and matrix is None:
        obj = objs[0]
    else:
        obj = {"uuid": _uid(), "type": "Group", "matrix": matrix or _matrix(), "children": objs}
    return {"metadata": {"version": 4.5, "type": "Object"}, "geometries": geos, "materials": [material],
            "object": obj}


def capsule_geometry(length: float, cap: float, segments: int = 16) -> dict:
    """A three.js LatheGeometry of a capsule along +y from 0 to ``length``, cross-section radius 1
    (scaled by the node), end caps of height ``cap`` (the smaller cross-section radius)."""
    # the profile (radius, height) from the bottom pole over the two caps to the top pole
    a = np.linspace(-np.pi / 2, 0.0, 7)
    lower = [(np.cos(x), cap * np.sin(x)) for x in a]
    upper = [(np.cos(x), length + cap * np.sin(x)) for x in -a[::-1]]
    pts = [{"x": float(max(x, 0.0)), "y": float(y)} for x, y in lower + upper]
    return {"type": "LatheGeometry", "points": pts, "segments": segments, "phiStart": 0.0, "phiLength": 2 * np.pi}


def arrow_geometries() -> list:
    """A unit arrow along +y from 0 to 1: shaft and head, with their placements."""
    shaft = {"type": "CylinderGeometry", "radiusTop": 0.008, "radiusBottom": 0.008, "height": 0.8,
             "radialSegments": 10, "heightSegments": 1, "openEnded": False}
    head = {"type": "ConeGeometry", "radius": 0.022, "height": 0.2, "radialSegments": 12, "heightSegments": 1,
            "openEnded": False}
    return [(shaft, _matrix(p=[0, 0.4, 0])), (head, _matrix(p=[0, 0.9, 0]))]


class Scene:
    """The commands of one page: objects, fixed transforms, properties and one animation."""

    def __init__(self):
        self.commands = []
        self.clips = []

    def set_object(self, path: str, obj: dict) -> None:
        self.commands.append({"type": "set_object", "path": f"{ROOT}/{path}", "object": obj})

    def set_transform(self, path: str, matrix: list) -> None:
        self.commands.append({"type": "set_transform", "path": f"{ROOT}/{path}", "matrix": _f32(matrix)})

    def set_property(self, path: str, key: str, value) -> None:
        p = path if path.startswith("/") else f"{ROOT}/{path}"
        self.commands.append({"type": "set_property", "path": p, "property": key, "value": value})

    def animate(self, path: str, times: np.ndarray, tracks: dict) -> None:
        """One clip on the node ``path``: ``tracks`` maps a property (``position``, ``quaternion``,
        ``scale``) to its (T, k) values at ``times`` (s)."""
        kinds = {"position": "vector3", "quaternion": "quaternion", "scale": "vector3"}
        tt = _f32(times)
        self.clips.append({"path": f"{ROOT}/{path}", "clip": {
            "fps": 1.0, "name": "default",
            "tracks": [{"name": f".{k}", "type": kinds[k], "times": tt, "values": _f32(np.asarray(v).ravel())}
                       for k, v in tracks.items()]}})

    def messages(self, play: bool = True) -> list:
        """The msgpack-encoded commands, the animation last."""
        pack = _umsgpack().packb
        out = [pack(c) for c in self.commands]
        if self.clips:
            out.append(pack({"type": "set_animation", "animations": self.clips, "path": "",
                             "options": {"play": bool(play), "repetitions": 1}}))
        return out


_STYLE = """
body { margin: 0; overflow: hidden; font-family: sans-serif; }
#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#hbe-hud { position: absolute; left: 8px; top: 8px; color: #fff; background: rgba(0,0,0,0.45);
  padding: 6px 10px; border-radius: 4px; font-size: 13px; line-height: 1.45; pointer-events: none; }
#hbe-hud b { font-size: 14px; }
"""

_DRIVER = """
(function () {
  var data = JSON.parse(document.getElementById("hbe-view-data").textContent);
  var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  window.hbeViewer = viewer;
  function bytes(b64) {
    var s = atob(b64), out = new Uint8Array(s.length);
    for (var i = 0; i < s.length; ++i) out[i] = s.charCodeAt(i);
    return out;
  }
  var msgs = document.getElementById("hbe-view-commands").textContent.trim().split(/\\s+/);
  for (var i = 0; i < msgs.length; ++i) if (msgs[i].length) viewer.handle_command_bytearray(bytes(msgs[i]));
  // the camera looks at the body from the front-left, under the mouse (orbit, pan, zoom)
  var T = function (p) { return [p[0], p[2], -p[1]]; };  // meshcat's z-up world in three's y-up frame
  var eye = T(data.camera.eye), at = T(data.camera.target);
  viewer.set_property(["Cameras", "default", "rotated", "<object>"], "position", eye);
  viewer.controls.target.set(at[0], at[1], at[2]);
  viewer.controls.update();
  var anim = viewer.animator, hud = document.getElementById("hbe-hud-time");
  function seek(t) {
    var x = Math.max(0, Math.min(anim.duration, t - data.t0));
    // the clips must be running for the mixer to apply a time; the clock stays stopped
    anim.play();
    anim.pause();
    anim.seek(x);
    anim.display_progress(x);
  }
  function fromHash() {
    var h = {};
    location.hash.replace(/^#/, "").split("&").forEach(function (kv) {
      var p = kv.split("=");
      if (p[0]) h[decodeURIComponent(p[0])] = decodeURIComponent(p[1] || "");
    });
    if (h.speed !== undefined && isFinite(parseFloat(h.speed))) anim.mixer.timeScale = Math.max(0, parseFloat(h.speed));
    if (h.t !== undefined && isFinite(parseFloat(h.t))) seek(parseFloat(h.t));
    if (h.hide !== undefined) h.hide.split(",").forEach(function (name) {
      if (name) viewer.set_property(["meshcat", name], "visible", false);
    });
    viewer.set_dirty();
  }
  if (!data.play) seek(data.t0);
  fromHash();
  window.addEventListener("hashchange", fromHash);
  window.addEventListener("keydown", function (e) {
    if (e.code === "Space") { anim.playing ? anim.pause() : anim.play(); e.preventDefault(); }
  });
  // the origin's axes would read as force arrows at the feet; the animation controls open
  viewer.set_property(["Axes"], "visible", false);
  viewer.gui.open();
  if (viewer.gui.__folders && viewer.gui.__folders["Scene"]) viewer.gui.__folders["Scene"].close();
  (function tick() {
    hud.textContent = "t = " + (data.t0 + anim.time).toFixed(3) + " s of " + (data.t0 + anim.duration).toFixed(3) + " s";
    requestAnimationFrame(tick);
  })();
  // two frames drawn after the scene is set: the page is ready for a screenshot
  requestAnimationFrame(function () { requestAnimationFrame(function () {
    viewer.render(); document.body.setAttribute("data-hbe-ready", "1");
  }); });
})();
"""


def _escape_json(text: str) -> str:
    # JSON inside a <script> element: no "</" may close it early
    return text.replace("</", "<\\/")


def render_page(scene: Scene, data: dict, title: str, legend: list, play: bool = True) -> str:
    """The self-contained page: meshcat's client, the scene's commands and the driver."""
    msgs = "\n".join(base64.b64encode(m).decode("ascii") for m in scene.messages(play=play))
    rows = "".join(f"<br>{html_escape(r)}" for r in legend)
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{html_escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
            "<div id=\"meshcat-pane\"></div>\n"
            f"<div id=\"hbe-hud\"><b>{html_escape(title)}</b><br><span id=\"hbe-hud-time\"></span>{rows}"
            "<br>space: play / pause; drag: orbit; wheel: zoom; right-drag: pan</div>\n"
            f"<script type=\"application/json\" id=\"hbe-view-data\">{_escape_json(json.dumps(data))}</script>\n"
            f"<script type=\"text/plain\" id=\"hbe-view-commands\">\n{msgs}\n</script>\n"
            f"<script>\n{client_script()}\n</script>\n"
            f"<script>{_DRIVER}</script>\n</body>\n</html>\n")


def html_escape(s: str) -> str:
    return str(s).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")
