"""What the body touches: the ground, moving frames (a seat, a vehicle), contact planes and
patches, belts.

Everything here is data: the compiled simulator (``templates/sim/contact.c.j2``) evaluates the
forces every step. Points are named body points (``(body, position in the body frame[, radius])``);
the default subject provides contact spheres on every body (``model.contact_sites``), the foot
points among them (heel, first and fifth metatarsal heads, toe tip).

Contact law (Hunt & Crossley 1975, "Coefficient of restitution interpreted as damping in
vibroimpact"): a sphere of radius r whose centre lies at signed distance s from the plane
penetrates it by d = r - s; with d' its rate the normal force is ``k d^e (1 + c d')`` (never
pulling), along the normal through the centre. Friction is Coulomb's ``μ F_n``, regularised as
``−μ F_n v_t / sqrt(|v_t|² + ε²)`` with v_t the slip of the body point at the contact point
(the point of the plane under the centre): it acts there, so a sphere that slides also feels
the moment ``(−s n) × F_t`` and a sphere that rolls does not slip. A plane may be bounded: a
rectangular patch (half extents along two in-plane axes) of finite depth touches only the
points over it and less deep than its depth (a backrest does not catch the heels).

Belts are tension-only paths: anchors on frames and body points in between (frictionless via
points), one tension ``T = k (L − L0 − slack) + c L'`` along the whole length L, and each via
point gets ``T (u_prev + u_next)``, u the unit vectors toward its neighbours.
"""

from __future__ import annotations

import importlib.resources
import math
from dataclasses import dataclass, field, fields
from typing import Any, Sequence

import numpy as np

from ..codegen import layout as L

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Ground", "MovingFrame", "ContactPlane", "Belt", "Anchor", "Environment", "EnvironmentError",
           "settled_on_ground", "contact_sites", "FOOT_POINTS", "Seat", "SEATS", "HARNESSES", "seated_pose",
           "seated_environment", "PROVISIONAL_SEATED_POSE"]

#: the foot contact points of the default subject (per side), the support of a standing body
FOOT_POINTS = ("heel", "mt1", "mt5", "toe_tip")
#: samples kept of a moving frame's motion in :meth:`Environment.describe`
DESCRIBE_KNOTS = 400
#: a contact pressed past its bottom depth answers this many times its stiffness beyond it (the
#: cushion's rigid shell, the tissue's bone; templates/sim/contact.c.j2: cushion_spring)
BOTTOM_STIFFNESS = 20.0
#: a patch of finite depth D is a cushion of BOTTOM_AT * D on a rigid shell
BOTTOM_AT = 0.75
#: the ground's bottom depth (m): the soft tissue over the bone of the heel, the metatarsal heads,
#: the knees, elbows and the skull (see :func:`Ground`)
GROUND_BOTTOM = 0.008


class EnvironmentError(ValueError):
    """An impossible environment: unknown point or frame, negative stiffness, bad table."""


def contact_sites(model) -> dict:
    """The model's contact spheres: ``<name>`` -> (body name, (3,) centre in the body frame, radius)
    for every site ``contact.<name>`` (radius 0: a point, e.g. the foot soles'); every one of
    them meets the planes of ``Environment(points=None)``."""
    return {n[len("contact."):]: (model.body_names[b], np.array(p, float), float(r))
            for n, b, p, r in zip(model.site_names, model.site_body, model.site_pos, model.site_radius)
            if n.startswith("contact.")}


def _positive(name, value, allow_zero=True):
    v = float(value)
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise EnvironmentError(f"{name} must be {'non-negative' if allow_zero else 'positive'} and finite, got {value!r}")
    return v


@dataclass
class ContactPlane:
    """A one-sided compliant plane, or a bounded rectangular patch of it: points may not cross
    it against its normal.

    Attributes
    ----------
    frame : None (the world) or the name of a :class:`MovingFrame`.
    origin, normal : (3,) a point of the plane (the patch's centre) and its normal (pointing out
        of the solid), world axes, relative to the frame's position.
    points : names of the body points that touch it (None: every point of the environment).
    stiffness : N/m^exponent.  exponent : Hertz-like exponent (1.5 for a sphere on a plane).
    damping : s/m, Hunt-Crossley c.  friction : Coulomb μ.  v_eps : m/s, friction regularisation.
    extent : None (unbounded) or the patch's half extents (a, b), m, along ``axis`` and along
        normal × axis.
    axis : (3,) an in-plane direction of the patch (default: the projection of world x, or y).
    depth : None (unbounded) or m: a cushion of 3/4 of the depth on a rigid shell: pressed past the
        cushion the contact bottoms out (20 times the stiffness); points deeper than ``depth``
        behind the surface are not in contact (a point passing under the patch's edge is not caught).
    bottom : None or m: the penetration past which the contact bottoms out, whatever the depth:
        the soft tissue over bone on a hard floor (:func:`Ground`). None: 3/4 of a finite
        ``depth``, or never.
    bottom_stiffness : how many times the stiffness the contact answers with beyond the bottom
        depth (20: a cushion's rigid shell).
    """

    name: str = "plane"
    frame: str | None = None
    origin: Sequence[float] = (0.0, 0.0, 0.0)
    normal: Sequence[float] = (0.0, 0.0, 1.0)
    points: Sequence[str] | None = None
    stiffness: float = 5.8e5
    exponent: float = 1.5
    damping: float = 2.0
    friction: float = 0.8
    v_eps: float = 0.01
    extent: Sequence[float] | None = None
    axis: Sequence[float] | None = None
    depth: float | None = None
    bottom: float | None = None
    bottom_stiffness: float = BOTTOM_STIFFNESS

    def bottom_depth(self) -> float:
        """The penetration (m) past which the contact bottoms out (0: never)."""
        if self.bottom is not None:
            return _positive(f"plane {self.name!r} bottom", self.bottom, False)
        return 0.0 if self.depth is None else BOTTOM_AT * _positive(f"plane {self.name!r} depth", self.depth, False)

    def spring(self, d) -> np.ndarray:
        """The elastic normal force (N) at penetration ``d`` (m, array): k d^e, and past the bottom
        depth h, k (h^e + K_b (d - h)^e), K_b = ``bottom_stiffness`` (templates/sim/contact.c.j2:
        cushion_spring). Depth and patch extents (whether a point is in contact at all) are not
        applied here."""
        d = np.clip(np.asarray(d, float), 0.0, None)
        h, k, e = self.bottom_depth(), float(self.stiffness), float(self.exponent)
        if h <= 0.0:
            return k * d ** e
        return k * (np.minimum(d, h) ** e + self._kb() * np.clip(d - h, 0.0, None) ** e)

    def _kb(self) -> float:
        return _positive(f"plane {self.name!r} bottom_stiffness", self.bottom_stiffness, False)

    def spring_energy(self, d) -> np.ndarray:
        """The elastic energy (J) stored at penetration ``d`` (m): the integral of :meth:`spring`."""
        d = np.clip(np.asarray(d, float), 0.0, None)
        h, k, e = self.bottom_depth(), float(self.stiffness), float(self.exponent)
        if h <= 0.0:
            return k * d ** (e + 1) / (e + 1)
        past = np.clip(d - h, 0.0, None)
        return k * (np.minimum(d, h) ** (e + 1) / (e + 1) + h ** e * past
                    + self._kb() * past ** (e + 1) / (e + 1))

    def geometry(self) -> tuple:
        """(origin, unit normal, unit in-plane axis u, half extents (a, b) (0: unbounded), depth (0:
        unbounded)), checked."""
        n = np.asarray(self.normal, float)
        if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
            raise EnvironmentError(f"plane {self.name!r}: normal must be a non-zero 3-vector, got {self.normal!r}")
        n = n / np.linalg.norm(n)
        o = np.asarray(self.origin, float)
        if o.shape != (3,) or not np.all(np.isfinite(o)):
            raise EnvironmentError(f"plane {self.name!r}: origin must be 3 finite numbers, got {self.origin!r}")
        if self.axis is None:
            u = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        else:
            u = np.asarray(self.axis, float)
            if u.shape != (3,) or not np.all(np.isfinite(u)):
                raise EnvironmentError(f"plane {self.name!r}: axis must be 3 finite numbers, got {self.axis!r}")
        u = u - (u @ n) * n
        if np.linalg.norm(u) < 1e-9:
            raise EnvironmentError(f"plane {self.name!r}: axis {self.axis!r} is parallel to the normal")
        u = u / np.linalg.norm(u)
        if self.extent is None:
            ext = (0.0, 0.0)
        else:
            ext = tuple(np.asarray(self.extent, float).ravel())
            if len(ext) != 2 or not all(np.isfinite(e) and e > 0 for e in ext):
                raise EnvironmentError(f"plane {self.name!r}: extent must be two positive half sizes (m), "
                                       f"got {self.extent!r}")
        depth = 0.0 if self.depth is None else _positive(f"plane {self.name!r} depth", self.depth, False)
        return o, n, u, ext, depth


def Ground(height: float = 0.0, **kw) -> ContactPlane:
    """The floor: a world-fixed plane z = height with normal +z.

    Defaults calibrated so that the default subject standing on 8 foot points sinks about
    3 mm: k δ^1.5 = m g / 8 gives k ≈ 5.8e5 N/m^1.5. The body's spheres stand for bone under
    soft tissue: pressed more than :data:`GROUND_BOTTOM` (8 mm) into a hard floor, the tissue
    bottoms out on the bone and the contact is 20 times stiffer (the heel pad, about 17 mm
    thick unloaded, compresses 9-11 mm at a running heel strike, De Clercq, Aerts & Kunnen
    1994, J Biomech 27:1213; the plantar pad under the metatarsal heads is about 1 cm thick;
    both recalled). Quiet standing (3 mm on each of 8 foot points) stays below it; one sphere
    carrying the body's weight sinks 9 mm instead of 12 mm.
    """
    kw.setdefault("bottom", GROUND_BOTTOM)
    return ContactPlane(name=kw.pop("name", "ground"), frame=None, origin=(0.0, 0.0, float(height)),
                        normal=(0.0, 0.0, 1.0), **kw)


@dataclass
class MovingFrame:
    """A rigid frame translating with a prescribed motion (a seat, a vehicle); no rotation.

    Give either ``acceleration`` (T, 3) on the time grid ``t`` with initial ``velocity0`` and
    ``position0`` (integrated by the trapezoidal rule), or ``position`` and ``velocity`` (T, 3).
    """

    name: str
    t: Sequence[float]
    acceleration: Sequence | None = None
    position: Sequence | None = None
    velocity: Sequence | None = None
    position0: Sequence[float] = (0.0, 0.0, 0.0)
    velocity0: Sequence[float] = (0.0, 0.0, 0.0)

    @classmethod
    def pulse(cls, name: str, peak: float, duration: float, direction=(0.0, 0.0, 1.0), shape: str = "half-sine",
              total: float | None = None, velocity0=(0.0, 0.0, 0.0), samples: int = 2001,
              start: float = 0.0) -> "MovingFrame":
        """An acceleration pulse of ``peak`` m/s² for ``duration`` s along ``direction``, from
        ``start`` s on (the frame moves at ``velocity0`` before it).

        ``shape`` is ``"half-sine"`` or ``"rect"``; after the pulse the acceleration is zero. The
        table covers ``[0, start + max(total, duration)]``; past its end the frame moves on at
        its last velocity.
        """
        for nm, val in (("peak", peak), ("start", start)):
            if not np.isfinite(val):
                raise EnvironmentError(f"pulse {nm} must be finite, got {val!r}")
        if not (np.isfinite(duration) and duration > 0):
            raise EnvironmentError(f"pulse duration must be positive, got {duration!r}")
        if start < 0:
            raise EnvironmentError(f"pulse start must be >= 0 s, got {start!r}")
        total = max(total or duration, duration)
        d = np.asarray(direction, float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
            raise EnvironmentError(f"pulse direction must be a non-zero 3-vector, got {direction!r}")
        d = d / np.linalg.norm(d)
        # the grid has the pulse's start and end on it (a rectangle's edges are exact)
        t = np.union1d(np.linspace(0.0, start + total, samples), [start, start + duration])
        tau = (t - start) / duration
        inside = (tau >= 0) & (tau <= 1)
        if shape == "half-sine":
            amp = np.where(inside, peak * np.sin(np.pi * np.clip(tau, 0, 1)), 0.0)
        elif shape == "rect":
            # (the edges ramp over one grid interval)
            amp = np.where(inside, peak, 0.0)
        else:
            raise EnvironmentError(f"pulse shape {shape!r}: use 'half-sine' or 'rect'")
        return cls(name=name, t=t, acceleration=amp[:, None] * d, velocity0=velocity0)

    def tables(self) -> tuple:
        """(t (T,), position (T, 3), velocity (T, 3))."""
        t = np.asarray(self.t, float)
        if t.ndim != 1 or len(t) < 1 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise EnvironmentError(f"frame {self.name!r}: t must be a finite increasing 1-D grid")
        if self.acceleration is not None:
            a = np.asarray(self.acceleration, float).reshape(len(t), 3)
            dt = np.diff(t)[:, None]
            vel = np.vstack([np.zeros(3), np.cumsum(0.5 * (a[1:] + a[:-1]) * dt, axis=0)]) + np.asarray(self.velocity0)
            pos = np.vstack([np.zeros(3), np.cumsum(0.5 * (vel[1:] + vel[:-1]) * dt, axis=0)]) + np.asarray(self.position0)
        elif self.position is not None and self.velocity is not None:
            pos = np.asarray(self.position, float).reshape(len(t), 3)
            vel = np.asarray(self.velocity, float).reshape(len(t), 3)
        else:
            raise EnvironmentError(f"frame {self.name!r}: give acceleration, or position and velocity")
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
            raise EnvironmentError(f"frame {self.name!r}: non-finite motion table")
        return t, pos, vel


@dataclass
class Anchor:
    """A fixed point of a belt's path: ``position`` (m, world axes) relative to ``frame`` (None:
    the world; else the name of a :class:`MovingFrame`)."""

    position: Sequence[float]
    frame: str | None = None


@dataclass
class Belt:
    """A tension-only strap: a path from node to node, each node an :class:`Anchor` or the name
    of a body point (a frictionless via point the webbing slides over).

    Give ``path`` (at least two nodes, one of them a body point), or the older single span
    ``point`` to ``anchor`` on ``frame``. One tension acts along the whole path,
    ``T = k (L − L0 − slack) + c L'`` when positive, with L the path's length.

    Attributes
    ----------
    rest_length : m, L0; None: from the path's length at the start of the run, less what
        ``pretension`` stretches (so the belt starts at that tension).
    pretension : N, the tension at the start of the run (with ``rest_length`` None).
    slack : m, added to L0 (a loose belt).
    stiffness : N/m, k of the whole belt; or ``strain_stiffness`` EA (N per unit strain, the
        webbing's property), then k = EA / L0.
    damping : N s/m, c.
    """

    point: str | None = None
    anchor: Sequence[float] | None = None
    frame: str | None = None
    path: Sequence | None = None
    rest_length: float | None = None
    pretension: float = 0.0
    slack: float = 0.0
    stiffness: float | None = None
    strain_stiffness: float | None = None
    damping: float = 200.0
    name: str = "belt"

    def nodes(self) -> list:
        """The path as a list of :class:`Anchor` and point names."""
        if self.path is not None:
            if self.point is not None or self.anchor is not None:
                raise EnvironmentError(f"belt {self.name!r}: give path, or point and anchor, not both")
            nodes = list(self.path)
            bad = [n for n in nodes if not isinstance(n, (Anchor, str))]
            if bad:
                raise EnvironmentError(f"belt {self.name!r}: a path node is an Anchor or a point name, got {bad[0]!r}")
        elif self.point is not None and self.anchor is not None:
            nodes = [self.point, Anchor(self.anchor, self.frame)]
        else:
            raise EnvironmentError(f"belt {self.name!r}: give a path, or a point and an anchor")
        if len(nodes) < 2 or not any(isinstance(n, str) for n in nodes):
            raise EnvironmentError(f"belt {self.name!r}: a path needs at least two nodes, one of them a body "
                                   f"point, got {self.path!r}")
        if len(nodes) > L.BELT_MAX_NODES:
            raise EnvironmentError(f"belt {self.name!r}: at most {L.BELT_MAX_NODES} nodes, got {len(nodes)}")
        return nodes


@dataclass
class Environment:
    """Ground, frames, planes and belts, and the named body points they act on.

    Attributes
    ----------
    points : name -> (body name, (3,) position in the body frame[, radius]). ``None``: every
        contact site of the model (``contact.<name>``, named ``<name>``: the subject's spheres on
        every body); ``"feet"``: only the foot points (``<side>.heel|mt1|mt5|toe_tip``).
        Belt via points (sites ``belt.<name>``) are added when a belt uses them.
    planes : contact planes and patches (the ground is one).  frames : moving frames.
    belts : straps.  seat : what :meth:`seated` fitted (the occupant's placement), or None.
    """

    planes: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    belts: list = field(default_factory=list)
    points: dict | str | None = None
    seat: Any = None

    @classmethod
    def standing(cls, **ground_kw) -> "Environment":
        """A compliant ground under the subject's foot points."""
        return cls(planes=[Ground(**ground_kw)], points="feet")

    @classmethod
    def lying(cls, **ground_kw) -> "Environment":
        """A compliant ground under every contact sphere of the subject (a body that falls, lies,
        kneels or crawls)."""
        return cls(planes=[Ground(**ground_kw)])

    @classmethod
    def none(cls) -> "Environment":
        """Gravity only: no contacts."""
        return cls(points={})

    @classmethod
    def seated(cls, model, seat: Any = "car", harness: str | None = "3-point", frame: "MovingFrame | None" = None,
               q=None, armrests: bool = False) -> "Environment":
        """A seat on a moving frame, fitted to ``model``'s subject sitting in pose ``q``: seat pan,
        backrest, headrest and foot plate as cushioned patches, and a harness (``"lap"``,
        ``"3-point"`` (car), ``"5-point"`` (ejection seat) or None) of webbing belts over the
        body. The data and its sources: hbe_sym/data/seats.toml, webbing.toml, docs/seating.md.

        Parameters
        ----------
        model : CompiledModel with a subject.  seat : ``"car"``, ``"ejection"`` or a
            :class:`Seat`.  frame : the seat's motion (default: at rest;
            e.g. :meth:`MovingFrame.pulse`); its name becomes the seat's frame.
        q : the seated pose (default :func:`seated_pose`).
        armrests : add the seat's elbow rests (``armrest_*`` in seats.toml; the ejection seat has
            them) under the forearms; a seat without them is a ``ValueError``.
        """
        return seated_environment(model, seat=seat, harness=harness, frame=frame, q=q, armrests=armrests)

    def _model_points(self, model, prefix: str, names=None) -> dict:
        out = {}
        for n, b, p, r in zip(model.site_names, model.site_body, model.site_pos, model.site_radius):
            if n.startswith(prefix) and (names is None or n[len(prefix):] in names):
                out[n[len(prefix):]] = (model.body_names[b], p, r)
        return out

    def resolve_points(self, model) -> dict:
        """name -> (body index, (3,) position in the body frame, radius) of every point.

        ``points`` None takes the model's contact sites (``contact.<name>``, named ``<name>``),
        ``"feet"`` its foot points; a given mapping takes ``(body, position)`` (a point) or
        ``(body, position, radius)`` (a sphere, radius > 0) per name. Body points that a belt
        names and that are not among them are taken from the model's sites (``belt.<name>`` or
        ``contact.<name>``).
        """
        pts = self.points
        if pts is None:
            pts = self._model_points(model, "contact.")
        elif isinstance(pts, str):
            if pts != "feet":
                raise EnvironmentError(f"points {pts!r}: give None, 'feet' or a mapping")
            pts = self._model_points(model, "contact.", {f"{s}.{p}" for s in ("l", "r") for p in FOOT_POINTS})
        pts = dict(pts)
        sites = None
        for b in self.belts:
            for nd in b.nodes():
                if isinstance(nd, str) and nd not in pts:
                    sites = sites or {**self._model_points(model, "contact."), **self._model_points(model, "belt.")}
                    if nd not in sites:
                        raise EnvironmentError(f"belt {b.name!r}: unknown point {nd!r}; give it in points or as a "
                                               f"model site belt.{nd} (sites: {sorted(sites)[:8]} ...)")
                    pts[nd] = sites[nd]
        out = {}
        for name, spec in pts.items():
            if not isinstance(spec, (tuple, list)) or len(spec) not in (2, 3):
                raise EnvironmentError(f"point {name!r}: give (body, position) or (body, position, radius), "
                                       f"got {spec!r}")
            body, pos = spec[0], spec[1]
            if body not in model.body_names:
                raise EnvironmentError(f"point {name!r}: no body {body!r} in the model (bodies: "
                                       f"{list(model.body_names[:6])} ...)")
            p = np.asarray(pos, float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise EnvironmentError(f"point {name!r}: position must be 3 finite numbers, got {pos!r}")
            radius = 0.0
            if len(spec) == 3:
                radius = float(spec[2])
                from_model = self.points is None or isinstance(self.points, str) or name not in self.points
                # a site's 0 marks a point; a radius given here must be a real sphere's
                if not np.isfinite(radius) or radius < 0 or (radius == 0 and not from_model):
                    raise EnvironmentError(f"point {name!r}: contact radius {spec[2]!r} must be positive and "
                                           "finite (give (body, position) for a point)")
            out[name] = (model.body_names.index(body), p, radius)
        return out

    def pack(self, model, q0, body_state) -> dict:
        """The flat tables of the compiled simulator (see hbe_sym/codegen/layout.py)."""
        points = self.resolve_points(model)
        names = list(points)
        index = {n: k for k, n in enumerate(names)}
        frames = {f.name: k for k, f in enumerate(self.frames)}
        if len(frames) != len(self.frames):
            raise EnvironmentError("frame names must be unique")

        def frame_id(f):
            if f is None:
                return -1
            if f not in frames:
                raise EnvironmentError(f"unknown frame {f!r}; frames are {sorted(frames)}")
            return frames[f]

        pos = np.array([p for _, p, _ in points.values()], float).reshape(-1, 3)
        pts = L.PT.pack(len(names), body=[b for b, _, _ in points.values()], rx=pos[:, 0], ry=pos[:, 1], rz=pos[:, 2],
                        radius=[r for _, _, r in points.values()])
        planes, pairs = [], []
        for k, pl in enumerate(self.planes):
            o, n, u, (ha, hb), depth = pl.geometry()
            planes.append(L.PLANE.pack(1, frame=frame_id(pl.frame), ox=o[0], oy=o[1], oz=o[2], nx=n[0], ny=n[1],
                                       nz=n[2], ux=u[0], uy=u[1], uz=u[2], half_u=ha, half_v=hb, depth=depth,
                                       k=_positive(f"plane {pl.name!r} stiffness", pl.stiffness),
                                       exponent=_positive(f"plane {pl.name!r} exponent", pl.exponent, False),
                                       damping=_positive(f"plane {pl.name!r} damping", pl.damping),
                                       mu=_positive(f"plane {pl.name!r} friction", pl.friction),
                                       bottom=pl.bottom_depth() if pl.bottom is not None else 0.0,
                                       bottom_k=pl._kb())[0])
            eps = _positive(f"plane {pl.name!r} v_eps", pl.v_eps, False)
            for pn in (names if pl.points is None else pl.points):
                if pn not in index:
                    raise EnvironmentError(f"plane {pl.name!r}: unknown point {pn!r}; points are {names}")
                pairs.append(L.PAIR.pack(1, point=index[pn], plane=k, v_eps=eps)[0])
        frame_tab, grid = self.frame_table()
        # belts: BELT rows, then every belt's nodes (BNODE rows)
        belts, nodes = [], []
        for b in self.belts:
            path = b.nodes()
            rows = []
            for nd in path:
                if isinstance(nd, str):
                    rows.append(L.BNODE.pack(1, point=index[nd], frame=-1, x=0.0, y=0.0, z=0.0)[0])
                else:
                    a = np.asarray(nd.position, float)
                    if a.shape != (3,) or not np.all(np.isfinite(a)):
                        raise EnvironmentError(f"belt {b.name!r}: anchor must be 3 finite numbers, got {nd.position!r}")
                    rows.append(L.BNODE.pack(1, point=-1, frame=frame_id(nd.frame), x=a[0], y=a[1], z=a[2])[0])
            rest, k = self._belt_rest(b, path, points, body_state)
            belts.append(L.BELT.pack(1, node0=len(nodes), nnode=len(path), rest=rest,
                                     slack=_positive(f"belt {b.name!r} slack", b.slack), k=k,
                                     damping=_positive(f"belt {b.name!r} damping", b.damping))[0])
            nodes.extend(rows)
        belt_tab = np.concatenate([np.array(belts, float).ravel(), np.array(nodes, float).ravel()])
        return {
            "point_names": tuple(names),
            "pts": pts, "planes": np.array(planes, float).reshape(-1, L.PLANE.stride),
            "pairs": np.array(pairs, float).reshape(-1, L.PAIR.stride),
            "belts": belt_tab, "nbelt": len(belts),
            "frames": frame_tab, "nframe": len(self.frames), "nframe_t": len(grid),
        }

    def frame_table(self) -> tuple:
        """(flat frames table, common time grid): every frame's position and velocity on one grid."""
        if not self.frames:
            return np.zeros(1), np.zeros(0)
        tabs = [f.tables() for f in self.frames]
        grid = np.unique(np.concatenate([t for t, _, _ in tabs]))
        vals = np.zeros((len(grid), len(self.frames), 6))
        for k, (t, pos, vel) in enumerate(tabs):
            for c in range(3):
                # outside a frame's own table it moves on at its end velocity (as in the C)
                vals[:, k, c] = np.interp(grid, t, pos[:, c]) + vel[-1, c] * np.clip(grid - t[-1], 0, None) \
                    + vel[0, c] * np.clip(grid - t[0], None, 0)
                vals[:, k, 3 + c] = np.interp(grid, t, vel[:, c])
        return np.concatenate([grid, vals.ravel()]), grid

    def frame_state(self, name: str | None, t: float = 0.0) -> tuple:
        """(position (3,), velocity (3,)) of frame ``name`` at time t (None: the world)."""
        if name is None:
            return np.zeros(3), np.zeros(3)
        names = [f.name for f in self.frames]
        if name not in names:
            raise EnvironmentError(f"unknown frame {name!r}; frames are {sorted(names)}")
        tt, pos, vel = self.frames[names.index(name)].tables()
        dt = t - tt[-1] if t > tt[-1] else (t - tt[0] if t < tt[0] else 0.0)
        p = np.array([np.interp(t, tt, pos[:, c]) for c in range(3)])
        v = np.array([np.interp(t, tt, vel[:, c]) for c in range(3)])
        return p + v * dt, v

    def describe(self, model, knots: int = DESCRIBE_KNOTS) -> dict:
        """The environment's geometry as plain JSON data, for ``Result.info["environment"]`` and
        the viewer (:mod:`hbe_sym.viewer`): ``{"points": {name: [body, [x, y, z], radius]},
        "planes": [{"name", "frame", "origin", "normal", "axis", "extent", "depth"}], "frames":
        {name: {"t", "position", "velocity_end"}}, "belts": [{"name", "nodes"}]}``; a belt node is
        a point name or ``{"anchor": [x, y, z], "frame": name | None}``. A frame's motion table is
        kept at up to ``knots`` samples (linear interpolation between them; past the end it moves
        on at ``velocity_end``): the picture of the motion, not the simulated one."""
        points = self.resolve_points(model)
        out = {"points": {n: [model.body_names[b], [float(x) for x in p], float(r)] for n, (b, p, r) in points.items()},
               "planes": [], "frames": {}, "belts": []}
        for pl in self.planes:
            o, n, u, ext, depth = pl.geometry()
            out["planes"].append({"name": pl.name, "frame": pl.frame, "origin": o.tolist(), "normal": n.tolist(),
                                  "axis": u.tolist(), "extent": [float(e) for e in ext], "depth": float(depth)})
        for f in self.frames:
            t, pos, vel = f.tables()
            if len(t) > knots:
                tk = np.linspace(t[0], t[-1], knots)
                pos = np.column_stack([np.interp(tk, t, pos[:, c]) for c in range(3)])
                t = tk
            out["frames"][f.name] = {"t": t.tolist(), "position": pos.tolist(), "velocity_end": vel[-1].tolist()}
        for b in self.belts:
            out["belts"].append({"name": b.name, "nodes": [nd if isinstance(nd, str) else
                                                           {"anchor": [float(x) for x in nd.position], "frame": nd.frame}
                                                           for nd in b.nodes()]})
        return out

    def belt_path(self, belt: Belt, points: dict, body_state, t: float = 0.0) -> np.ndarray:
        """World positions (n, 3) of ``belt``'s nodes; ``body_state`` is [(R, o)] per body."""
        out = []
        for nd in belt.nodes():
            if isinstance(nd, str):
                bi, r, _ = points[nd]
                R, o = body_state[bi]
                out.append(R @ r + o)
            else:
                out.append(self.frame_state(nd.frame, t)[0] + np.asarray(nd.position, float))
        return np.array(out)

    def _belt_rest(self, b: Belt, path, points, body_state) -> tuple:
        """(rest length L0, stiffness k) of belt b: L0 given, or from the path at the start less the
        pretension's stretch."""
        if (b.stiffness is None) == (b.strain_stiffness is None) and b.stiffness is not None:
            raise EnvironmentError(f"belt {b.name!r}: give stiffness or strain_stiffness, not both")
        T0 = _positive(f"belt {b.name!r} pretension", b.pretension)
        if b.rest_length is not None:
            rest = _positive(f"belt {b.name!r} rest_length", b.rest_length, False)
            if T0:
                raise EnvironmentError(f"belt {b.name!r}: pretension needs rest_length None (it sets the rest length)")
        else:
            P = self.belt_path(b, points, body_state)
            length = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
            if b.strain_stiffness is not None:
                EA = _positive(f"belt {b.name!r} strain_stiffness", b.strain_stiffness, False)
                rest = length * EA / (EA + T0)
            else:
                k = _positive(f"belt {b.name!r} stiffness", 2.0e4 if b.stiffness is None else b.stiffness, False)
                rest = length - T0 / k
            if not rest > 0:
                raise EnvironmentError(f"belt {b.name!r}: pretension {T0} N leaves no rest length")
        if b.strain_stiffness is not None:
            k = _positive(f"belt {b.name!r} strain_stiffness", b.strain_stiffness, False) / rest
        else:
            k = _positive(f"belt {b.name!r} stiffness", 2.0e4 if b.stiffness is None else b.stiffness)
        return rest, k


# -- seats and harnesses ------------------------------------------------------------------------
# (the seated settle: hbe_sym.sim.seating)

#: the shipped seat and webbing data (``hbe_sym/data``, a resource of the installed package)
DATA = importlib.resources.files("hbe_sym") / "data"
#: the harnesses :meth:`Environment.seated` builds
HARNESSES = ("lap", "3-point", "5-point")

#: the provisional seated posture (coordinate -> rad; both sides alike, ``{s}`` = l, r): hip
#: flexion 1.2 rad, knee flexion 74 deg, the feet flat, the lumbar spine flexed 11.5 deg, the neck
#: 23 deg (head upright on a reclined trunk), upper arms hanging, elbows flexed. The root's pose
#: comes from the seat (fit and settle).
PROVISIONAL_SEATED_POSE = {
    "hip_{s}_ry": -1.2, "knee_{s}_ry": 1.29, "ankle_{s}_ry": 0.45,
    **{f"{j}_ry": 0.04 for j in ("L5_S1", "L4_L5", "L3_L4", "L2_L3", "L1_L2")},
    **{f"{j}_ry": 0.05 for j in ("C7_T1", "C6_C7", "C5_C6", "C4_C5", "C3_C4", "C2_C3", "C1_C2", "C0_C1")},
    "glenohumeral_{s}_ry": -0.4, "elbow_{s}_ry": -1.3,
}
#: the pelvis leans back from upright by the pan angle plus this (thighs parallel to the pan)
_PELVIS_RECLINE = math.radians(90.0) - 1.2

#: the body's spheres each seat surface carries
PAN_POINTS = tuple(f"{s}.{p}" for s in ("l", "r") for p in ("ischium", "buttock", "thigh_back", "thigh_distal"))
BACK_POINTS = ("sacrum", "back.L3", "back.T12", "back.T8", "back.T4", "back.C7", "l.scapula", "r.scapula")
HEAD_POINTS = ("head.occiput",)
#: the spheres against the pan's and the backrest's side bolsters, per side
PAN_BOLSTER_POINTS = ("trochanter",)
BACK_BOLSTER_POINTS = ("flank",)
FOOT_PLATE_POINTS = tuple(f"{s}.{p}" for s in ("l", "r") for p in FOOT_POINTS)
#: the spheres an armrest carries, per side
ARMREST_POINTS = ("elbow", "forearm")


def seated_pose(cm) -> np.ndarray:
    """The seated posture of ``cm``'s default skeleton: ``cm.seated_pose()`` when the build has
    one, else :data:`PROVISIONAL_SEATED_POSE` (root at zero; the seat places it)."""
    if hasattr(cm, "seated_pose"):
        return np.asarray(cm.seated_pose(), float).copy()
    m = cm.model
    q = np.zeros(m.nq)
    for name, val in PROVISIONAL_SEATED_POSE.items():
        for s in (("l", "r") if "{s}" in name else ("",)):
            q[m.coordinate_id(name.format(s=s))] = val
    return q


@dataclass(frozen=True)
class Seat:
    """A seat's geometry and cushions (see ``hbe_sym/data/seats.toml`` for every field's meaning
    and source). Angles in degrees, lengths in m, stiffness N/m (a surface's total, shared by
    the spheres it carries), damping s/m (Hunt-Crossley c)."""

    name: str
    pan_angle: float
    back_angle: float
    pan_length: float
    pan_width: float
    back_length: float
    back_width: float
    headrest_gap: float
    headrest_height: float
    headrest_width: float
    pan_depth: float
    back_depth: float
    headrest_depth: float
    pan_stiffness: float
    pan_damping: float
    back_stiffness: float
    back_damping: float
    headrest_stiffness: float
    headrest_damping: float
    foot_stiffness: float
    foot_damping: float
    bolster_angle: float
    bolster_stiffness: float
    bolster_damping: float
    friction: float
    foot_friction: float
    #: elbow rests at the sides (0: none): a patch under each arm's elbow and forearm spheres
    armrest_length: float = 0.0
    armrest_width: float = 0.0
    armrest_stiffness: float = 0.0
    armrest_damping: float = 0.0
    description: str = ""
    source_geometry: str = ""

    @classmethod
    def named(cls, name: str) -> "Seat":
        """The seat ``name`` of ``seats.toml`` (``"car"``, ``"ejection"``)."""
        if name not in SEATS:
            raise ValueError(f"unknown seat {name!r}; seats are {sorted(SEATS)} (or give a Seat)")
        return SEATS[name]

    def __post_init__(self):
        for f in fields(self):
            if f.type in ("float", float):
                v = getattr(self, f.name)
                ok = np.isfinite(v) and (v > 0 or (v >= 0 and (f.name in ("pan_angle", "back_angle", "headrest_gap")
                                                              or f.name.startswith("armrest_"))))
                if not ok:
                    raise ValueError(f"seat {self.name!r}: {f.name} = {v!r} must be finite and positive")

    @property
    def pan_normal(self) -> np.ndarray:
        a = math.radians(self.pan_angle)
        return np.array([-math.sin(a), 0.0, math.cos(a)])

    @property
    def pan_axis(self) -> np.ndarray:
        a = math.radians(self.pan_angle)
        return np.array([math.cos(a), 0.0, math.sin(a)])

    @property
    def back_normal(self) -> np.ndarray:
        b = math.radians(self.back_angle)
        return np.array([math.cos(b), 0.0, math.sin(b)])

    @property
    def back_axis(self) -> np.ndarray:
        b = math.radians(self.back_angle)
        return np.array([-math.sin(b), 0.0, math.cos(b)])


def _load_seats() -> dict:
    doc = tomllib.loads((DATA / "seats.toml").read_text(encoding="utf-8"))
    return {k: Seat(name=k, **v) for k, v in doc.items()}


SEATS = _load_seats()
WEBBING = tomllib.loads((DATA / "webbing.toml").read_text(encoding="utf-8"))


def _sites(m, prefix: str) -> dict:
    return {n[len(prefix):]: (int(b), np.asarray(p, float), float(r)) for n, b, p, r in
            zip(m.site_names, m.site_body, m.site_pos, m.site_radius) if n.startswith(prefix)}


def _world(cm, q, sites: dict, names) -> np.ndarray:
    oMi = cm.forward_kinematics(q)
    return np.array([oMi[sites[n][0]][:3, :3] @ sites[n][1] + oMi[sites[n][0]][:3, 3] for n in names])


def seated_environment(cm, seat: Any = "car", harness: str | None = "3-point", frame: MovingFrame | None = None,
                       q=None, armrests: bool = False) -> Environment:
    """The seat and harness of :meth:`Environment.seated`, fitted to ``cm``'s subject in pose ``q``.

    The fit: the pelvis leans back so that the thighs lie along the pan; the body is translated
    (in the sagittal plane) until its buttocks touch the pan and its back the backrest; the foot
    plate is placed under the soles (normal along the soles' normal), the headrest behind the
    occiput, and the belt anchors where a car's or an ejection seat's are relative to the
    occupant's hips and shoulders. The fitted pose is kept in ``environment.seat["q"]`` as the
    starting guess of :func:`settled_in_seat`.
    """
    if isinstance(seat, str):
        seat = Seat.named(seat)
    elif not isinstance(seat, Seat):
        raise ValueError(f"seat must be a seat name {sorted(SEATS)} or a Seat, got {seat!r}")
    if harness is not None and harness not in HARNESSES:
        raise ValueError(f"unknown harness {harness!r}; harnesses are {list(HARNESSES)} (or None)")
    if armrests and not seat.armrest_stiffness > 0:
        raise ValueError(f"seat {seat.name!r} has no armrests (armrest_* in seats.toml)")
    m = cm.model
    contact, belt = _sites(m, "contact."), _sites(m, "belt.")
    need = set(PAN_POINTS + BACK_POINTS + HEAD_POINTS + FOOT_PLATE_POINTS
               + tuple(f"{s}.{p}" for s in ("l", "r") for p in PAN_BOLSTER_POINTS + BACK_BOLSTER_POINTS
                       + (ARMREST_POINTS if armrests else ())))
    missing = sorted(need - set(contact))
    if missing:
        raise ValueError(f"Environment.seated needs the subject's contact spheres; the model has no sites "
                         f"contact.{missing[0]} ... ({len(missing)} missing)")
    frame = frame if frame is not None else MovingFrame("seat", t=[0.0], acceleration=[[0.0, 0.0, 0.0]])
    if not isinstance(frame, MovingFrame):
        raise ValueError(f"frame must be a MovingFrame, got {frame!r}")
    f0 = np.asarray(frame.tables()[1][0], float)  # the frame's position at t = 0
    q = seated_pose(cm) if q is None else np.asarray(q, float).copy()
    if q.shape != (m.nq,):
        raise ValueError(f"q must have shape ({m.nq},), got {q.shape}")
    root = m.joint_names[0]
    iry, itx, itz = (m.coordinate_id(f"{root}_{c}") for c in ("ry", "tx", "tz"))
    q[iry] = -(math.radians(seat.pan_angle) + _PELVIS_RECLINE)
    # translate until the buttocks touch the pan and the back the backrest (both through f0)
    npan, nback = seat.pan_normal, seat.back_normal

    def clearance(qq, names, n):
        P = _world(cm, qq, contact, names)
        return float(np.min((P - f0) @ n - np.array([contact[k][2] for k in names])))

    hp, hb = clearance(q, PAN_POINTS, npan), clearance(q, BACK_POINTS, nback)
    A = np.array([[npan[0], npan[2]], [nback[0], nback[2]]])
    dx, dz = np.linalg.solve(A, [-hp, -hb])
    q[itx] += dx
    q[itz] += dz
    # the foot plate under the soles, the headrest behind the occiput
    oMi = cm.forward_kinematics(q)
    P = _world(cm, q, contact, FOOT_PLATE_POINTS)
    n_sole = oMi[m.body_id("foot_l")][:3, 2]
    foot_o = P.mean(axis=0)
    foot_o = foot_o + n_sole * (np.min((P - foot_o) @ n_sole))
    occ = _world(cm, q, contact, HEAD_POINTS)[0]
    s_head = float((occ - f0) @ seat.back_axis)
    head_o = f0 + seat.back_axis * s_head + nback * seat.headrest_gap
    fr = frame.name

    def patch(name, origin, n, axis, length_along, width, depth, k, c, mu, pts, centre_along=None):
        ctr = origin + axis * (length_along / 2 if centre_along is None else centre_along)
        return ContactPlane(name=name, frame=fr, origin=tuple(ctr - f0), normal=tuple(n), axis=tuple(axis),
                            extent=(length_along / 2, width / 2), depth=depth, stiffness=k / len(pts),
                            exponent=1.0, damping=c, friction=mu, points=list(pts))

    planes = [
        patch("seat_pan", f0, npan, seat.pan_axis, seat.pan_length, seat.pan_width, seat.pan_depth,
              seat.pan_stiffness, seat.pan_damping, seat.friction, PAN_POINTS),
        patch("backrest", f0, nback, seat.back_axis, seat.back_length, seat.back_width, seat.back_depth,
              seat.back_stiffness, seat.back_damping, seat.friction, BACK_POINTS),
        patch("headrest", head_o, nback, seat.back_axis, seat.headrest_height, seat.headrest_width,
              seat.headrest_depth, seat.headrest_stiffness, seat.headrest_damping, seat.friction, HEAD_POINTS,
              centre_along=0.0),
        patch("foot_plate", foot_o, n_sole, np.cross(np.array([0.0, 1.0, 0.0]), n_sole), 0.5, 0.5, 0.05,
              seat.foot_stiffness, seat.foot_damping, seat.foot_friction, FOOT_PLATE_POINTS, centre_along=0.0),
    ]
    # side bolsters: rising from each side of pan and backrest at bolster_angle, each fitted to
    # hold its spheres (trochanters, flanks) once the body has sunk into the cushion (by the
    # static deflection of about 60 % of the weight on the pan, 10 % on the backrest)
    y = np.array([0.0, 1.0, 0.0])
    beta = math.radians(seat.bolster_angle)
    W = m.total_mass * float(np.linalg.norm(m.gravity))
    for surf, n0, ax, length, group, sink in (
            ("pan", npan, seat.pan_axis, seat.pan_length, PAN_BOLSTER_POINTS, 0.6 * W / seat.pan_stiffness),
            ("back", nback, seat.back_axis, seat.back_length, BACK_BOLSTER_POINTS, 0.1 * W / seat.back_stiffness)):
        for s, sg in (("l", 1.0), ("r", -1.0)):
            names = [f"{s}.{p}" for p in group]
            nb = n0 * math.cos(beta) - sg * y * math.sin(beta)
            Pb = _world(cm, q, contact, names) - n0 * sink
            rb = np.array([contact[k][2] for k in names])
            # the bolster's plane through the sphere that reaches out farthest toward it, 5 mm into
            # it (a light preload, so that both sides hold the body from the start)
            o = Pb[np.argmin(Pb @ nb - rb)] - nb * (rb[np.argmin(Pb @ nb - rb)] - 0.005)
            o = o - ax * float((o - f0) @ ax) + ax * length / 2
            planes.append(ContactPlane(name=f"{surf}_bolster_{s}", frame=fr, origin=tuple(o - f0), normal=tuple(nb),
                                       axis=tuple(ax), extent=(length / 2, 0.15), depth=0.06,
                                       stiffness=seat.bolster_stiffness / len(names), exponent=1.0,
                                       damping=seat.bolster_damping, friction=seat.friction, points=names))
    # armrests: a patch parallel to the pan under each arm's elbow and forearm spheres, its
    # surface 2 mm into the lower of them at the fitted pose (a light preload)
    if armrests:
        for s in ("l", "r"):
            names = [f"{s}.{p}" for p in ARMREST_POINTS]
            Pa = _world(cm, q, contact, names)
            ra = np.array([contact[k][2] for k in names])
            low = int(np.argmin(Pa @ npan - ra))
            o = Pa[low] - npan * (ra[low] - 0.002)
            ctr = Pa.mean(axis=0)
            o = o + seat.pan_axis * float((ctr - o) @ seat.pan_axis) + y * float((ctr - o) @ y)
            planes.append(ContactPlane(name=f"armrest_{s}", frame=fr, origin=tuple(o - f0), normal=tuple(npan),
                                       axis=tuple(seat.pan_axis),
                                       extent=(seat.armrest_length / 2, seat.armrest_width / 2), depth=0.05,
                                       stiffness=seat.armrest_stiffness / len(names), exponent=1.0,
                                       damping=seat.armrest_damping, friction=seat.friction, points=names))
    belts = _harness(cm, q, harness, seat, fr, f0, belt) if harness is not None else []
    env = Environment(planes=planes, frames=[frame], belts=belts, points=None)
    env.seat = {"seat": seat, "harness": harness, "q": q, "frame": fr}
    return env


def _harness(cm, q, harness, seat, fr, f0, belt) -> list:
    """The belts of ``harness``, anchored where a seat's anchors are relative to the occupant."""
    m = cm.model
    need = {"lap": ("l.lap", "r.lap"), "3-point": ("l.lap", "r.lap", "l.clavicle", "sternum", "r.ribs"),
            "5-point": ("l.lap", "r.lap", "l.clavicle", "r.clavicle", "l.ribs", "r.ribs", "buckle")}[harness]
    missing = [n for n in need if n not in belt]
    if missing:
        raise ValueError(f"harness {harness!r} runs over the belt points {list(need)}; the model has no site "
                         f"belt.{missing[0]}")
    oMi = cm.forward_kinematics(q)
    hip = oMi[m.body_id("pelvis")][:3, 3]
    y = np.array([0.0, 1.0, 0.0])
    web = WEBBING["car" if harness != "5-point" else "harness"]

    def anchor(p):
        return Anchor(tuple(np.asarray(p, float) - f0), fr)

    def strap(name, path):
        return Belt(path=path, name=name, strain_stiffness=web["strain_stiffness"], damping=web["damping"],
                    pretension=web["pretension"])

    # lap anchors beside the hips, 8 cm behind and 12 cm below the hip centres (a lap belt
    # pulling down and back at about 45 deg, within FMVSS 210's 30-75 deg for front seats)
    lap_l, lap_r = hip + np.array([-0.08, 0.24, -0.12]), hip + np.array([-0.08, -0.24, -0.12])
    if harness == "lap":
        return [strap("lap", [anchor(lap_l), "l.lap", "r.lap", anchor(lap_r)])]
    if harness == "3-point":
        # the upper anchor (D-ring) 12 cm above, 12 cm behind and 10 cm outboard of the left
        # shoulder belt point; the buckle inboard (right) beside the hip
        clav = _world(cm, q, belt, ["l.clavicle"])[0]
        dring = clav + np.array([-0.12, 0.10, 0.12])
        buckle = hip + np.array([-0.08, -0.20, -0.10])
        return [strap("lap", [anchor(lap_l), "l.lap", "r.lap", anchor(buckle)]),
                strap("shoulder", [anchor(dring), "l.clavicle", "sternum", "r.ribs", anchor(buckle)])]
    # 5-point: shoulder straps from the backrest behind the shoulders, lap straps from beside
    # the hips and a crotch strap from the front of the pan, all to the buckle on the abdomen
    out = []
    nb, ab = seat.back_normal, seat.back_axis
    for s in ("l", "r"):
        clav = _world(cm, q, belt, [f"{s}.clavicle"])[0]
        on_back = f0 + ab * float((clav - f0) @ ab) - nb * 0.02 + y * (0.07 if s == "l" else -0.07)
        out.append(strap(f"shoulder_{s}", [anchor(on_back), f"{s}.clavicle", f"{s}.ribs", "buckle"]))
        out.append(strap(f"lap_{s}", [anchor(lap_l if s == "l" else lap_r), f"{s}.lap", "buckle"]))
    crotch = f0 + seat.pan_axis * float((hip - f0) @ seat.pan_axis + 0.20) - seat.pan_normal * 0.02
    out.append(strap("crotch", [anchor(crotch), "buckle"]))
    return out



def settled_on_ground(cm, ground: ContactPlane | None = None, q=None, passive: bool = False) -> np.ndarray:
    """A pose resting on the ground: ``q`` (default the standing pose) with the root's height and
    pitch (``<root>_tz``, ``<root>_ry``) solved so that the Hunt-Crossley contacts of the
    subject's points carry the weight with the centre of pressure under the centre of mass.

    Started from it, a body neither drops onto the ground nor rocks on first contact (from
    q = 0, where the soles just touch, the impact loads all points alike and the centre of
    pressure lies ahead of the centre of mass).

    ``passive=True`` also lets the passive translations (discs, joint laxities) take their
    static load: the translations of every joint and the root's height, roll and pitch are
    solved so that, with the rotations held (by whatever holds them: torques or muscles),
    the springs, the contacts and gravity balance on every one of those coordinates. A body
    whose rotations are tracked through its muscles needs it: from a pose with unloaded discs
    the body first sags into them at their kHz frequencies, faster than muscles can answer.
    """
    from scipy.optimize import fsolve

    ground = ground or Ground()
    m = cm.model
    pts = Environment(planes=[ground], points="feet").resolve_points(m)
    if not pts:
        raise EnvironmentError("settled_on_ground needs contact points (a model with a subject)")
    root = m.joint_names[0]
    iz, iry = m.coordinate_id(f"{root}_tz"), m.coordinate_id(f"{root}_ry")
    q0 = cm.standing_pose() if q is None else np.asarray(q, float).copy()
    W = m.total_mass * abs(m.gravity[2])
    k, e = ground.stiffness, ground.exponent

    def resid(u):
        qq = q0.copy()
        qq[iz] += u[0]
        qq[iry] += u[1]
        P, F = _static_contacts(cm, ground, pts, qq)
        return [F.sum() / W - 1.0, (F * (P[:, 0] - cm.com(qq)[0])).sum() / W]

    u, _, ok, msg = fsolve(resid, [-(W / (len(pts) * k)) ** (1 / e), 0.0], full_output=True)
    if ok != 1:
        raise EnvironmentError(f"no resting pose found: {msg}")
    q0[iz] += u[0]
    q0[iry] += u[1]
    if passive:
        q0 = _settle_passive(cm, ground, pts, q0)
    return q0


#: quiet stance: the centre of mass about 5 cm in front of the ankle joints (the line of gravity
#: passes a few centimetres anterior to the ankles; Winter 1995, Gait Posture 3:193, recalled)
QUIET_STANCE_COM_AHEAD = 0.05


def quiet_stance(cm, com_ahead: float = QUIET_STANCE_COM_AHEAD, ground: ContactPlane | None = None,
                 passive: bool = True) -> np.ndarray:
    """The standing pose leaning at the ankles (dorsiflexion, the feet flat) so that the centre of
    mass lies ``com_ahead`` m in front of the midpoint of the ankle joints, then
    :func:`settled_on_ground` (with ``passive``). The standing pose itself (every joint at zero)
    has the centre of mass about 2 cm behind the ankles, a few centimetres in front of the heels:
    a body held rigid there tips backwards under a small sway."""
    from scipy.optimize import brentq

    m = cm.model
    if not (np.isfinite(com_ahead) and -0.1 <= com_ahead <= 0.15):
        raise ValueError(f"com_ahead must lie in [-0.1, 0.15] m, got {com_ahead!r}")
    root = m.joint_names[0]
    iry = m.coordinate_id(f"{root}_ry")
    ankles = [m.coordinate_id(n) for n in m.coordinate_names if n.startswith("ankle_") and n.endswith("_ry")]
    feet = [m.body_id(b) for b in m.body_names if b.startswith("foot_")]
    if len(ankles) != 2 or len(feet) != 2:
        raise ValueError("quiet_stance needs a body with two ankles (ankle_*_ry) and two feet (foot_*)")
    q = cm.standing_pose()

    def pose(phi):
        # the body pitched forward by phi about the root, the ankles dorsiflexed by phi: feet flat
        qq = q.copy()
        qq[iry] += phi
        qq[ankles] -= phi
        return qq

    def ahead(phi):
        qq = pose(phi)
        ankle = cm.forward_kinematics(qq)[feet, :3, 3].mean(axis=0)
        return cm.com(qq)[0] - ankle[0] - com_ahead

    def ahead_settled(phi):
        # the same on the ground: the settle pitches the root to put the pressure under the mass
        qq = settled_on_ground(cm, ground=ground, q=pose(phi))
        ankle = cm.forward_kinematics(qq)[feet, :3, 3].mean(axis=0)
        return cm.com(qq)[0] - ankle[0] - com_ahead

    phi = brentq(ahead, -0.3, 0.3, xtol=1e-12)
    # a secant on the settled lean, from the unsettled one and a step beside it
    p0, p1 = phi, phi + 0.01
    f0, f1 = ahead_settled(p0), ahead_settled(p1)
    for _ in range(8):
        if abs(f1) < 1e-5 or f1 == f0:
            break
        p0, p1, f0 = p1, p1 - f1 * (p1 - p0) / (f1 - f0), f1
        f1 = ahead_settled(p1)
    return settled_on_ground(cm, ground=ground, q=pose(p1), passive=passive)


def _static_contacts(cm, ground, pts, q) -> tuple:
    """World positions (n, 3) of the contact points and their static normal forces (n,) on a
    horizontal ground: the Hunt-Crossley spring k d^e at rest."""
    oMi = cm.forward_kinematics(q)
    P = np.array([oMi[b][:3, :3] @ r + oMi[b][:3, 3] for b, r, _ in pts.values()])
    radius = np.array([rad for _, _, rad in pts.values()])
    return P, ground.spring(ground.origin[2] + radius - P[:, 2])


def _settle_passive(cm, ground, pts, q0) -> np.ndarray:
    """Static balance of the passive translations and the root's height, roll and pitch."""
    from scipy.optimize import least_squares

    from .forces import passive_forces

    m = cm.model
    names = m.coordinate_names
    root = m.joint_names[0]
    unknown = [m.coordinate_id(f"{root}_{s}") for s in ("tz", "rx", "ry")]
    unknown += [i for i, n in enumerate(names) if n[-2] == "t" and not n.startswith(root + "_")]
    unknown = np.array(unknown)
    trans = np.array([names[i][-2] == "t" and not names[i].startswith(root + "_") for i in unknown])
    body = np.array([b for b, _, _ in pts.values()])
    r_loc = np.array([r for _, r, _ in pts.values()])
    zero = np.zeros(m.nv)
    W = m.total_mass * abs(m.gravity[2])

    def spring(qq):
        # the simulator's own passive law (compiled), at rest, on the translations
        return np.where(trans, passive_forces(cm, qq, zero)[unknown], 0.0)

    def resid(u):
        qq = q0.copy()
        qq[unknown] = u
        P, Fz = _static_contacts(cm, ground, pts, qq)
        R = cm.forward_kinematics(qq)[body, :3, :3]
        F = np.zeros_like(P)
        F[:, 2] = Fz
        fext = np.zeros((m.nbody, 6))
        fb = np.einsum("nji,nj->ni", R, F)  # body-frame force
        np.add.at(fext, (body, slice(0, 3)), fb)
        np.add.at(fext, (body, slice(3, 6)), np.cross(r_loc, fb))
        # with every coordinate at rest and prescribed: tau = g(q) - sum J^T f
        _, tau = cm.hybrid_dynamics(qq, zero, zero, zero, zero, fext)
        return (spring(qq) - tau[unknown]) / W

    sol = least_squares(resid, q0[unknown], xtol=1e-14, ftol=1e-14, gtol=1e-14, x_scale="jac")
    if not sol.success or np.abs(sol.fun).max() > 1e-6:
        raise EnvironmentError(f"no static balance of the passive translations found: {sol.message}")
    out = q0.copy()
    out[unknown] = sol.x
    return out
