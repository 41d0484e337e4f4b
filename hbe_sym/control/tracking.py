"""The cerebellar Lie-derivative tracking controller (Ivancevic, "Human–Robot Biodynamics",
sec. 2.7) for coordinate outputs, through compiled hybrid dynamics (O(n) for any outputs):
relative degree 2 with generalized forces,
u = (L_g L_f h)⁻¹ (y_R″ − L_f² h + c₁(y_R′ − L_f h) + c₀(y_R − h)), so e″ + c₁ e′ + c₀ e = 0;
or relative degree 3 through the muscles' stimulation (``muscles=True``), with L_f³ h and
L_g L_f² h from the forward-mode derivative of the hybrid dynamics, so
e‴ + c₂ e″ + c₁ e′ + c₀ e = 0; adaptive forms for a constant disturbance or a payload's inertia.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..codegen import layout as L

__all__ = ["Reference", "Tracking", "tracking_efficiency"]


@dataclass
class Reference:
    """Reference trajectories y_R(t) with derivatives up to the third, from samples.

    ``t`` (T,), ``q`` (T, m). The samples are joined by a quintic interpolating spline, which
    has continuous derivatives up to the fourth: the jerk y_R‴ that tracking through the
    muscles (relative degree 3) needs is continuous. Its end conditions are not-a-knot, or with
    ``at_rest=True`` zero rate and acceleration at both ends (for samples of a movement that
    starts and ends at rest; on samples that do not, it bends sharply in the first and last
    interval). :meth:`tables` samples y_R … y_R‴ on a grid; the reference holds its end values
    outside [t₀, t_end].
    """

    t: Sequence[float]
    q: Any
    at_rest: bool = False

    def __post_init__(self):
        from scipy.interpolate import make_interp_spline

        t = np.asarray(self.t, float)
        q = np.asarray(self.q, float)
        if q.ndim == 1:
            q = q[:, None]
        if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0) or q.shape[0] != len(t):
            raise ValueError("Reference needs increasing times t (T,) and samples q (T, m)")
        if not np.all(np.isfinite(q)):
            raise ValueError("Reference samples must be finite")
        if len(t) < 6 and not self.at_rest:
            raise ValueError("Reference needs at least 6 samples for its quintic spline (or at_rest=True)")
        zero = np.zeros(q.shape[1])
        rest = [(1, zero), (2, zero)]
        self._spline = make_interp_spline(t, q, k=5, bc_type=(rest, rest) if self.at_rest else None)
        self.m = q.shape[1]
        self._t0, self._t1 = t[0], t[-1]

    def __call__(self, t, nu: int = 0):
        t = np.asarray(t, float)
        out = self._spline(np.clip(t, self._t0, self._t1), nu)
        if nu > 0:
            # at rest outside the reference's span
            outside = (t < self._t0) | (t > self._t1)
            out = np.where(outside.reshape(outside.shape + (1,) * (out.ndim - outside.ndim)), 0.0, out)
        return out

    def tables(self, grid: np.ndarray) -> np.ndarray:
        """(len(grid), 4 m): y_R, y_R′, y_R″, y_R‴ per row."""
        return np.hstack([self(grid, nu) for nu in range(4)])


@dataclass
class Tracking:
    """The cerebellar Lie-derivative tracking controller for chosen coordinates.

    ``coordinates``: a list of names, or

    * ``"all"``: every coordinate; on a floating body the controller's forces on the root are
      the residual actuation (reported in ``Result.control_torque``);
    * ``"joints"``: every coordinate but the floating root's six, which stay unactuated
      (contact-consistent control: the body moves its root only through its contacts and
      momentum; no residual forces);
    * ``"rotations"``: the rotations of every joint but a floating root; the translations
      (the passive discs and joint laxities) and the root are left to the dynamics;
    * ``"root+rotations"``: the same and the floating root's six, driven by residual forces.

    ``muscles=False``: the outputs are driven by generalized forces (relative degree 2), with
    the error dynamics e″ + c₁ e′ + c₀ e = 0.

    ``muscles=True``: every tracked rotation is driven through the stimulation of its two
    muscles (relative degree 3: stimulation → Wilkie's excitation dynamics → Hill force →
    acceleration), with the error dynamics e‴ + c₂ e″ + c₁ e′ + c₀ e = 0; the stimulation is
    limited to [0, 1] and the muscles to their force–velocity curve, so tracking is only as
    good as the muscles are strong and fast. Tracked translations and root coordinates (no
    muscles) are driven by generalized forces, with the gains ``force_gains`` = (c₀, c₁).
    Both polynomials must be Hurwitz. With explicit integrators the law is evaluated at every
    stage (exact decoupling); with ``integrator="implicit"`` it is discrete: the stimulation is
    held over each step and set so that the step ends on the error dynamics' next acceleration
    (``templates/sim/cerebellum.c.j2``, ``cerebellum_step``).

    ``allocation``: what the muscle-driven outputs do when a demand exceeds their muscles (a
    stimulation beyond [0, 1]). ``"bounded"`` (the default): the torque rates that the outputs'
    muscles can give (their stimulations in [0, 1]) that best realise the demanded jerks of all
    of them together, min Σ wᵢ (jᵢ − jᵢ*)², the outputs coupled through the mass matrix (the
    bounded least squares of ``templates/sim/boxls.c.j2``, solved in the compiled loop at every
    evaluation of the law, warm-started from the last one's active set); while every demand is
    feasible it is not solved and the law is the exact linearisation's, bit for bit.
    ``"clip"``: each output's stimulation clipped on its own (the others assume its demand met).
    The implicit step's discrete law (``cerebellum_step``) clips per output (its pair's
    ``allocate_pair``) whatever ``allocation`` says: the bounded solve is the explicit
    integrators' for now.
    ``Result.saturated`` records which outputs were saturated, ``Result.saturated_share()`` the
    share over the run.

    ``weights``: the weight wᵢ of each muscle-driven output's jerk error in the bounded
    allocation (posture before the distal task): None gives each output the mass its joint
    carries (its child body's subtree) as a share of the body's, so trunk and hips come before
    the arms and the fingers; or a mapping from coordinate names or ``fnmatch`` patterns
    (``"shoulder_*"``) to weights (the first matching pattern counts; the rest keep the
    default), or one weight per tracked coordinate. Every weight must be positive and finite.
    """

    coordinates: Any
    reference: Reference
    c0: float = 400.0
    c1: float = 40.0
    c2: float | None = None
    grid_dt: float | None = None
    #: adaptation gain Γ > 0 of the adaptive form (None: the rigid law). It estimates a constant
    #: generalized disturbance θ on the outputs (an unmodelled load or push: the prescribed
    #: ``tau`` of a run is such a disturbance) with θ̂′ = Γ [M⁻¹ (p₁₂ e + p₂₂ e′)]_T, where P
    #: solves Aᵀ P + P A = −I for the error dynamics A = [[0, 1], [−c₀, −c₁]]; then
    #: V = xᵀ P x + θ̃ᵀ θ̃ / Γ is non-increasing and e → 0 (Craig, Hsu & Sastry 1987; the
    #: adaptive Lie-derivative controller of Sastry & Isidori 1989). Relative degree 2 only.
    adaptation: float | None = None
    #: adapt the inertia of these bodies instead of a disturbance: each body's ten linear
    #: parameters (m, h = m c, I_O) are its model's scaled by an estimate s (a payload of
    #: unknown mass and known shape; physically consistent for every s > 0), with the adaptive
    #: computed-torque law s′ = −Γ π₀ᵀ Y(q, q̇, q̈)ᵀ M̂⁻¹ (p₁₂ e + p₂₂ e′), e = q − y_R, Y the
    #: RNEA's regressor (Craig, Hsu & Sastry 1987), projected so that s ≥ ``adapt_min``. Then
    #: V = Σ xᵀ P x + |s̃|² / Γ never increases. Needs every coordinate tracked by generalized
    #: forces (``"all"``) and an ``adaptation`` gain Γ; the estimates start at 1 (the model).
    adapt_bodies: Sequence[str] | None = None
    adapt_min: float = 0.05
    #: the controller's model of the body (what its law believes): a parameter vector in
    #: ``Model.param_vector`` layout, a Model or a CompiledModel of the same topology; None: the
    #: simulated body's own parameters (a perfect model)
    model: Any = None
    muscles: bool = False
    force_gains: tuple | None = None
    #: with muscles: start the muscle-driven outputs' muscles at the activation that realises
    #: the reference acceleration at t = 0 (a body holding its posture), on top of the run's
    #: ``activation0``; False keeps ``activation0`` as given
    settle: bool = True
    #: the capture-point balance layer (:class:`hbe_sym.control.Balance`): shifts the references
    #: of the tracked ankle and hip rotations towards keeping the centre of mass over the support
    #: (force-driven outputs only)
    balance: Any = None
    allocation: str = "bounded"
    weights: Any = None

    def allocation_weights(self, model, idx: np.ndarray) -> np.ndarray:
        """The bounded allocation's weight of each tracked output (see ``weights``)."""
        from fnmatch import fnmatchcase

        # the mass each joint carries: its child body's subtree
        sub = np.array(model.body_mass, float).copy()
        for b in range(model.nbody - 1, 0, -1):
            if model.body_parent[b] >= 0:
                sub[model.body_parent[b]] += sub[b]
        joint = np.searchsorted(np.asarray(model.joint_qadr), np.arange(model.nv), side="right") - 1
        w = sub[joint[idx]] / float(np.sum(model.body_mass))
        names = [model.coordinate_names[i] for i in idx]
        if self.weights is None:
            return w
        if isinstance(self.weights, dict):
            pats = list(self.weights.items())
            unused = [p for p, _ in pats if not any(fnmatchcase(n, p) for n in names)]
            if unused:
                raise ValueError(f"tracking weights: {unused[:3]} match no tracked coordinate")
            for k, n in enumerate(names):
                for p, val in pats:
                    if fnmatchcase(n, p):
                        w[k] = val
                        break
        else:
            arr = np.asarray(self.weights, float)
            if arr.shape != (len(idx),):
                raise ValueError(f"tracking weights: give a mapping or {len(idx)} weights (one per tracked "
                                 f"coordinate), got shape {arr.shape}")
            w = arr.copy()
        w = np.asarray(w, float)
        bad = np.flatnonzero(~(np.isfinite(w) & (w > 0)))
        if bad.size:
            raise ValueError(f"tracking weights must be positive and finite; {names[bad[0]]!r} has {w[bad[0]]}")
        return w

    def controller_params(self, model, default: np.ndarray) -> np.ndarray:
        """The parameter vector of the controller's model."""
        if self.model is None:
            return np.asarray(default, float)
        src = self.model
        if hasattr(src, "params") and hasattr(src, "model"):  # a CompiledModel
            if src.model.topology_key() != model.topology_key():
                raise ValueError("tracking model: its topology differs from the simulated body's")
            return np.asarray(src.params, float)
        if hasattr(src, "param_vector"):
            if src.topology_key() != model.topology_key():
                raise ValueError("tracking model: its topology differs from the simulated body's")
            return np.asarray(src.param_vector(), float)
        arr = np.asarray(src, float)
        if arr.shape != (model.nparam,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"tracking model: a parameter vector needs {model.nparam} finite entries")
        return arr

    def adapted_parameters(self, model) -> tuple:
        """(offsets of the adapted bodies' blocks in the parameter vector, estimate names)."""
        if not self.adapt_bodies:
            return np.zeros(0, int), ()
        idx = []
        for b in self.adapt_bodies:
            if b not in model.body_names:
                raise ValueError(f"adapt_bodies: no body {b!r}")
            idx.append(model.BODY_NP * model.body_names.index(b))
        if not self.adapt_min > 0:
            raise ValueError("adapt_min must be positive")
        return np.array(idx, int), tuple(f"{b}.scale" for b in self.adapt_bodies)

    @classmethod
    def critically_damped(cls, coordinates, reference, omega: float, muscles: bool = False, **kw) -> "Tracking":
        """Gains of a critically damped error with natural frequency ``omega`` (rad/s):
        (s + ω)² for force-driven outputs, (s + ω)³ for muscle-driven ones."""
        if muscles:
            return cls(coordinates, reference, c0=omega**3, c1=3 * omega**2, c2=3 * omega, muscles=True,
                       force_gains=(omega**2, 2 * omega), **kw)
        return cls(coordinates, reference, c0=omega**2, c1=2 * omega, **kw)

    @staticmethod
    def _floating_root(model) -> bool:
        return model.body_parent[0] == -1 and bool(np.all(model.joint_dofmask[0])) and model.joint_nq[0] == 6

    def indices(self, model) -> np.ndarray:
        names = model.coordinate_names
        rot = np.array([n[-2] == "r" for n in names])
        if isinstance(self.coordinates, str):
            mode = self.coordinates
            if mode == "all":
                return np.arange(model.nv)
            if mode not in ("joints", "rotations", "root+rotations"):
                raise ValueError(f"tracking: unknown coordinate set {mode!r} (all, joints, rotations, "
                                 "root+rotations, or a list of names)")
            root = 6 if self._floating_root(model) else 0
            if mode == "joints":
                if not root:
                    raise ValueError('tracking "joints" needs a floating root with all six coordinates free')
                return np.arange(6, model.nv)
            sel = [i for i in range(root, model.nv) if rot[i]]
            return np.array((list(range(root)) if mode == "root+rotations" else []) + sel, int)
        names = list(self.coordinates)
        bad = [n for n in names if n not in model.coordinate_names]
        if bad:
            raise ValueError(f"tracking: unknown coordinates {bad[:5]}")
        return np.array([model.coordinate_id(n) for n in names], int)

    def levels(self, model, idx: np.ndarray, muscle_table: np.ndarray) -> np.ndarray:
        """Per output, 2 (driven by a generalized force) or 3 (driven through its muscles)."""
        if not self.muscles:
            return np.full(len(idx), 2.0)
        names = model.coordinate_names
        root = 6 if self._floating_root(model) else 0
        strong = {}
        for c, sgn, F0 in muscle_table[:, [L.MUS.col("coord"), L.MUS.col("sign"), L.MUS.col("F0")]]:
            strong.setdefault(int(c), set()).add(sgn if F0 > 0 else 0.0)
        out = []
        for i in idx:
            if names[i][-2] != "r" or i < root:
                out.append(2.0)
            elif strong.get(int(i), set()) >= {1.0, -1.0}:
                out.append(3.0)
            else:
                raise ValueError(f"tracking through muscles: coordinate {names[i]!r} has no pair of muscles "
                                 "with F0 > 0")
        return np.array(out)

    def pack(self, model, duration: float, record_every: float, muscle_table: np.ndarray | None = None,
             cm=None, q0=None) -> tuple:
        """(track table (m, TRACK stride): coordinate, level and the balance layer's feed,
        reference table, its length, gains and configuration entries). The balance layer needs
        the compiled model ``cm`` and the start ``q0``."""
        idx = self.indices(model)
        if self.reference.m != len(idx):
            raise ValueError(f"tracking: the reference has {self.reference.m} outputs for {len(idx)} coordinates")
        lv = self.levels(model, idx, np.zeros((0, L.MUS.stride)) if muscle_table is None else muscle_table)
        if self.allocation not in ("bounded", "clip"):
            raise ValueError(f"tracking allocation {self.allocation!r}: give 'bounded' or 'clip'")
        weight = self.allocation_weights(model, idx)
        if self.muscles:
            if self.c2 is None:
                raise ValueError("tracking through muscles needs c2 (the error polynomial has order 3)")
            c0, c1, c2 = float(self.c0), float(self.c1), float(self.c2)
            # Routh–Hurwitz for s³ + c₂ s² + c₁ s + c₀
            if not (c0 > 0 and c1 > 0 and c2 > 0 and c2 * c1 > c0):
                raise ValueError("tracking gains c0, c1, c2 must make s³ + c2 s² + c1 s + c0 Hurwitz "
                                 "(all positive, c2 c1 > c0)")
            f0, f1 = self.force_gains if self.force_gains is not None else (c1 / 3.0, np.sqrt(4 * c1 / 3.0))
            if not (f0 > 0 and f1 > 0):
                raise ValueError("tracking force_gains must be positive (a Hurwitz error polynomial)")
            gains = dict(c0=float(f0), c1=float(f1), k0=c0, k1=c1, k2=c2)
            if self.adaptation is not None:
                raise ValueError("the adaptive form is for outputs driven by generalized forces (muscles=False)")
        else:
            if not (self.c0 > 0 and self.c1 > 0):
                raise ValueError("tracking gains c0, c1 must be positive (a Hurwitz error polynomial)")
            gains = dict(c0=float(self.c0), c1=float(self.c1), k0=0.0, k1=0.0, k2=0.0)
        if self.adaptation is not None and not self.adaptation > 0:
            raise ValueError("the adaptation gain must be positive")
        if self.adapt_bodies:
            if self.adaptation is None:
                raise ValueError("adapt_bodies needs an adaptation gain")
            if self.muscles or len(idx) != model.nv:
                raise ValueError('adapting inertial parameters needs every coordinate tracked by generalized '
                                 'forces (coordinates="all", muscles=False)')
        step = self.grid_dt or min(record_every, 1e-3)
        grid = np.arange(0.0, duration + step, step)
        tab = np.concatenate([grid, self.reference.tables(grid).ravel()])
        axis, bgain = np.full(len(idx), -1.0), np.zeros(len(idx))
        if self.balance is not None:
            if cm is None or q0 is None:
                raise ValueError("tracking with a balance layer needs the compiled model and q0 (Simulator.run)")
            if self.muscles:
                raise ValueError("the balance layer feeds outputs driven by generalized forces (muscles=False)")
            axis, bgain = self.balance.feeds(cm, q0, idx)
            gains.update(self.balance.config(cm, q0))
        return (L.TRACK.pack(len(idx), coord=idx, level=lv, bal_axis=axis, bal_gain=bgain, weight=weight), tab,
                len(grid), gains)


def tracking_efficiency(result, reference: Reference, coordinates=None) -> float:
    """Tracking efficiency in per cent: 100 (1 − ‖q − q_R‖ / ‖q_R − q_R(0)‖), norms over all
    records and tracked coordinates (the share of the commanded motion that was realised).

    ``coordinates``: column indices into ``result.q`` (default: ``result.tracked_names``).
    """
    names = list(result.coordinate_names)
    idx = [names.index(n) for n in result.tracked_names] if coordinates is None else list(coordinates)
    qr = reference(result.t)
    err = np.linalg.norm(result.q[:, idx] - qr)
    span = np.linalg.norm(qr - qr[0])
    if span == 0:
        raise ValueError("the reference does not move")
    return 100.0 * (1.0 - err / span)
