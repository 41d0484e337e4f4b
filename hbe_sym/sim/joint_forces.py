"""The generalized force each joint transmits, from a run's recorded joint wrenches.

F = S̃ᵀ f: f the recorded ``joint_wrench`` (joint-frame axes at the child origin), S̃ = diag(A, A) S
the joint's motion subspace in those axes (A the joint's rotation), so F is what an inverse
dynamics gives at the joint's coordinates: the net of every force the joint transmits (muscles,
passive tissue, controllers, prescribed forces). The joint's functions are CasADi graphs of
:func:`hbe_sym.derive.joint.calc`, built once per model; :mod:`hbe_sym.injury.covariant` takes
their rates for the covariant jolt.
"""

from __future__ import annotations

import weakref
from dataclasses import replace

import numpy as np

__all__ = ["generalized_joint_forces", "generalized_forces"]

_AXES = ("tx", "ty", "tz", "rx", "ry", "rz")
#: model -> {"joint": [...], "connection": ...} (the covariant jolt's connection term is kept here too)
_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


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


def generalized_forces(model, result) -> np.ndarray:
    """(T, nv) the generalized force on every coordinate, in the model's coordinate order: each
    joint's :func:`generalized_joint_forces` on its free coordinates. A switching joint's records
    in its second chart are converted to its first (:meth:`hbe_sym.sim.Result.in_chart`) first."""
    model = getattr(model, "model", model)
    if tuple(model.coordinate_names) != tuple(result.coordinate_names):
        raise ValueError(f"model {model.name!r}: its coordinates are not the run's ({model.nq} against "
                         f"{len(result.coordinate_names)}); pass the model the run used")
    charts = np.asarray(result.charts)
    if charts.size and np.any(charts != 0):
        q, v = result.in_chart(0)
        result = replace(result, q=q, v=v, charts=np.zeros_like(charts))
    F = generalized_joint_forces(model, result)
    idx = _coords(model)
    on = idx >= 0
    tau = np.zeros((len(result.t), model.nv))
    tau[:, idx[on]] = F[:, on]
    return tau
