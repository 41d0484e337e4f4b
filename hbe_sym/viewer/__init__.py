"""A run in the browser: one self-contained HTML page that animates the body.

:func:`write_view` draws every segment of the subject as a capsule (from its joint to its
children's joints, sized from the subject's contact spheres or its inertia), the contact and
belt forces the run recorded as arrows at their points, the planes (ground, seat patches, moving
with their frames) and the belts' webbing, and animates them over the records with play, pause,
a time scrubber and a speed control (meshcat's client), the camera under the mouse. The page
needs no network: meshcat's bundled client is inlined (:mod:`hbe_sym.viewer.page`). A time in
the address (``view.html#t=0.35``, also ``&speed=0.25``, ``&hide=forces,belts``) sets the
frame shown, for screenshots and links. docs/viewer.md describes the page.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..body.model import Model
from .page import Scene, _material, _matrix, _mesh, arrow_geometries, capsule_geometry, render_page
from .scene import ViewerError, body_placements, point_geometry, segments

__all__ = ["write_view", "ViewerError", "body_placements", "segments", "as_model"]

#: colours (0xRRGGBB)
BODY_COLOR = 0xE0B48C
CONTACT_COLOR = 0x20C040
BELT_FORCE_COLOR = 0xFF8800
BELT_COLOR = 0x303030
GROUND_COLOR = 0x8A8A80
SEAT_COLOR = 0x5070A0
#: a point whose force never exceeds this is drawn without an arrow (N)
MIN_FORCE = 1.0
#: the half size of a drawn unbounded plane (m)
UNBOUNDED_HALF = 1.5
#: tolerance of the model check against the run's recorded centres of mass (m)
COM_TOLERANCE = 1e-4


def as_model(source: Any) -> Model:
    """The :class:`Model` of a CompiledModel, a Model, a Subject, a tree or subject file, or None
    (the default subject)."""
    if isinstance(source, Model):
        return source
    inner = getattr(source, "model", None)
    if isinstance(inner, Model):
        return inner
    from ..api import load_model

    return load_model(source)


def _quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) as three.js orders them (x, y, z, w) of rotations R (..., 3, 3)."""
    m = R.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    # the four candidates (4 w², 4 x², 4 y², 4 z²); each row takes its largest, the stable one
    cand = np.stack([1 + tr, 1 + 2 * m[:, 0, 0] - tr, 1 + 2 * m[:, 1, 1] - tr, 1 + 2 * m[:, 2, 2] - tr], axis=1)
    k = np.argmax(cand, axis=1)
    q = np.empty((len(m), 4))
    s = np.sqrt(np.maximum(cand[np.arange(len(m)), k], 1e-300))
    d21, d02, d10 = m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]
    s01, s02, s12 = m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1]
    rows = [np.stack([s, d21 / s, d02 / s, d10 / s], 1), np.stack([d21 / s, s, s01 / s, s02 / s], 1),
            np.stack([d02 / s, s01 / s, s, s12 / s], 1), np.stack([d10 / s, s02 / s, s12 / s, s], 1)]
    for j in range(4):
        q[k == j] = rows[j][k == j]
    q *= 0.5
    q = q[:, [1, 2, 3, 0]]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(R.shape[:-2] + (4,))


def _continuous(q: np.ndarray) -> np.ndarray:
    """Quaternions (T, 4) with signs chosen so that neighbours are on the same side (q ~ -q)."""
    if len(q) < 2:
        return q
    flip = np.einsum("ij,ij->i", q[1:], q[:-1]) < 0
    sign = np.concatenate([[1.0], np.cumprod(np.where(flip, -1.0, 1.0))])
    return q * sign[:, None]


def _y_to(d: np.ndarray) -> np.ndarray:
    """Quaternions (T, 4) (x, y, z, w) turning +y onto the unit vectors d (T, 3)."""
    # q = (y × d, 1 + y·d), normalised; d = -y turns about x
    q = np.column_stack([d[:, 2], np.zeros(len(d)), -d[:, 0], 1.0 + d[:, 1]])
    bad = q[:, 3] < 1e-9
    q[bad] = [1.0, 0.0, 0.0, 0.0]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _frame_positions(env: dict, name: str | None, t: np.ndarray) -> np.ndarray:
    """(T, 3) position of the described frame ``name`` (None: the world, zeros) at times t."""
    if name is None:
        return np.zeros((len(t), 3))
    fr = (env.get("frames") or {}).get(name)
    if fr is None:
        raise ViewerError(f"the environment names the frame {name!r} but does not describe its motion")
    tt, pos, vend = np.asarray(fr["t"], float), np.asarray(fr["position"], float).reshape(-1, 3), \
        np.asarray(fr["velocity_end"], float)
    out = np.column_stack([np.interp(t, tt, pos[:, c]) for c in range(3)])
    # past the table the frame moves on at its last velocity (as the simulator's frames do)
    return out + np.clip(t - tt[-1], 0.0, None)[:, None] * vend


def _check_names(model: Model, result) -> None:
    names = tuple(getattr(result, "coordinate_names", ()) or ())
    q = np.asarray(result.q)
    if q.ndim != 2 or q.shape[1] != model.nq:
        raise ViewerError(f"the result has {q.shape[-1] if q.ndim else 0} coordinates, the model {model.name!r} "
                          f"{model.nq}: pass the model (or subject) the run used")
    if names and names != tuple(model.coordinate_names):
        bad = next(i for i, (a, b) in enumerate(zip(names, model.coordinate_names)) if a != b)
        raise ViewerError(f"the result's coordinate {bad} is {names[bad]!r}, the model's {model.coordinate_names[bad]!r}: "
                          "pass the model (or subject) the run used")


def _check_com(model: Model, result, X: np.ndarray) -> None:
    """Refuse a model whose segments are not the run's: the centres of mass it places must be
    where the run recorded them."""
    com = np.asarray(getattr(result, "body_com", np.zeros((0, 0, 3))))
    if com.shape != (len(X), model.nbody, 3) or not com.size:
        return
    mine = np.einsum("tbij,bj->tbi", X[:, :, :3, :3], model.body_com) + X[:, :, :3, 3]
    err = np.linalg.norm(mine - com, axis=2)
    ok = np.isfinite(err)
    if ok.any() and np.max(err[ok]) > COM_TOLERANCE:
        t, b = np.unravel_index(np.argmax(np.where(ok, err, -1.0)), err.shape)
        raise ViewerError(f"the model {model.name!r} does not match the run: it puts the centre of mass of "
                          f"{model.body_names[b]!r} {err[t, b]:.3g} m from where the run recorded it (t = "
                          f"{float(result.t[t]):.4g} s); pass the model or subject the run used")


def _segment_object(seg, color: int) -> dict:
    L = float(np.linalg.norm(seg.end - seg.start))
    u = (seg.end - seg.start) / L
    a0, a1 = seg.axes
    # local x, y, z = first section axis, the segment, second section axis (right-handed)
    if np.linalg.det(np.column_stack([a0, u, a1])) < 0:
        a1 = -a1
    R = np.column_stack([a0, u, a1])
    r0, r1 = seg.radii
    geom = capsule_geometry(L, min(r0, r1))
    return _mesh([(geom, _matrix(R, seg.start, scale=(r0, 1.0, r1)))], _material(color))


def _plane_object(pl: dict, center: np.ndarray, color: int, opacity: float) -> tuple:
    """(three.js object, placement matrix at frame position 0) of a plane or patch: a slab whose
    top face is the plane."""
    o, n, u = (np.asarray(pl[k], float) for k in ("origin", "normal", "axis"))
    v = np.cross(n, u)
    a, b = pl["extent"]
    if not a:
        # an unbounded plane: a square under the body
        a = b = UNBOUNDED_HALF
        o = o + (center - o) - ((center - o) @ n) * n
    thick = min(pl.get("depth") or 0.02, 0.05)
    box = {"type": "BoxGeometry", "width": 2 * a, "height": 2 * b, "depth": thick,
           "widthSegments": 1, "heightSegments": 1, "depthSegments": 1}
    R = np.column_stack([u, v, n])
    # 1 mm below the surface: the ground grid and the soles stay visible
    p = o - (thick / 2 + 1e-3) * n
    return _mesh([(box, None)], _material(color, opacity)), R, p


def write_view(result, model: Any = None, path: Any = "view.html", *, environment: Any = None,
               force_scale: float | None = None, title: str | None = None, every: int = 1,
               play: bool = True) -> Path:
    """Write the viewer page of ``result`` to ``path`` (a folder gets ``view.html``); returns
    the page's path.

    Parameters
    ----------
    result : :class:`hbe_sym.sim.Result` (its ``q``, ``charts``, ``contact_force``,
        ``point_names``, ``info["environment"]``).
    model : the CompiledModel, Model or Subject (or subject file; None: the default subject)
        the run used. The centres of mass the model places must be where the run recorded them
        (within 0.1 mm), else :class:`ViewerError`.
    environment : the run's :class:`hbe_sym.sim.Environment` (default: the description the
        simulator saved in ``result.info["environment"]``; without either, no planes, belts or
        force kinds are drawn, and forces are drawn at the model's named sites).
    force_scale : N per metre of arrow (default: the subject's weight per metre).
    title : the page's title.  every : draw every ``every``-th record.
    play : start playing when the page opens (a ``#t=`` address pauses it at that time).
    """
    m = as_model(model)
    _check_names(m, result)
    every = int(every)
    if every < 1:
        raise ViewerError(f"every must be a positive integer, got {every!r}")
    t = np.asarray(result.t, float)
    if t.ndim != 1 or len(t) == 0:
        raise ViewerError("the result has no records to show")
    rows = np.arange(0, len(t), every)
    t = t[rows]
    X = body_placements(m, np.asarray(result.q, float)[rows], _RowView(result, rows))
    _check_com(m, _RowView(result, rows), X)
    if environment is not None:
        env = environment.describe(m)
    else:
        env = dict((getattr(result, "info", None) or {}).get("environment") or {})
    from ..sim.environment import contact_sites

    sites = contact_sites(m)
    scene = Scene()
    times = t - t[0]

    # the body: one animated node per body, its capsules fixed in it
    for i, seg in enumerate(segments(m, sites)):
        scene.set_object(f"body/{m.body_names[seg.body]}/seg{i}", _segment_object(seg, BODY_COLOR))
    quat = _quaternions(X[:, :, :3, :3])
    for b, name in enumerate(m.body_names):
        scene.animate(f"body/{name}", times, {"position": X[:, b, :3, 3], "quaternion": _continuous(quat[:, b])})

    # planes: the ground and the seat's patches, moving with their frames
    center = X[:, :, :3, 3].reshape(-1, 3).mean(axis=0)
    for k, pl in enumerate(env.get("planes") or []):
        seat = pl.get("frame") is not None or bool(pl["extent"][0])
        obj, R, p = _plane_object(pl, center, SEAT_COLOR if seat else GROUND_COLOR, 0.85 if seat else 0.55)
        path_k = f"environment/{pl.get('name') or 'plane'}_{k}"
        scene.set_object(path_k, obj)
        if pl.get("frame") is None:
            scene.set_transform(path_k, _matrix(R, p))
        else:
            pos = _frame_positions(env, pl["frame"], t) + p
            scene.animate(path_k, times, {"position": pos, "quaternion": np.tile(_quaternions(R), (len(t), 1))})

    # forces at the points: contact (green) and belt (orange), 1 m per force_scale newtons
    weight = float(m.total_mass * np.linalg.norm(m.gravity)) or 1.0
    scale = float(force_scale) if force_scale is not None else weight
    if not (np.isfinite(scale) and scale > 0):
        raise ViewerError(f"force_scale must be a positive number of newtons per metre, got {force_scale!r}")
    names = list(getattr(result, "point_names", ()) or ())
    F = np.asarray(result.contact_force, float)[rows]
    geo = point_geometry(m, names, env.get("points"))
    belted = {nd for b in env.get("belts") or [] for nd in b["nodes"] if isinstance(nd, str)}
    drawn = 0
    point_world = {}
    for j, name in enumerate(names[:F.shape[1]]):
        if name not in geo:
            continue
        b, r_body, radius = geo[name]
        x = np.einsum("tij,j->ti", X[:, b, :3, :3], r_body) + X[:, b, :3, 3]
        point_world[name] = x
        f = F[:, j]
        mag = np.linalg.norm(f, axis=1)
        if not np.nanmax(np.where(np.isfinite(mag), mag, 0.0), initial=0.0) > MIN_FORCE:
            continue
        d = np.where(mag[:, None] > 0, f / np.where(mag > 0, mag, 1.0)[:, None], [0.0, 0.0, 1.0])
        # the arrow ends where the force enters the sphere (its surface), pointing along the force
        tail = x - radius * d
        length = np.maximum(np.nan_to_num(mag) / scale, 1e-5)
        path_j = f"forces/{name}"
        color = BELT_FORCE_COLOR if name in belted else CONTACT_COLOR
        scene.set_object(path_j, _mesh(arrow_geometries(), _material(color, on_top=True), render_order=10))
        scene.animate(path_j, times, {"position": tail, "quaternion": _continuous(_y_to(d)),
                                      "scale": np.column_stack([np.ones_like(length), length, np.ones_like(length)])})
        drawn += 1

    # belts: the webbing from node to node
    webbing = {"type": "CylinderGeometry", "radiusTop": 0.012, "radiusBottom": 0.012, "height": 1.0,
               "radialSegments": 8, "heightSegments": 1, "openEnded": False}
    for bi, belt in enumerate(env.get("belts") or []):
        nodes = []
        for nd in belt["nodes"]:
            if isinstance(nd, str):
                if nd not in point_world:
                    if nd not in geo:
                        nodes = []
                        break
                    b, r_body, _ = geo[nd]
                    point_world[nd] = np.einsum("tij,j->ti", X[:, b, :3, :3], r_body) + X[:, b, :3, 3]
                nodes.append(point_world[nd])
            else:
                nodes.append(_frame_positions(env, nd.get("frame"), t) + np.asarray(nd["anchor"], float))
        for k in range(len(nodes) - 1):
            a, c = nodes[k], nodes[k + 1]
            seg = c - a
            L = np.linalg.norm(seg, axis=1)
            d = seg / np.where(L > 0, L, 1.0)[:, None]
            path_k = f"belts/{belt.get('name') or 'belt'}_{bi}/{k}"
            scene.set_object(path_k, _mesh([(webbing, None)], _material(BELT_COLOR)))
            scene.animate(path_k, times, {"position": 0.5 * (a + c), "quaternion": _continuous(_y_to(d)),
                                          "scale": np.column_stack([np.ones_like(L), np.maximum(L, 1e-5),
                                                                    np.ones_like(L)])})

    # the camera: from the front-left, far enough for the body's reach over the run
    origins = X[:, :, :3, 3]
    lo, hi = np.nanmin(origins.reshape(-1, 3), axis=0), np.nanmax(origins.reshape(-1, 3), axis=0)
    target = 0.5 * (lo + hi)
    reach = max(float(np.max(hi - lo)), 0.5)
    eye = target + 1.25 * reach * np.array([0.80, 0.55, 0.22]) / np.linalg.norm([0.80, 0.55, 0.22])
    data = {"t0": float(t[0]), "t1": float(t[-1]), "records": int(len(t)), "camera": {"eye": eye.tolist(),
            "target": target.tolist()}, "bodies": list(m.body_names), "arrows": drawn, "force_scale": scale,
            "planes": len(env.get("planes") or []), "belts": len(env.get("belts") or []), "play": bool(play)}
    legend = [f"{m.name}: {len(t)} records, t = {t[0]:.3f} .. {t[-1]:.3f} s"]
    if drawn:
        legend.append(f"arrows: contact forces (green), belt forces (orange); 1 m = {scale:.4g} N")
    page = render_page(scene, data, title or "HBE-Sym run", legend, play=play)
    out = Path(path)
    if out.is_dir():
        out = out / "view.html"
    out.write_text(page, encoding="utf-8")
    return out


class _RowView:
    """The records ``rows`` of a result, as far as the viewer reads them (charts, info, t,
    body_com), without copying the rest."""

    def __init__(self, result, rows):
        self._r, self._rows = result, rows

    @property
    def info(self):
        return getattr(self._r, "info", None) or {}

    @property
    def charts(self):
        c = np.asarray(getattr(self._r, "charts", np.zeros((len(self._r.t), 0))))
        return c[self._rows] if c.ndim == 2 and len(c) == len(self._r.t) else c

    @property
    def t(self):
        return np.asarray(self._r.t)[self._rows]

    @property
    def body_com(self):
        c = np.asarray(getattr(self._r, "body_com", np.zeros((0, 0, 3))))
        return c[self._rows] if c.ndim == 3 and len(c) == len(self._r.t) else c
