"""The seated settle, and the static law it solves (the seats and harnesses themselves are
data of :mod:`hbe_sym.sim.environment`).

``Environment.seated(cm, seat="car" | "ejection", harness="lap" | "3-point" | "5-point")`` builds
a seat on a :class:`~hbe_sym.sim.environment.MovingFrame`, fitted to the subject sitting in a
pose: seat pan, backrest, headrest and foot plate as bounded cushion patches (data and sources in
``hbe_sym/data/seats.toml``), and a harness of webbing belts routed over the body's belt points
(``belt.*`` sites: clavicles, sternum, lower ribs, the front of the pelvis, the buckle; webbing
data in ``hbe_sym/data/webbing.toml``). :func:`settled_in_seat` returns the seated state in
static equilibrium. See docs/seating.md.

The seated pose: until the default skeleton offers ``seated_pose()`` (joint charts free of the
gimbal lock at 90 deg of hip flexion), :data:`PROVISIONAL_SEATED_POSE` holds a posture within
the current chart's safe range (hip flexion 1.2 rad; the pelvis tilts back so that the thighs
lie on the pan, the lumbar spine flexes to bring the trunk onto the backrest).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..body.strength import force_length
from .environment import (HARNESSES, PROVISIONAL_SEATED_POSE, SEATS, Environment, EnvironmentError, Seat,
                          seated_environment, seated_pose)

__all__ = ["Seat", "SeatedState", "HARNESSES", "SEATS", "PROVISIONAL_SEATED_POSE", "seated_pose",
           "seated_environment", "settled_in_seat", "static_point_forces", "ARM_JOINTS"]

# -- the static problem ----------------------------------------------------------------------



class _Static:
    """The environment's forces on the body at rest, set up once for many poses: the contact law
    at zero velocity (Hunt-Crossley springs k d^e on the patches; regularised friction carries
    nothing at rest) and the belts' tension (their pretension, when the rest length comes from
    the path; else k (L - L0 - slack))."""

    def __init__(self, env: Environment, cm, t: float = 0.0):
        m = cm.model
        self.env, self.cm, self.t = env, cm, t
        pts = env.resolve_points(m)
        self.points = pts
        self.names = list(pts)
        index = {n: k for k, n in enumerate(self.names)}
        self.body = np.array([b for b, _, _ in pts.values()], int)
        self.r_loc = np.array([r for _, r, _ in pts.values()], float).reshape(-1, 3)
        self.rad = np.array([r for _, _, r in pts.values()], float)
        rows = []
        self.plane_names = []
        for k, pl in enumerate(env.planes):
            o, n, u, (ha, hb), depth = pl.geometry()
            o = o + env.frame_state(pl.frame, t)[0]
            self.plane_names.append(pl.name)
            for pn in (self.names if pl.points is None else pl.points):
                rows.append((index[pn], k, *o, *n, *u, *np.cross(n, u), ha, hb, depth))
        R = np.array(rows, float).reshape(-1, 17)
        self.pair_pt, self.pair_pl = R[:, 0].astype(int), R[:, 1].astype(int)
        self.o, self.n, self.u, self.w = R[:, 2:5], R[:, 5:8], R[:, 8:11], R[:, 11:14]
        self.ha, self.hb, self.depth = (R[:, c] for c in range(14, 17))
        self.belts = []
        for b in env.belts:
            path = b.nodes()
            nodes = [index[nd] if isinstance(nd, str) else
                     env.frame_state(nd.frame, t)[0] + np.asarray(nd.position, float) for nd in path]
            self.belts.append((b, path, nodes))

    def __call__(self, q) -> tuple:
        """(world positions (n, 3), forces (n, 3), {plane or belt name: force (3,) or tension},
        body transforms) at pose q."""
        oMi = self.cm.forward_kinematics(q)
        P = np.einsum("nij,nj->ni", oMi[self.body, :3, :3], self.r_loc) + oMi[self.body, :3, 3]
        F = np.zeros_like(P)
        rel = P[self.pair_pt] - self.o
        s = np.einsum("ij,ij->i", rel, self.n)
        d = self.rad[self.pair_pt] - s
        on = d > 0
        on &= (self.depth == 0) | (d <= self.depth)
        on &= (self.ha == 0) | (np.abs(np.einsum("ij,ij->i", rel, self.u)) <= self.ha)
        on &= (self.hb == 0) | (np.abs(np.einsum("ij,ij->i", rel, self.w)) <= self.hb)
        # the cushion and its rigid shell, or the tissue and its bone (ContactPlane.spring)
        fn = np.zeros(len(d))
        for k, pl in enumerate(self.env.planes):
            sel = self.pair_pl == k
            fn[sel] = pl.spring(d[sel])
        fn = np.where(on, fn, 0.0)
        f = fn[:, None] * self.n
        np.add.at(F, self.pair_pt, f)
        loads = {}
        for k, name in enumerate(self.plane_names):
            loads[name] = f[self.pair_pl == k].sum(axis=0)
        body_state = None
        for b, path, nodes in self.belts:
            X = np.array([P[nd] if isinstance(nd, (int, np.integer)) else nd for nd in nodes])
            seg = np.diff(X, axis=0)
            lens = np.linalg.norm(seg, axis=1)
            U = seg / np.where(lens > 0, lens, 1.0)[:, None]
            if b.rest_length is None:
                T = float(b.pretension)
            else:
                body_state = body_state or [(Ti[:3, :3], Ti[:3, 3]) for Ti in oMi]
                rest, k = self.env._belt_rest(b, path, self.points, body_state)
                T = max(k * (lens.sum() - rest - b.slack), 0.0)
            loads[b.name] = T
            for j, nd in enumerate(nodes):
                if isinstance(nd, (int, np.integer)):
                    F[nd] += T * ((U[j] if j + 1 < len(nodes) else 0.0) - (U[j - 1] if j > 0 else 0.0))
        return P, F, loads, oMi

    def generalized(self, q, F, oMi) -> np.ndarray:
        """tau = g(q) - J^T f: the generalized forces that hold the body at rest under the point
        forces F (every coordinate prescribed, at rest)."""
        m = self.cm.model
        R = oMi[self.body, :3, :3]
        fext = np.zeros((m.nbody, 6))
        fb = np.einsum("nji,nj->ni", R, F)
        np.add.at(fext, (self.body, slice(0, 3)), fb)
        np.add.at(fext, (self.body, slice(3, 6)), np.cross(self.r_loc, fb))
        zero = np.zeros(m.nv)
        return self.cm.hybrid_dynamics(q, zero, zero, zero, zero, fext)[1]


def static_point_forces(env: Environment, cm, q, t: float = 0.0) -> tuple:
    """(point names, world positions (n, 3), forces (n, 3), {plane or belt name: force (3,) on the
    body or belt tension}) of ``env`` on the body at rest in pose q at time t: the contact law at
    zero velocity (Hunt-Crossley springs k d^e on the patches; regularised friction carries
    nothing at rest) and the belts' tension (their pretension when the rest length comes from
    the path, else k (L - L0 - slack))."""
    st = _Static(env, cm, t)
    P, F, loads, _ = st(np.asarray(q, float))
    return st.names, P, F, loads


def _passive_law(cm):
    """The simulator's compiled passive law at rest, with the Model's physiology (the table of
    :func:`hbe_sym.sim.forces.passive_forces` packed once)."""
    from ..codegen import layout as L
    from .forces import _DP, passive_function

    m = cm.model
    coord = np.ascontiguousarray(L.coordinate_tables(m)[0])
    fn = passive_function(cm)
    zero = np.zeros(m.nv)

    def law(q):
        q = np.ascontiguousarray(q, float)
        out = np.zeros(m.nv)
        fn(coord.ctypes.data_as(_DP), q.ctypes.data_as(_DP), zero.ctypes.data_as(_DP), out.ctypes.data_as(_DP),
           None, None)
        return out

    return law


@dataclass
class SeatedState:
    """A seated initial state in static equilibrium (:func:`settled_in_seat`).

    Attributes
    ----------
    q, v : (nq,), (nv,) the pose and zero rates.  activation : (nmuscle,) the muscles' active
        states that hold the rotations (a settled tone plus each joint's holding torque on the
        muscle that pulls that way), to pass as ``activation0`` and ``stimulation``.
    residual : the largest force or torque imbalance on the solved coordinates / the weight.
    loads : {surface or belt name: world force (3,) on the body, N, or belt tension, N}.
    weight : N.  effort : the largest holding torque / strength of a muscle (> 1: cannot hold).
    """

    q: np.ndarray
    v: np.ndarray
    activation: np.ndarray
    residual: float
    loads: dict = field(default_factory=dict)
    weight: float = 0.0
    effort: float = 0.0
    muscle_names: tuple = ()
    #: (nmuscle,) the part of ``activation`` that holds the posture's torques (without the tone)
    holding: np.ndarray | None = None
    #: the model's gravity (m/s^2, world)
    gravity: tuple = (0.0, 0.0, -9.80665)

    def braced(self, environment: Environment, frame: str | None = None, lead: float = 0.0,
               samples: int = 2001) -> tuple:
        """The stimulation of an occupant braced for a known pulse of the seat (a pilot who pulls
        the ejection handle): the settled tone plus the holding activations scaled with the load
        factor n(t) = |g - a(t)| / |g| of the seat's frame, ``lead`` s ahead of the pulse, as a
        ``(t, S)`` table for ``Simulator.run(stimulation=...)``. Each muscle is bounded by 1: a
        holding torque beyond a muscle's strength at n g is not held.

        Exact for the gravity loads of a pulse along gravity (the ejection seat's): the holding
        torques of a rigidly carried body are then n times the settled ones. A pulse across
        gravity (a car's deceleration) tilts the load: refused.

        Raises
        ------
        ValueError : no holding activations, a frame that does not exist, a pulse not along gravity.
        """
        if self.holding is None:
            raise ValueError("braced: this SeatedState has no holding activations (settle it with settled_in_seat)")
        if not (np.isfinite(lead) and lead >= 0):
            raise ValueError(f"braced: lead must be a non-negative time, got {lead!r}")
        name = frame if frame is not None else (environment.seat or {}).get("frame")
        frames = {f.name: f for f in environment.frames}
        if name not in frames:
            raise ValueError(f"braced: no frame {name!r} in the environment (frames: {sorted(frames)})")
        t, _, vel = frames[name].tables()
        g = np.asarray(self.gravity, float)
        # the frame's acceleration on a fine grid (the table's own, by differencing its velocity)
        ts = np.linspace(float(t[0]), float(t[-1]), samples) if len(t) > 1 else np.array([0.0, 1.0])
        acc = np.gradient(np.c_[[np.interp(ts, t, vel[:, k]) for k in range(3)]].T, ts, axis=0) \
            if len(t) > 1 else np.zeros((2, 3))
        geff = g[None, :] - acc
        across = np.linalg.norm(np.cross(geff, g / np.linalg.norm(g)), axis=1)
        worst = int(np.argmax(across))
        if across[worst] > 0.01 * np.linalg.norm(geff[worst]) + 1e-9:
            raise ValueError(f"braced: the seat's acceleration at t = {ts[worst]:.4g} s is not along gravity "
                             f"({across[worst]:.3g} m/s^2 across it); the holding torques of a tilted load are "
                             "not a scale of the settled ones")
        n = np.linalg.norm(geff, axis=1) / np.linalg.norm(g)
        n_ahead = np.interp(ts + lead, ts, n)
        tone = self.activation - self.holding
        return ts, np.clip(tone[None, :] + self.holding[None, :] * n_ahead[:, None], 0.0, 1.0)

    def arm_reflexes(self, k_length: float = 0.4, k_velocity: float = 0.01):
        """Stretch reflexes that hold the seated arms at this posture: a
        :class:`~hbe_sym.control.SpinalReflexes` with gains on the muscles of the shoulder
        girdle, shoulder, elbow and wrist (:data:`ARM_JOINTS`) only, lengths measured from ``q``,
        the default per-region delays (pass it as ``Simulator.run(reflexes=...)``).

        Why: the settled activation is constant and this muscle model has no force-length term,
        so a held joint has only its passive spring for stiffness. That holds the trunk, legs
        and head (their holding torques change little when nudged), but not the upper arm's
        axial rotation under the flexed forearm's weight: nudged at 3 cm/s, the glenohumeral
        axial rotation drifts at 0.87 rad/s after 1 s without reflexes, every coordinate is below
        0.05 rad/s with them (``tests/test_seating.py``). The gains: 0.4 stimulation per rad,
        0.01 per rad/s, chosen with the measured strengths (docs/strength.md: the elbow and wrist
        F0 grew by half, so a gain gives more torque): nudged, the arms settle within 0.03
        rad/s between 0.8 and 1.0 s. The delayed loop at the wrists is the limit: 0.5 per rad
        with 0.025 or 0.05 per rad/s rings at 0.25-1.3 rad/s, 1.0 with 0.05 (the gains before
        the measured strengths) at 1.3 rad/s."""
        from ..control import SpinalReflexes

        if not self.muscle_names:
            raise ValueError("arm_reflexes: this SeatedState has no muscle names")
        arm = np.array([n.split("_")[0] in ARM_JOINTS for n in self.muscle_names], float)
        return SpinalReflexes(k_length=k_length * arm, k_velocity=k_velocity * arm, q_ref=self.q)


#: the joint families of the arms (the muscles :meth:`SeatedState.arm_reflexes` gives reflexes to)
ARM_JOINTS = ("sternoclavicular", "acromioclavicular", "glenohumeral", "elbow", "wrist")


def settled_in_seat(cm, environment: Environment, q=None, tone: float = 0.02, tol: float = 1e-7,
                    max_nfev: int = 100) -> SeatedState:
    """The seated state of ``cm`` in ``environment`` (from :meth:`Environment.seated`) in static
    equilibrium: the root's six coordinates and every passive translation (discs, joint laxities)
    are solved so that the seat's cushions, the foot plate, the belts (at their pretension),
    gravity and the passive springs balance on each of them, with the rotations held at the pose;
    the muscles' holding activations (a ``tone`` of the weaker muscle's strength on both sides
    plus the holding torque on the muscle that pulls that way) keep them there.

    ``max_nfev`` bounds the solver's iterations (function evaluations besides the Jacobian's).

    Raises
    ------
    EnvironmentError : the settle did not converge (the message gives its residual and where).
    """
    from scipy.optimize import least_squares

    from ..codegen import layout as L

    m = cm.model
    if q is None:
        if not environment.seat:
            raise EnvironmentError("settled_in_seat needs q or an environment from Environment.seated")
        q = environment.seat["q"]
    q0 = np.asarray(q, float).copy()
    if q0.shape != (m.nq,):
        raise ValueError(f"q must have shape ({m.nq},), got {q0.shape}")
    if not (np.isfinite(tone) and 0 <= tone < 1):
        raise ValueError(f"tone must lie in [0, 1), got {tone!r}")
    names = m.coordinate_names
    root = m.joint_names[0]
    # the root's six coordinates (the sagittal ones first, alone) and the passive translations
    sag = [m.coordinate_id(f"{root}_{s}") for s in ("tx", "tz", "ry")]
    root6 = [m.coordinate_id(f"{root}_{s}") for s in ("tx", "ty", "tz", "rx", "ry", "rz")]
    unknown = np.array(root6 + [i for i, n in enumerate(names) if n[-2] == "t" and not n.startswith(root + "_")])
    trans = np.array([names[i][-2] == "t" and not names[i].startswith(root + "_") for i in unknown])
    W = m.total_mass * float(np.linalg.norm(m.gravity))
    static = _Static(environment, cm)
    passive = _passive_law(cm)

    def resid_on(idx, is_trans):
        def resid(u):
            qq = q0.copy()
            qq[idx] = u
            P, F, _, oMi = static(qq)
            spring = np.where(is_trans, passive(qq)[idx], 0.0)
            return (spring - static.generalized(qq, F, oMi)[idx]) / W
        return resid

    # first the root's sagittal pose alone (the body as it is, pressed into the cushions), then
    # every passive translation with it: from the fit, where the cushions just touch, the full
    # problem has no gradient to start from
    n = environment.seat["seat"].pan_normal if environment.seat else np.array([0.0, 0.0, 1.0])
    first = least_squares(resid_on(np.array(sag), np.zeros(3, bool)), q0[sag] - 0.01 * np.r_[n[0], n[2], 0.0],
                          xtol=1e-12, ftol=1e-12, gtol=1e-12, x_scale="jac", max_nfev=max_nfev)
    q0[sag] = first.x
    sol = least_squares(resid_on(unknown, trans), q0[unknown], xtol=1e-15, ftol=1e-15, gtol=1e-15,
                        x_scale="jac", max_nfev=max_nfev)
    worst = int(np.argmax(np.abs(sol.fun)))
    res = float(np.abs(sol.fun).max())
    if res > tol:
        raise EnvironmentError(f"settled_in_seat did not converge: residual {res:.3g} of the weight at "
                               f"{names[unknown[worst]]!r} ({sol.message})")
    qs = q0.copy()
    qs[unknown] = sol.x
    # the holding torques of the rotations, on the muscles
    _, F, loads, oMi = static(qs)
    tau = static.generalized(qs, F, oMi) - passive(qs)
    _, mus, mnames = L.coordinate_tables(m)
    coord, sign, F0 = (mus[:, L.MUS.col(c)] for c in ("coord", "sign", "F0"))
    # the muscles' isometric capacity at the seated pose: F0 times the torque-angle factor
    F0 = F0 * np.array([force_length(qs[int(r[L.MUS.col("coord")])], int(r[L.MUS.col("fl_kind")]),
                                     r[L.MUS.col("q_opt")], r[L.MUS.col("fl_width")], r[L.MUS.col("fl_min")])[0]
                        for r in mus])
    act = np.zeros(len(mnames))
    hold = np.zeros(len(mnames))
    effort = 0.0
    for i in range(len(mnames)):
        c = int(coord[i])
        pair = F0[(coord == c)]
        base = tone * (pair.min() if len(pair) else 0.0)
        need = max(sign[i] * tau[c], 0.0)
        if F0[i] > 0:
            act[i] = (base + need) / F0[i]
            hold[i] = need / F0[i]
            effort = max(effort, need / F0[i])
    act = np.clip(act, 0.0, 1.0)
    return SeatedState(q=qs, v=np.zeros(m.nv), activation=act, residual=res, loads=loads,
                       weight=W, effort=effort, muscle_names=tuple(mnames),
                       holding=np.minimum(hold, act), gravity=tuple(float(x) for x in m.gravity))
