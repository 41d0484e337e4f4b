"""Impact scenarios: the ejection seat and the frontal crash (the source paper's injury cases).

Both run the full default body seated on a moving frame (:meth:`Environment.seated`), settled in
static equilibrium first (:func:`settled_in_seat`: the seat, the foot plate and the belts carry
the weight), the muscles at the settled tone that holds the posture, the spinal reflexes on
with their delays, nothing else holding the body: no posture law stiffens the trunk (issue 9,
"the muscles act as muscles"). The implicit integrator (ROS2) steps the stiff discs, cushions
and belts; every record carries the body kinematics and the SE(3)-jolt.

The report's figures come from :mod:`hbe_sym.injury` on the run's channels
(:mod:`hbe_sym.injury.body`): HIC from the head's accelerometer reading, Nij and neck forces at
the occipital condyles in J211 signs, the spine's axial force per level (compression positive),
the chest's 3 ms clip at the thorax's centre of mass, DRI from the seat's acceleration along the spine.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import injury
from ..control import SpinalReflexes
from ..sim import Environment, MovingFrame, SimulationError, Simulator
from ..sim.seating import settled_in_seat

__all__ = ["ScenarioResult", "ejection", "frontal_crash", "pulse_table", "SCENARIOS"]

G = injury.G
LUMBAR = ("L5_S1", "L4_L5", "L3_L4", "L2_L3", "L1_L2")
THORACIC = ("T12_L1", "T11_T12", "T10_T11", "T9_T10", "T8_T9", "T7_T8", "T6_T7", "T5_T6", "T4_T5", "T3_T4",
            "T2_T3", "T1_T2")
#: the pulse starts after this much settled sitting (the reflex histories fill, the cushions rest)
SETTLE_TIME = 0.02
#: the energy balance of a run must close to this share of the larger of the energy change and
#: the work (the implicit step's numerical dissipation on the stiff cushions and belts is about
#: 3 % at the default dt in the crash, 1 % in the ejection; docs/injury.md)
ENERGY_TOLERANCE = 0.05


@dataclass
class ScenarioResult:
    """A scenario's run and its report: ``report`` maps figure names to values (SI units);
    ``report["not_computed"]`` lists figures the run could not give, with the reason."""

    name: str
    result: Any
    report: dict
    environment: Any = None
    options: dict = field(default_factory=dict)
    #: the frame's acceleration pulse ``(t, a)`` (s, m/s² along the pulse's axis), or None
    pulse: Any = None
    #: the subject the run used: height, mass, sex, weight_N
    subject: dict = field(default_factory=dict)

    def save(self, out, overwrite: bool = False, build: dict | None = None, model=None):
        """Write the run, the report, the figures, ``report.html`` and ``view.html`` into the
        folder ``out`` (:func:`hbe_sym.report.write`; ``model``: the model the run used, for the
        viewer); returns the page's path."""
        from ..report import write

        return write(self, out, overwrite=overwrite, build=build, model=model)


def pulse_table(shape, peak: float, duration: float, start: float, total: float, samples: int = 4001):
    """(t, a) of a pulse: ``"rectangular"``, ``"half-sine"``, or a user table ``(t, a)``
    (m/s², along the pulse's direction; times increasing, finite), shifted by ``start``."""
    if isinstance(shape, str):
        if shape not in ("rectangular", "half-sine"):
            raise ValueError(f"pulse shape {shape!r}: use 'rectangular', 'half-sine' or a (t, a) table")
        for nm, v in (("peak", peak), ("duration", duration)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"pulse {nm} must be positive and finite, got {v!r}")
        t = np.union1d(np.linspace(0.0, total, samples), [start, start + duration])
        tau = (t - start) / duration
        inside = (tau >= 0) & (tau <= 1)
        if shape == "rectangular":
            a = np.where(inside, peak, 0.0)
        else:
            a = np.where(inside, peak * np.sin(np.pi * np.clip(tau, 0.0, 1.0)), 0.0)
        return t, a
    try:
        tt, aa = (np.asarray(x, float) for x in shape)
    except (TypeError, ValueError):
        raise ValueError("pulse: give a shape name or a (t, a) table of two arrays") from None
    if tt.ndim != 1 or aa.shape != tt.shape or len(tt) < 2:
        raise ValueError(f"pulse table: t and a must be 1-D of one length >= 2, got {tt.shape} and {aa.shape}")
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(aa))):
        raise ValueError("pulse table: the times and accelerations must be finite")
    if np.any(np.diff(tt) <= 0):
        raise ValueError("pulse table: the times must increase")
    tt = tt + start
    if tt[0] > 0:
        # at rest before the table begins
        tt, aa = np.concatenate([[0.0], tt]), np.concatenate([[0.0], aa])
    return tt, aa


def _run(cm, name: str, env: Environment, v0_frame, duration: float, dt: float, record_every: float,
         tone: float, reflexes: bool, options: dict, progress: Any = None):
    # sitting in static equilibrium first: the seat, the foot plate and the belts carry the weight
    st = settled_in_seat(cm, env, tone=tone)
    m = cm.model
    v0 = np.zeros(m.nv)
    root = m.joint_names[0]
    for k, c in enumerate(("tx", "ty", "tz")):
        v0[m.coordinate_id(f"{root}_{c}")] = v0_frame[k]
    sim = Simulator(cm, integrator="implicit", dt=dt)
    kw = dict(q0=st.q, v0=v0, activation0=st.activation, stimulation=np.clip(st.activation, 0.0, 1.0),
              environment=env, record_every=record_every, record_jolt=True,
              reflexes=SpinalReflexes(k_length=2.0, k_velocity=0.1, q_ref=st.q) if reflexes else None,
              progress=progress)
    try:
        res = sim.run(duration, **kw)
        err = None
    except SimulationError as e:
        res, err = e.result, e
    return res, st, err


SPINE_KEYS = "spine_compression_peak, spine_jolt_peak, lumbar_load_peak"


def _spine(res, report, limit: bool = False):
    # every lumbar and thoracic level's peak compression and jolt; the lumbar peak (and its limit)
    peaks, jolts = _spine_report(res, LUMBAR + THORACIC)
    report["spine_compression_peak"] = peaks
    report["spine_jolt_peak"] = jolts
    report["lumbar_load_peak"] = max(peaks[lv] for lv in LUMBAR)
    if limit:
        report["lumbar_load_limit"] = float(injury.LUMBAR_LIMIT)


def _spine_report(res, levels) -> dict:
    comp = injury.spine_compression(res, levels)
    peaks = {lv: float(np.max(c)) for lv, c in comp.items()}
    jolt = injury.jolt_peaks(res.t, res.joint_jolt[:, [res.joint_names.index(lv) for lv in levels]], levels)
    return peaks, {lv: (float(jolt[lv].rotational), float(jolt[lv].translational)) for lv in levels}


def _energy_residual(res) -> float:
    # the balance of a run: energy - energy[0] == work (the work of every non-gravitational force)
    scale = max(float(np.max(np.abs(res.work))), float(np.max(np.abs(res.energy - res.energy[0]))), 1.0)
    return float(np.max(np.abs(res.energy - res.energy[0] - res.work)) / scale)


ROM_KEYS = "rom_overshoot_max_deg, rom_overshoot_joint, rom_overshoot_deg"


def _rom_report(cm, res, report):
    # how far the rotations pass their ranges of motion (the simulator's own limits), every record
    from ..codegen import layout as L

    coord = L.coordinate_tables(cm.model)[0]
    ix = {n: i for i, n in enumerate(L.COORD.names)}
    has = coord[:, ix["has_rom"]] > 0
    # the ranges are in each joint's first chart
    q = res.q_in_chart(0) if np.size(res.charts) else res.q
    over = np.maximum(q - coord[:, ix["rmax"]], coord[:, ix["rmin"]] - q).max(axis=0)
    over = np.degrees(np.where(has, np.maximum(over, 0.0), 0.0))
    order = [i for i in np.argsort(-over) if over[i] > 0]
    report["rom_overshoot_max_deg"] = float(over.max())
    report["rom_overshoot_joint"] = res.coordinate_names[order[0]] if order else ""
    report["rom_overshoot_deg"] = {res.coordinate_names[i]: float(over[i]) for i in order}


def _neck(res, report):
    neck = injury.upper_neck(res)
    fs = 1.0 / np.median(np.diff(res.t))
    cfc = 600 if fs >= 6000 else None
    n = injury.nij(res.t, neck["fx"], neck["fz"], neck["my"], cfc=cfc)
    report["Nij"] = float(n.value)
    report["Nij_mode"] = n.mode
    report["neck_tension_peak"] = float(max(0.0, np.max(neck["fz"])))
    report["neck_compression_peak"] = float(max(0.0, -np.min(neck["fz"])))


def _head(res, report, hic36: bool):
    a = injury.proper_acceleration(res, "head")
    fs = 1.0 / np.median(np.diff(res.t))
    ar = np.linalg.norm(injury.cfc(res.t, a, 1000) if fs >= 10000 else a, axis=1)
    report["HIC15"] = float(injury.hic15(res.t, ar).value)
    if hic36:
        report["HIC36"] = float(injury.hic36(res.t, ar).value)
    report["head_acceleration_peak"] = float(np.max(ar))


def _subject(model) -> dict:
    m = model.model
    s = m.subject
    out = {"model": m.name, "mass_kg": float(m.total_mass), "weight_N": float(m.total_mass * G)}
    for k in ("height", "sex"):
        if s is not None and hasattr(s, k):
            out[k] = getattr(s, k)
    return out


def _checks(r: float) -> dict:
    # invariants every scenario run is held to (r: the energy balance's residual); a failed one is
    # flagged (and warned), not hidden
    checks = {"energy_balance": {"value": r, "limit": ENERGY_TOLERANCE, "passed": bool(r <= ENERGY_TOLERANCE),
                                 "meaning": "max |energy - energy[0] - work| / max(|work|, |energy change|)"}}
    return checks


def _finite_prefix(res):
    """The records before the first non-finite one (a diverged run's last records), or None."""
    bad = np.zeros(len(res), bool)
    for k in ("q", "v", "joint_wrench", "contact_force", "energy", "work", "joint_jolt", "body_com_acceleration"):
        x = np.asarray(getattr(res, k))
        if x.size:
            bad |= ~np.isfinite(x.reshape(len(res), -1)).all(axis=1)
    if not bad.any():
        return res
    k = int(np.argmax(bad))
    return res.slice(None, float(res.t[k - 1])) if k >= 3 else None


def _finish(name, res, st, err, env, options, fill, model=None, pulse=None) -> ScenarioResult:
    report = {"not_computed": {}}
    if res is not None and err is not None:
        # a stopped run: the criteria read the records that are finite
        res = _finite_prefix(res)
    if res is not None and len(res) > 2:
        for label, step in fill:
            try:
                step(res, report)
            except (ValueError, KeyError, IndexError, FloatingPointError) as e:
                # a figure the run cannot give: say which and why, keep the others
                report["not_computed"][label] = f"{type(e).__name__}: {e}"[:300]
        report["energy_balance_residual"] = _energy_residual(res)
        report["settle_residual"] = float(st.residual)
        report["t_end"] = float(res.t[-1])
        report["checks"] = _checks(report["energy_balance_residual"])
        failed = [k for k, c in report["checks"].items() if not c["passed"]]
        if failed and err is None:
            warnings.warn(f"scenario {name}: failed checks: "
                          + ", ".join(f"{k} {report['checks'][k]['value']:.3g} > {report['checks'][k]['limit']:.3g}"
                                      for k in failed), RuntimeWarning, stacklevel=3)
    else:
        report["not_computed"]["every figure"] = "the run recorded fewer than three finite samples"
    if err is not None:
        report["not_computed"]["after the stop"] = str(err)
        e = SimulationError(f"scenario {name}: {err}", err.result if hasattr(err, "result") else res)
        e.report = report
        raise e
    return ScenarioResult(name, res, report, env, options, pulse=pulse,
                          subject=_subject(model) if model is not None else {})


def ejection(model, peak_g: float = 15.0, duration: float = 0.15, shape: Any = "rectangular",
             run_time: float = 0.3, dt: float = 5e-5, record_every: float = 1e-4, tone: float = 0.02,
             reflexes: bool = True, progress: Any = None) -> ScenarioResult:
    """A pilot in a 5-point harness on an ejection seat accelerated along the spine (the seat's
    back axis): ``peak_g`` (g) for ``duration`` (s), ``shape`` ``"rectangular"``, ``"half-sine"``
    or a ``(t, a)`` table (m/s²); ``run_time`` s of simulated time from the start of the pulse.

    Report: ``DRI``, ``spine_compression_peak`` ({level: N} for every lumbar and thoracic level),
    ``spine_jolt_peak`` ({level: (rotational N m/s, translational N/s)}), ``lumbar_load_peak``
    (N), ``neck_tension_peak``, ``Nij``, ``HIC15``, ``energy_balance_residual``,
    ``rom_overshoot_max_deg`` (how far the rotation that most passes its range of motion goes
    past it, deg), ``rom_overshoot_joint`` (that coordinate), ``rom_overshoot_deg`` ({coordinate:
    deg} for every rotation that passes its range, largest first).
    """
    for nm, v in (("peak_g", peak_g), ("duration", duration), ("run_time", run_time)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"ejection: {nm} must be positive and finite, got {v!r}")
    options = dict(peak_g=peak_g, duration=duration, shape=shape if isinstance(shape, str) else "table",
                   run_time=run_time, dt=dt)
    from ..sim.environment import Seat

    axis = Seat.named("ejection").back_axis
    total = SETTLE_TIME + run_time
    t, a = pulse_table(shape, peak_g * G, duration, SETTLE_TIME, total)
    frame = MovingFrame("seat", t=t, acceleration=a[:, None] * axis)
    env = Environment.seated(model, seat="ejection", harness="5-point", frame=frame)
    res, st, err = _run(model, "ejection", env, (0.0, 0.0, 0.0), total, dt, record_every, tone, reflexes, options,
                        progress)

    # the figures, each computed on its own (a stopped run may give some and not others)
    fill = [(ROM_KEYS, lambda res, report: _rom_report(model, res, report)),
            ("DRI", lambda res, report: report.__setitem__("DRI", float(injury.dri(t, a)))),
            (SPINE_KEYS + ", lumbar_load_limit", lambda res, report: _spine(res, report, limit=True)),
            ("Nij, neck_tension_peak, neck_compression_peak", _neck),
            ("HIC15, head_acceleration_peak", lambda res, report: _head(res, report, hic36=False))]

    return _finish("ejection", res, st, err, env, options, fill, model, (t, a))


def frontal_crash(model, speed_kmh: float = 70.0, pulse: Any = "half-sine", duration: float = 0.1,
                  harness: str = "3-point", run_time: float = 0.3, dt: float = 5e-5, record_every: float = 1e-4,
                  tone: float = 0.02, reflexes: bool = True, progress: Any = None) -> ScenarioResult:
    """A belted car occupant on a sled decelerating from ``speed_kmh``: by default the half-sine
    that stops it in ``duration`` s (peak π v / (2 T): 31.1 g for 70 km/h in 100 ms), or
    ``"rectangular"`` (v / T), or a ``(t, a)`` deceleration table (m/s², positive decelerates).

    Report: ``HIC15``, ``HIC36``, ``Nij``, ``neck_tension_peak``, ``chest_3ms`` (m/s², the thorax's
    centre of mass, T1-T12),
    ``head_excursion`` (m, forward, relative to the sled), ``spine_compression_peak``,
    ``spine_jolt_peak``, ``lumbar_load_peak``, ``energy_balance_residual``, and the range-of-motion
    keys of :func:`ejection`.
    """
    if not (np.isfinite(speed_kmh) and speed_kmh > 0):
        raise ValueError(f"frontal_crash: speed_kmh must be positive and finite, got {speed_kmh!r}")
    if harness not in ("lap", "3-point", "5-point"):
        raise ValueError(f"frontal_crash: unknown harness {harness!r}; use 'lap', '3-point' or '5-point'")
    v = speed_kmh / 3.6
    options = dict(speed_kmh=speed_kmh, pulse=pulse if isinstance(pulse, str) else "table", duration=duration,
                   harness=harness, run_time=run_time, dt=dt)
    peak = {"half-sine": math.pi * v / (2 * duration), "rectangular": v / duration}.get(pulse, 1.0) \
        if isinstance(pulse, str) else 1.0
    total = SETTLE_TIME + run_time
    t, a = pulse_table(pulse, peak, duration, SETTLE_TIME, total)
    frame = MovingFrame("seat", t=t, acceleration=-a[:, None] * np.array([1.0, 0.0, 0.0]), velocity0=(v, 0.0, 0.0))
    env = Environment.seated(model, seat="car", harness=harness, frame=frame)
    res, st, err = _run(model, "frontal_crash", env, (v, 0.0, 0.0), total, dt, record_every, tone, reflexes, options,
                        progress)

    def chest(res, report):
        # the chest: the thorax's centre of mass (the twelve thoracic bodies, mass-weighted), as a
        # sternum-mounted accelerometer sees the rib cage; one vertebra alone rings on its contacts
        m = model.model
        idx = [m.body_id(f"T{k}") for k in range(1, 13)]
        w = m.body_mass[idx] / m.body_mass[idx].sum()
        chest = np.einsum("b,tbk->tk", w, res.body_com_acceleration[:, idx]) - np.asarray(res.info["gravity"])
        fs = 1.0 / np.median(np.diff(res.t))
        report["chest_3ms"] = float(injury.chest_3ms(res.t, chest, cfc=180 if fs >= 1800 else None))

    def excursion(res, report):
        # the head's forward travel relative to the sled
        head = res.body_motion("head")["com"][:, 0]
        sled = np.interp(res.t, frame.tables()[0], frame.tables()[1][:, 0])
        rel = head - sled
        report["head_excursion"] = float(np.max(rel - rel[0]))

    fill = [(ROM_KEYS, lambda res, report: _rom_report(model, res, report)),
            ("HIC15, HIC36, head_acceleration_peak", lambda res, report: _head(res, report, hic36=True)),
            ("Nij, neck_tension_peak, neck_compression_peak", _neck),
            ("chest_3ms", chest), ("head_excursion", excursion),
            (SPINE_KEYS, _spine)]

    return _finish("frontal_crash", res, st, err, env, options, fill, model, (t, a))


#: scenario name -> (function, its options with defaults)
SCENARIOS = {
    "ejection": (ejection, dict(peak_g=15.0, duration=0.15, shape="rectangular", run_time=0.3)),
    "frontal-crash": (frontal_crash, dict(speed_kmh=70.0, pulse="half-sine", duration=0.1, harness="3-point",
                                          run_time=0.3)),
}
