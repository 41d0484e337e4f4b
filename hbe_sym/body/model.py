"""The frozen in-memory model: a tree of SE(3) joints as flat arrays.

Every body ``i`` hangs from its parent ``body_parent[i]`` (``-1`` is the world) through one
SE(3) joint, also indexed ``i``. The joint's motion is g = (A, a), A = R_x(φ)·R_y(ψ)·R_z(θ),
a = (x, y, z): a point p of the child maps into the joint frame as A·p + a (Ivancevic,
"Human–Robot Biodynamics", Appendix: (A, a)·x = Ax + a). The joint frame sits in the parent
at ``joint_pos`` with orientation ``joint_rot``. A joint's six coordinates are ordered
[x, y, z, φ, ψ, θ] (``COORD_SUFFIXES``); ``joint_dofmask`` says which are free. Locked
coordinates stay at zero, so a planar leg and the 270-DOF body share one compiler.

Arrays follow MuJoCo's ``<object>_<attribute>`` naming; the Model is immutable (its arrays are
read-only), and numerical parameters live beside the topology so that a new subject of the
same topology is a new parameter vector, not a new compile (see :meth:`Model.topology_key`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

__all__ = ["Model", "BodySpec", "COORD_SUFFIXES", "rot_xyz", "ModelError"]

#: order of a joint's coordinates (and of its six-vectors: force then torque)
COORD_SUFFIXES = ("tx", "ty", "tz", "rx", "ry", "rz")


class ModelError(ValueError):
    """A model description that cannot be a valid tree (names the offending item)."""


def rot_xyz(phi: float, psi: float, theta: float) -> np.ndarray:
    """A = R_x(φ)·R_y(ψ)·R_z(θ) as a numpy 3×3 (the paper's Euler order)."""
    from ..backend import NUMPY
    from ..derive.joint import rot_xyz as rot_rows

    return np.array(rot_rows(NUMPY, float(phi), float(psi), float(theta)), dtype=float)


@dataclass
class BodySpec:
    """One body and the joint that carries it (the input form of a tree).

    Attributes
    ----------
    name, parent, joint : str
        Body name, parent body name (``"world"`` for the root), joint name.
    free : sequence of str
        Free coordinates among ``COORD_SUFFIXES`` (``"all"`` for the six).
    joint_pos : (3,) m, joint frame origin in the parent body frame.
    joint_rot : (3, 3), joint frame orientation in the parent body frame.
    mass : kg. com : (3,) m, centre of mass in the body frame.
    inertia : (3, 3) kg m², about the centre of mass, body axes.
    """

    name: str
    parent: str
    joint: str
    free: Sequence[str] = COORD_SUFFIXES
    joint_pos: Sequence[float] = (0.0, 0.0, 0.0)
    joint_rot: Any = None
    mass: float = 1.0
    com: Sequence[float] = (0.0, 0.0, 0.0)
    inertia: Any = None


def _frozen(a: Any, dtype=float) -> np.ndarray:
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Model:
    """An SE(3) joint tree with its numerical parameters (immutable).

    Topology: ``body_names``, ``body_parent`` (nbody,), ``joint_names``, ``joint_dofmask``
    (nbody, 6) bool, ``joint_qadr`` (nbody,) first coordinate index, ``joint_nq`` (nbody,).
    Parameters (SI): ``body_mass`` (nbody,), ``body_com`` (nbody, 3) body frame,
    ``body_inertia`` (nbody, 3, 3) about the COM in body axes, ``joint_pos`` (nbody, 3) and
    ``joint_rot`` (nbody, 3, 3) of the joint frame in the parent frame, ``gravity`` (3,)
    world frame (x forward, y left, z up).
    """

    name: str
    body_names: tuple
    body_parent: np.ndarray
    joint_names: tuple
    joint_dofmask: np.ndarray
    body_mass: np.ndarray
    body_com: np.ndarray
    body_inertia: np.ndarray
    joint_pos: np.ndarray
    joint_rot: np.ndarray
    gravity: np.ndarray = field(default_factory=lambda: _frozen([0.0, 0.0, -9.81]))
    subject: Any = None  # the Subject (or None) the parameters came from
    # derived, filled in __post_init__
    joint_qadr: np.ndarray = field(init=False)
    joint_nq: np.ndarray = field(init=False)
    coordinate_names: tuple = field(init=False)
    body_children: tuple = field(init=False)

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 - frozen dataclass
        nb = len(self.body_names)
        set_("body_names", tuple(self.body_names))
        set_("joint_names", tuple(self.joint_names))
        set_("body_parent", _frozen(self.body_parent, int))
        set_("joint_dofmask", _frozen(self.joint_dofmask, bool))
        for k, shape in (("body_mass", (nb,)), ("body_com", (nb, 3)), ("body_inertia", (nb, 3, 3)),
                         ("joint_pos", (nb, 3)), ("joint_rot", (nb, 3, 3)), ("gravity", (3,))):
            arr = np.array(getattr(self, k), dtype=float)
            if arr.shape != shape:
                raise ModelError(f"{k} has shape {arr.shape}, expected {shape}")
            set_(k, _frozen(arr))
        if len(self.joint_names) != nb or self.body_parent.shape != (nb,) or self.joint_dofmask.shape != (nb, 6):
            raise ModelError("body_names, joint_names, body_parent and joint_dofmask disagree in length")
        self._validate()
        nq = self.joint_dofmask.sum(axis=1)
        set_("joint_nq", _frozen(nq, int))
        set_("joint_qadr", _frozen(np.concatenate([[0], np.cumsum(nq)[:-1]]), int))
        names = []
        for j, jn in enumerate(self.joint_names):
            names += [f"{jn}_{s}" for s, free in zip(COORD_SUFFIXES, self.joint_dofmask[j]) if free]
        set_("coordinate_names", tuple(names))
        children = [[] for _ in range(nb)]
        for i, p in enumerate(self.body_parent):
            if p >= 0:
                children[p].append(i)
        set_("body_children", tuple(tuple(c) for c in children))

    def _validate(self):
        nb = len(self.body_names)
        for names, what in ((self.body_names, "body"), (self.joint_names, "joint")):
            seen = set()
            for n in names:
                if not isinstance(n, str) or not n.isidentifier():
                    raise ModelError(f"{what} name {n!r} is not an identifier")
                if n in seen:
                    raise ModelError(f"{what} name {n!r} appears twice")
                seen.add(n)
        for i, p in enumerate(self.body_parent):
            # parents come first: the arrays are in topological order
            if not (-1 <= p < i):
                raise ModelError(f"body {self.body_names[i]!r}: parent index {p} must precede it "
                                 "(bodies are listed parents first)")
        for i in range(nb):
            m = self.body_mass[i]
            if not np.isfinite(m) or m <= 0:
                raise ModelError(f"body {self.body_names[i]!r}: mass {m} kg must be positive and finite")
            inertia = self.body_inertia[i]
            if not np.all(np.isfinite(inertia)) or not np.allclose(inertia, inertia.T, atol=1e-12):
                raise ModelError(f"body {self.body_names[i]!r}: inertia must be a finite symmetric 3x3")
            ev = np.linalg.eigvalsh(inertia)
            if ev[0] <= 0:
                raise ModelError(f"body {self.body_names[i]!r}: inertia is not positive definite "
                                 f"(principal moments {ev})")
            # triangle inequality of principal moments (a physical rigid body)
            if ev[0] + ev[1] < ev[2] * (1 - 1e-9):
                raise ModelError(f"body {self.body_names[i]!r}: principal moments {ev} violate the "
                                 "triangle inequality I1 + I2 >= I3")
            r = self.joint_rot[i]
            if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
                raise ModelError(f"joint {self.joint_names[i]!r}: joint_rot is not a rotation matrix")
        for k in ("body_com", "joint_pos", "gravity"):
            if not np.all(np.isfinite(getattr(self, k))):
                raise ModelError(f"{k} has non-finite entries")

    # -- sizes --------------------------------------------------------------------------
    @property
    def nbody(self) -> int:
        return len(self.body_names)

    @property
    def nq(self) -> int:
        return int(self.joint_nq.sum())

    @property
    def nv(self) -> int:
        return self.nq

    @property
    def total_mass(self) -> float:
        return float(self.body_mass.sum())

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_bodies(cls, bodies: Iterable[BodySpec], name: str = "model",
                    gravity: Sequence[float] = (0.0, 0.0, -9.81), subject: Any = None) -> "Model":
        """Build a model from :class:`BodySpec` items (parents before children)."""
        bodies = list(bodies)
        index = {}
        parents, mask = [], []
        for i, b in enumerate(bodies):
            if b.parent == "world":
                parents.append(-1)
            elif b.parent in index:
                parents.append(index[b.parent])
            else:
                raise ModelError(f"body {b.name!r}: parent {b.parent!r} is not defined before it")
            index[b.name] = i
            free = COORD_SUFFIXES if (isinstance(b.free, str) and b.free == "all") else tuple(b.free)
            bad = [f for f in free if f not in COORD_SUFFIXES]
            if bad:
                raise ModelError(f"joint {b.joint!r}: unknown coordinates {bad}; use {COORD_SUFFIXES}")
            mask.append([s in free for s in COORD_SUFFIXES])
        eye = np.eye(3)
        return cls(
            name=name,
            body_names=[b.name for b in bodies],
            body_parent=parents,
            joint_names=[b.joint for b in bodies],
            joint_dofmask=mask,
            body_mass=[b.mass for b in bodies],
            body_com=[b.com for b in bodies],
            body_inertia=[eye * 1e-3 if b.inertia is None else b.inertia for b in bodies],
            joint_pos=[b.joint_pos for b in bodies],
            joint_rot=[eye if b.joint_rot is None else b.joint_rot for b in bodies],
            gravity=gravity,
            subject=subject,
        )

    def replace(self, **changes) -> "Model":
        """A copy with some fields changed (the model itself never changes)."""
        kw = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}
        kw.update(changes)
        return Model(**kw)

    def locked(self, free: Mapping[str, Sequence[str]] | None = None, keep: Sequence[str] | None = None) -> "Model":
        """A sub-model with coordinates locked (same joints, fewer free coordinates).

        Parameters
        ----------
        free : mapping joint name -> free coordinate suffixes; joints not named keep theirs.
        keep : coordinate names to keep free; all others are locked (alternative to ``free``).
        """
        mask = np.array(self.joint_dofmask)
        if keep is not None:
            keep = set(keep)
            unknown = keep - set(self.coordinate_names)
            if unknown:
                raise ModelError(f"unknown coordinates {sorted(unknown)}")
            for j, jn in enumerate(self.joint_names):
                mask[j] = [f"{jn}_{s}" in keep for s in COORD_SUFFIXES]
        for jn, fr in (free or {}).items():
            if jn not in self.joint_names:
                raise ModelError(f"unknown joint {jn!r}")
            mask[self.joint_names.index(jn)] = [s in fr for s in COORD_SUFFIXES]
        return self.replace(joint_dofmask=mask)

    # -- topology and parameters ------------------------------------------------------------
    @property
    def joint_rotated(self) -> np.ndarray:
        """Per joint, whether its frame is rotated in the parent (``joint_rot`` is not exactly I).

        Part of the topology: an unrotated joint frame is a structural identity that the
        generated code does not multiply by.
        """
        return np.array([not np.array_equal(r, np.eye(3)) for r in self.joint_rot])

    def topology(self) -> dict:
        """What determines the generated code: names, parents, free coordinates, rotated frames."""
        return {
            "bodies": list(self.body_names),
            "parents": [int(p) for p in self.body_parent],
            "joints": list(self.joint_names),
            "dofmask": ["".join("1" if f else "0" for f in row) for row in self.joint_dofmask],
            "rotated": [int(r) for r in self.joint_rotated],
        }

    def topology_key(self) -> str:
        """Hex digest of :meth:`topology` (the parameters are not part of it)."""
        blob = json.dumps(self.topology(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()

    #: length of one body's block in :meth:`param_vector`
    BODY_NP = 19
    #: length of one joint's block in :meth:`param_vector`
    JOINT_NP = 12

    @property
    def nparam(self) -> int:
        return self.nbody * (self.BODY_NP + self.JOINT_NP) + 3

    def param_vector(self) -> np.ndarray:
        """The runtime parameter vector of the compiled functions.

        Layout, body ``i`` at ``19 i``: mass, com (3), inertia about the com (xx, yy, zz, xy,
        xz, yz), then two derived blocks so that no call recomputes them: the first moment
        h = m c (3) and the inertia about the body origin I_O = I_c + m (|c|² 1 − c cᵀ) (6, same
        order). Joint ``i`` at ``19 nbody + 12 i``: pos (3), rot (row-major 9). Then gravity (3).
        """
        nb = self.nbody
        out = np.empty(self.nparam)
        m, c, ic = self.body_mass, self.body_com, self.body_inertia
        h = m[:, None] * c
        # parallel-axis theorem
        io = ic + m[:, None, None] * (np.einsum("bi,bi->b", c, c)[:, None, None] * np.eye(3)
                                      - np.einsum("bi,bj->bij", c, c))
        six = lambda t: np.column_stack([t[:, 0, 0], t[:, 1, 1], t[:, 2, 2], t[:, 0, 1], t[:, 0, 2], t[:, 1, 2]])  # noqa: E731
        body = np.column_stack([m, c, six(ic), h, six(io)])
        out[: nb * 19] = body.ravel()
        joint = np.column_stack([self.joint_pos, self.joint_rot.reshape(nb, 9)])
        out[nb * 19: nb * 31] = joint.ravel()
        out[nb * 31:] = self.gravity
        return out

    # -- indexing helpers ----------------------------------------------------------------------
    def body_id(self, name: str) -> int:
        try:
            return self.body_names.index(name)
        except ValueError:
            raise KeyError(f"no body named {name!r}") from None

    def coordinate_id(self, name: str) -> int:
        try:
            return self.coordinate_names.index(name)
        except ValueError:
            raise KeyError(f"no coordinate named {name!r}") from None

    def joint_q(self, j: int, q: Sequence[Any], zero: Any = 0.0) -> list:
        """The six coordinates of joint ``j`` from the free-coordinate vector (locked = ``zero``)."""
        out, k = [], int(self.joint_qadr[j])
        for free in self.joint_dofmask[j]:
            if free:
                out.append(q[k])
                k += 1
            else:
                out.append(zero)
        return out

    def ancestors(self, i: int) -> list:
        """Body ``i`` and its ancestors, from ``i`` up to the root."""
        out = []
        while i >= 0:
            out.append(i)
            i = int(self.body_parent[i])
        return out

    def __repr__(self) -> str:
        return (f"Model({self.name!r}, nbody={self.nbody}, nq={self.nq}, "
                f"mass={self.total_mass:.3f} kg)")
