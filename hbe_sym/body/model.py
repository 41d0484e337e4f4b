"""The frozen in-memory model: a tree of SE(3) joints as flat arrays.

Every body ``i`` hangs from its parent ``body_parent[i]`` (``-1`` is the world) through one
SE(3) joint, also indexed ``i``. The joint's motion is g = (A, a), A = R_x(φ)·R_y(ψ)·R_z(θ) in
the paper's chart (``joint_sequence`` may order the three rotations otherwise), a = (x, y, z):
a point p of the child maps into the joint frame as A·p + a (Ivancevic, "Human–Robot
Biodynamics", Appendix: (A, a)·x = Ax + a). The joint frame sits in the parent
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

from .charts import SEQUENCES, check_sequence, convert_chart, middle_angle

__all__ = ["Model", "BodySpec", "COORD_SUFFIXES", "SEQUENCES", "rot_xyz", "ModelError"]

#: order of a joint's coordinates (and of its six-vectors: force then torque)
COORD_SUFFIXES = ("tx", "ty", "tz", "rx", "ry", "rz")


class ModelError(ValueError):
    """A model description that cannot be a valid tree (names the offending item)."""


def rot_xyz(phi: float, psi: float, theta: float) -> np.ndarray:
    """A = R_x(φ)·R_y(ψ)·R_z(θ) as a numpy 3×3 (the paper's Euler order), for placements given
    as angles (tree files, examples); the joints' own charts are :mod:`hbe_sym.derive.joint`'s."""
    c1, s1, c2, s2, c3, s3 = np.cos(phi), np.sin(phi), np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, c1, -s1], [0.0, s1, c1]])
    ry = np.array([[c2, 0.0, s2], [0.0, 1.0, 0.0], [-s2, 0.0, c2]])
    rz = np.array([[c3, -s3, 0.0], [s3, c3, 0.0], [0.0, 0.0, 1.0]])
    return rx @ ry @ rz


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
    sequence : rotation sequence of the joint, a permutation of ``"xyz"``.
    points : mapping name -> (3,) m, named points (markers, landmarks) in the body frame, or
        name -> ((3,), radius) for a sphere (a contact site); they become the model's sites.

    A body of zero mass with no free coordinate is a fixed frame: :meth:`Model.from_bodies`
    merges it into its parent (its children and points move to the parent, its placement is
    kept as a named frame, ``Model.frame_names``). A massless body with free coordinates has no
    well-posed dynamics and is refused.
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
    sequence: str = "xyz"
    points: Any = None


def _point_spec(x) -> tuple:
    """A named point's (position (3,), radius): from (x, y, z) or ((x, y, z), radius)."""
    if len(x) == 2 and np.ndim(x[0]) == 1:
        return np.asarray(x[0], float), float(x[1])
    return np.asarray(x, float), 0.0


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

    Physiology (filled by a Subject; neutral defaults otherwise), per joint and coordinate
    slot in ``COORD_SUFFIXES`` order, free or locked:

    * ``joint_stiffness`` (nbody, 6): N/m (translations) or N m/rad (rotations), 0;
    * ``joint_damping`` (nbody, 6): N s/m, or the Rayleigh–Van der Pol α (N m s/rad), 0;
    * ``joint_beta`` (nbody, 6): N m s/rad³, the quadratic dissipation β, 0;
    * ``joint_limit`` (nbody, 6): m, where a translation's spring stiffens (inf: linear);
    * ``joint_range`` (nbody, 6, 2): rad, a rotation's range of motion (−inf, inf: none);
    * ``joint_end_range`` (nbody, 6, 2, 3): per rotation and end of its range (min, max) the
      end-of-range barrier [K (N m), w (rad), tau (s)]: beyond the limit by δ the moment
      K (exp(δ/w) − 1) max(0, 1 + tau δ'/w) pushes back (docs/passive.md); default
      [2 N m, 0.1 rad, 0 s] (:attr:`END_RANGE_DEFAULT`);
    * ``joint_muscle`` (nbody, 6, 2, 8): per rotation its two equivalent muscles (positive,
      negative torque), each [F0 (N m), Hill b (rad/s), v_max (rad/s), Wilkie γ (1/s), torque-angle
      shape (0 flat, 1 cosine, 2 Gaussian: :func:`hbe_sym.body.strength.force_length`), optimal angle
      (rad), width, floor]; defaults F0 = 0 (no muscle), b = 2.5, v_max = 10, γ = 25, flat;
    * ``joint_sequence`` (nbody,): the rotation sequence (chart) of each joint, a permutation
      of ``"xyz"``; ``"abc"`` means A = R_a(q_ra) R_b(q_rb) R_c(q_rc) (default ``"xyz"``); the
      coordinates keep their names and order [tx, ty, tz, rx, ry, rz] in every chart;
    * ``joint_sequence_alt`` (nbody,): a second chart per joint (``""``: none) that the joint
      switches to near its first chart's singularity; it shares the first or the last axis of
      ``joint_sequence``, so the two singular sets are disjoint. The active chart is a runtime
      entry of the parameter vector (:meth:`param_vector`), the switch :meth:`switch_charts`;
    * ``joint_region`` (nbody,): "cervical", "thoracic", "lumbar", "pelvis", "arm", "leg" or ""
      (the spinal segment that serves it: reflex latencies grow with the distance);
    * sites: ``site_names`` (nsite,), ``site_body`` (nsite,) int, ``site_pos`` (nsite, 3) m in
      the body frame, ``site_radius`` (nsite,) m (0: a point).

    Coordinate views (``coord_*``, in ``coordinate_names`` order) and the muscle list
    (``muscle_*``, two per free rotation, positive first) are derived from them.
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
    # physiology, per joint and coordinate slot (all six, free or locked, so that locking
    # never re-indexes them); None: the neutral defaults of __post_init__
    joint_stiffness: Any = None
    joint_damping: Any = None
    joint_beta: Any = None
    joint_limit: Any = None
    joint_range: Any = None
    joint_end_range: Any = None
    joint_muscle: Any = None
    joint_region: Any = None
    # per joint its rotation sequence (chart), a permutation of "xyz": A = R_a R_b R_c for "abc"
    joint_sequence: Any = None
    # per joint a second chart it switches to near the first one's singularity ("": none)
    joint_sequence_alt: Any = None
    # named body points (contact spheres, landmarks, belt routing points)
    site_names: Any = ()
    site_body: Any = None
    site_pos: Any = None
    site_radius: Any = None
    # fixed frames (massless bodies without free coordinates merged into their parent body):
    # names, carrying body (-1: the world), placement in the carrying body's frame
    frame_names: Any = ()
    frame_body: Any = None
    frame_pos: Any = None
    frame_rot: Any = None
    # derived, filled in __post_init__
    joint_qadr: np.ndarray = field(init=False)
    joint_nq: np.ndarray = field(init=False)
    coordinate_names: tuple = field(init=False)
    body_children: tuple = field(init=False)
    joint_chart_slot: np.ndarray = field(init=False)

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
        self._fill_physiology(set_)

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

    #: defaults of one equivalent muscle's [F0, b, v_max, gamma, fl_kind, q_opt, fl_width, fl_min] (F0 = 0: no
    #: muscle; fl_kind 0: no torque-angle term)
    MUSCLE_DEFAULT = (0.0, 2.5, 10.0, 25.0, 0.0, 0.0, 0.0, 0.0)
    MUSCLE_FIELDS = ("F0", "b", "v_max", "gamma", "fl_kind", "q_opt", "fl_width", "fl_min")
    #: default end-of-range barrier [K (N m), w (rad), tau (s)] of each end of a rotation's range
    END_RANGE_DEFAULT = (2.0, 0.1, 0.0)

    def _fill_physiology(self, set_):
        nb = self.nbody
        spec = {"joint_stiffness": ((nb, 6), 0.0), "joint_damping": ((nb, 6), 0.0), "joint_beta": ((nb, 6), 0.0),
                "joint_limit": ((nb, 6), np.inf), "joint_range": ((nb, 6, 2), None),
                "joint_end_range": ((nb, 6, 2, 3), None), "joint_muscle": ((nb, 6, 2, len(self.MUSCLE_FIELDS)), None)}
        for k, (shape, default) in spec.items():
            val = getattr(self, k)
            if val is None:
                if k == "joint_range":
                    val = np.empty(shape)
                    val[..., 0], val[..., 1] = -np.inf, np.inf
                elif k == "joint_muscle":
                    val = np.broadcast_to(np.array(self.MUSCLE_DEFAULT), shape)
                elif k == "joint_end_range":
                    val = np.broadcast_to(np.array(self.END_RANGE_DEFAULT), shape)
                else:
                    val = np.full(shape, default)
            arr = np.array(val, dtype=float)
            if arr.shape != shape:
                raise ModelError(f"{k} has shape {arr.shape}, expected {shape}")
            set_(k, _frozen(arr))
        region = ("",) * nb if self.joint_region is None else tuple(self.joint_region)
        if len(region) != nb:
            raise ModelError(f"joint_region has {len(region)} entries for {nb} joints")
        set_("joint_region", region)
        seqs = ("xyz",) * nb if self.joint_sequence is None else tuple(self.joint_sequence)
        if len(seqs) != nb:
            raise ModelError(f"joint_sequence has {len(seqs)} entries for {nb} joints")
        for jn, s in zip(self.joint_names, seqs):
            try:
                check_sequence(s, f"joint {jn!r}: sequence")
            except ValueError as e:
                raise ModelError(str(e)) from None
        set_("joint_sequence", seqs)
        alts = ("",) * nb if self.joint_sequence_alt is None else tuple(a or "" for a in self.joint_sequence_alt)
        if len(alts) != nb:
            raise ModelError(f"joint_sequence_alt has {len(alts)} entries for {nb} joints")
        for jn, s, a in zip(self.joint_names, seqs, alts):
            if not a:
                continue
            try:
                check_sequence(a, f"joint {jn!r}: second chart (sequence_alt)")
            except ValueError as e:
                raise ModelError(str(e)) from None
            # sharing the first (or last) axis makes the two singular sets disjoint:
            # sin²β₁ + sin²β₂ ≤ 1, so one of the charts always has |β| ≤ 45°
            if a == s or not (a[0] == s[0] or a[2] == s[2]):
                raise ModelError(f"joint {jn!r}: second chart {a!r} must differ from {s!r} and share its first "
                                 f"or last axis (e.g. {s[0] + s[2] + s[1]!r} or {s[1] + s[0] + s[2]!r})")
        set_("joint_sequence_alt", alts)
        slots = np.full(nb, -1, int)
        k = 0
        for j, a in enumerate(alts):
            if a:
                slots[j] = k
                k += 1
        set_("joint_chart_slot", _frozen(slots, int))
        names = tuple(self.site_names or ())
        ns = len(names)
        set_("site_names", names)
        for k, shape, default in (("site_body", (ns,), 0), ("site_pos", (ns, 3), 0.0), ("site_radius", (ns,), 0.0)):
            val = getattr(self, k)
            arr = np.array(np.full(shape, default) if val is None else val, dtype=int if k == "site_body" else float)
            if arr.shape != shape:
                raise ModelError(f"{k} has shape {arr.shape}, expected {shape} (one per site)")
            set_(k, _frozen(arr, int if k == "site_body" else float))
        names = tuple(self.frame_names or ())
        nf = len(names)
        set_("frame_names", names)
        for k, shape, dt in (("frame_body", (nf,), int), ("frame_pos", (nf, 3), float), ("frame_rot", (nf, 3, 3), float)):
            val = getattr(self, k)
            arr = np.array(np.zeros(shape) if val is None else val, dtype=dt).reshape(shape)
            set_(k, _frozen(arr, dt))
        clash = [n for n in names if n in self.body_names]
        if clash or len(set(names)) != nf:
            raise ModelError(f"frame name {(clash or [n for n in names if names.count(n) > 1])[0]!r} "
                             "appears twice or is a body's name")
        self._validate_physiology()

    def _validate_physiology(self):
        for k in ("joint_stiffness", "joint_damping", "joint_beta"):
            a = getattr(self, k)
            bad = np.argwhere(~np.isfinite(a) | (a < 0))
            if len(bad):
                j, c = bad[0]
                raise ModelError(f"{k} of {self.joint_names[j]}_{COORD_SUFFIXES[c]} is {a[j, c]}: it must be "
                                 "non-negative and finite")
        bad = np.argwhere(~(self.joint_limit > 0))
        if len(bad):
            j, c = bad[0]
            raise ModelError(f"joint_limit of {self.joint_names[j]}_{COORD_SUFFIXES[c]} is {self.joint_limit[j, c]}: "
                             "it must be positive (inf: a linear spring)")
        lo, hi = self.joint_range[..., 0], self.joint_range[..., 1]
        bad = np.argwhere(np.isnan(lo) | np.isnan(hi) | (lo >= hi))
        if len(bad):
            j, c = bad[0]
            raise ModelError(f"joint_range of {self.joint_names[j]}_{COORD_SUFFIXES[c]} is [{lo[j, c]}, {hi[j, c]}]: "
                             "the minimum must lie below the maximum")
        er = self.joint_end_range
        ok = np.isfinite(er).all(axis=-1) & (er[..., 0] >= 0) & (er[..., 1] > 0) & (er[..., 2] >= 0)
        bad = np.argwhere(~ok)
        if len(bad):
            j, c, d = bad[0]
            raise ModelError(f"joint_end_range of {self.joint_names[j]}_{COORD_SUFFIXES[c]} at its "
                             f"{('min', 'max')[d]} end is {list(er[j, c, d])}: expected [K >= 0 N m, w > 0 rad, "
                             "tau >= 0 s], finite")
        mus = self.joint_muscle
        kind, width, fmin = mus[..., 4], mus[..., 6], mus[..., 7]
        ok = np.isfinite(mus).all(axis=-1) & (mus[..., 0] >= 0) & (mus[..., 1:4] > 0).all(axis=-1) \
            & np.isin(kind, (0.0, 1.0, 2.0)) & ((kind == 0) | ((width > 0) & (fmin > 0) & (fmin < 0.5)))
        bad = np.argwhere(~ok)
        if len(bad):
            j, c, d = bad[0]
            raise ModelError(f"muscle {self.joint_names[j]}_{COORD_SUFFIXES[c]}.{('pos', 'neg')[d]}: "
                             f"{list(self.MUSCLE_FIELDS)} = {list(mus[j, c, d])} needs F0 >= 0, b, v_max, "
                             "gamma > 0, fl_kind 0, 1 or 2 and (fl_kind > 0) fl_width > 0, 0 < fl_min < 0.5")
        if len(set(self.site_names)) != len(self.site_names):
            dup = [n for n in self.site_names if self.site_names.count(n) > 1][0]
            raise ModelError(f"site name {dup!r} appears twice")
        for k, n in enumerate(self.site_names):
            if not (0 <= self.site_body[k] < self.nbody):
                raise ModelError(f"site {n!r}: body index {self.site_body[k]} is not a body of the model")
            if not np.all(np.isfinite(self.site_pos[k])):
                raise ModelError(f"site {n!r}: position {self.site_pos[k]} is not finite")
            if not (np.isfinite(self.site_radius[k]) and self.site_radius[k] >= 0):
                raise ModelError(f"site {n!r}: radius {self.site_radius[k]} must be non-negative and finite")

    # -- physiology in coordinate order ------------------------------------------------------
    @property
    def coord_rotational(self) -> np.ndarray:
        """(nv,) bool: the coordinate is a rotation."""
        return np.array([n[-2] == "r" for n in self.coordinate_names], bool)

    def _coord(self, arr: np.ndarray) -> np.ndarray:
        out = arr[self.joint_dofmask]
        out.setflags(write=False)
        return out

    @property
    def coord_stiffness(self) -> np.ndarray:
        """(nv,) N/m or N m/rad."""
        return self._coord(self.joint_stiffness)

    @property
    def coord_damping(self) -> np.ndarray:
        """(nv,) N s/m, or the rotations' Rayleigh–Van der Pol α (N m s/rad)."""
        return self._coord(self.joint_damping)

    @property
    def coord_beta(self) -> np.ndarray:
        """(nv,) N m s/rad³ (rotations; 0 for translations)."""
        return self._coord(self.joint_beta)

    @property
    def coord_limit(self) -> np.ndarray:
        """(nv,) m, translations' stiffening limits (inf: linear, and for rotations)."""
        return np.where(self.coord_rotational, np.inf, self._coord(self.joint_limit))

    @property
    def coord_range(self) -> np.ndarray:
        """(nv, 2) rad, rotations' ranges of motion (−inf, inf: none, and for translations)."""
        out = self.joint_range[self.joint_dofmask].copy()
        out[~self.coord_rotational] = (-np.inf, np.inf)
        out.setflags(write=False)
        return out

    @property
    def coord_end_range(self) -> np.ndarray:
        """(nv, 2, 3) per coordinate and end (min, max) the end-of-range barrier [K (N m), w (rad),
        tau (s)] (meaningful for rotations with a range)."""
        return self._coord(self.joint_end_range)

    @property
    def muscle_coord(self) -> np.ndarray:
        """(nmuscle,) coordinate index of each equivalent muscle: two per rotation, positive first."""
        return np.repeat(np.flatnonzero(self.coord_rotational), 2)

    @property
    def muscle_sign(self) -> np.ndarray:
        """(nmuscle,) +1 for the muscle that pulls its coordinate positive, −1 for the other."""
        return np.tile([1.0, -1.0], int(self.coord_rotational.sum()))

    @property
    def muscle_names(self) -> tuple:
        """``<coordinate>.pos`` and ``<coordinate>.neg`` per rotation."""
        return tuple(f"{self.coordinate_names[i]}.{d}" for i in np.flatnonzero(self.coord_rotational)
                     for d in ("pos", "neg"))

    @property
    def muscle_params(self) -> np.ndarray:
        """(nmuscle, 8): [F0 (N m), b (rad/s), v_max (rad/s), gamma (1/s), fl_kind, q_opt (rad), fl_width,
        fl_min] per muscle (:attr:`MUSCLE_FIELDS`)."""
        per = self.joint_muscle[self.joint_dofmask]  # (nv, 2, 8)
        return per[self.coord_rotational].reshape(-1, len(self.MUSCLE_FIELDS))

    @property
    def coord_group(self) -> tuple:
        """(nv,) the region of each coordinate's joint (:attr:`joint_region`)."""
        return tuple(self.joint_region[j] for j in range(self.nbody) for f in self.joint_dofmask[j] if f)

    def site_id(self, name: str) -> int:
        try:
            return self.site_names.index(name)
        except ValueError:
            import difflib

            near = difflib.get_close_matches(name, self.site_names, n=3)
            raise KeyError(f"no site named {name!r}" + (f"; did you mean {near}?" if near else "")) from None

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
        bodies, frames, points = cls._merge_frames(bodies)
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
        for n, (body, _, _) in points.items():
            if body == "world":
                raise ModelError(f"point {n!r} is on a frame fixed to the world; put it on a body")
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
            joint_sequence=[b.sequence for b in bodies],
            site_names=list(points), site_body=[index[b] for b, _, _ in points.values()],
            site_pos=np.reshape([p for _, p, _ in points.values()], (-1, 3)),
            site_radius=[r for _, _, r in points.values()],
            frame_names=list(frames), frame_body=[index.get(b, -1) for b, _, _ in frames.values()],
            frame_pos=np.reshape([p for _, p, _ in frames.values()], (-1, 3)),
            frame_rot=np.reshape([r for _, _, r in frames.values()], (-1, 3, 3)),
        )

    @staticmethod
    def _merge_frames(bodies: list) -> tuple:
        """Merge every massless body without free coordinates (a fixed frame) into its parent.

        A child of a frame F (placement (R_F, p_F) in F's parent) at (R_c, p_c) in F is placed at
        (R_F R_c, p_F + R_F p_c) in F's parent; F's points x map to p_F + R_F x. Returns the kept
        bodies (with their points removed), the frames name -> (carrying body or "world", p, R) and
        the points name -> (body, (3,) position in its frame).
        """
        eye = np.eye(3)
        place = {}   # frame name -> (carrying body, p, R) in the carrying body's frame
        kept, points = [], {}
        for b in bodies:
            free = COORD_SUFFIXES if (isinstance(b.free, str) and b.free == "all") else tuple(b.free)
            mass = float(b.mass)
            if not np.isfinite(mass) or mass < 0:
                raise ModelError(f"body {b.name!r}: mass {b.mass} kg must be positive and finite")
            jr = eye if b.joint_rot is None else np.asarray(b.joint_rot, float)
            jp = np.asarray(b.joint_pos, float)
            if b.parent in place:
                carrier, pp, pr = place[b.parent]
                parent, jp, jr = carrier, pp + pr @ jp, pr @ jr
            else:
                parent = b.parent
            if mass == 0.0:
                if free:
                    raise ModelError(f"body {b.name!r}: massless with free coordinates {list(free)}; its dynamics "
                                     "is not well posed (give it a mass and inertia, or no free coordinates to "
                                     "make it a fixed frame merged into its parent)")
                if b.name in place or any(k.name == b.name for k in kept):
                    raise ModelError(f"body name {b.name!r} appears twice")
                place[b.name] = (parent, jp, jr)
                for n, x in (b.points or {}).items():
                    if str(n) in points:
                        raise ModelError(f"point name {n!r} appears twice (on {points[str(n)][0]!r} and the frame "
                                         f"{b.name!r})")
                    x, r = _point_spec(x)
                    points[str(n)] = (parent, jp + jr @ x, r)
                continue
            kept.append(dataclasses.replace(b, parent=parent, joint_pos=jp, joint_rot=jr, points=None))
            for n, x in (b.points or {}).items():
                if str(n) in points:
                    raise ModelError(f"point name {n!r} appears twice (bodies {points[str(n)][0]!r} and {b.name!r})")
                x, r = _point_spec(x)
                points[str(n)] = (b.name, x, r)
        if not kept:
            raise ModelError("the tree has no body with mass (only fixed massless frames)")
        return kept, place, points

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

    def chained(self, joints: Sequence[str], free=("rx", "ry", "rz"), name: str | None = None) -> "Model":
        """A fixed-base sub-model of only the bodies carried by ``joints`` (a connected chain or tree).

        Parameters
        ----------
        joints : joint (or body) names; the first one's parent is welded to the world at its
            placement in the model's zero pose, so gravity keeps its direction. Each other joint's
            parent body must be in the chain.
        free : free coordinates for every joint (a tuple of suffixes), per joint (a mapping
            joint -> suffixes, or a sequence of tuples in ``joints`` order), or None (keep the
            model's). Coordinates locked in the model stay locked (a sub-model only locks).

        Returns
        -------
        Model with the chain's bodies, masses, COMs, inertias and joint placements from the model.
        """
        model = self
        if isinstance(joints, str):
            joints = [j.strip() for j in joints.split(",") if j.strip()]
        if not joints:
            raise ModelError("chain needs at least one joint")
        idx = []
        for jn in joints:
            if jn in model.joint_names:
                idx.append(model.joint_names.index(jn))
            elif jn in model.body_names:
                idx.append(model.body_names.index(jn))
            else:
                raise ModelError(f"model {model.name!r} has no joint or body named {jn!r}")
        if len(set(idx)) != len(idx):
            raise ModelError(f"chain names a joint twice: {list(joints)}")
        idx_sorted = sorted(idx)  # topological order of the model
        root = idx_sorted[0]
        chosen = set(idx)
        for i in idx_sorted[1:]:
            par = int(model.body_parent[i])
            if par not in chosen:
                raise ModelError(
                    f"joint {model.joint_names[i]!r}: its parent body {model.body_names[par] if par >= 0 else 'world'!r} "
                    "is not in the chain; list the joints in between too (a chain is a connected piece)")
        # per-joint free coordinates
        if free is None:
            per = {i: tuple(s for s, f in zip(COORD_SUFFIXES, model.joint_dofmask[i]) if f) for i in idx}
        elif isinstance(free, Mapping):
            per = {}
            for i in idx:
                jn = model.joint_names[i]
                fr = free.get(jn, free.get(model.body_names[i]))
                per[i] = tuple(s for s, f in zip(COORD_SUFFIXES, model.joint_dofmask[i]) if f) if fr is None else tuple(fr)
        elif isinstance(free, str) or all(isinstance(f, str) for f in free):
            fr = tuple(f.strip() for f in free.split(",")) if isinstance(free, str) else tuple(free)
            per = {i: fr for i in idx}
        else:
            free = list(free)
            if len(free) != len(joints):
                raise ModelError(f"free has {len(free)} entries for {len(joints)} joints")
            per = {i: tuple(f) for i, f in zip(idx, free)}
        for i, fr in per.items():
            bad = [f for f in fr if f not in COORD_SUFFIXES]
            if bad:
                raise ModelError(f"joint {model.joint_names[i]!r}: unknown coordinates {bad}")
        # the first joint's frame in the world at the model's zero pose
        par = int(model.body_parent[root])
        if par >= 0:
            Rp, pp = model.zero_pose()[par]
            root_rot = Rp @ model.joint_rot[root]
            root_pos = pp + Rp @ model.joint_pos[root]
        else:
            root_rot, root_pos = model.joint_rot[root], model.joint_pos[root]
        mask = [[s in per[i] and bool(model.joint_dofmask[i][c]) for c, s in enumerate(COORD_SUFFIXES)]
                for i in idx_sorted]
        keep = [root_pos if i == root else model.joint_pos[i] for i in idx_sorted]
        keep_rot = [root_rot if i == root else model.joint_rot[i] for i in idx_sorted]
        return model._select(idx_sorted, name or f"{model.name}_chain_" + "_".join(model.joint_names[i] for i in idx_sorted),
                             mask, keep, keep_rot)

    def _select(self, idx: Sequence[int], name: str, mask, joint_pos, joint_rot) -> "Model":
        """The bodies ``idx`` (topological order, the first one the new root) as a new model."""
        new_index = {i: k for k, i in enumerate(idx)}
        root = idx[0]
        sites = [k for k, b in enumerate(self.site_body) if int(b) in new_index]
        frames = [k for k, b in enumerate(self.frame_body) if int(b) in new_index]
        pick = lambda a: [a[i] for i in idx]  # noqa: E731
        return Model(
            name=name, body_names=pick(self.body_names),
            body_parent=[-1 if i == root else new_index[int(self.body_parent[i])] for i in idx],
            joint_names=pick(self.joint_names), joint_dofmask=mask, body_mass=pick(self.body_mass),
            body_com=pick(self.body_com), body_inertia=pick(self.body_inertia), joint_pos=joint_pos,
            joint_rot=joint_rot, gravity=self.gravity, subject=self.subject,
            joint_stiffness=pick(self.joint_stiffness), joint_damping=pick(self.joint_damping),
            joint_beta=pick(self.joint_beta), joint_limit=pick(self.joint_limit), joint_range=pick(self.joint_range),
            joint_end_range=pick(self.joint_end_range), joint_muscle=pick(self.joint_muscle), joint_region=pick(self.joint_region),
            joint_sequence=pick(self.joint_sequence), joint_sequence_alt=pick(self.joint_sequence_alt),
            site_names=[self.site_names[k] for k in sites], site_body=[new_index[int(self.site_body[k])] for k in sites],
            site_pos=np.reshape([self.site_pos[k] for k in sites], (-1, 3)),
            site_radius=[self.site_radius[k] for k in sites],
            frame_names=[self.frame_names[k] for k in frames], frame_body=[new_index[int(self.frame_body[k])] for k in frames],
            frame_pos=np.reshape([self.frame_pos[k] for k in frames], (-1, 3)),
            frame_rot=np.reshape([self.frame_rot[k] for k in frames], (-1, 3, 3)))

    def zero_pose(self) -> list:
        """World placement (R (3, 3), p (3,)) of every body frame at q = 0 (numpy)."""
        out = []
        for i in range(self.nbody):
            par = int(self.body_parent[i])
            Rp, pp = (np.eye(3), np.zeros(3)) if par < 0 else out[par]
            out.append((Rp @ self.joint_rot[i], pp + Rp @ self.joint_pos[i]))
        return out

    # -- topology and parameters ------------------------------------------------------------
    @property
    def joint_rotated(self) -> np.ndarray:
        """Per joint, whether its frame is rotated in the parent (``joint_rot`` is not exactly I).

        Part of the topology: an unrotated joint frame is a structural identity that the
        generated code does not multiply by.
        """
        return np.array([not np.array_equal(r, np.eye(3)) for r in self.joint_rot])

    def topology(self) -> dict:
        """What determines the generated code: names, parents, free coordinates, rotated frames,
        rotation sequences."""
        return {
            "bodies": list(self.body_names),
            "parents": [int(p) for p in self.body_parent],
            "joints": list(self.joint_names),
            "dofmask": ["".join("1" if f else "0" for f in row) for row in self.joint_dofmask],
            "rotated": [int(r) for r in self.joint_rotated],
            "sequences": list(self.joint_sequence),
            "sequences_alt": list(self.joint_sequence_alt),
        }

    def topology_key(self) -> str:
        """Hex digest of :meth:`topology` (the parameters are not part of it)."""
        blob = json.dumps(self.topology(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()

    #: one body's block in :meth:`param_vector`: (name, width) in order; the first moment h and
    #: the inertia about the origin with the mass are its ten linear (inertial) parameters
    BODY_FIELDS = (("mass", 1), ("com", 3), ("inertia_com", 6), ("h", 3), ("inertia_origin", 6))
    #: length of one body's block in :meth:`param_vector`
    BODY_NP = 19
    #: length of one joint's block in :meth:`param_vector`
    JOINT_NP = 12

    @property
    def nchart(self) -> int:
        """Number of joints with a second chart (one selector each at the end of the parameters)."""
        return int((self.joint_chart_slot >= 0).sum())

    @property
    def nparam(self) -> int:
        return self.nbody * (self.BODY_NP + self.JOINT_NP) + 3 + self.nchart

    def param_vector(self, charts=None) -> np.ndarray:
        """The runtime parameter vector of the compiled functions.

        Layout, body ``i`` at ``19 i``: mass, com (3), inertia about the com (xx, yy, zz, xy,
        xz, yz), then two derived blocks so that no call recomputes them: the first moment
        h = m c (3) and the inertia about the body origin I_O = I_c + m (|c|² 1 − c cᵀ) (6, same
        order). Joint ``i`` at ``19 nbody + 12 i``: pos (3), rot (row-major 9). Then gravity (3).
        Then one chart selector per joint with a second chart (0: ``joint_sequence``, 1:
        ``joint_sequence_alt``), from ``charts`` ((nbody,) 0/1, or a mapping joint -> 0/1; None:
        every joint in its first chart).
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
        out[nb * 31: nb * 31 + 3] = self.gravity
        out[nb * 31 + 3:] = self.chart_selectors(charts)
        return out

    # -- switching charts ----------------------------------------------------------------------
    def _charts(self, charts) -> np.ndarray:
        sel = np.zeros(self.nbody, int)
        if charts is None:
            return sel
        if isinstance(charts, Mapping):
            for jn, c in charts.items():
                sel[self.joint_names.index(jn) if jn in self.joint_names else self.body_id(jn)] = int(c)
        else:
            sel[:] = np.asarray(charts, int)
        bad = [self.joint_names[j] for j in np.flatnonzero(sel) if self.joint_chart_slot[j] < 0 or sel[j] != 1]
        if bad:
            raise ModelError(f"charts: joints {bad} have no second chart (or a selector other than 0/1)")
        return sel

    def chart_selectors(self, charts=None) -> np.ndarray:
        """(nchart,) the selector entries of the parameter vector for ``charts``."""
        sel = self._charts(charts)
        return np.array([float(sel[j]) for j in np.flatnonzero(self.joint_chart_slot >= 0)])

    def active_sequences(self, charts=None) -> tuple:
        """The rotation sequence each joint uses under ``charts``."""
        sel = self._charts(charts)
        return tuple(self.joint_sequence_alt[j] if sel[j] else self.joint_sequence[j] for j in range(self.nbody))

    def with_active_charts(self, charts=None) -> "Model":
        """A single-chart Model: every joint in its active chart (for exports and oracles)."""
        return self.replace(joint_sequence=self.active_sequences(charts), joint_sequence_alt=None)

    def switch_charts(self, q, v, charts=None, limit: float = np.radians(60.0)) -> tuple:
        """Move every switching joint whose middle angle passed ``limit`` to its other chart.

        The joint's rotation and its child-frame angular velocity are carried across exactly
        (to rounding): angles' = chart'⁻¹(A(angles)), rates' = E'⁻¹ E rates. In the other chart
        the middle angle is then at most 90° − ``limit`` (the charts share an axis), so the
        switch has a built-in hysteresis and never chatters.

        Returns
        -------
        (q, v, charts, switched) : new arrays (nbody,) charts, and the names of the joints that
        switched.
        """
        sel = self._charts(charts).copy()
        q, v = np.array(q, float), np.array(v, float)
        switched = []
        for j in np.flatnonzero(self.joint_chart_slot >= 0):
            mask = self.joint_dofmask[j]
            if not mask[3:].all():
                continue  # a partly locked joint stays in its first chart
            o = int(self.joint_qadr[j]) + int(mask[:3].sum())
            seq, other = ((self.joint_sequence_alt[j], self.joint_sequence[j]) if sel[j] else
                          (self.joint_sequence[j], self.joint_sequence_alt[j]))
            ang = q[o: o + 3]
            if abs(middle_angle(seq, ang)) <= limit:
                continue
            q[o: o + 3], v[o: o + 3] = convert_chart(ang, v[o: o + 3], seq, other, near=ang)
            sel[j] = 1 - sel[j]
            switched.append(self.joint_names[j])
        return q, v, sel, switched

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
