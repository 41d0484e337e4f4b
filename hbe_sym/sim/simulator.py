"""The compiled simulator: set a run up once in Python, integrate it in C, get arrays back.

>>> sim = hbe_sym.Simulator(model, integrator="dopri5")                     # doctest: +SKIP
>>> result = sim.run(duration=1.0, environment=Environment.standing(), stimulation=0.05)  # doctest: +SKIP

Integrators (all in ``templates/sim.c.j2``):

``"rk4"``            classical Runge-Kutta, fixed step ``dt``;
``"dopri5"``         Dormand-Prince 5(4), adaptive (``rtol``, ``atol``), dense output by cubic
                     Hermite interpolation at the record times;
``"symplectic"``     Störmer-Verlet on Hamilton's equations (q, p), fixed step, implicit parts by
                     fixed-point iteration; second order and symplectic for conservative forces;
``"implicit"``       linearly implicit ROS2 (Rosenbrock-W, order 2, L-stable), fixed step, for the
                     stiff disc springs and joint dampers: its Jacobian comes from structure (the
                     passive and muscle forces are per coordinate, so diagonal) and its linear
                     solve is an ABA with armature, (M + D) x = b, in O(n);
``"euler"``          explicit Euler (first order; a reference);
``"euler-maruyama"`` Euler-Maruyama for the stochastic forces B dW (strong order 1/2);
``"heun"``           stochastic Heun (strong order 1 for the additive noise used here).

With ``noise``, ``"implicit"`` holds the stochastic forces over each step: a linearly implicit
Euler-Maruyama step (strong order 1/2) for stiff bodies under noise.

Muscles: two equivalent muscles per rotational coordinate, ``<coord>.pos`` (positive torque)
and ``<coord>.neg``; their parameters come from the model's subject
(:meth:`Subject.coordinate_arrays`), or from ``passive=`` / ``muscles=`` arrays.
"""

from __future__ import annotations

import ctypes
import math
import time
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ..codegen import layout as L
from ..codegen.layout import INTEGRATORS, STATUS_CODES
from .environment import Environment
from .forces import rom_overrides
from .result import Result

__all__ = ["Simulator", "SimulationError", "SimulationInterrupted", "DCMotor", "INTEGRATORS"]

_STOCHASTIC = ("euler-maruyama", "heun", "implicit")
_STATUS = {code: text for code, (_, text) in STATUS_CODES.items()}
_INTERRUPTED = next(c for c, (n, _) in STATUS_CODES.items() if n == "INTERRUPTED")
#: the compiled loop calls the hook every this many steps (Ctrl-C latency: 32 steps)
_HOOK_EVERY = 32
_PROGRESS_INTERVAL = 0.2
#: with ``out``, the record buffer's size before it is flushed to disk
_CHUNK_BYTES = 64 * 2**20
#: the simulator's per-record outputs (every result but the status row)
_RECORDED = tuple(r for r in L.RESULTS if r != "status")
_DP = ctypes.POINTER(ctypes.c_double)
_HOOK_TYPE = ctypes.CFUNCTYPE(ctypes.c_int, _DP)


def _fields(buf: dict, i0: int, i1: int, views: dict) -> dict:
    """Result fields from the simulator's record buffers, rows [i0, i1)."""
    r = slice(i0, i1)
    bk = buf["bkin"][r]
    return dict(t=buf["t"][r], q=buf["q"][r], v=buf["v"][r], activation=buf["act"][r, :views["nmus"]],
                joint_wrench=buf["wrench"][r], contact_force=buf["fc"][r, :views["npt"]], energy=buf["energy"][r],
                work=buf["work"][r], motor_current=buf["cur"][r, :views["nmot"]],
                stimulation=buf["st"][r, :views["nmus"]], control_torque=buf["ut"][r, :views["ntrack"]],
                fuzzy_torque=buf["uf"][r, :views["nfz"]], adaptive_estimate=buf["th"][r, :views["nadapt"]],
                body_com=bk[:, :, L.BK.cols("com")], body_com_velocity=bk[:, :, L.BK.cols("com_v")],
                body_com_acceleration=bk[:, :, L.BK.cols("com_a")], body_angular_velocity=bk[:, :, L.BK.cols("w")],
                body_angular_acceleration=bk[:, :, L.BK.cols("alpha")],
                joint_jolt=buf["jolt"][r] if views["jolt"] else None, charts=buf["chart"][r, :views["nchart"]])


def _chart_table(m, enabled: bool, pinned_coords: set) -> tuple:
    """The CHART table of a run (one row per joint with a second chart and all three rotations
    free) and its description for ``Result.info["charts"]``."""
    from ..body.charts import _perm

    rows, info = [], {"joints": [], "coordinate": [], "sequence": [], "sequence_alt": []}
    base = m.nparam - m.nchart
    for j in np.flatnonzero(m.joint_chart_slot >= 0):
        mask = m.joint_dofmask[j]
        if not mask[3:].all():
            continue  # a partly locked joint stays in its first chart
        o = int(m.joint_qadr[j]) + int(mask[:3].sum())
        seq, alt = m.joint_sequence[j], m.joint_sequence_alt[j]
        (p1, e1), (p2, e2) = _perm(seq), _perm(alt)
        pinned = any(m.coordinate_names[o + k] in pinned_coords for k in range(3))
        rows.append([base + int(m.joint_chart_slot[j]), o, *p1, e1, *p2, e2, float(enabled and not pinned)])
        info["joints"].append(m.joint_names[j])
        info["coordinate"].append(o)
        info["sequence"].append(seq)
        info["sequence_alt"].append(alt)
    tab = np.array(rows, float).reshape(-1, L.CHART.stride)
    assert L.CHART.names == ("sel", "coord", "seq", "eps", "alt", "eps_alt", "enabled")
    return tab, info


class _Stream:
    """Records streamed to a folder of ``.npy`` files (one per Result field), preallocated for
    the whole run and filled chunk by chunk; :meth:`finish` writes ``meta.json`` last."""

    def __init__(self, folder, nrec: int, shapes: dict, record_jolt: bool):
        from pathlib import Path

        self.folder = Path(folder)
        if self.folder.exists():
            raise FileExistsError(f"out={str(self.folder)!r} exists; give a new folder for the streamed records")
        self.folder.mkdir(parents=True)
        self.nrec, self.maps = nrec, {}
        self.shapes, self.record_jolt = shapes, record_jolt

    def write(self, buf: dict, flushed: int, n: int, views: dict) -> None:
        from numpy.lib.format import open_memmap

        for k, a in _fields(buf, 0, n, views).items():
            if a is None:
                continue
            if k not in self.maps:
                self.maps[k] = open_memmap(self.folder / f"{k}.npy", mode="w+", dtype=np.float64,
                                           shape=(self.nrec,) + a.shape[1:])
            self.maps[k][flushed:flushed + n] = a

    def finish(self, n: int, names: dict, info: dict) -> Result:
        for mm in self.maps.values():
            mm.flush()
        self.maps.clear()
        return Result.finish_folder(self.folder, n, names, info)


def _progress(progress, duration: float):
    """A reporter ``f(t, steps, wall) -> stop?`` for ``Simulator.run(progress=...)``, or None."""
    import sys

    if progress is None or progress is False:
        return None
    if callable(progress):
        return progress
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    bar = tqdm(total=float(duration), unit="s sim", unit_scale=False, file=sys.stderr, leave=False,
               bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s simulated [{elapsed}<{remaining}]")

    def report(t, steps, wall):
        if t is None:
            bar.close()
            return False
        bar.update(t - bar.n)
        return False

    return report


def _catch_sigint(stop: list):
    """Ctrl-C during a run sets ``stop`` (the hook stops the compiled loop); the main thread only."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    try:
        return signal.signal(signal.SIGINT, lambda *_: stop.__setitem__(0, True))
    except ValueError:  # pragma: no cover - not the main interpreter
        return None


def _restore_sigint(previous) -> None:
    import signal

    if previous is not None:
        signal.signal(signal.SIGINT, previous)


class SimulationInterrupted(KeyboardInterrupt):
    """Ctrl-C (or the progress callback) stopped a run; ``result`` holds what was recorded."""

    def __init__(self, message: str, result: Result | None = None):
        super().__init__(message)
        self.result = result


def _seed(seed) -> int:
    """A seed of the full unsigned 64-bit range (negative seeds wrap modulo 2**64, like numpy's)."""
    if isinstance(seed, (bool, float)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    return int(seed) % 2**64


class SimulationError(RuntimeError):
    """A run that stopped early; ``result`` holds everything recorded until then."""

    def __init__(self, message: str, result: Result | None = None):
        super().__init__(message)
        self.result = result


@dataclass
class DCMotor:
    """The paper's hybrid actuator on one coordinate: l i' + R i + C q̇ = u, torque i − J q̈ − B q̇.

    Attributes: coordinate name, inductance l (H), resistance R (Ω), back-EMF constant C
    (V s/rad), viscous damping B (N m s/rad), rotor inertia J (kg m², reflected to the
    coordinate; it joins the mass matrix). Torque per ampere is 1 (as in the paper).
    """

    coordinate: str
    inductance: float = 1e-3
    resistance: float = 1.0
    back_emf: float = 0.1
    damping: float = 0.0
    rotor_inertia: float = 0.0


class Simulator:
    """A configured integrator for one compiled model.

    Parameters
    ----------
    model : CompiledModel.  integrator : one of :data:`INTEGRATORS`.
    dt : s, step of the fixed-step integrators (and the first trial step of dopri5).
    rtol, atol : dopri5 tolerances.  h_min, h_max : dopri5 step bounds.
    noise : the diagonal of B in the stochastic forces B(t) dW on the momenta (N s^½ per
        coordinate): a scalar, an (nv,) array, a ``(t, values (T, nv))`` table, a callable
        f(t) -> (nv,) (sampled every ``record_every``), or {coordinate: value | callable};
        only the stochastic integrators (and ``implicit``) use it. (B depends on time, not on the state: the
        noise is additive, for which Heun's scheme has strong order 1.)
    passive : dict of per-coordinate arrays overriding the subject's (keys of
        ``Subject.coordinate_arrays``).  motors : list of :class:`DCMotor`.
    rom_stiffness, rom_width, rom_damping : the end-of-range barrier's K (N m), width w (rad) and
        damping time tau (s) for every rotation and both ends, −K (exp(δ/w) − 1) max(0, 1 + tau δ'/w)
        at δ = q − q_max beyond q_max (mirrored below q_min); None (default): each coordinate's
        own, from the subject's data (``hbe_sym/data/joint_end_range.csv``, docs/passive.md).
        (``passive=`` sets them per coordinate and end: ``rom_k_min``, ``rom_w_min``, ``rom_k_max``,
        ``rom_w_max``, ``rom_tau``.)
    eccentric_max : the Hill force factor's plateau when the muscle lengthens (Katz 1939: 1.8).
    """

    def __init__(self, model, integrator: str = "dopri5", dt: float = 1e-4, rtol: float = 1e-6,
                 atol: float = 1e-8, h_min: float = 1e-12, h_max: float | None = None, max_steps: int = 10**8,
                 noise: Any = None, passive: Mapping | None = None, motors: Sequence[DCMotor] = (),
                 rom_stiffness: float | None = None, rom_width: float | None = None,
                 rom_damping: float | None = None, eccentric_max: float = 1.8,
                 fixed_point_tol: float = 1e-12, fixed_point_maxit: int = 100):
        if integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator {integrator!r}; choose one of {sorted(INTEGRATORS)}")
        for nm, val in (("dt", dt), ("rtol", rtol), ("atol", atol), ("h_min", h_min)):
            if not (np.isfinite(val) and val > 0):
                raise ValueError(f"{nm} must be positive and finite, got {val!r}")
        passive = rom_overrides(passive, rom_stiffness, rom_width, rom_damping)
        if not eccentric_max > 1.0:
            raise ValueError(f"eccentric_max must exceed 1, got {eccentric_max}")
        if "sim" not in model.library.raw:
            raise ValueError("this build has no simulator; rebuild with hbe_sym.build(..., force=True)")
        self.model = model
        self.integrator = integrator
        self.dt, self.rtol, self.atol, self.h_min = float(dt), float(rtol), float(atol), float(h_min)
        self.h_max = float(h_max) if h_max is not None else math.inf
        self.max_steps = int(max_steps)
        self.rom_stiffness, self.rom_width, self.rom_damping = rom_stiffness, rom_width, rom_damping
        self.eccentric_max = float(eccentric_max)
        self.fixed_point_tol, self.fixed_point_maxit = float(fixed_point_tol), int(fixed_point_maxit)
        m = model.model
        nv = m.nv
        self.noise = noise
        if noise is not None and not callable(noise) and not isinstance(noise, (Mapping, tuple)):
            arr = np.asarray(noise, float)
            if arr.ndim > 1 or (arr.ndim == 1 and arr.shape != (nv,)):
                raise ValueError(f"noise must be a scalar, ({nv},), a (t, values) table, a callable or a mapping")
        self._coord, self._mus, self.muscle_names = L.coordinate_tables(m, passive)
        self.motors = list(motors)
        self._adapt_names = ()
        mot = []
        for mo in self.motors:
            if mo.coordinate not in m.coordinate_names:
                raise ValueError(f"motor on unknown coordinate {mo.coordinate!r}")
            if not (mo.inductance > 0 and mo.resistance >= 0 and mo.back_emf >= 0 and mo.damping >= 0
                    and mo.rotor_inertia >= 0):
                raise ValueError(f"motor {mo.coordinate}: inductance > 0; resistance, back_emf, damping, "
                                 "rotor_inertia >= 0")
            mot.append([m.coordinate_id(mo.coordinate), mo.inductance, mo.resistance, mo.back_emf, mo.damping,
                        mo.rotor_inertia])
        mot = np.array(mot, float).reshape(-1, 6)
        self._mot = L.MOT.pack(len(mot), **{c: mot[:, k] for k, c in enumerate(L.MOT.names)})
        addr, dll = model.library.raw["sim"]
        self._addr = addr
        # called through ctypes (which releases the GIL for the run and takes it for the hook)
        self._sim_fn = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(_DP), ctypes.POINTER(_DP),
                                        ctypes.POINTER(ctypes.c_longlong), _DP, ctypes.c_int)(addr)
        sym = model.library.manifest["functions"]["sim"]["symbol"]
        self._work = getattr(dll, sym + "_work")
        self._work.argtypes = [ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_longlong),
                               ctypes.POINTER(ctypes.c_longlong)]

    @property
    def nmuscle(self) -> int:
        return len(self.muscle_names)

    # -- the run ----------------------------------------------------------------------------------
    def run(self, duration: float, q0=None, v0=None, activation0=None, stimulation: Any = None,
            tau: Any = None, environment: Environment | None = None, seed: int = 0,
            record_every: float = 1e-3, motor_voltage: Any = None, motor_current0=None,
            tracking=None, reflexes=None, fuzzy=None, record_jolt: bool = False, progress: Any = None,
            out: Any = None, max_record_bytes: float = 4 * 2**30, charts: Any = None,
            switch_charts: bool = True, chart_limit: float = math.radians(60.0)) -> Result:
        """Integrate for ``duration`` seconds and return the recorded :class:`Result`.

        Parameters
        ----------
        q0, v0 : (nq,), (nv,) initial state (default: the standing pose at rest).
        activation0 : (nmuscle,) initial active states (default 0).
        stimulation : muscle stimulation S ∈ [0, 1]: None (0), a scalar or (nmuscle,) constant,
            a callable f(t) -> (nmuscle,), a ``(t, values)`` table, or {muscle name: value |
            callable}; callables are sampled every ``record_every`` and interpolated linearly.
        tau : prescribed generalized forces, same forms, (nv,) wide, labelled by coordinate; the
            controllers do not model them (an external disturbance, e.g. a push).
        environment : :class:`Environment` (default: the ground under the subject's feet when
            the model has a subject, else none).
        seed : seed of the stochastic forces (same seed, same run, bit for bit).
        record_every : s between records (a multiple of ``dt`` for fixed-step integrators).
        motor_voltage : voltages of the DC motors (same forms, nmotor wide).
        tracking : :class:`hbe_sym.control.Tracking`, the cerebellar Lie-derivative controller.
        reflexes : :class:`hbe_sym.control.SpinalReflexes` (fixed-step integrators only: the
            delays read a history sampled every step).
        fuzzy : :class:`hbe_sym.control.FuzzyController`, the cortical fuzzy controller.
        record_jolt : record ``Result.joint_jolt``, the joint wrenches' time rate (the SE(3)-jolt;
            one forward-mode sweep of the dynamics and of the RNEA per record). Not with
            force-driven tracking, the fuzzy controller or motor rotor inertia, whose force
            rates are not derived (ValueError).
        progress : None (quiet), True (a progress bar on stderr when it is a terminal: simulated
            time, wall time, the estimated rest), or a callable ``f(t, steps, wall)`` called at
            most every 0.2 s of wall time from the compiled loop (and once at the end with
            ``t = steps = None``); a true return value stops the run like Ctrl-C.
        out : a folder (must not exist) to stream the records to, in chunks, as ``.npy`` files
            (:meth:`Result.load` reads it, memory-mapped): memory stays bounded for any length.
        max_record_bytes : without ``out``, a run whose records would need more memory is
            refused up front (ValueError naming the size).
        charts : the chart each switching joint's part of ``q0``/``v0`` is in ((nbody,) 0/1 or a
            mapping joint -> 0/1, as :meth:`Model.param_vector`; default: every joint in its first).
        switch_charts : let the switching joints (``Model.joint_sequence_alt``: the glenohumeral
            joints and the free root) change charts during the run when their middle angle passes
            ``chart_limit`` (docs/charts.md); ``Result.charts`` says which chart each record is in
            and ``Result.q_in_chart(0)`` gives q in the first charts throughout. A joint with a
            motor or a fuzzy-controlled coordinate, and every joint in a run with a ``tracking``
            controller or ``record_jolt``, stays in its starting chart.
        chart_limit : rad, the middle angle past which a joint switches (default 60°; at most
            85°). In the other chart it is then at most 90° minus the limit.

        Ctrl-C stops a run within a few steps (the loop checks every 32 steps) and raises
        :class:`SimulationInterrupted` (a KeyboardInterrupt) whose ``result`` holds the records.

        Raises
        ------
        SimulationError : the run stopped early (non-finite state, step floor, no convergence);
            its ``result`` holds what was recorded, the message names the time and coordinate.
        """
        cm, m = self.model, self.model.model
        nq, nv = m.nq, m.nv
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be positive, got {duration!r}")
        if not (np.isfinite(record_every) and 0 < record_every):
            raise ValueError(f"record_every must be positive, got {record_every!r}")
        fixed = self.integrator != "dopri5"
        if fixed:
            ratio = record_every / self.dt
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
                raise ValueError(f"record_every ({record_every}) must be a multiple of dt ({self.dt})")
        q0 = cm.standing_pose() if q0 is None else np.asarray(q0, float)
        v0 = np.zeros(nv) if v0 is None else np.asarray(v0, float)
        nmus, nmot = self.nmuscle, len(self.motors)
        a0 = np.zeros(nmus) if activation0 is None else np.broadcast_to(np.asarray(activation0, float), (nmus,))
        i0 = np.zeros(nmot) if motor_current0 is None else np.broadcast_to(np.asarray(motor_current0, float), (nmot,))
        for nm, x, n in (("q0", q0, nq), ("v0", v0, nv), ("activation0", a0, nmus)):
            if x.shape != (n,):
                raise ValueError(f"{nm} must have shape ({n},), got {x.shape}")
            bad = np.flatnonzero(~np.isfinite(x))
            if bad.size:
                lab = m.coordinate_names[bad[0]] if nm != "activation0" else self.muscle_names[bad[0]]
                raise ValueError(f"{nm} is not finite at {lab!r}")
        grid = np.arange(0.0, duration + 0.5 * record_every, record_every)
        stim, nstim_t = L.table("stimulation", stimulation, nmus, grid, self.muscle_names, clip=(0.0, 1.0))
        tau_tab, ntau_t = L.table("tau", tau, nv, grid, m.coordinate_names)
        u_tab, nu_t = L.table("motor_voltage", motor_voltage, nmot, grid, [mo.coordinate for mo in self.motors])
        stochastic = self.integrator in _STOCHASTIC and self.noise is not None
        noise_tab, nnoise_t = L.table("noise", self.noise if stochastic else None, nv, grid, m.coordinate_names,
                                     clip=(0.0, np.inf))
        if environment is None:
            environment = Environment.standing() if m.subject is not None else Environment.none()
        oMi = cm.forward_kinematics(q0)
        env = environment.pack(m, q0, [(T[:3, :3], T[:3, 3]) for T in oMi])
        npt = len(env["point_names"])
        nrec = int(math.floor(duration / record_every + 1e-9)) + 1
        seed = _seed(seed)
        cfg = dict.fromkeys(L.CFG.names, 0.0)
        cfg.update(integrator=INTEGRATORS[self.integrator], h=self.dt, duration=float(duration),
                   record_every=float(record_every), rtol=self.rtol, atol=self.atol, hmin=self.h_min,
                   hmax=min(self.h_max, duration), seed_hi=float(seed >> 32), seed_lo=float(seed & 0xFFFFFFFF),
                   nstim_t=nstim_t, ntau_t=ntau_t,
                   npt=npt, nplane=len(env["planes"]), npair=len(env["pairs"]), nbelt=env["nbelt"],
                   nframe=env["nframe"], nframe_t=env["nframe_t"], nmot=nmot, nu_t=nu_t,
                   max_steps=float(self.max_steps), noise=float(nnoise_t), nmus=nmus,
                   nrec=nrec, ecc_n=self.eccentric_max,
                   fp_tol=self.fixed_point_tol, fp_maxit=float(self.fixed_point_maxit))
        # controllers
        track, ref_tab, nref_t, ntrack = np.zeros((0, L.TRACK.stride)), np.zeros(1), 0, 0
        p_ctrl, adapt_idx, adapt_names = cm.params, np.zeros(0, int), ()
        if tracking is not None:
            track, ref_tab, nref_t, gains = tracking.pack(m, duration, record_every, self._mus, cm=cm, q0=q0)
            ntrack = len(track)
            if ntrack < nv and any(mo.rotor_inertia for mo in self.motors):
                raise ValueError("tracking a subset of coordinates with motor rotor inertia is not supported")
            cfg.update(adapt=float(tracking.adaptation or 0.0), settle=float(bool(tracking.settle)), **gains)
            p_ctrl = tracking.controller_params(m, cm.params)
            adapt_idx, adapt_names = tracking.adapted_parameters(m)
            cfg.update(nadapt_p=float(len(adapt_idx)), adapt_min=float(tracking.adapt_min))
        track_idx = track[:ntrack, L.TRACK.col("coord")] if ntrack else np.zeros(1)
        rfx, nhist = np.zeros(1), 0
        if reflexes is not None:
            if not fixed or self.integrator == "symplectic":
                raise ValueError("spinal reflexes need a fixed-step integrator other than symplectic "
                                 "(rk4, implicit, euler, heun, euler-maruyama)")
            rfx, nhist = reflexes.pack(m, self._mus, q0, self.dt)
        fz, nfz = np.zeros(1), 0
        if fuzzy is not None:
            fz = fuzzy.pack(m)
            nfz = len(fz)
            cfg.update(fuzzy_ngrid=float(fuzzy.ngrid))
        if record_jolt:
            levels = track[:ntrack, L.TRACK.col("level")] if ntrack else np.zeros(0)
            if np.any(levels == 2) or fuzzy is not None or any(mo.rotor_inertia for mo in self.motors):
                raise ValueError("record_jolt: the jolt needs every force's rate; force-driven tracking "
                                 "(Tracking(muscles=False) or its translations and root), the fuzzy controller "
                                 "and motor rotor inertia have none derived (muscle-driven tracking, reflexes, "
                                 "passive forces, motors and contacts do)")
        cfg.update(ntrack=ntrack, nref_t=nref_t, reflex=float(reflexes is not None), nhist=nhist, nfuzzy=nfz,
                   jolt=float(bool(record_jolt)))
        cfg_arr = np.array([cfg[k] for k in L.CFG.names], float)
        if len(adapt_idx):
            # the adapted bodies' inertia scales, from the controller's model (1)
            nadapt, theta0 = len(adapt_idx), np.ones(len(adapt_idx))
            self._adapt_names = adapt_names
        else:
            nadapt = ntrack if (tracking is not None and tracking.adaptation) else 0
            theta0 = np.zeros(nadapt)
            self._adapt_names = tuple(m.coordinate_names[int(i)] for i in track_idx[:nadapt])
        y0 = np.concatenate([q0, v0, a0, i0, theta0, [0.0]])
        # the switching joints: their selectors, coordinates and charts (templates/sim/charts.c.j2)
        if not (0.0 < chart_limit <= math.radians(85.0)):
            raise ValueError(f"chart_limit must lie in (0, 85°] (rad), got {chart_limit!r}")
        pinned_coords = {mo.coordinate for mo in self.motors}
        if fuzzy is not None:
            pinned_coords |= set(fuzzy.coordinates)
        chart_tab, chart_info = _chart_table(m, switch_charts and tracking is None and not record_jolt,
                                             pinned_coords)
        params = np.array(cm.params, float)
        if m.nchart:
            params[m.nparam - m.nchart:] = m.chart_selectors(charts)
            if tracking is not None:
                p_ctrl = np.array(p_ctrl, float)
                p_ctrl[m.nparam - m.nchart:] = params[m.nparam - m.nchart:]
        elif charts is not None:
            m.chart_selectors(charts)  # names the joints that have no second chart
        cfg_arr[L.CFG.col("nchart")] = float(len(chart_tab))
        cfg_arr[L.CFG.col("chart_limit")] = float(chart_limit)
        flat = lambda x: np.ascontiguousarray(np.asarray(x, float).ravel() if np.size(x) else np.zeros(1))  # noqa: E731
        inputs = dict(cfg=cfg_arr, p=params, y0=y0, coord=self._coord, mus=self._mus, stim=stim, tau=tau_tab,
                      pts=env["pts"], planes=env["planes"], pairs=env["pairs"], belts=env["belts"],
                      frames=env["frames"], noise=noise_tab, mot=self._mot, u=u_tab, track=track, ref=ref_tab,
                      rfx=rfx, fz=fz, p_ctrl=p_ctrl, adapt_idx=adapt_idx.astype(float), charts=chart_tab)
        nb = m.nbody
        shapes = dict(t=(nrec,), q=(nrec, nq), v=(nrec, nv), act=(nrec, max(nmus, 1)), wrench=(nrec, nb, 6),
                      fc=(nrec, max(npt, 1), 3), energy=(nrec,), work=(nrec,), cur=(nrec, max(nmot, 1)),
                      status=(L.STATUS.stride,), ut=(nrec, max(ntrack, 1)), uf=(nrec, max(nfz, 1)),
                      st=(nrec, max(nmus, 1)), th=(nrec, max(nadapt, 1)), bkin=(nrec, nb, L.BK.stride),
                      jolt=(nrec, nb, 6) if record_jolt else (1,), chart=(nrec, max(len(chart_tab), 1)))
        # the record buffers: all records, or with ``out`` a chunk that the hook streams to disk
        per_record = sum(int(np.prod(shapes[r][1:])) for r in _RECORDED if not (r == "jolt" and not record_jolt))
        need = 8 * nrec * per_record
        stream = None
        if out is not None:
            cap = int(max(1, min(nrec, _CHUNK_BYTES // (8 * per_record))))
            stream = _Stream(out, nrec, shapes, record_jolt)
        else:
            if need > max_record_bytes:
                raise ValueError(f"the records of this run need {need / 2**30:.3g} GiB ({nrec} records of "
                                 f"{8 * per_record} bytes), above max_record_bytes = {max_record_bytes / 2**30:.3g} GiB: "
                                 "record less often (record_every), or stream the records to disk with out=PATH")
            cap = nrec
        shapes = {r: ((cap,) + shp[1:] if r in _RECORDED and not (r == "jolt" and not record_jolt) else shp)
                  for r, shp in shapes.items()}
        cfg_arr[L.CFG.col("nrec")] = cap
        cfg_arr[L.CFG.col("stream")] = float(stream is not None)
        cfg_arr[L.CFG.col("hook_every")] = float(_HOOK_EVERY)
        out_buf = {r: np.zeros(shapes[r]) for r in L.RESULTS}
        views = dict(nmus=nmus, npt=npt, nmot=nmot, ntrack=ntrack, nfz=nfz, nadapt=nadapt, jolt=record_jolt,
                     nchart=len(chart_tab))
        # the hook: progress, Ctrl-C, and the full buffer's flush to disk
        stop = [False]
        report = _progress(progress, duration)
        t_start = time.perf_counter()
        last = [-np.inf]  # the first hook call reports

        def hook(info_ptr):
            info = info_ptr[:L.HOOK.stride]
            if info[L.HOOK.col("flush")]:
                stream.write(out_buf, int(info[L.HOOK.col("flushed")]), int(info[L.HOOK.col("records")]), views)
            now = time.perf_counter()
            if report is not None and now - last[0] >= _PROGRESS_INTERVAL:
                last[0] = now
                if report(info[L.HOOK.col("t")], int(info[L.HOOK.col("steps")]), now - t_start):
                    stop[0] = True
            return 1 if stop[0] else 0

        c_hook = _HOOK_TYPE(hook)
        inputs["hook"] = np.array([ctypes.cast(c_hook, ctypes.c_void_p).value or 0], dtype=np.uint64).view(np.float64)
        args = [flat(inputs[a]) for a in L.ARGS]
        outs = [out_buf[r] for r in L.RESULTS]
        sz_w, sz_iw = ctypes.c_longlong(0), ctypes.c_longlong(0)
        if self._work(cfg_arr.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), ctypes.byref(sz_w), ctypes.byref(sz_iw)):
            raise RuntimeError("sim_work failed")
        work = np.zeros(max(1, sz_w.value))
        iwork = np.zeros(max(1, sz_iw.value), dtype=np.int64)
        arg_p = (_DP * len(args))(*[a.ctypes.data_as(_DP) for a in args])
        res_p = (_DP * len(outs))(*[o.ctypes.data_as(_DP) for o in outs])
        fn = self._sim_fn
        previous = _catch_sigint(stop)
        t0 = time.perf_counter()
        try:
            # ctypes releases the GIL for the run and takes it back for the hook
            rc = fn(arg_p, res_p, iwork.ctypes.data_as(ctypes.POINTER(ctypes.c_longlong)), work.ctypes.data_as(_DP), 0)
        finally:
            _restore_sigint(previous)
        wall = time.perf_counter() - t0
        if report is not None:
            report(None, None, wall)
        if rc != 0:
            raise RuntimeError(f"the compiled simulator returned error code {rc}")
        st = dict(zip(L.STATUS.names, out_buf["status"]))
        n = int(st["records"])
        info = {"integrator": self.integrator, "steps": int(st["steps"]), "rejected": int(st["rejected"]),
                "seed": int(seed), "wall_time": wall, "status": int(st["code"]), "t_end": float(st["time"]),
                "dt": self.dt, "last_step": float(st["h_last"]), "adaptive_names": list(self._adapt_names),
                "gravity": [float(g) for g in m.gravity], "charts": chart_info,
                "chart_switches": int(st["switches"]), "chart_switch_jump": float(st["switch_dx"]),
                "chart_switch_jump_rate": float(st["switch_dv"]),
                # what the body touched, for the viewer (hbe_sym.viewer)
                "environment": environment.describe(m)}
        names = dict(coordinate_names=m.coordinate_names, body_names=m.body_names,
                     tracked_names=tuple(m.coordinate_names[int(i)] for i in track_idx[:ntrack]),
                     fuzzy_names=tuple(fuzzy.coordinates) if fuzzy is not None else (),
                     joint_names=m.joint_names, muscle_names=self.muscle_names, point_names=env["point_names"])
        if stream is not None:
            stream.write(out_buf, int(st["flushed"]), n, views)
            res = stream.finish(int(st["flushed"]) + n, names, info)
            n = len(res)
        else:
            res = Result(**_fields(out_buf, 0, n, views), **names, info=info)
        status = int(st["code"])
        if status != 0:
            idx = int(st["index"])
            if status == _INTERRUPTED:
                raise SimulationInterrupted(f"the run was interrupted at t = {st['time']:.6g} s; {n} records kept in "
                                            ".result", res)
            raise SimulationError(f"the run stopped at t = {st['time']:.6g} s: {_STATUS.get(status, status)}"
                                  + (f", first at {self._state_label(idx)}" if idx >= 0 else "")
                                  + f"; {n} records kept in .result", res)
        return res

    def _state_label(self, idx: int) -> str:
        m = self.model.model
        nq = m.nq
        if idx < nq:
            return f"coordinate {m.coordinate_names[idx]!r}"
        if idx < 2 * nq:
            return f"rate of {m.coordinate_names[idx - nq]!r}"
        idx -= 2 * nq
        if idx < self.nmuscle:
            return f"activation of {self.muscle_names[idx]!r}"
        idx -= self.nmuscle
        if idx < len(self.motors):
            return f"current of motor on {self.motors[idx].coordinate!r}"
        idx -= len(self.motors)
        if idx < len(self._adapt_names):
            return f"adaptive estimate on {self._adapt_names[idx]!r}"
        return "the work integral"



