"""Joint strengths of the equivalent muscles: measured maximal voluntary torques per joint and direction.

Each rotation of the body carries two equivalent muscles (one per direction). Their isometric peak, the
torque-angle (force-length) term and the torque-velocity (Hill) constants come from
``hbe_sym/data/joint_strength.csv``, one row per joint group, coordinate, direction (and sex where the source
measured both), each with its source and whether it is a measurement or an estimate:

* hip, knee and ankle flexion and extension: Anderson, Madigan & Nussbaum 2007 (J Biomech 40:3105, Table 3,
  young adults), the torque ``C1 m g h cos(C2 (theta - C3))`` and their concentric torque-velocity term, which is
  exactly a Hill hyperbola (:func:`hill_from_anderson`);
* shoulder, elbow, forearm, wrist and lumbar flexion/extension: the whole-body gymnast set (Jackson 2010;
  Kentel, King & Mitchell 2011; Raschke & Chaffin 1996; Beimborn & Morrissey 1988), peaks scaled to the subject
  by ``m g h`` from the measured gymnast (69.6 kg, 1.732 m);
* the neck: Fice, Siegmund & Blouin 2014 (principal-axis maximal isometric moments of nine men);
* the rest (trunk lateral bending and twist, shoulder girdle, frontal-plane hip and shoulder, the co-contraction
  directions): order-of-magnitude estimates, marked so.

The Anderson coefficients and the gymnast set were read from their transcription in RBDL's muscle addon
(``Millard2016TorqueMuscle``); the numbers are the papers'.

The muscle law the compiled simulator integrates (``templates/sim/muscle.c.j2``) is
``tau = sgn F0 fl(q) f_v(sgn qdot / v_max) mu``; :func:`force_length` is its torque-angle factor ``fl`` in Python
(the reference the tests compare the C with).
"""

from __future__ import annotations

import csv
import importlib.resources
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["STRENGTH_CSV", "G_ANDERSON", "FL_KINDS", "StrengthError", "StrengthRow", "read_strength_rows",
           "pick_row", "hill_from_anderson", "hill_from_tv_half", "fl_tail", "force_length", "define_muscles",
           "strength_table", "StrengthTable"]

#: the strength table
STRENGTH_CSV = importlib.resources.files("hbe_sym") / "data" / "joint_strength.csv"
#: the gravitational acceleration of Anderson et al.'s normalisation (torque / (m g h))
G_ANDERSON = 9.81
#: torque-angle shapes: 0 flat, 1 Anderson's cosine, 2 Gaussian
FL_KINDS = {"none": 0, "cos": 1, "gauss": 2}

_COLUMNS = ("group", "coord", "dir", "action", "sex", "C1", "peak_Nm", "ref_mass_kg", "ref_height_m",
            "angle_shape", "opt_rad", "width", "angle_sign", "c4", "c5", "vmax_rad_per_s", "tv_half", "status",
            "source")


class StrengthError(ValueError):
    """A row of the strength table is malformed (the message names the file, line and row)."""


@dataclass(frozen=True)
class StrengthRow:
    """One row of ``joint_strength.csv``: the reference strength of one equivalent muscle.

    ``C1`` is the isometric peak over body weight x height (1); ``opt`` (rad) and ``width`` the torque-angle term
    in the source's convention, ``angle_sign`` its map to the model (q = angle_sign theta); ``vmax`` (rad/s) and
    ``a_rel`` the Hill constants (NaN: the joint_rotational.csv / constants.csv defaults); ``exact_velocity`` is
    False where Anderson's curve has no finite v_max and the hyperbola through its 75 % point is used.
    """

    group: str
    coord: str
    direction: str
    action: str
    sex: str
    C1: float
    shape: str
    opt: float
    width: float
    angle_sign: float
    vmax: float
    a_rel: float
    exact_velocity: bool
    velocity: str
    measured: bool
    source: str
    line: int

    @property
    def label(self) -> str:
        return f"{self.group}.{self.coord}.{self.direction} ({self.sex})"


def _float(row, key, where, required=False):
    s = (row.get(key) or "").strip()
    if s == "":
        if required:
            raise StrengthError(f"{where}: column {key!r} is empty; a number is required")
        return math.nan
    try:
        v = float(s)
    except ValueError:
        raise StrengthError(f"{where}: column {key!r} = {s!r} is not a number") from None
    if not math.isfinite(v):
        raise StrengthError(f"{where}: column {key!r} = {s!r} is not finite")
    return v


def hill_from_anderson(c4: float, c5: float, a_default: float) -> tuple:
    """Hill's (v_max, a/F0) from Anderson et al.'s torque-velocity constants.

    Their concentric term (2 c4 c5 + w (c5 - 3 c4)) / (2 c4 c5 + w (2 c5 - 4 c4)) (0.75 at w = c4, 0.5 at
    w = c5) is Hill's (1 - x) / (1 + x / a), x = w / v_max, with v_max = 2 c4 c5 / (3 c4 - c5) and
    a = (3 c4 - c5) / (2 (c5 - 2 c4)). Where c5 >= 3 c4 the curve never reaches zero (Anderson's ankle
    extension; noted in RBDL's transcription) and the hyperbola with a = ``a_default`` through the 75 % point is
    returned. Returns (v_max, a, exact).
    """
    if not (0 < c4 < c5):
        raise StrengthError(f"Anderson c4 = {c4}, c5 = {c5}: need 0 < c4 < c5 (rad/s at 75 % and 50 % torque)")
    if 3 * c4 > c5 and c5 > 2 * c4:
        return 2 * c4 * c5 / (3 * c4 - c5), (3 * c4 - c5) / (2 * (c5 - 2 * c4)), True
    # (1 - x) / (1 + x / a) = 3/4 at x = c4 / v_max
    x = 0.25 / (1 + 0.75 / a_default)
    return c4 / x, a_default, False


def hill_from_tv_half(vmax: float, tv_half: float) -> float:
    """Hill's a/F0 from the torque-velocity factor at v_max / 2: (1 - 1/2) / (1 + 1 / (2 a)) = tv_half."""
    if not (0 < tv_half < 0.5):
        raise StrengthError(f"tv_half = {tv_half}: the factor at half v_max must lie in (0, 0.5)")
    return tv_half / (1 - 2 * tv_half)


def read_strength_rows(path: str | Path | None = None, a_default: float = 0.25) -> dict:
    """The strength table, checked: {(group, coord, dir, sex): StrengthRow}. ``a_default``: Hill's a/F0 where
    the source's velocity term needs one (constants.csv muscle.a_rel).

    Raises :class:`StrengthError` naming the line and row of a negative or missing strength, a missing source
    or status, an unknown shape, direction or sex, or a duplicate row.
    """
    path = Path(path) if path is not None else STRENGTH_CSV
    with path.open(newline="", encoding="utf-8") as f:
        lines = [(k + 1, ln) for k, ln in enumerate(f) if not ln.startswith("#")]
    reader = csv.DictReader(ln for _, ln in lines)
    missing = [c for c in _COLUMNS if c not in (reader.fieldnames or ())]
    if missing:
        raise StrengthError(f"{path}: missing columns {missing}")
    out = {}
    for (lineno, _), row in zip(lines[1:], reader):
        key = (row["group"], row["coord"], row["dir"], row["sex"])
        where = f"{path.name} line {lineno} ({'.'.join(key[:3])}, {key[3]})"
        if key[2] not in ("pos", "neg"):
            raise StrengthError(f"{where}: dir {key[2]!r} must be 'pos' or 'neg'")
        if key[1] not in ("rx", "ry", "rz"):
            raise StrengthError(f"{where}: coord {key[1]!r} must be rx, ry or rz")
        if key[3] not in ("male", "female", "any"):
            raise StrengthError(f"{where}: sex {key[3]!r} must be 'male', 'female' or 'any'")
        source = (row.get("source") or "").strip()
        if not source:
            raise StrengthError(f"{where}: the source is missing; every strength must cite where it comes from")
        status = (row.get("status") or "").strip()
        if status not in ("measured", "estimated"):
            raise StrengthError(f"{where}: status {status!r} must be 'measured' or 'estimated'")
        c1 = _float(row, "C1", where)
        if math.isnan(c1):
            peak = _float(row, "peak_Nm", where, required=True)
            m_ref = _float(row, "ref_mass_kg", where, required=True)
            h_ref = _float(row, "ref_height_m", where, required=True)
            if peak < 0:
                raise StrengthError(f"{where}: peak_Nm = {peak:g} N m is negative; a strength is >= 0")
            if not (m_ref > 0 and h_ref > 0):
                raise StrengthError(f"{where}: ref_mass_kg = {m_ref:g}, ref_height_m = {h_ref:g} must be positive")
            c1 = peak / (m_ref * G_ANDERSON * h_ref)
        elif c1 < 0:
            raise StrengthError(f"{where}: C1 = {c1:g} is negative; a strength is >= 0")
        shape = (row.get("angle_shape") or "").strip()
        if shape not in FL_KINDS:
            raise StrengthError(f"{where}: angle_shape {shape!r} must be one of {list(FL_KINDS)}")
        opt = width = sign = math.nan
        if shape != "none":
            opt = _float(row, "opt_rad", where, required=True)
            width = _float(row, "width", where, required=True)
            sign = _float(row, "angle_sign", where, required=True)
            if not width > 0:
                raise StrengthError(f"{where}: width = {width:g} must be positive")
            if sign not in (1.0, -1.0):
                raise StrengthError(f"{where}: angle_sign = {sign:g} must be +1 or -1")
        c4, c5 = _float(row, "c4", where), _float(row, "c5", where)
        vmax, tvh = _float(row, "vmax_rad_per_s", where), _float(row, "tv_half", where)
        a_rel, exact, velocity = math.nan, True, ""
        try:
            if not math.isnan(c4) or not math.isnan(c5):
                vmax, a_rel, exact = hill_from_anderson(c4, c5, a_default)
                velocity = "Anderson et al. 2007 c4, c5 (hill_from_anderson" + ("" if exact else
                                                                             ", the 75 % point") + ")"
            elif not math.isnan(vmax):
                if not vmax > 0:
                    raise StrengthError(f"vmax_rad_per_s = {vmax:g} must be positive")
                velocity = "the source's v_max"
                if not math.isnan(tvh):
                    a_rel = hill_from_tv_half(vmax, tvh)
                    velocity = "the source's v_max and torque-velocity factor at v_max / 2"
        except StrengthError as e:
            raise StrengthError(f"{where}: {e}") from None
        if key in out:
            raise StrengthError(f"{where}: duplicate of line {out[key].line}")
        out[key] = StrengthRow(key[0], key[1], key[2], row["action"], key[3], c1, shape, opt, width, sign, vmax,
                               a_rel, exact, velocity, status == "measured", source, lineno)
    return out


def pick_row(rows: dict, group: str, coord: str, direction: str, sex: str) -> tuple:
    """(row, sex_factor_applies) for a subject of ``sex``: the row of its sex, else the 'any' row, else (for a
    woman) the male row with the sex factor on top."""
    for s in (sex, "any"):
        if (group, coord, direction, s) in rows:
            return rows[(group, coord, direction, s)], s == "any" and sex == "female"
    if sex == "female" and (group, coord, direction, "male") in rows:
        return rows[(group, coord, direction, "male")], True
    raise StrengthError(f"{STRENGTH_CSV.name}: no strength for {group}.{coord}.{direction} ({sex})")


def fl_tail(kind: int, width: float, fl_min: float) -> tuple:
    """(u1, s1): where the torque-angle curve hands over to its floor and its slope magnitude there.

    The source's curve (cos(width u) or exp(-u^2 / (2 width^2)), u = q - q_opt) holds while it is above
    2 fl_min; beyond |u| = u1 it decays exponentially to fl_min with the slope matched (C1):
    fl = fl_min (1 + exp(-s1 (|u| - u1) / fl_min)). The floor keeps every muscle able to act across its range
    (Anderson's cosine is a fit over the measured range and reaches zero outside it).
    """
    if kind == 0:
        return math.inf, 0.0
    if not (0 < fl_min < 0.5):
        raise StrengthError(f"fl_min = {fl_min}: the torque-angle floor must lie in (0, 0.5)")
    g1 = 2 * fl_min
    if kind == 1:
        u1 = math.acos(g1) / width
        return u1, width * math.sin(width * u1)
    u1 = width * math.sqrt(-2 * math.log(g1))
    return u1, u1 / width ** 2 * g1


def force_length(q, kind: int, q_opt: float, width: float, fl_min: float) -> tuple:
    """The torque-angle factor fl(q) of one equivalent muscle and its derivative dfl/dq (the law of
    ``templates/sim/muscle.c.j2``): 1 for kind 0, Anderson's cos(width (q - q_opt)) for kind 1, the Gaussian
    exp(-(q - q_opt)^2 / (2 width^2)) for kind 2, each floored by :func:`fl_tail`."""
    q = np.asarray(q, float)
    if kind == 0:
        return np.ones_like(q), np.zeros_like(q)
    u1, s1 = fl_tail(kind, width, fl_min)
    u = q - q_opt
    au = np.abs(u)
    if kind == 1:
        g, gd = np.cos(width * u), -width * np.sin(width * u)
    else:
        g = np.exp(-u ** 2 / (2 * width ** 2))
        gd = -u / width ** 2 * g
    e = np.exp(-s1 * np.maximum(au - u1, 0.0) / fl_min)
    tail = au > u1
    return np.where(tail, fl_min * (1 + e), g), np.where(tail, -np.sign(u) * s1 * e, gd)


_CACHE: dict = {}


def _rows(a_default: float) -> dict:
    if a_default not in _CACHE:
        _CACHE[a_default] = read_strength_rows(a_default=a_default)
    return _CACHE[a_default]


def define_muscles(D, C, c, grp, suffix, right, sex, M, H, rot_row, sex_factor, thoracic_t=None):
    """Define the named parameters of the two equivalent muscles of rotation ``c`` (``muscle.<c>.<pos|neg>.*``)
    through the subject builder's ``D`` (name, value, unit, source, description, check).

    ``grp``: the joint group, ``suffix``: rx / ry / rz, ``right``: the mirrored right side, ``M``, ``H``: body
    mass and stature, ``rot_row``: the group's joint_rotational.csv row (default v_max), ``sex_factor``: the name
    of the constants.csv factor for women on rows measured on men, ``thoracic_t``: for a thoracic level, the
    weight of the cervical value in the linear interpolation between the lumbar and cervical strengths.
    """
    rows = _rows(C["muscle.a_rel"])
    swap = right and suffix in ("rx", "rz")
    mirror = -1.0 if swap else 1.0

    def peak(g, d):
        # F0 = C1 m g h (Anderson 2007), times the sex factor where a woman uses a man's row
        row, fac = pick_row(rows, g, suffix, d, sex)
        f0 = row.C1 * M * G_ANDERSON * H * (C[sex_factor] if fac else 1.0)
        what = f"C1 {row.C1:.4g} * subject.mass * {G_ANDERSON} * subject.height" + (f" * {sex_factor}" if fac else "")
        return row, f0, what

    for d in ("pos", "neg"):
        mu = f"muscle.{c}.{d}"
        dd = {"pos": "neg", "neg": "pos"}[d] if swap else d
        if thoracic_t is not None:
            t = thoracic_t
            rl, fl_, wl = peak("lumbar", dd)
            rc, fc, wc = peak("cervical", dd)
            f0 = (1 - t) * fl_ + t * fc
            src = (f"derived: linear interpolation over T12..T1 (weight {t:.3f} on the cervical value) between the "
                   f"lumbar ({wl}; {rl.source}) and cervical ({wc}; {rc.source}) strengths")
            row, measured, action = None, 0.0, f"{rl.action} (thoracic level)"
        else:
            row, f0, what = peak(grp, dd)
            src = f"derived: {what} ({row.source})" + (" (mirrored for the right side)" if swap else "")
            measured, action = float(row.measured), row.action
        F0 = D(f"{mu}.F0", f0, "N m", src, f"maximal isometric torque of the equivalent muscle of {c}: {action}",
               "nonneg")
        D(f"{mu}.measured", measured, "1", "joint_strength.csv status (1 measured, 0 estimated or interpolated)",
          f"whether {mu}.F0 is a measurement", "nonneg")
        # Hill's force-velocity constants: the source's where it gives them
        if row is not None and math.isfinite(row.a_rel):
            how = row.velocity
            a_rel = D(f"{mu}.a_rel", row.a_rel, "1", f"derived: {how} ({row.source})", "Hill constant a / F0",
                      "positive")
            vmax = D(f"{mu}.v_max", row.vmax, "rad/s", f"derived: {how} ({row.source})",
                     "maximal shortening velocity (Hill: F = 0 at v_max)", "positive")
        else:
            a_rel = D(f"{mu}.a_rel", C["muscle.a_rel"], "1", "derived: muscle.a_rel (Hill 1938)",
                      "Hill constant a / F0", "positive")
            if row is not None and math.isfinite(row.vmax):
                vmax = D(f"{mu}.v_max", row.vmax, "rad/s", row.source, "maximal shortening velocity (Hill: F = 0 "
                         "at v_max)", "positive")
            else:
                vmax = D(f"{mu}.v_max", float(rot_row["vmax_rad_per_s"]), "rad/s", rot_row["vmax_source"],
                         "maximal shortening velocity (Hill: F = 0 at v_max)", "positive")
        D(f"{mu}.a", a_rel * F0, "N m", f"derived: {mu}.a_rel * {mu}.F0", "Hill constant a", "nonneg")
        D(f"{mu}.b", a_rel * vmax, "rad/s", f"derived: {mu}.a_rel * {mu}.v_max (Hill: v_max = F0 b / a)",
          "Hill constant b", "positive")
        tau = D(f"{mu}.tau", C["muscle.tau"], "s", "derived: muscle.tau (Zajac 1989, order of magnitude)",
                "time constant of the impulse force-time relation", "positive")
        D(f"{mu}.gamma", 1.0 / tau, "1/s", f"derived: 1 / {mu}.tau (Wilkie 1956 active-state gain)",
          "Wilkie active-state element gain", "positive")
        # the torque-angle (force-length) term, in the model's convention
        kind = FL_KINDS[row.shape] if row is not None else 0
        fsrc = row.source if kind else "no torque-angle term (flat): the source gives the peak only"
        D(f"{mu}.fl_kind", kind, "1", fsrc, "torque-angle shape (0 flat, 1 Anderson cosine, 2 Gaussian)", "nonneg")
        D(f"{mu}.q_opt", mirror * row.angle_sign * row.opt if kind else 0.0, "rad",
          f"derived: angle_sign {row.angle_sign:+g} * opt {row.opt:g} rad ({row.source})" if kind else fsrc,
          "joint angle of the isometric peak (model coordinate)")
        D(f"{mu}.fl_width", row.width if kind else 0.0, "1" if kind == 1 else "rad", fsrc,
          "torque-angle width (Anderson C2, or the Gaussian's standard deviation)", "nonneg")
        D(f"{mu}.fl_min", C["muscle.fl_min"] if kind else 0.0, "1", "derived: muscle.fl_min" if kind else fsrc,
          "floor of the torque-angle factor", "nonneg")


@dataclass(frozen=True)
class StrengthTable:
    """The subject's strengths: ``rows`` (one dict per coordinate and direction: coordinate, direction, action,
    F0 (N m, the isometric peak), q_opt (rad, model convention; NaN: no angle term), angle_shape, v_max,
    status ('measured' / 'estimated'), source) and the measured share, by count of muscles and by strength."""

    rows: tuple
    measured_share: float
    measured_share_by_strength: float

    def format(self) -> str:
        """A readable listing."""
        lines = [f"{'coordinate':24s} {'dir':3s} {'action':30s} {'F0 N m':>8s} {'q_opt deg':>9s} "
                 f"{'v_max':>6s} {'status':9s} source"]
        for r in self.rows:
            qo = "-" if not np.isfinite(r["q_opt"]) else f"{math.degrees(r['q_opt']):.1f}"
            lines.append(f"{r['coordinate']:24s} {r['direction']:3s} {r['action'][:30]:30s} {r['F0']:8.1f} "
                         f"{qo:>9s} {r['v_max']:6.1f} {r['status']:9s} {r['source']}")
        lines.append(f"measured: {100 * self.measured_share:.1f} % of the muscles, "
                     f"{100 * self.measured_share_by_strength:.1f} % of the total strength")
        return "\n".join(lines)


def strength_table(subject) -> StrengthTable:
    """Per rotation and direction of ``subject`` (a :class:`~hbe_sym.body.subject.Subject`): the isometric peak,
    the optimal angle, the source and whether it is measured or estimated, plus the measured share (muscles with
    F0 > 0)."""
    p = subject.parameters
    rows = []
    model = subject.model()
    for i, c in enumerate(model.coordinate_names):
        if not model.coord_rotational[i]:
            continue
        for d in ("pos", "neg"):
            mu = f"muscle.{c}.{d}"
            F0 = p[f"{mu}.F0"].value
            if F0 <= 0:
                continue
            kind = int(p[f"{mu}.fl_kind"].value)
            meta = p[f"{mu}.F0"].source
            rows.append({"coordinate": c, "direction": d, "action": p[f"{mu}.F0"].description.split(": ", 1)[-1],
                         "F0": F0,
                         "q_opt": p[f"{mu}.q_opt"].value if kind else math.nan,
                         "angle_shape": {v: k for k, v in FL_KINDS.items()}[kind],
                         "v_max": p[f"{mu}.v_max"].value,
                         "status": "measured" if p[f"{mu}.measured"].value else "estimated", "source": meta})
    n = len(rows)
    meas = [r for r in rows if r["status"] == "measured"]
    total = sum(r["F0"] for r in rows)
    return StrengthTable(tuple(rows), len(meas) / n if n else 0.0,
                         sum(r["F0"] for r in meas) / total if total else 0.0)
