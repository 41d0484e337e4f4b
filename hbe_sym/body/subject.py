"""The subject generator: every number of the default 45-body HBE skeleton, named and cited.

A :class:`Subject` (height, mass, sex, overrides) expands into a :class:`ParameterSet` of
over 3000 named :class:`Parameter` values, each with an SI unit and a source (a literature
citation, or ``"derived: <formula>"``), and builds the frozen :class:`~hbe_sym.body.model.Model`
of :data:`~hbe_sym.body.skeleton.SKELETON` with all 270 coordinates free.

>>> s = Subject()
>>> round(s.parameters.value("segment.thigh_l.mass") / 77.7, 4)     # de Leva 1996 Table 4
0.1416
>>> s.model().nq
270

Tables live in ``hbe_sym/data`` (CSV with source columns); this module holds the formulas.

Modelling choices (see also the CSV headers)
--------------------------------------------
* Frames. Standing anatomical pose (palms forward) with every coordinate zero; world x
  forward, y left, z up. Every body frame has its origin at the body's proximal joint centre
  and axes parallel to the world in that pose (``joint_rot`` = identity). The pelvis origin is
  the midpoint of the hip joint centres (de Leva's MIDH); the root joint ``pelvis`` sits at
  ``(0, 0, hip height)`` so that q = 0 stands with the soles on z = 0.
* Vertical stack. Ankle centre at 0.039 H above the sole (Winter 2009 Fig. 4.1); shank and thigh
  lengths from de Leva, scaled by H / H_ref; the hip height is the longer leg's. The spine is a
  straight vertical column (sagittal curvature neglected) from the hip centres to the vertex at
  z = H, divided between the pelvis, L5 ... T1, C7 ... C1 and the head in proportion to the level
  heights of ``spine_levels.csv`` (vertebral body + half discs), so it always closes on H.
* Segment masses: de Leva mass fractions, normalised by their sum (the female column sums to
  99.99 %), times the body mass: the body masses sum to the subject mass. De Leva's trunk
  subsegments are split over vertebral levels by the surface landmarks' levels (Moore & Dalley,
  Clinically Oriented Anatomy): the upper trunk (SUPR-XYPH; its Zatsiorsky boundary runs
  through the cervicale) = T1..T9, the middle trunk (XYPH-OMPH; xiphion ~ T9/T10) = T10..L3,
  the lower trunk (OMPH-MIDH; umbilicus ~ L3/L4 disc) = L4, L5 and the pelvis; within each
  subsegment the mass is shared in proportion to the level spans (uniform mass per unit
  height). The clavicle and scapula masses (Veeger et al. 1991) come out of the upper trunk;
  the coccyx mass out of the lower trunk. De Leva's head (head + neck) is split into the head
  (80 %) and the neck, shared by C7..C1 in proportion to their spans.
* Inertia: diagonal in body axes. For segments that are vertical in the standing pose, de
  Leva's sagittal radius (about the antero-posterior axis) -> I_xx, transverse (about the
  medio-lateral axis) -> I_yy, longitudinal -> I_zz; for the foot (long axis along x),
  longitudinal -> I_xx, transverse -> I_yy, sagittal -> I_zz. I = m (r L)^2. Trunk slices use
  the subsegment's cross-sectional radii (k^2 = (r L)^2 - L^2/12) plus their own thickness.
"""

from __future__ import annotations

import csv
import difflib
import importlib.resources
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Mapping

import numpy as np

from .model import COORD_SUFFIXES, BodySpec, Model
from .strength import define_muscles
from .skeleton import CERVICAL, LUMBAR, SIDES, SKELETON, THORACIC, joint_charts, joint_region

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Subject", "Parameter", "ParameterSet", "SubjectError", "standing_origins", "seated_pose", "DATA_DIR",
           "PLUG_IN_GAIT"]

#: the shipped data tables (``hbe_sym/data``, a resource of the installed package)
DATA_DIR = importlib.resources.files("hbe_sym") / "data"
DELEVA = "de Leva 1996, J Biomech 29:1223, Table 4"

#: de Leva segments of each side's limbs, by body name
LIMB_SEGMENTS = ("upper_arm", "forearm", "hand", "thigh", "shank", "foot")
#: the bodies that come in pairs (``<name>_l``, ``<name>_r``)
LIMB_BODIES = ("clavicle", "scapula", "upper_arm", "forearm", "hand", "thigh", "shank", "foot", "toes")
#: spine groups of each spinal joint (for passive and strength tables)
_UPPER = ("sternoclavicular", "acromioclavicular", "glenohumeral", "elbow", "wrist")
_LOWER = ("hip", "knee", "ankle", "metatarsophalangeal", "sacrococcygeal")
#: Vicon Plug-in Gait marker names -> the subject's landmark points (markers on the skin over them)
PLUG_IN_GAIT = {
    **{f"{S}{m}": f"landmark.{s}.{p}" for S, s in (("L", "l"), ("R", "r")) for m, p in (
        ("ASI", "asis"), ("PSI", "psis"), ("KNE", "knee_lateral"), ("ANK", "ankle_lateral"), ("HEE", "heel"),
        ("TOE", "toe"), ("SHO", "acromion"), ("ELB", "elbow_lateral"), ("WRA", "wrist_radial"),
        ("WRB", "wrist_ulnar"))},
    **{f"{S}{m}HD": f"landmark.head.{s}.{p}" for S, s in (("L", "l"), ("R", "r")) for m, p in (("F", "front"), ("B", "back"))},
    "C7": "landmark.c7",
}
#: de Leva trunk subsegment of each spinal body (level of the surface landmarks)
TRUNK_SPLIT = {"upt": tuple(f"T{k}" for k in range(1, 10)),
               "mpt": ("T10", "T11", "T12", "L1", "L2", "L3"),
               "lpt": ("L4", "L5", "pelvis")}
TRUNK_SPLIT_SOURCE = ("derived: de Leva trunk subsegment mass shared in proportion to the level spans; "
                      "UPT = T1..T9, MPT = T10..L3, LPT = L4, L5, pelvis (xiphion ~ T9/T10, omphalion ~ L3/L4: "
                      "Moore & Dalley, Clinically Oriented Anatomy)")


class SubjectError(ValueError):
    """An invalid subject: unknown or impossible parameter, bad TOML file (names the culprit)."""


@dataclass(frozen=True)
class Parameter:
    """One named subject parameter.

    Attributes
    ----------
    name : dotted name, e.g. ``"segment.thigh_l.length"``.
    value : float, SI units. unit : str, e.g. ``"kg m^2"``.
    source : literature citation, ``"derived: <formula>"`` or ``"override ..."``.
    description : str.
    """

    name: str
    value: float
    unit: str
    source: str
    description: str = ""


class ParameterSet(Mapping):
    """Ordered, read-only mapping name -> :class:`Parameter`."""

    def __init__(self, params: Mapping[str, Parameter]):
        self._p = dict(params)

    def __getitem__(self, name: str) -> Parameter:
        try:
            return self._p[name]
        except KeyError:
            close = difflib.get_close_matches(name, self._p, n=3, cutoff=0.6)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise KeyError(f"no parameter named {name!r}{hint}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._p)

    def __len__(self) -> int:
        return len(self._p)

    def value(self, name: str) -> float:
        return self[name].value

    def values_dict(self) -> dict:
        """name -> value."""
        return {k: p.value for k, p in self._p.items()}

    def group_counts(self) -> dict:
        """Number of parameters per leading name component (``segment``, ``muscle`` ...)."""
        out: dict = {}
        for k in self._p:
            g = k.split(".", 1)[0]
            out[g] = out.get(g, 0) + 1
        return out

    def __repr__(self) -> str:
        return f"ParameterSet({len(self)} parameters: {self.group_counts()})"


# ---------------------------------------------------------------------------------------------
# data files

def _read_csv(name: str) -> list:
    with (DATA_DIR / name).open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def _num(s: str) -> float:
    return float(s) if s not in ("", None) else math.nan


# ---------------------------------------------------------------------------------------------
# the builder: definitions in dependency order, overrides substituted as they are defined

_CHECKS = {
    "any": (lambda v: True, "must be finite"),
    "positive": (lambda v: v > 0, "must be positive"),
    "nonneg": (lambda v: v >= 0, "must be non-negative"),
    "fraction": (lambda v: 0 <= v <= 1, "must lie in [0, 1]"),
}


class _Builder:
    def __init__(self, overrides: Mapping[str, float]):
        self.overrides = dict(overrides)
        self.params: dict = {}

    def define(self, name, value, unit, source, description="", check="any", allow_inf=False):
        if name in self.params:  # pragma: no cover - a bug in this module
            raise RuntimeError(f"parameter {name!r} defined twice")
        if name in self.overrides:
            raw = self.overrides[name]
            try:
                new = float(raw)
            except (TypeError, ValueError):
                raise SubjectError(f"override {name} = {raw!r} is not a number") from None
            source = f"override (default {float(value):.6g}; {source})"
            value = new
        value = float(value)
        if math.isnan(value) or (math.isinf(value) and not allow_inf):
            raise SubjectError(f"parameter {name} = {value} [{unit}] is not a finite number")
        ok, msg = _CHECKS[check]
        if not ok(value):
            raise SubjectError(f"parameter {name} = {value:g} [{unit}] {msg}")
        self.params[name] = Parameter(name, value, unit, source, description)
        return value

    def check_range(self, lo_name, hi_name):
        lo, hi = self.params[lo_name].value, self.params[hi_name].value
        if not lo < hi:
            raise SubjectError(f"range {lo_name} = {lo:g} must be below {hi_name} = {hi:g}")

    def check_inertia(self, body):
        names = [f"segment.{body}.inertia_{a}" for a in ("xx", "yy", "zz")]
        d = np.array([self.params[n].value for n in names])
        if np.any(d <= 0):
            raise SubjectError(f"inertia of {body} ({', '.join(names)} = {d}) is not positive definite")
        s = np.sort(d)
        if s[0] + s[1] < s[2] * (1 - 1e-9):
            raise SubjectError(f"inertia of {body} ({', '.join(names)} = {d}) violates the triangle "
                               "inequality of principal moments")

    def check_unknown(self):
        unknown = [k for k in self.overrides if k not in self.params]
        if unknown:
            lines = []
            for k in unknown:
                close = difflib.get_close_matches(k, self.params, n=3, cutoff=0.6)
                lines.append(f"{k!r}" + (f" (did you mean {', '.join(close)}?)" if close else ""))
            raise SubjectError("unknown parameter override(s): " + "; ".join(lines))


def _mirror(side: str) -> float:
    return 1.0 if side == "l" else -1.0


def standing_origins(model: Model) -> np.ndarray:
    """World positions (nbody, 3) of the body origins at q = 0.

    Valid for subject models, whose joint rotations are the identity in the standing pose.
    """
    out = np.zeros((model.nbody, 3))
    for i in range(model.nbody):
        p = int(model.body_parent[i])
        out[i] = model.joint_pos[i] + (out[p] if p >= 0 else 0.0)
    return out


#: the seated posture of :func:`seated_pose`, degrees, left side (the right mirrors rx, rz; these
#: are all flexions, ry): hips and knees at 95° (shanks vertical, thighs slightly raised), trunk
#: and head upright, upper arms 20° forward, elbows 70° flexed, forearms in the thumb-up neutral
#: (80° pronation from the anatomical palm-forward pose): a relaxed posture on a seat with the
#: forearms towards the thighs
SEATED_DEG = {"hip_{s}_ry": -95.0, "knee_{s}_ry": 95.0, "glenohumeral_{s}_ry": -20.0,
              "elbow_{s}_ry": -70.0, "elbow_{s}_rz": -80.0}


def _world_sites(model: Model, q) -> np.ndarray:
    """World positions (nsite, 3) of the model's sites at q (every joint in its first chart)."""
    from .charts import rotation

    R = [None] * model.nbody
    o = [None] * model.nbody
    for i in range(model.nbody):
        q6 = model.joint_q(i, q)
        A = rotation(model.joint_sequence[i], q6[3:])
        par = int(model.body_parent[i])
        Rp, op = (np.eye(3), np.zeros(3)) if par < 0 else (R[par], o[par])
        Rj = Rp @ model.joint_rot[i]
        o[i] = op + Rp @ model.joint_pos[i] + Rj @ np.asarray(q6[:3], float)
        R[i] = Rj @ A
    return np.array([o[b] + R[b] @ p for b, p in zip(model.site_body, model.site_pos)]).reshape(-1, 3)


def seated_pose(model: Model) -> np.ndarray:
    """A seated configuration q (nq,) of a default-skeleton model (:data:`SEATED_DEG`).

    Hips and knees at 95° of flexion, trunk upright, arms resting; the pelvis keeps its
    standing orientation and is lowered so that the lowest foot contact point is on z = 0 (the
    soles on the floor or a foot plate; the seat is the caller's). Every joint is in its first
    chart; in the default charts no joint is near its singularity (in the paper's R_x R_y R_z
    chart the 95° hips and knees would be 5° from gimbal lock).
    """
    q = np.zeros(model.nq)
    for side in SIDES:
        for name, deg in SEATED_DEG.items():
            c = name.format(s=side)
            if c not in model.coordinate_names:
                raise KeyError(f"seated_pose needs the default skeleton's coordinate {c!r}; "
                               f"model {model.name!r} has no such coordinate")
            mirror = -1.0 if side == "r" and c[-2:] in ("rx", "rz") else 1.0
            q[model.coordinate_id(c)] = mirror * math.radians(deg)
    root = model.joint_names[0]
    feet = [k for k, n in enumerate(model.site_names)
            if n.startswith("contact.") and model.body_names[model.site_body[k]].startswith(("foot_", "toes_"))]
    if not feet or f"{root}_tz" not in model.coordinate_names:
        raise KeyError("seated_pose needs foot contact sites and a free root height")
    z = _world_sites(model, q)[feet, 2]
    q[model.coordinate_id(f"{root}_tz")] -= z.min()
    return q


# ---------------------------------------------------------------------------------------------

class Subject:
    """A human subject: anthropometry -> named parameters -> the 45-body Model.

    Parameters
    ----------
    height : float, m (0.5 - 2.5). mass : float, kg (10 - 300). sex : ``"male"`` or ``"female"``.
    overrides : mapping parameter name -> value (SI). An override of a primary quantity (a
        segment length, a table ratio) propagates to everything derived from it; an override
        of a derived quantity replaces it (and propagates further down). ``subject.height`` and
        ``subject.mass`` may be given here too.

    Raises
    ------
    SubjectError
        unknown override names (with close matches), impossible values (naming the parameter),
        height/mass/sex out of range.
    """

    def __init__(self, height: float = 1.75, mass: float = 77.7, sex: str = "male",
                 overrides: Mapping[str, float] | None = None):
        overrides = dict(overrides or {})
        height = overrides.pop("subject.height", height)
        mass = overrides.pop("subject.mass", mass)
        try:
            height, mass = float(height), float(mass)
        except (TypeError, ValueError):
            raise SubjectError(f"height {height!r} and mass {mass!r} must be numbers") from None
        if not (0.5 <= height <= 2.5):
            raise SubjectError(f"height {height} m is outside 0.5 - 2.5 m")
        if not (10.0 <= mass <= 300.0):
            raise SubjectError(f"mass {mass} kg is outside 10 - 300 kg")
        if sex not in ("male", "female"):
            raise SubjectError(f"sex {sex!r} must be 'male' or 'female'")
        self.height, self.mass, self.sex = height, mass, sex
        self.overrides = {str(k): v for k, v in overrides.items()}
        b = _Builder(self.overrides)
        self._body_specs, self._points, self._radius = _build(b, height, mass, sex)
        b.check_unknown()
        self._parameters = ParameterSet(b.params)

    # -- public ----------------------------------------------------------------------------
    @property
    def parameters(self) -> ParameterSet:
        return self._parameters

    def with_overrides(self, overrides: Mapping[str, float]) -> "Subject":
        """A new subject with these overrides added to (and replacing) the current ones."""
        merged = dict(self.overrides)
        merged.update(overrides)
        return Subject(self.height, self.mass, self.sex, merged)

    def model(self, name: str = "hbe_default") -> Model:
        """The 45-body SE(3) tree, all 270 coordinates free, with the subject's physiology
        (passive joint properties, ranges of motion, equivalent muscles, regions, sites)."""
        charts = [joint_charts(sp.joint) for sp in self._body_specs]
        return Model.from_bodies(self._body_specs, name=name, subject=self).replace(
            joint_sequence=[c[0] for c in charts], joint_sequence_alt=[c[1] for c in charts], **self.physiology())

    def seated_pose(self) -> np.ndarray:
        """:func:`seated_pose` of this subject's model."""
        return seated_pose(self.model())

    def physiology(self) -> dict:
        """The Model's physiology arrays (see :class:`~hbe_sym.body.model.Model`), per joint and
        coordinate slot, from the named parameters ``passive.*``, ``range.*`` and ``muscle.*``, and
        the sites from the named points."""
        v = self._parameters.value
        joints = [sp.joint for sp in self._body_specs]
        nb = len(joints)
        out = {k: np.zeros((nb, 6)) for k in ("joint_stiffness", "joint_damping", "joint_beta")}
        out["joint_limit"] = np.full((nb, 6), np.inf)
        out["joint_range"] = np.tile([-np.inf, np.inf], (nb, 6, 1))
        out["joint_end_range"] = np.broadcast_to(np.array(Model.END_RANGE_DEFAULT), (nb, 6, 2, 3)).copy()
        out["joint_muscle"] = np.broadcast_to(np.array(Model.MUSCLE_DEFAULT),
                                              (nb, 6, 2, len(Model.MUSCLE_FIELDS))).copy()
        for j, jn in enumerate(joints):
            for k, suffix in enumerate(COORD_SUFFIXES):
                c = f"{jn}_{suffix}"
                out["joint_stiffness"][j, k] = v(f"passive.{c}.stiffness")
                if suffix[0] == "r":
                    out["joint_damping"][j, k] = v(f"passive.{c}.alpha")
                    out["joint_beta"][j, k] = v(f"passive.{c}.beta")
                    out["joint_range"][j, k] = (v(f"range.{c}.min"), v(f"range.{c}.max"))
                    for d, end in enumerate(("min", "max")):
                        out["joint_end_range"][j, k, d] = [v(f"passive.{c}.end_{end}.{f}") for f in ("K", "w", "tau")]
                    for d, dn in enumerate(("pos", "neg")):
                        out["joint_muscle"][j, k, d] = [v(f"muscle.{c}.{dn}.{f}") for f in Model.MUSCLE_FIELDS]
                else:
                    out["joint_damping"][j, k] = v(f"passive.{c}.damping")
                    out["joint_limit"][j, k] = v(f"passive.{c}.limit")
        out["joint_region"] = [joint_region(jn) for jn in joints]
        bodies = [sp.name for sp in self._body_specs]
        sites = list(self._points.items())
        out["site_names"] = [n for n, _ in sites]
        out["site_body"] = [bodies.index(b) for _, (b, _) in sites]
        out["site_pos"] = np.reshape([p for _, (_, p) in sites], (-1, 3))
        out["site_radius"] = np.array([self._radius.get(n, 0.0) for n, _ in sites], float)
        return out

    @property
    def points(self) -> dict:
        """Named points: name -> (body, (3,) position in the body frame, m).

        Contact spheres ``contact.<name>`` on every body (their radii: :meth:`contact_spheres`),
        the foot-sole points ``contact.<side>.heel|mt1|mt5|toe_tip`` among them, belt routing
        points ``belt.<name>``, and the anatomical landmarks ``landmark.<name>`` (the vertex, ASIS,
        PSIS, femoral and humeral epicondyles, malleoli, heel, toe, acromion, wrist styloids, C7,
        head; :data:`PLUG_IN_GAIT` maps the Plug-in Gait marker names to them).
        """
        return dict(self._points)

    def contact_points(self) -> dict:
        """The foot-sole points that carry a standing body: ``contact.<side>.heel|mt1|mt5|toe_tip``
        -> (body, position)."""
        feet = {f"contact.{s}.{p}" for s in SIDES for p in ("heel", "mt1", "mt5", "toe_tip")}
        return {k: v for k, v in self._points.items() if k in feet}

    def contact_spheres(self) -> dict:
        """Every contact site: ``contact.<name>`` -> (body, (3,) centre in the body frame, radius)
        (radius 0: the foot-sole points)."""
        return {k: (b, p, self._radius.get(k, 0.0)) for k, (b, p) in self._points.items() if k.startswith("contact.")}

    def coordinate_arrays(self, model: Model | None = None) -> dict:
        """Per-coordinate parameter arrays in ``model.coordinate_names`` order (for the simulator).

        Keys: ``rotational`` (bool), ``stiffness``, ``damping`` (translational c, rotational
        alpha), ``beta``, ``limit`` (translational, m; NaN for rotational), ``range_min``,
        ``range_max`` (rotational, rad; NaN for translational), and per muscle direction
        ``F0_pos``, ``F0_neg``, ``a_pos``, ``a_neg``, ``b_pos``, ``b_neg``, ``v_max_pos``,
        ``v_max_neg``, ``gamma_pos``, ``gamma_neg``, ``tau_pos``, ``tau_neg`` (NaN for translational).
        """
        model = model or self.model()
        v = self._parameters.value
        n = model.nq
        keys = ["stiffness", "damping", "beta", "limit", "range_min", "range_max"]
        mkeys = ["F0", "a", "b", "v_max", "gamma", "tau"]
        out = {k: np.full(n, np.nan) for k in keys}
        out["rotational"] = np.zeros(n, bool)
        for mk in mkeys:
            for d in ("pos", "neg"):
                out[f"{mk}_{d}"] = np.full(n, np.nan)
        for i, c in enumerate(model.coordinate_names):
            out["stiffness"][i] = v(f"passive.{c}.stiffness")
            if c[-2] == "r":
                out["rotational"][i] = True
                out["damping"][i] = v(f"passive.{c}.alpha")
                out["beta"][i] = v(f"passive.{c}.beta")
                out["range_min"][i] = v(f"range.{c}.min")
                out["range_max"][i] = v(f"range.{c}.max")
                for mk in mkeys:
                    for d in ("pos", "neg"):
                        out[f"{mk}_{d}"][i] = v(f"muscle.{c}.{d}.{mk}")
            else:
                out["damping"][i] = v(f"passive.{c}.damping")
                out["limit"][i] = v(f"passive.{c}.limit")
                out["beta"][i] = 0.0
        return out

    # -- files -----------------------------------------------------------------------------
    def to_toml(self, path, overwrite: bool = False) -> None:
        """Write ``height``, ``mass``, ``sex`` and ``[overrides]`` as readable TOML.

        An existing file is not replaced unless ``overwrite=True``.
        """
        import tomli_w
        if Path(path).exists() and not overwrite:
            raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
        doc = {"height": self.height, "mass": self.mass, "sex": self.sex,
               "overrides": {k: float(v) for k, v in self.overrides.items()}}
        text = "# HBE-Sym subject (hbe_sym.body.subject.Subject); SI units\n" + tomli_w.dumps(doc)
        Path(path).write_text(text, encoding="utf-8")

    @classmethod
    def from_toml(cls, path) -> "Subject":
        """Read a subject file (see :meth:`to_toml`); errors name the file and the problem."""
        path = Path(path)
        try:
            doc = tomllib.loads(path.read_text(encoding="utf-8"))
        except OSError as e:
            raise SubjectError(f"{path}: cannot read subject file ({e})") from None
        except tomllib.TOMLDecodeError as e:
            raise SubjectError(f"{path}: malformed TOML: {e}") from None
        from .tomlio import check_keys

        check_keys(f"{path}: top level", doc, {"height", "mass", "sex", "overrides"}, SubjectError)
        for k in ("height", "mass"):
            if k in doc and (isinstance(doc[k], bool) or not isinstance(doc[k], (int, float))):
                raise SubjectError(f"{path}: {k} must be a number, got {doc[k]!r}")
        if "sex" in doc and not isinstance(doc["sex"], str):
            raise SubjectError(f"{path}: sex must be a string, got {doc['sex']!r}")
        ov = doc.get("overrides", {})
        if not isinstance(ov, dict):
            raise SubjectError(f"{path}: [overrides] must be a table of name = number")
        flat = {}

        def walk(prefix, d):  # accept both quoted dotted keys and nested tables
            for k, v in d.items():
                name = f"{prefix}.{k}" if prefix else k
                if isinstance(v, dict):
                    walk(name, v)
                elif isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise SubjectError(f"{path}: override {name} must be a number, got {v!r}")
                else:
                    flat[name] = float(v)
        walk("", ov)
        try:
            return cls(doc.get("height", 1.75), doc.get("mass", 77.7), doc.get("sex", "male"), flat)
        except SubjectError as e:
            raise SubjectError(f"{path}: {e}") from None

    def __repr__(self) -> str:
        return (f"Subject(height={self.height}, mass={self.mass}, sex={self.sex!r}, "
                f"{len(self.overrides)} overrides, {len(self._parameters)} parameters)")


# ---------------------------------------------------------------------------------------------
# the construction, in dependency order

def _build(b: _Builder, H: float, M: float, sex: str):
    D = b.define
    D("subject.height", H, "m", "subject input", "stature", "positive")
    D("subject.mass", M, "kg", "subject input", "body mass", "positive")

    # -- constants -------------------------------------------------------------------------
    C = {}
    for row in _read_csv("constants.csv"):
        unit = row["unit"]
        val = float(row[sex])
        if unit == "H":
            desc = f"{row['description']} (fraction of stature)"
            C[row["name"]] = D(row["name"], val, "1", row["source"], desc)
        else:
            if unit == "1":
                check = "nonneg"
            elif unit in ("kg", "m", "s", "Pa") and not row["name"].endswith("_offset"):
                check = "positive"
            else:
                check = "any"
            C[row["name"]] = D(row["name"], val, unit, row["source"], row["description"], check)
    H_ref = C["deleva.reference_stature"]
    s = D("geometry.stature_scale", H / H_ref, "1", "derived: subject.height / deleva.reference_stature",
          "length scale factor of all reference-stature lengths", "positive")

    # -- de Leva Table 4 ---------------------------------------------------------------------
    T = {}
    for row in _read_csv("deleva_1996_table4.csv"):
        if row["sex"] != sex:
            continue
        g = row["segment"]
        src = f"{row['source']} ({sex}, {row['endpoints']})"
        T[g] = {
            "length": D(f"deleva.{g}.length", float(row["length_mm"]) / 1000, "m", src,
                        f"{g} length {row['endpoints']} at the reference stature", "positive"),
            "mass": D(f"deleva.{g}.mass_fraction", float(row["mass_pct"]) / 100, "1", src,
                      f"{g} mass / body mass", "fraction"),
            "com": D(f"deleva.{g}.com_fraction", float(row["com_pct"]) / 100, "1", src,
                     f"{g} CM distance from {row['endpoints'].split('-')[0]} / length", "fraction"),
            "r_sag": D(f"deleva.{g}.r_sagittal", float(row["r_sag_pct"]) / 100, "1", src,
                       f"{g} radius of gyration about the sagittal (antero-posterior) axis / length", "positive"),
            "r_trans": D(f"deleva.{g}.r_transverse", float(row["r_trans_pct"]) / 100, "1", src,
                         f"{g} radius of gyration about the transverse (medio-lateral) axis / length", "positive"),
            "r_long": D(f"deleva.{g}.r_longitudinal", float(row["r_long_pct"]) / 100, "1", src,
                        f"{g} radius of gyration about the longitudinal axis / length", "positive"),
        }
    frac_sum = (T["head"]["mass"] + T["upt"]["mass"] + T["mpt"]["mass"] + T["lpt"]["mass"]
                + 2 * sum(T[g]["mass"] for g in LIMB_SEGMENTS))
    fsum = D("deleva.mass_fraction_sum", frac_sum, "1",
             "derived: head + upt + mpt + lpt + 2 (upper_arm + forearm + hand + thigh + shank + foot)",
             "sum of de Leva's mass fractions (used to normalise them)", "positive")

    def seg_mass(g):
        return M * T[g]["mass"] / fsum

    mass_src = "derived: deleva.{g}.mass_fraction / deleva.mass_fraction_sum * subject.mass"

    # -- spine level table -----------------------------------------------------------------------
    levels = _read_csv("spine_levels.csv")
    column = [r["body"] for r in levels]
    assert column == ["pelvis", *LUMBAR, *THORACIC, *CERVICAL, "head"], column
    vbh, disc, area = {}, {}, {}
    for r in levels:
        body, joint = r["body"], r["joint"]
        vbh[body] = D(f"spine.{body}.bony_height", float(r["vbh_mm"]) / 1000, "m", r["geometry_source"],
                      f"height of {body} between its joints' discs at the reference stature", "positive")
        if float(r["disc_mm"]) > 0:
            disc[joint] = D(f"spine.{joint}.disc_height", float(r["disc_mm"]) / 1000, "m", r["geometry_source"],
                            f"height of the {joint} disc at the reference stature", "positive")
            area[joint] = D(f"spine.{joint}.disc_area", float(r["disc_area_mm2"]) * 1e-6, "m^2",
                            r["geometry_source"], f"endplate area of the {joint} disc at the reference stature",
                            "positive")
    joint_of = {r["body"]: r["joint"] for r in levels}
    weights = []
    for k, body in enumerate(column):
        below = disc.get(joint_of[body], 0.0) / 2
        above = disc.get(joint_of[column[k + 1]], 0.0) / 2 if k + 1 < len(column) else 0.0
        weights.append(below + vbh[body] + above)
    wsum = sum(weights)

    # -- legs and the vertical stack -------------------------------------------------------------
    L = {}   # segment lengths per body
    for side in SIDES:
        for g in LIMB_SEGMENTS:
            L[f"{g}_{side}"] = D(f"segment.{g}_{side}.length", T[g]["length"] * s, "m",
                                 f"derived: deleva.{g}.length * geometry.stature_scale",
                                 f"{g} length ({'heel-toe tip' if g == 'foot' else 'joint to joint'})", "positive")
    ankle_h, foot_w = {}, {}
    for side in SIDES:
        ankle_h[side] = D(f"segment.foot_{side}.ankle_height", C["anthro.ankle_height"] * H, "m",
                          "derived: anthro.ankle_height * subject.height", "ankle centre above the sole", "positive")
        foot_w[side] = D(f"segment.foot_{side}.width", C["anthro.foot_width"] * H, "m",
                         "derived: anthro.foot_width * subject.height", "foot breadth", "positive")
    leg = {side: ankle_h[side] + L[f"shank_{side}"] + L[f"thigh_{side}"] for side in SIDES}
    hip_h = D("geometry.hip_height", max(leg.values()), "m",
              "derived: max over sides of (ankle height + shank length + thigh length)",
              "height of the hip-centre midpoint (pelvis origin) in the standing pose", "positive")
    col = D("geometry.column_length", H - hip_h, "m", "derived: subject.height - geometry.hip_height",
            "straight column from the hip centres to the vertex", "positive")
    span = {}
    for body, w in zip(column, weights):
        span[body] = D(f"segment.{body}.length", col * w / wsum, "m",
                       "derived: geometry.column_length * level span / sum of level spans (spine.*.bony_height, "
                       "spine.*.disc_height; straight column, White & Panjabi curvature neglected)",
                       f"vertical span of {body} from its joint to the next one up"
                       + (" (the vertex)" if body == "head" else ""), "positive")

    # -- masses ----------------------------------------------------------------------------------
    m = {}

    def mass(body, value, source, desc=""):
        m[body] = D(f"segment.{body}.mass", value, "kg", source, desc or f"mass of {body}", "positive")
        return m[body]

    for side in SIDES:
        for g in ("upper_arm", "forearm", "hand", "thigh", "shank"):
            mass(f"{g}_{side}", seg_mass(g), mass_src.format(g=g))
        foot_total = D(f"segment.foot_{side}.deleva_mass", seg_mass("foot"), "kg", mass_src.format(g="foot"),
                       "de Leva foot (foot + toes) mass", "positive")
        toes = mass(f"toes_{side}", C["mass.toes_share"] * foot_total, "derived: mass.toes_share * deleva foot mass")
        mass(f"foot_{side}", foot_total - toes, "derived: deleva foot mass - toes mass")
    head_neck = D("segment.head.deleva_mass", seg_mass("head"), "kg", mass_src.format(g="head"),
                  "de Leva head + neck mass", "positive")
    neck = D("segment.neck.mass", C["mass.neck_share"] * head_neck, "kg",
             "derived: mass.neck_share * segment.head.deleva_mass", "neck mass (cervical bodies C7..C1)", "positive")
    mass("head", head_neck - neck, "derived: segment.head.deleva_mass - segment.neck.mass")
    neck_span = sum(span[v] for v in CERVICAL)
    for v in CERVICAL:
        mass(v, neck * span[v] / neck_span, "derived: segment.neck.mass * span / sum of C7..C1 spans")
    sub = {g: D(f"segment.{g}.mass", seg_mass(g), "kg", mass_src.format(g=g), f"de Leva {g} mass", "positive")
           for g in ("upt", "mpt", "lpt")}
    for side in SIDES:
        mass(f"clavicle_{side}", C["mass.clavicle"] * M, "derived: mass.clavicle * subject.mass (from de Leva UPT)")
        mass(f"scapula_{side}", C["mass.scapula"] * M, "derived: mass.scapula * subject.mass (from de Leva UPT)")
    mass("coccyx", C["mass.coccyx"] * M, "derived: mass.coccyx * subject.mass (from de Leva LPT)")
    shoulder = sum(m[f"{g}_{sd}"] for g in ("clavicle", "scapula") for sd in SIDES)
    left = {"upt": sub["upt"] - shoulder, "mpt": sub["mpt"], "lpt": sub["lpt"] - m["coccyx"]}
    for g, bodies in TRUNK_SPLIT.items():
        if left[g] <= 0:
            raise SubjectError(f"segment.{g}.mass = {sub[g]:g} kg leaves nothing for the spinal bodies "
                               "after the shoulder girdle / coccyx share")
        tot = sum(span[v] for v in bodies)
        for v in bodies:
            extra = (" - clavicle and scapula masses" if g == "upt" else " - coccyx mass" if g == "lpt" else "")
            mass(v, left[g] * span[v] / tot, f"{TRUNK_SPLIT_SOURCE}; (segment.{g}.mass{extra}) * span / "
                                            f"sum of {bodies[0]}..{bodies[-1]} spans")

    # -- body COM and inertia --------------------------------------------------------------------
    specs_com, specs_I = {}, {}

    def com(body, xyz, source):
        specs_com[body] = tuple(D(f"segment.{body}.com_{a}", v, "m", source, f"COM of {body}, body frame, {a}")
                                for a, v in zip("xyz", xyz))

    def inertia(body, dxyz, source):
        specs_I[body] = tuple(D(f"segment.{body}.inertia_{a}", v, "kg m^2", source,
                                f"moment of inertia of {body} about its COM, body axis {a[0]}", "positive")
                              for a, v in zip(("xx", "yy", "zz"), dxyz))
        b.check_inertia(body)

    for side in SIDES:
        for g in ("upper_arm", "forearm", "hand", "thigh", "shank"):
            body, Lg, t = f"{g}_{side}", L[f"{g}_{side}"], T[g]
            com(body, (0.0, 0.0, -t["com"] * Lg), f"derived: -deleva.{g}.com_fraction * segment.{body}.length")
            inertia(body, [m[body] * (t[r] * Lg) ** 2 for r in ("r_sag", "r_trans", "r_long")],
                    f"derived: mass * (r * length)^2 with r = deleva.{g}.r_sagittal (xx), r_transverse (yy), "
                    "r_longitudinal (zz)")
    # head: the head proper gets the de Leva head+neck CM and radii, corrected for the neck
    z = {}  # world heights of the spinal body origins
    acc = hip_h
    for body in column:
        z[body] = acc
        acc += span[body]
    z_vertex = acc
    for v in CERVICAL:
        com(v, (0.0, 0.0, span[v] / 2), "derived: mid-span of the level (uniform neck cylinder)")
    rn = C["anthro.neck_radius"] * H
    for v in CERVICAL:
        h = span[v]
        inertia(v, [m[v] * (rn ** 2 / 4 + h ** 2 / 12)] * 2 + [m[v] * rn ** 2 / 2],
                "derived: solid cylinder of radius anthro.neck_radius * H and height = span")
    L_head = D("segment.head.deleva_length", T["head"]["length"] * s, "m",
               "derived: deleva.head.length * geometry.stature_scale", "vertex to mid-gonion length", "positive")
    z_hn = z_vertex - T["head"]["com"] * L_head
    z_neck = sum(m[v] * (z[v] + specs_com[v][2]) for v in CERVICAL) / neck
    z_head = (head_neck * z_hn - neck * z_neck) / m["head"]
    com("head", (0.0, 0.0, z_head - z["head"]),
        "derived: de Leva head+neck CM (deleva.head.com_fraction below the vertex) minus the neck's share")
    t = T["head"]
    inertia("head", [m["head"] * (t[r] * L_head) ** 2 for r in ("r_sag", "r_trans", "r_long")],
            "derived: segment.head.mass * (r * segment.head.deleva_length)^2, r = deleva.head radii "
            "(sagittal -> xx, transverse -> yy, longitudinal -> zz)")
    # trunk slices: cross-sectional radii of the de Leva subsegment + the slice's own thickness
    for g, bodies in TRUNK_SPLIT.items():
        Lg = D(f"segment.{g}.length", T[g]["length"] * s, "m", f"derived: deleva.{g}.length * geometry.stature_scale",
               f"de Leva {g} length", "positive")
        kx2 = (T[g]["r_sag"] * Lg) ** 2 - Lg ** 2 / 12
        ky2 = (T[g]["r_trans"] * Lg) ** 2 - Lg ** 2 / 12
        kz2 = (T[g]["r_long"] * Lg) ** 2
        for v in bodies:
            h = span[v]
            com(v, (0.0, 0.0, h / 2), "derived: mid-span of the level (uniform trunk slice on the column axis)")
            inertia(v, [m[v] * (kx2 + h ** 2 / 12), m[v] * (ky2 + h ** 2 / 12), m[v] * min(kz2, kx2 + ky2)],
                    f"derived: trunk slice, I_xx = m ((deleva.{g}.r_sagittal L)^2 - L^2/12 + h^2/12), I_yy likewise "
                    f"with r_transverse, I_zz = m (deleva.{g}.r_longitudinal L)^2 capped at the lamina bound; "
                    f"L = segment.{g}.length, h = span")
    # coccyx: a small rod hanging from the sacrococcygeal joint
    lc = C["anthro.coccyx_length"] * H
    com("coccyx", (0.0, 0.0, -lc / 2), "derived: half of anthro.coccyx_length * H below the joint")
    rc = lc / 3
    inertia("coccyx", [m["coccyx"] * (3 * rc ** 2 + lc ** 2) / 12] * 2 + [m["coccyx"] * rc ** 2 / 2],
            "derived: solid cylinder, length anthro.coccyx_length * H, radius length / 3")
    # shoulder girdle
    ret, ele = math.radians(C["anthro.clavicle_retraction"]), math.radians(C["anthro.clavicle_elevation"])
    clav = {}
    for side in SIDES:
        sg = _mirror(side)
        Lc = D(f"segment.clavicle_{side}.length", C["anthro.clavicle_length"] * H, "m",
               "derived: anthro.clavicle_length * subject.height", "SC to AC joint distance", "positive")
        v = np.array([-math.sin(ret) * math.cos(ele), sg * math.cos(ret) * math.cos(ele), math.sin(ele)]) * Lc
        clav[side] = v
        com(f"clavicle_{side}", v / 2, "derived: midpoint of the SC-AC line (anthro.clavicle_* angles)")
        r = C["anthro.clavicle_radius"] * H
        mc = m[f"clavicle_{side}"]
        i_end = mc * (3 * r ** 2 + Lc ** 2) / 12
        inertia(f"clavicle_{side}", [i_end, mc * r ** 2 / 2, i_end],
                "derived: rod of length segment.clavicle.length and radius anthro.clavicle_radius * H along y")
        com(f"scapula_{side}", (C["anthro.scapula_com_x"] * H, sg * C["anthro.scapula_com_y"] * H,
                                C["anthro.scapula_com_z"] * H), "derived: anthro.scapula_com_* * subject.height")
        wx, wy, wz = (C["anthro.scapula_thickness"] * H, C["anthro.scapula_width"] * H, C["anthro.scapula_height"] * H)
        ms = m[f"scapula_{side}"]
        inertia(f"scapula_{side}", [ms * (wy ** 2 + wz ** 2) / 12, ms * (wx ** 2 + wz ** 2) / 12,
                                    ms * (wx ** 2 + wy ** 2) / 12],
                "derived: box of anthro.scapula_thickness, _width, _height * subject.height")
    # foot and toes
    foot_geom = {}
    for side in SIDES:
        sg = _mirror(side)
        Lf, ha, fw = L[f"foot_{side}"], ankle_h[side], foot_w[side]
        x_heel = -C["anthro.heel_to_ankle"] * Lf
        x_mtp = x_heel + C["anthro.mtp1_position"] * Lf
        z_mtp = -ha + C["anthro.mtp_height"] * ha
        foot_geom[side] = (x_heel, x_mtp, z_mtp)
        t = T["foot"]
        mf, mt = m[f"foot_{side}"], m[f"toes_{side}"]
        lt = Lf + x_heel - x_mtp
        x_toes_com = x_mtp + lt / 2
        x_all = x_heel + t["com"] * Lf
        com(f"foot_{side}", ((x_all * (mf + mt) - mt * x_toes_com) / mf, 0.0, -ha + C["anthro.foot_com_height"] * ha),
            "derived: de Leva foot CM (deleva.foot.com_fraction from the heel) minus the toes' share; "
            "height anthro.foot_com_height * ankle height above the sole")
        inertia(f"foot_{side}", [mf * (t[r] * Lf) ** 2 for r in ("r_long", "r_trans", "r_sag")],
                "derived: segment.foot.mass * (r * segment.foot.length)^2 with longitudinal -> xx, transverse -> yy, "
                "sagittal -> zz (toes' contribution neglected)")
        tz = 2 * C["anthro.mtp_height"] * ha
        com(f"toes_{side}", (lt / 2, 0.0, 0.0), "derived: middle of the toes (MTP joint to toe tip)")
        inertia(f"toes_{side}", [mt * (fw ** 2 + tz ** 2) / 12, mt * (lt ** 2 + tz ** 2) / 12,
                                 mt * (lt ** 2 + fw ** 2) / 12],
                "derived: box of toe length x foot width x twice the MTP height")

    # -- joint placements ------------------------------------------------------------------------
    jpos = {}

    def place(joint, xyz, source):
        jpos[joint] = tuple(D(f"joint.{joint}.pos_{a}", v, "m", source,
                              f"{joint} joint centre in the parent body frame, {a}") for a, v in zip("xyz", xyz))

    place("pelvis", (0.0, 0.0, hip_h), "derived: (0, 0, geometry.hip_height): the pelvis origin (hip-centre "
                                       "midpoint) in the world, soles on z = 0")
    place("sacrococcygeal", (C["anthro.coccyx_x"] * H, 0.0, C["anthro.coccyx_z"] * H),
          "derived: anthro.coccyx_x, anthro.coccyx_z * subject.height")
    for k in range(1, len(column)):
        body, below = column[k], column[k - 1]
        place(joint_of[body], (0.0, 0.0, span[below]), f"derived: (0, 0, segment.{below}.length), straight column")
    pw = D("segment.pelvis.inter_asis_width", C["anthro.inter_asis_width"] * H, "m",
           "derived: anthro.inter_asis_width * subject.height", "inter-ASIS width", "positive")
    hjc_y = D("segment.pelvis.hip_half_width", C["anthro.hjc_lateral_slope"] * pw + C["anthro.hjc_lateral_offset"],
              "m", "derived: anthro.hjc_lateral_slope * inter-ASIS width + anthro.hjc_lateral_offset "
                   "(Harrington et al. 2007)", "lateral offset of each hip joint centre from the midline", "positive")
    for side in SIDES:
        sg = _mirror(side)
        place(f"hip_{side}", (0.0, sg * hjc_y, 0.0), "derived: (0, +/- segment.pelvis.hip_half_width, 0)")
        place(f"knee_{side}", (0.0, 0.0, -L[f"thigh_{side}"]), f"derived: (0, 0, -segment.thigh_{side}.length)")
        place(f"ankle_{side}", (0.0, 0.0, -L[f"shank_{side}"]), f"derived: (0, 0, -segment.shank_{side}.length)")
        x_heel, x_mtp, z_mtp = foot_geom[side]
        place(f"metatarsophalangeal_{side}", (x_mtp, 0.0, z_mtp),
              "derived: heel + anthro.mtp1_position * foot length; anthro.mtp_height * ankle height above the sole")
        place(f"sternoclavicular_{side}", (C["anthro.sc_x"] * H, sg * C["anthro.sc_y"] * H, C["anthro.sc_z"] * H),
              "derived: anthro.sc_x, sc_y, sc_z * subject.height (in the T1 frame)")
        place(f"acromioclavicular_{side}", tuple(clav[side]),
              "derived: segment.clavicle.length along anthro.clavicle_retraction / _elevation")
        place(f"glenohumeral_{side}", (C["anthro.gh_x"] * H, sg * C["anthro.gh_y"] * H, C["anthro.gh_z"] * H),
              "derived: anthro.gh_x, gh_y, gh_z * subject.height (in the scapula frame)")
        place(f"elbow_{side}", (0.0, 0.0, -L[f"upper_arm_{side}"]),
              f"derived: (0, 0, -segment.upper_arm_{side}.length)")
        place(f"wrist_{side}", (0.0, 0.0, -L[f"forearm_{side}"]), f"derived: (0, 0, -segment.forearm_{side}.length)")

    # -- points ----------------------------------------------------------------------------------
    points = {}

    def point(name, body, xyz, source, desc):
        points[name] = (body, np.array([D(f"{name}.{a}", v, "m", source, f"{desc}, {body} frame, {a}")
                                        for a, v in zip("xyz", xyz)]))

    point("landmark.vertex", "head", (0.0, 0.0, span["head"]), "derived: (0, 0, segment.head.length)",
          "top of the head")
    for side in SIDES:
        sg = _mirror(side)
        x_heel, x_mtp, z_mtp = foot_geom[side]
        Lf, ha, fw = L[f"foot_{side}"], ankle_h[side], foot_w[side]
        point(f"contact.{side}.heel", f"foot_{side}", (x_heel, 0.0, -ha),
              "derived: anthro.heel_to_ankle * foot length behind the ankle, on the sole", "heel contact point")
        point(f"contact.{side}.mt1", f"foot_{side}", (x_mtp, -sg * C["anthro.mt1_medial"] * fw, -ha),
              "derived: anthro.mtp1_position, anthro.mt1_medial; on the sole", "first metatarsal head")
        point(f"contact.{side}.mt5", f"foot_{side}",
              (x_heel + C["anthro.mtp5_position"] * Lf, sg * C["anthro.mt5_lateral"] * fw, -ha),
              "derived: anthro.mtp5_position, anthro.mt5_lateral; on the sole", "fifth metatarsal head")
        point(f"contact.{side}.toe_tip", f"toes_{side}",
              (Lf + x_heel - x_mtp, -sg * C["anthro.toe_tip_medial"] * fw, -(z_mtp + ha)),
              "derived: heel + segment.foot.length (de Leva TTIP), anthro.toe_tip_medial; on the sole", "toe tip")

    # contact spheres on every body and belt routing points (contact_sites.csv): centres on the
    # skin's side of the landmarks, sphere surfaces on the skin
    radius = {}
    for row in _read_csv("contact_sites.csv"):
        for side in (SIDES if row["side"] == "s" else ("",)):
            sg = _mirror(side) if side else 1.0
            name = row["name"].format(s=side)
            # a pair on a limb sits on that side's body; on a midline body (pelvis, T5, head) on it
            body = row["body"] + (f"_{side}" if side and row["body"] in LIMB_BODIES else "")
            xyz = (float(row["x_H"]) * H, sg * float(row["y_H"]) * H, float(row["z_H"]) * H)
            src = f"derived: contact_sites.csv fraction of stature * subject.height ({row['source']})"
            point(name, body, xyz, src, row["description"])
            if float(row["radius_H"]) > 0:
                radius[name] = D(f"{name}.radius", float(row["radius_H"]) * H, "m",
                                 f"derived: contact_sites.csv radius_H * subject.height ({row['source']})",
                                 f"radius of the contact sphere {row['description']}", "positive")

    # anatomical landmarks where the standard marker sets put their markers (ISB recommendations,
    # Wu et al. 2002 J Biomech 35:543 and 2005 J Biomech 38:981; Vicon Plug-in Gait marker
    # placement: PLUG_IN_GAIT maps its names): bony points derived from the skeleton's own joint
    # centres and segment lengths (de Leva 1996) and the widths of constants.csv, y mirrored
    # (lateral is +y on the left); pelvis after Harrington et al. 2007 J Biomech 40:595 (hip
    # centre = ASIS midpoint + (-0.24 PD - 9.9 mm, -0.30 PW - 10.9 mm) antero-posterior and
    # vertical)
    pd = D("segment.pelvis.depth", C["anthro.pelvis_depth"] * H, "m", "derived: anthro.pelvis_depth * subject.height",
           "pelvis depth (ASIS midpoint to PSIS midpoint)", "positive")
    asis_x = 0.24 * pd + 0.0099
    asis_z = 0.30 * pw + 0.0109
    harrington = "derived: Harrington et al. 2007 hip-centre regression inverted (0.24 PD + 9.9 mm forward, 0.30 PW + 10.9 mm up)"
    for side in SIDES:
        sg = _mirror(side)
        x_heel, x_mtp, z_mtp = foot_geom[side]
        ha = ankle_h[side]
        lm = f"landmark.{side}."
        point(lm + "asis", "pelvis", (asis_x, sg * pw / 2, asis_z),
              f"{harrington}, +/- inter-ASIS width / 2", "anterior superior iliac spine")
        point(lm + "psis", "pelvis", (asis_x - pd, sg * C["anthro.inter_psis_width"] * H / 2, asis_z),
              "derived: the ASIS moved back by segment.pelvis.depth, +/- anthro.inter_psis_width * H / 2 "
              "(PSIS at the ASIS height: pelvic tilt neglected)", "posterior superior iliac spine")
        for what, body, length, width, desc in (
                ("knee", f"thigh_{side}", L[f"thigh_{side}"], "knee_width", "femoral epicondyle"),
                ("ankle", f"shank_{side}", L[f"shank_{side}"], "ankle_width", "malleolus"),
                ("elbow", f"upper_arm_{side}", L[f"upper_arm_{side}"], "elbow_width", "humeral epicondyle")):
            half = C[f"anthro.{width}"] * H / 2
            for tag, sign in (("lateral", 1.0), ("medial", -1.0)):
                point(f"{lm}{what}_{tag}", body, (0.0, sign * sg * half, -length),
                      f"derived: the {what} centre (0, 0, -segment.{body}.length) +/- anthro.{width} * H / 2",
                      f"{tag} {desc}")
        half = C["anthro.wrist_width"] * H / 2
        # palms forward: the radius (thumb side) is lateral
        for tag, sign in (("radial", 1.0), ("ulnar", -1.0)):
            point(f"{lm}wrist_{tag}", f"forearm_{side}", (0.0, sign * sg * half, -L[f"forearm_{side}"]),
                  f"derived: the wrist centre (0, 0, -segment.forearm_{side}.length) +/- anthro.wrist_width * H / 2",
                  f"{tag} styloid process")
        # Plug-in Gait: the toe marker on the second metatarsal head, the heel marker on the
        # calcaneus at the same height above the sole
        z_dorsum = -ha + 2 * C["anthro.mtp_height"] * ha
        point(lm + "toe", f"foot_{side}", (x_mtp, 0.0, z_dorsum),
              "derived: over the MTP joint line on the dorsum, twice anthro.mtp_height * ankle height above the sole",
              "second metatarsal head (dorsal)")
        point(lm + "heel", f"foot_{side}", (x_heel, 0.0, z_dorsum),
              "derived: back of the heel (anthro.heel_to_ankle * foot length behind the ankle) at the toe marker's height",
              "posterior calcaneus")
        point(lm + "acromion", f"scapula_{side}", (0.0, 0.0, 0.0),
              "derived: the acromioclavicular joint centre (the scapula's origin)", "acromioclavicular joint")
    # the skin over C7 and the head markers (temples, back of the head) on the contact spheres' surfaces
    c7, r7 = points["contact.back.C7"][1], radius["contact.back.C7"]
    point("landmark.c7", "C7", (c7[0] - r7, c7[1], c7[2]),
          "derived: the surface of the contact.back.C7 sphere behind its centre", "spinous process of C7")
    for side in SIDES:
        sg = _mirror(side)
        for tag, sphere, sx in (("front", "contact.head.forehead", 1.0), ("back", "contact.head.occiput", -1.0)):
            c, r = points[sphere][1], radius[sphere]
            point(f"landmark.head.{side}.{tag}", "head",
                  (c[0] + sx * r * math.cos(math.radians(30.0)), sg * r * math.sin(math.radians(30.0)), c[2]),
                  f"derived: the surface of the {sphere} sphere, 30 degrees to the side",
                  f"{tag} head marker ({'temple' if tag == 'front' else 'back of the head'})")

    # -- the bodies --------------------------------------------------------------------------------
    specs = []
    for body, parent, joint in SKELETON:
        specs.append(BodySpec(body, parent, joint, free="all", joint_pos=jpos[joint], mass=m[body],
                              com=specs_com[body], inertia=np.diag(specs_I[body])))
    _passive_and_muscles(b, C, specs, m, disc, area, levels, s, H, M, sex)
    return specs, points, radius


def _subtree_mass(specs, masses):
    total = {sp.name: masses[sp.name] for sp in specs}
    for sp in reversed(specs):
        if sp.parent != "world":
            total[sp.parent] += total[sp.name]
    return total


def _group(joint: str) -> str:
    """The property group of a joint (tables ``joint_*.csv``)."""
    if joint in ("pelvis", "sacrococcygeal"):
        return joint
    base = joint.rsplit("_", 1)[0] if joint.endswith(("_l", "_r")) else None
    if base:
        return base
    upper = joint.split("_")[0]
    if upper in ("C0", "C1"):
        return "upper_cervical"
    if upper in CERVICAL:
        return "cervical"
    if upper in THORACIC:
        return "thoracic"
    if upper in LUMBAR:
        return "lumbar"
    raise KeyError(joint)  # pragma: no cover


def _end_of_range(b, c, joint, grp, suffix, right, ends):
    """The end-of-range barrier of rotation ``c`` at both ends (joint_end_range.csv: a level's row
    before its group's; the right side's rx and rz ends mirrored), as named parameters
    ``passive.<c>.end_<min|max>.{K, moment, beyond, w, tau}``; w from the two-point calibration
    K (exp(beyond / w) - 1) = moment."""
    D = b.define
    base = joint[:-2] if joint.endswith(("_l", "_r")) else joint
    for end in ("min", "max"):
        # the right side's rx, rz ranges are the left's negated: its min end is the left's max end
        src_end = {"min": "max", "max": "min"}[end] if right and suffix in ("rx", "rz") else end
        r = ends.get((base, suffix, src_end)) or ends.get((grp, suffix, src_end))
        if r is None and grp == "pelvis":
            # the free root joint has no range: the Model's default barrier, never reached
            K0, w0, tau0 = Model.END_RANGE_DEFAULT
            r = dict(K_Nm=K0, moment_Nm=K0 * math.expm1(1.0), beyond_deg=math.degrees(w0), tau_ms=tau0 * 1e3,
                     status="unused", source="free root joint (no range of motion): the Model's default barrier")
        if r is None:
            raise SubjectError(f"joint_end_range.csv has no row for {base} or {grp}, {suffix}, {src_end}")
        src = f"{r['source']} [{r['status']}]" + (" (mirrored for the right side)" if src_end != end else "")
        p = f"passive.{c}.end_{end}"
        K = D(f"{p}.K", float(r["K_Nm"]), "N m", src, f"end-of-range barrier of {c} at its {end} end: the moment "
              "scale K (stiffness K/w at the limit)", "positive")
        Mr = D(f"{p}.moment", float(r["moment_Nm"]), "N m", src,
               f"moment the {c} barrier reaches {end}-side at {p}.beyond past the limit", "positive")
        be = D(f"{p}.beyond", math.radians(float(r["beyond_deg"])), "rad", src,
               f"rotation past the {end} limit of {c} at which the barrier reaches {p}.moment", "positive")
        D(f"{p}.w", be / math.log1p(Mr / K), "rad",
          f"derived: {p}.beyond / ln(1 + {p}.moment / {p}.K) (K (exp(beyond / w) - 1) = moment)",
          f"stiffening width of the {c} barrier at its {end} end", "positive")
        D(f"{p}.tau", float(r["tau_ms"]) * 1e-3, "s", src,
          f"end-of-range damping time of {c} at its {end} end (damping = tau x barrier moment / w)", "nonneg")


def _passive_and_muscles(b, C, specs, m, disc, area, levels, s, H, M, sex):
    D = b.define
    rot = {(r["group"], r["coord"]): r for r in _read_csv("joint_rotational.csv")}
    ends = {(r["key"], r["coord"], r["end"]): r for r in _read_csv("joint_end_range.csv")}
    trans = {(r["group"], r["coord"]): r for r in _read_csv("joint_translational.csv")}
    rom = {r["joint"]: r for r in levels}
    distal = _subtree_mass(specs, m)
    zeta = C["passive.damping_ratio"]
    E = C["spine.disc_modulus"]
    thoracic_joints = [f"T{k}_{'L1' if k == 12 else 'T' + str(k + 1)}" for k in range(12, 0, -1)]
    for sp in specs:
        joint = sp.joint
        grp = _group(joint)
        side = joint[-1] if joint.endswith(("_l", "_r")) else None
        right = side == "r"
        for suffix in COORD_SUFFIXES[:3]:
            c = f"{joint}_{suffix}"
            if joint in disc:  # intervertebral disc: k = E A / h, level-specific
                A, h = area[joint] * s ** 2, disc[joint] * s
                kz = E * A / h
                if suffix == "tz":
                    k = D(f"passive.{c}.stiffness", kz, "N/m",
                          f"derived: spine.disc_modulus * spine.{joint}.disc_area * s^2 / "
                          f"(spine.{joint}.disc_height * s), s = geometry.stature_scale",
                          f"disc compression stiffness at {joint}", "nonneg")
                    D(f"passive.{c}.limit", C["spine.disc_compression_limit"] * h, "m",
                      f"derived: spine.disc_compression_limit * spine.{joint}.disc_height * s",
                      f"compression where the {joint} disc stiffens", "positive")
                else:
                    ratio = "spine.disc_shear_ratio_ap" if suffix == "tx" else "spine.disc_shear_ratio_lat"
                    k = D(f"passive.{c}.stiffness", C[ratio] * kz, "N/m",
                          f"derived: {ratio} * disc compression stiffness (E A / h)",
                          f"disc shear stiffness at {joint}", "nonneg")
                    D(f"passive.{c}.limit", C["spine.disc_shear_limit"] * h, "m",
                      f"derived: spine.disc_shear_limit * spine.{joint}.disc_height * s",
                      f"shear displacement where the {joint} disc stiffens", "positive")
            else:
                r = trans[(grp, suffix)]
                k = D(f"passive.{c}.stiffness", float(r["stiffness_N_per_m"]) * s, "N/m",
                      f"derived: {float(r['stiffness_N_per_m']):g} N/m * geometry.stature_scale ({r['source']})",
                      f"linear stiffness of {c}", "nonneg")
                D(f"passive.{c}.limit", float(r["limit_m"]) * s, "m",
                  f"derived: {float(r['limit_m']):g} m * geometry.stature_scale ({r['source']})",
                  f"physiological displacement limit of {c}", "positive", allow_inf=True)
            D(f"passive.{c}.damping", 2 * zeta * math.sqrt(k * distal[sp.name]), "N s/m",
              f"derived: 2 passive.damping_ratio sqrt(passive.{c}.stiffness * mass distal to {joint})",
              f"viscous damping of {c}", "nonneg")
        for suffix in COORD_SUFFIXES[3:]:
            c = f"{joint}_{suffix}"
            r = rot[(grp, suffix)]
            # range of motion
            if grp in ("lumbar", "thoracic", "cervical", "upper_cervical"):
                lv = rom[joint]
                if suffix == "ry":
                    tot, fs = float(lv["rom_flex_ext_deg"]), float(lv["flex_share"])
                    lo, hi = -tot * (1 - fs), tot * fs
                    rsrc = f"{lv['rom_source']} (flexion+extension {tot:g} deg, flexion share {fs:g})"
                else:
                    one = float(lv["rom_lat_bend_deg" if suffix == "rx" else "rom_axial_deg"])
                    lo, hi = -one, one
                    rsrc = f"{lv['rom_source']} ({'lateral bending' if suffix == 'rx' else 'axial rotation'} " \
                           f"{one:g} deg each side)"
            else:
                lo, hi = float(r["min_deg"]), float(r["max_deg"])
                rsrc = r["range_source"]
                if right and suffix in ("rx", "rz"):
                    lo, hi = -hi, -lo
                    rsrc += " (mirrored for the right side)"
            rlo = D(f"range.{c}.min", math.radians(lo), "rad", rsrc, f"lower limit of {c}")
            rhi = D(f"range.{c}.max", math.radians(hi), "rad", rsrc, f"upper limit of {c}")
            b.check_range(f"range.{c}.min", f"range.{c}.max")
            D(f"passive.{c}.stiffness", float(r["stiffness_Nm_per_rad"]), "N m/rad", r["stiffness_source"],
              f"passive elastic stiffness of {c} (mid-range)", "nonneg")
            alpha = D(f"passive.{c}.alpha", float(r["alpha_Nms_per_rad"]), "N m s/rad", r["alpha_source"],
                      f"Rayleigh-Van der Pol linear dissipation of {c}: R = 1/2 qdot^2 (alpha + beta q^2)", "nonneg")
            _end_of_range(b, c, joint, grp, suffix, right, ends)
            half = (rhi - rlo) / 2
            D(f"passive.{c}.beta", alpha / half ** 2, "N m s/rad^3",
              f"derived: passive.{c}.alpha / ((range max - min) / 2)^2 (dissipation doubles at the range half-width)",
              f"Rayleigh-Van der Pol quadratic dissipation of {c}", "nonneg")
            # two equivalent muscles: measured strengths where they exist (hbe_sym.body.strength)
            if grp in _UPPER:
                fac = "strength.sex_factor_upper"
            elif grp in _LOWER:
                fac = "strength.sex_factor_lower"
            else:
                fac = "strength.sex_factor_trunk"
            t = (thoracic_joints.index(joint) + 1) / 13.0 if grp == "thoracic" else None
            define_muscles(D, C, c, grp, suffix, right, sex, M, H, r, fac, thoracic_t=t)
