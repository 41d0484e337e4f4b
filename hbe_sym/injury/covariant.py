"""The paper's covariant jolt: the absolute time derivative of the generalized joint forces
along the motion, D F_μ/dt = Ḟ_μ − Γ^ν_λμ q̇^λ F_ν (docs/injury.md, "The paper's covariant form").

F_μ are the generalized forces each joint transmits, in its own coordinates
(``<joint>_tx, _ty, _tz, _rx, _ry, _rz``): F = S̃ᵀ f with f the recorded ``joint_wrench``
(joint-frame axes at the child origin) and S̃ = diag(A, A) S the joint's motion subspace in
those axes, so F is what the inverse dynamics gives at the joint's coordinates. Its plain rate
Ḟ = S̃ᵀ ḟ + (dS̃/dt)ᵀ f comes from the recorded SE(3)-jolt ḟ (``joint_jolt``, exact) and the
coordinate rates. The connection term uses the Levi-Civita connection of the mass matrix M(q)
(the kinetic-energy metric), contracted without forming the n³ symbols:

    Γ^ν_λμ q̇^λ F_ν = w^κ Γ_κλμ q̇^λ,  w = M⁻¹ F,
    Γ_κλμ = ½ (∂_λ M_κμ + ∂_μ M_κλ − ∂_κ M_λμ)          (Christoffel symbols of the first kind)
    ⇒ w^κ Γ_κλμ q̇^λ = ½ [ (∂_q̇ M) w + ∂_q (wᵀ M q̇) − (∂_w M) q̇ ]_μ

(∂_u M: the directional derivative of M(q) along u), each term one forward- or reverse-mode
derivative of the product M(q) x = RNEA(q, 0, x) without gravity, built with CasADi; w comes
from the compiled forward dynamics at rest, M⁻¹ F = ABA(q, 0, F + g(q)). The
covariant jolt is chart-independent as a covector along the curve; the plain rate is not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# the projection S̃ᵀ f of the recorded wrenches lives with the Result (the files a run exports use it)
from ..sim.joint_forces import (_CACHE, _check_result, _coords, _joint_forces, _joint_functions,  # noqa: F401
                                generalized_joint_forces)

__all__ = ["CovariantJolt", "covariant_jolt", "generalized_joint_forces"]


@dataclass
class CovariantJolt:
    """Per record and joint, the generalized joint force and its rates, (T, njoint, 6) each,
    in the joint's coordinate order tx, ty, tz, rx, ry, rz (force part first, like
    ``joint_wrench``; N and N m, their rates N/s and N m/s).

    ``force`` F, ``plain`` Ḟ, ``connection`` Γ^ν_λμ q̇^λ F_ν, ``covariant`` Ḟ − connection.
    """

    force: np.ndarray
    plain: np.ndarray
    connection: np.ndarray
    covariant: np.ndarray
    joint_names: tuple


def _connection_function(model):
    """The connection term ``(q, qdot, w) -> Γ(qdot, ·)ᵀ w`` as a CasADi function; cached per model."""
    cache = _CACHE.setdefault(model, {})
    if "connection" in cache:
        return cache["connection"]
    import casadi as ca

    from ..backend import get_backend
    from ..derive import rnea

    bk = get_backend("casadi")
    # M(q) x as the RNEA without velocity or gravity; its derivatives give the contraction
    n = model.nv
    q, qd, w = (ca.SX.sym(s, n) for s in ("q", "qd", "w"))
    P = model.param_vector()

    def Mx(x):
        return ca.vertcat(*rnea(model, [q[k] for k in range(n)], [0.0] * n, [x[k] for k in range(n)],
                                [float(p) for p in P], bk, gravity=False))

    Mw, Mqd = Mx(w), Mx(qd)
    term = 0.5 * (ca.jtimes(Mw, q, qd) + ca.gradient(ca.dot(w, Mqd), q) - ca.jtimes(Mqd, q, w))
    cache["connection"] = ca.Function("connection", [q, qd, w], [term])
    return cache["connection"]


def covariant_jolt(cm, result, connection: bool = True) -> CovariantJolt:
    """The covariant jolt of a run that recorded the SE(3)-jolt (``record_jolt=True``).

    Parameters
    ----------
    cm : the CompiledModel the run used (or its Model with ``connection=False``).
    result : :class:`hbe_sym.sim.Result` with ``joint_jolt``.
    connection : compute the connection term (needs M(q) per record, through ``cm``).

    Raises ``ValueError`` for a run without the jolt, or whose joints are not the model's.
    """
    model = getattr(cm, "model", cm)
    if not np.size(result.joint_jolt):
        raise ValueError("covariant_jolt: the run did not record the jolt; run with record_jolt=True")
    _check_result(model, result, "covariant_jolt")
    F, Fd = _joint_forces(model, result, np.asarray(result.joint_jolt))
    idx = _coords(model)
    on = idx >= 0
    T, nj = len(result.t), model.nbody
    q, v = np.asarray(result.q), np.asarray(result.v)
    C = np.zeros((T, nj, 6))
    if connection:
        if not hasattr(cm, "forward_dynamics"):
            raise ValueError("covariant_jolt: the connection term needs the CompiledModel (for M(q)^-1)")
        tau = np.zeros((T, model.nv))
        tau[:, idx[on]] = F[:, on]
        # w = M(q)^-1 F by the compiled articulated-body algorithm at rest (gravity cancelled),
        # a batch over the records, O(n) each
        w = cm.forward_dynamics(q, np.zeros_like(v), tau + cm.gravity_forces(q))
        c = np.asarray(_connection_function(model).map(T)(q.T, v.T, w.T)).T
        C[:, on] = c[:, idx[on]]
    return CovariantJolt(force=F, plain=Fd, connection=C, covariant=Fd - C, joint_names=tuple(model.joint_names))
