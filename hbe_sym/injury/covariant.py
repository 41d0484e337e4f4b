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

import weakref
from dataclasses import dataclass

import numpy as np

__all__ = ["CovariantJolt", "covariant_jolt", "generalized_joint_forces"]

_AXES = ("tx", "ty", "tz", "rx", "ry", "rz")
_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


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


def _coords(model):
    """(njoint, 6) coordinate index of each joint slot, -1 where the slot is locked."""
    names = {c: k for k, c in enumerate(model.coordinate_names)}
    return np.array([[names.get(f"{j}_{c}", -1) for c in _AXES] for j in model.joint_names])


def _joint_functions(model) -> list:
    """Per joint, the CasADi function ``(q6, f, q6dot, fdot) -> (F, Fdot)``; cached per model."""
    cache = _CACHE.setdefault(model, {})
    if "joint" in cache:
        return cache["joint"]
    import casadi as ca

    from ..backend import get_backend
    from ..derive.joint import calc

    bk = get_backend("casadi")
    joint = []
    for i in range(model.nbody):
        q6, f, qd6, fd = (ca.SX.sym(n, 6) for n in ("q6", "f", "qd6", "fd"))
        seq = model.joint_sequence[i]
        mask = [bool(x) for x in model.joint_dofmask[i]]
        jd = calc(bk, [q6[k] for k in range(6)], [0.0] * 6, mask, [0.0] * 3,
                  [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]], seq, None, 0.0)
        A = ca.SX(3, 3)
        for r in range(3):
            for c in range(3):
                A[r, c] = jd.A[r][c]
        # the child-frame wrench of the joint-frame one, then S^T f
        fc = ca.vertcat(A.T @ f[:3], A.T @ f[3:])
        # S^T f on the free coordinates, zero in the locked slots
        free = iter(jd.St_force([fc[k] for k in range(6)]))
        F = ca.vertcat(*[next(free) if mask[k] else ca.SX(0) for k in range(6)])
        Fdot = ca.jtimes(F, ca.vertcat(q6, f), ca.vertcat(qd6, fd))
        joint.append(ca.Function(f"F_{i}", [q6, f, qd6, fd], [F, Fdot]))
    cache["joint"] = joint
    return joint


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


def _check_result(model, result, what: str) -> None:
    if tuple(result.joint_names) != tuple(model.joint_names):
        raise ValueError(f"{what}: the result's joints are not the model's")
    charts = getattr(result, "charts", None)
    if charts is not None and np.size(charts) and np.any(np.asarray(charts) != 0):
        # the joints' functions are built in each joint's first chart
        raise ValueError(f"{what}: records in a joint's second chart are not supported yet "
                         "(convert them with Result.in_chart(0) first)")


def _joint_forces(model, result, jolt) -> tuple:
    """(F, Fdot), (T, njoint, 6) each, from the recorded wrenches and ``jolt`` (their rates)."""
    joint = _joint_functions(model)
    idx = _coords(model)
    T, nj = len(result.t), model.nbody
    # the joint slots' coordinates and rates (zero where locked)
    q6 = np.zeros((T, nj, 6))
    v6 = np.zeros((T, nj, 6))
    on = idx >= 0
    q6[:, on] = np.asarray(result.q)[:, idx[on]]
    v6[:, on] = np.asarray(result.v)[:, idx[on]]
    f = np.asarray(result.joint_wrench)
    F, Fd = np.zeros((T, nj, 6)), np.zeros((T, nj, 6))
    for i in range(nj):
        # one joint over every record at once
        fn = joint[i].map(T)
        a, b = fn(q6[:, i].T, f[:, i].T, v6[:, i].T, jolt[:, i].T)
        F[:, i], Fd[:, i] = np.asarray(a).T, np.asarray(b).T
    return F, Fd


def generalized_joint_forces(model, result) -> np.ndarray:
    """(T, njoint, 6) the generalized force each joint transmits, in its coordinates
    (S̃ᵀ f of the recorded ``joint_wrench``; zero in a joint's locked slots). ``model``: the
    Model (or CompiledModel) the run used; the jolt need not have been recorded."""
    model = getattr(model, "model", model)
    _check_result(model, result, "generalized_joint_forces")
    return _joint_forces(model, result, np.zeros_like(np.asarray(result.joint_wrench)))[0]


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
