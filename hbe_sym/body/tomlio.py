"""A readable TOML file format for SE(3) body trees.

Example (a pendulum)::

    [model]
    name = "pendulum"
    gravity = [0.0, 0.0, -9.81]      # m/s², world frame (x forward, y left, z up)

    [[body]]
    name = "rod"
    parent = "world"                 # or an earlier body's name
    joint = "pivot"
    free = ["rx"]                    # free coordinates among tx ty tz rx ry rz, or "all"
    joint_pos = [0.0, 0.0, 0.0]      # m, joint frame origin in the parent body frame
    joint_rot = [0.0, 0.0, 0.0]      # rad, φ ψ θ of A = Rx(φ)Ry(ψ)Rz(θ), or a 3×3 matrix
    sequence = "xyz"                 # the joint's rotation chart: "yxz" is A = Ry(q_ry) Rx(q_rx) Rz(q_rz)
    sequence_alt = "xzy"             # optional second chart the joint switches to (shares an end axis)
    mass = 1.0                       # kg
    com = [0.0, 0.0, -0.5]           # m, body frame
    inertia = [0.0834, 0.0834, 0.0002, 0.0, 0.0, 0.0]   # kg m², Ixx Iyy Izz Ixy Ixz Iyz about the COM
    points = {tip = [0.0, 0.0, -1.0], marker_1 = [0.02, 0.0, -0.5]}   # m, named points, body frame
    # (or name = {pos = [x, y, z], radius = r}: a sphere, e.g. a contact site "contact.<name>")

Bodies are listed parents first.

* ``points``: named points (markers, landmarks) on the body, in its frame; they become the
  model's sites (``Model.site_names``) that ``CompiledModel.jacobian``, ``point_kinematics``
  and ``point_positions`` take by name. Names are unique over the file.
* A fixed massless frame: ``mass = 0`` and ``free = []`` (``inertia`` may be left out). It is
  merged into its parent: its children and points move to the parent with their placements
  composed, and its name stays usable as a frame (``Model.frame_names``; ``body_pose``,
  ``jacobian``). A massless body with free coordinates is refused (its dynamics is singular).
* Planar shorthand: ``inertia = 0.05`` (one number, kg m²) is the moment of inertia about the
  centre of mass for a body moving in a plane, about the plane's normal. It is stored as the
  isotropic I·1, which for motion in the plane gives the same generalized forces and joint
  reactions as any inertia that has the plane's normal as a principal axis of moment I (with
  ω and ω̇ along the normal, I_c ω̇ = I ω̇ and ω × I_c ω = 0 either way); out-of-plane motion
  sees a sphere-like body. Every error names the file, the body and the key; a key
that is not one of the format's (a typo such as ``gravty``) is an error naming the file, the
table and the key, with the closest known keys (:func:`check_keys`, shared by every TOML
format of the package: tree, subject and motion files).
"""

from __future__ import annotations

import difflib
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .model import COORD_SUFFIXES, BodySpec, Model, ModelError, rot_xyz

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["load_tree", "save_tree", "read_toml", "check_keys", "TreeFileError"]

_TOP_KEYS = {"model", "body"}
_MODEL_KEYS = {"name", "gravity"}
_BODY_KEYS = {"name", "parent", "joint", "free", "joint_pos", "joint_rot", "mass", "com", "inertia", "sequence",
              "sequence_alt", "points"}


class TreeFileError(ModelError):
    """A malformed tree file; the message names the file and the item."""


def check_keys(where: str, table: dict, allowed, error: type = None) -> None:
    """Refuse keys of a TOML ``table`` that are not ``allowed``.

    ``where`` names the file and the table (``"leg.toml: [model]"``); the error (``error``,
    default :class:`TreeFileError`) names each unknown key with the closest allowed ones
    (difflib) and lists the allowed keys.
    """
    unknown = [k for k in table if k not in allowed]
    if not unknown:
        return
    parts = []
    for k in unknown:
        close = difflib.get_close_matches(str(k), [str(a) for a in allowed], n=3, cutoff=0.6)
        parts.append(f"{k!r}" + (f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""))
    noun = "key" if len(unknown) == 1 else "keys"
    raise (error or TreeFileError)(f"{where}: unknown {noun} {', '.join(parts)}; "
                                   f"known keys: {', '.join(sorted(map(str, allowed)))}")


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file, raising an error that names the file and the position."""
    path = Path(path)
    if not path.is_file():
        raise TreeFileError(f"{path}: no such file")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise TreeFileError(f"{path}: not valid TOML: {e}") from None


def _vec(where: str, value: Any, n: int) -> list:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise TreeFileError(f"{where}: expected a list of {n} numbers, got {value!r}")
    out = []
    for x in value:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise TreeFileError(f"{where}: {x!r} is not a finite number")
        out.append(float(x))
    return out


def _matrix_or(where: str, value: Any, kind: str) -> np.ndarray:
    if isinstance(value, list) and len(value) == 3 and all(isinstance(r, list) for r in value):
        return np.array([_vec(f"{where}[{k}]", r, 3) for k, r in enumerate(value)])
    if kind == "rot":
        return rot_xyz(*_vec(where, value, 3))
    xx, yy, zz, xy, xz, yz = _vec(where, value, 6)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def load_tree(path: str | Path) -> Model:
    """Read a tree file (see the module docstring) into a :class:`Model`."""
    path = Path(path)
    data = read_toml(path)
    check_keys(f"{path}: top level", data, _TOP_KEYS)
    head = data.get("model", {})
    if not isinstance(head, dict):
        raise TreeFileError(f"{path}: [model] must be a table")
    check_keys(f"{path}: [model]", head, _MODEL_KEYS)
    bodies_raw = data.get("body")
    if not isinstance(bodies_raw, list) or not bodies_raw:
        raise TreeFileError(f"{path}: no [[body]] entries")
    specs, alts = [], []
    for k, b in enumerate(bodies_raw):
        where = f"{path}: [[body]] #{k + 1}" + (f" ({b.get('name')!r})" if isinstance(b, dict) and "name" in b else "")
        if not isinstance(b, dict):
            raise TreeFileError(f"{where}: must be a table")
        check_keys(where, b, _BODY_KEYS)
        massless = b.get("mass") == 0
        for req in ("name", "parent", "mass") + (() if massless else ("inertia",)):
            if req not in b:
                raise TreeFileError(f"{where}: missing key {req!r}")
        free = b.get("free", "all")
        if free != "all":
            if not isinstance(free, list) or any(f not in COORD_SUFFIXES for f in free):
                raise TreeFileError(f"{where}: free must be \"all\" or a list among {list(COORD_SUFFIXES)}, got {free!r}")
        seq = b.get("sequence", "xyz")
        for key in ("sequence", "sequence_alt"):
            val = b.get(key, "xyz")
            if not isinstance(val, str) or len(val) != 3 or sorted(val) != ["x", "y", "z"]:
                raise TreeFileError(f"{where}.{key}: {val!r} is not a rotation sequence; expected a permutation "
                                    "of \"xyz\" (xyz, yzx, zxy, xzy, zyx, yxz)")
        alts.append((str(b["name"]), b.get("sequence_alt", "")))
        mass = b["mass"]
        if isinstance(mass, bool) or not isinstance(mass, (int, float)):
            raise TreeFileError(f"{where}: mass must be a number, got {mass!r}")
        points = b.get("points", {})
        if not isinstance(points, dict):
            raise TreeFileError(f"{where}.points: expected a table of name = [x, y, z], got {points!r}")
        for n in points:
            if not str(n).replace(".", "_").isidentifier():
                raise TreeFileError(f"{where}.points: {n!r} is not a point name (letters, digits, _ and .)")
        def _point(n, x):
            if isinstance(x, dict):
                check_keys(f"{where}.points.{n}", x, {"pos", "radius"})
                r = x.get("radius", 0.0)
                if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r < 0:
                    raise TreeFileError(f"{where}.points.{n}.radius: {r!r} must be a non-negative number (m)")
                return _vec(f"{where}.points.{n}.pos", x.get("pos"), 3), float(r)
            return _vec(f"{where}.points.{n}", x, 3)

        points = {str(n): _point(n, x) for n, x in points.items()}
        inertia = b.get("inertia", 0.0 if massless else None)
        if isinstance(inertia, (int, float)) and not isinstance(inertia, bool):
            # the planar shorthand: the moment about the plane's normal, stored isotropic
            if not math.isfinite(inertia) or inertia < 0 or (inertia == 0 and not massless):
                raise TreeFileError(f"{where}.inertia: {inertia!r} must be a positive moment of inertia (kg m²)")
            inertia = np.eye(3) * float(inertia)
        else:
            inertia = _matrix_or(f"{where}.inertia", inertia, "inertia")
        specs.append(BodySpec(
            name=str(b["name"]), parent=str(b["parent"]), joint=str(b.get("joint", b["name"])),
            free=COORD_SUFFIXES if free == "all" else tuple(free),
            joint_pos=_vec(f"{where}.joint_pos", b.get("joint_pos", [0.0, 0.0, 0.0]), 3),
            joint_rot=_matrix_or(f"{where}.joint_rot", b.get("joint_rot", [0.0, 0.0, 0.0]), "rot"),
            mass=float(mass), com=_vec(f"{where}.com", b.get("com", [0.0, 0.0, 0.0]), 3),
            inertia=inertia, sequence=seq, points=points or None,
        ))
    try:
        model = Model.from_bodies(specs, name=str(head.get("name", path.stem)),
                                  gravity=_vec(f"{path}: model.gravity", head.get("gravity", [0.0, 0.0, -9.81]), 3))
        alt = dict(alts)
        return model.replace(joint_sequence_alt=[alt[n] for n in model.body_names]) if any(alt.values()) else model
    except ModelError as e:
        raise TreeFileError(f"{path}: {e}") from None


def save_tree(model: Model, path: str | Path, overwrite: bool = False) -> Path:
    """Write ``model`` as a tree file; refuses to replace an existing file unless ``overwrite``."""
    import tomli_w

    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    bodies = []
    for i in range(model.nbody):
        par = int(model.body_parent[i])
        inertia = model.body_inertia[i]
        free = [s for s, f in zip(COORD_SUFFIXES, model.joint_dofmask[i]) if f]
        body = {
            "name": model.body_names[i], "parent": "world" if par < 0 else model.body_names[par],
            "joint": model.joint_names[i], "free": "all" if len(free) == 6 else free,
            "joint_pos": [float(x) for x in model.joint_pos[i]],
            "joint_rot": [[float(x) for x in row] for row in model.joint_rot[i]],
            "mass": float(model.body_mass[i]), "com": [float(x) for x in model.body_com[i]],
            "inertia": [float(inertia[0, 0]), float(inertia[1, 1]), float(inertia[2, 2]),
                        float(inertia[0, 1]), float(inertia[0, 2]), float(inertia[1, 2])],
        }
        if model.joint_sequence[i] != "xyz":
            body["sequence"] = model.joint_sequence[i]
        if model.joint_sequence_alt[i]:
            body["sequence_alt"] = model.joint_sequence_alt[i]
        pts = {n: ([float(x) for x in p] if r == 0 else {"pos": [float(x) for x in p], "radius": float(r)})
               for n, k, p, r in zip(model.site_names, model.site_body, model.site_pos, model.site_radius) if int(k) == i}
        if pts:
            body["points"] = pts
        bodies.append(body)
    # fixed frames as massless bodies without free coordinates on their carrying body
    for n, k, p, r in zip(model.frame_names, model.frame_body, model.frame_pos, model.frame_rot):
        bodies.append({"name": n, "parent": "world" if int(k) < 0 else model.body_names[int(k)], "free": [],
                       "joint_pos": [float(x) for x in p], "joint_rot": [[float(x) for x in row] for row in r],
                       "mass": 0.0})
    doc = {"model": {"name": model.name, "gravity": [float(g) for g in model.gravity]}, "body": bodies}
    path.write_text(tomli_w.dumps(doc))
    return path
