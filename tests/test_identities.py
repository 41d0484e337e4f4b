"""Tiers 2, 3 and 7 on the numpy reference of :mod:`hbe_sym.derive`.

* tier 2, cross-algorithm identities: CRBA columns from RNEA, ABA ∘ RNEA = id, the split
  τ = M a + C v + g, T = ½ vᵀ M v, H(q, M v) = T + V, locked sub-models;
* tier 3, finite differences (each guarded: the derivative is non-zero and the two sides
  are computed by different code): ∂V/∂q = g(q), C(q, v) v = Ṁ v − ∂T/∂q, Lagrange's
  equations along an integrated trajectory, Hamilton's equations;
* tier 7, conservation: spatial momentum in free flight, energy of the unforced tree (drift
  of RK4 shrinking as h⁴).

Numbers only; the symbolic and compiled paths are tested elsewhere against this reference.
"""

from __future__ import annotations

import numpy as np
import pytest

from _helpers import arr, close, models
from hbe_sym.derive import (aba, crba, hamiltonian, kinetic_energy, momentum, potential_energy,
                            rnea)

MODELS = models("pendulum", "double_pendulum", "two_link_arm", "planar_leg", "all_1", "all_5", "all_12",
                "mixed_4", "mixed_10", "mixed_15", "mixed_fixed_root")
#: trees whose root is a free 6-DOF joint (free flight conserves their momentum)
FLOATING = ["all_1", "all_5", "all_12", "mixed_4", "mixed_10"]
#: smaller set for the finite-difference and integration tests
SMALL = ["double_pendulum", "two_link_arm", "planar_leg", "all_5", "mixed_4", "mixed_10",
         "mixed_fixed_root"]



def state(model, seed=0, qs=1.0, vs=1.0):
    """Random q, v, a; angles within ±qs rad (away from gimbal lock at ψ = ±π/2)."""
    rng = np.random.default_rng(seed)
    return (rng.uniform(-qs, qs, model.nq), rng.uniform(-vs, vs, model.nq),
            rng.uniform(-2, 2, model.nq))




def grad_fd(f, x, h=1e-6):
    """Central finite-difference gradient of a scalar function."""
    x = arr(x)
    g = np.empty_like(x)
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h
        g[k] = (f(x + e) - f(x - e)) / (2 * h)
    return g


# -- tier 2: cross-algorithm identities ------------------------------------------------------------

@pytest.mark.parametrize("key", list(MODELS))
def test_crba_columns_from_rnea(key):
    model = MODELS[key]
    q, v, _ = state(model, 1)
    M = arr(crba(model, q))
    bias = arr(rnea(model, q, v, np.zeros(model.nv)))
    cols = np.empty_like(M)
    for j in range(model.nv):
        e = np.zeros(model.nv)
        e[j] = 1.0
        cols[:, j] = arr(rnea(model, q, v, e)) - bias
    close(cols, M, 1e-12, "RNEA columns vs CRBA")


@pytest.mark.parametrize("key", list(MODELS))
def test_mass_matrix_spd_and_kinetic_energy(key):
    model = MODELS[key]
    for seed in range(3):
        q, v, _ = state(model, seed)
        M = arr(crba(model, q))
        assert np.abs(M - M.T).max() <= 1e-14 * np.abs(M).max()
        ev = np.linalg.eigvalsh(M)
        assert ev[0] > 0, f"M not positive definite: smallest eigenvalue {ev[0]}"
        T = kinetic_energy(model, q, v)
        assert T > 0
        assert abs(T - 0.5 * v @ M @ v) <= 1e-12 * T


@pytest.mark.parametrize("key", list(MODELS))
def test_aba_inverts_rnea(key):
    model = MODELS[key]
    for seed in range(2):
        q, v, a = state(model, seed)
        tau = arr(rnea(model, q, v, a))
        close(aba(model, q, v, tau), a, 1e-10, "ABA(RNEA(a))")
        close(rnea(model, q, v, aba(model, q, v, a)), a, 1e-10, "RNEA(ABA(tau))")
        # without gravity
        tau0 = arr(rnea(model, q, v, a, gravity=False))
        close(aba(model, q, v, tau0, gravity=False), a, 1e-10, "ABA(RNEA(a)) without gravity")


@pytest.mark.parametrize("key", ["two_link_arm", "all_5", "mixed_10", "mixed_fixed_root"])
def test_aba_inverts_rnea_with_external_wrenches(key):
    model = MODELS[key]
    q, v, a = state(model, 3)
    rng = np.random.default_rng(4)
    f_ext = [list(rng.normal(size=6)) if i % 2 == 0 else None for i in range(model.nbody)]
    tau = arr(rnea(model, q, v, a, f_ext=f_ext))
    assert np.abs(tau - arr(rnea(model, q, v, a))).max() > 1e-3  # the wrenches do something
    close(aba(model, q, v, tau, f_ext=f_ext), a, 1e-10, "ABA(RNEA(a, f_ext), f_ext)")


@pytest.mark.parametrize("key", list(MODELS))
def test_inverse_dynamics_splits(key):
    """τ = M a + C(q, v) v + g(q), each term from its own call."""
    model = MODELS[key]
    q, v, a = state(model, 5)
    zero = np.zeros(model.nv)
    M = arr(crba(model, q))
    Cv = arr(rnea(model, q, v, zero, gravity=False))
    g = arr(rnea(model, q, zero, zero))
    close(M @ a + Cv + g, rnea(model, q, v, a), 1e-12, "M a + C v + g")
    # C v is quadratic in v (zero for a single hinge: nothing to compare there)
    if model.nv > 1:
        close(rnea(model, q, 2 * v, zero, gravity=False), 4 * Cv, 1e-12, "C(q, 2v) 2v = 4 C v")


@pytest.mark.parametrize("key", list(MODELS))
def test_hamiltonian_equals_energy(key):
    model = MODELS[key]
    q, v, _ = state(model, 6)
    p = arr(crba(model, q)) @ v
    E = kinetic_energy(model, q, v) + potential_energy(model, q)
    H = hamiltonian(model, q, p)
    assert abs(H - E) <= 1e-12 * (abs(E) + kinetic_energy(model, q, v))


@pytest.mark.parametrize("key", ["all_5", "mixed_10"])
def test_locked_submodel_is_a_restriction(key):
    """Locking coordinates equals setting them to zero in the larger model."""
    model = MODELS[key]
    names = model.coordinate_names
    keep = [n for k, n in enumerate(names) if k % 3 != 1 or n.startswith(model.joint_names[0])]
    sub = model.locked(keep=keep)
    idx = [model.coordinate_id(n) for n in sub.coordinate_names]
    assert 0 < len(idx) < model.nq
    qs, vs, as_ = state(sub, 7)
    q, v, a = np.zeros((3, model.nq))
    q[idx], v[idx], a[idx] = qs, vs, as_
    close(crba(sub, qs), arr(crba(model, q))[np.ix_(idx, idx)], 1e-13, "M of the sub-model")
    close(rnea(sub, qs, vs, as_), arr(rnea(model, q, v, a))[idx], 1e-13, "RNEA of the sub-model")
    assert abs(kinetic_energy(sub, qs, vs) - kinetic_energy(model, q, v)) <= 1e-13 * kinetic_energy(sub, qs, vs)


# -- tier 3: finite differences --------------------------------------------------------------------

@pytest.mark.parametrize("key", SMALL)
def test_gravity_is_potential_gradient(key):
    model = MODELS[key]
    q, _, _ = state(model, 8)
    zero = np.zeros(model.nv)
    g = arr(rnea(model, q, zero, zero))
    dV = grad_fd(lambda x: potential_energy(model, x), q)
    assert np.abs(dV).max() > 1e-3
    close(dV, g, 1e-7, "dV/dq (FD) vs RNEA(q, 0, 0)")


@pytest.mark.parametrize("key", SMALL)
def test_coriolis_from_lagrangian(key):
    """C(q, v) v = Ṁ v − ∂T/∂q, Ṁ = directional FD of CRBA along v, ∂T/∂q = FD of T."""
    model = MODELS[key]
    q, v, _ = state(model, 9)
    h = 1e-6
    Mdot = (arr(crba(model, q + h * v)) - arr(crba(model, q - h * v))) / (2 * h)
    dTdq = grad_fd(lambda x: kinetic_energy(model, x, v), q)
    lhs = Mdot @ v - dTdq
    Cv = arr(rnea(model, q, v, np.zeros(model.nv), gravity=False))
    assert np.abs(Mdot).max() > 1e-3 and np.abs(Cv).max() > 1e-3
    # both terms of the left side matter: C v is neither Mdot v nor -dT/dq alone
    assert np.abs(Mdot @ v - Cv).max() > 1e-3 and np.abs(dTdq + Cv).max() > 1e-3
    close(lhs, Cv, 1e-7, "Mdot v - dT/dq vs C v")


def _rk4(model, q, v, tau, h, n, gravity=True):
    """n RK4 steps of q̇ = v, v̇ = ABA(q, v, τ); returns the list of states (q, v)."""
    def f(q, v):
        return v, arr(aba(model, q, v, tau, gravity=gravity))
    out = [(q, v)]
    for _ in range(n):
        k1q, k1v = f(q, v)
        k2q, k2v = f(q + 0.5 * h * k1q, v + 0.5 * h * k1v)
        k3q, k3v = f(q + 0.5 * h * k2q, v + 0.5 * h * k2v)
        k4q, k4v = f(q + h * k3q, v + h * k3v)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        out.append((q, v))
    return out


@pytest.mark.parametrize("key", SMALL)
def test_lagrange_equations_along_trajectory(key):
    """d/dt ∂T/∂v − ∂T/∂q + ∂V/∂q = τ on a trajectory integrated with ABA under a constant τ.

    ∂T/∂v = M v (checked against the FD gradient of T), its time derivative a central
    difference over the trajectory, ∂T/∂q and ∂V/∂q FD gradients: nothing but T, V and the
    integrated motion enters the left side. The time derivative is Richardson-extrapolated
    from central differences over ±dt and ±dt/2 (error O(dt⁴): light limbs under a unit τ
    accelerate at ~50 rad/s², and a plain O(dt²) difference would leave 1e-4).
    """
    model = MODELS[key]
    q0, v0, _ = state(model, 10, vs=0.5)
    tau = np.random.default_rng(11).uniform(-1, 1, model.nv)
    dt, sub = 1e-3, 10
    traj = _rk4(model, q0, v0, tau, dt / sub, 2 * sub)
    q, v = traj[sub]
    p = [arr(crba(model, qk)) @ vk for qk, vk in traj]

    def dTdv(q, v):
        return grad_fd(lambda x: kinetic_energy(model, q, x), v)
    p_fd = dTdv(q, v)
    close(p_fd, arr(crba(model, q)) @ v, 1e-8, "dT/dv (FD) vs M v")
    d_wide = (p[2 * sub] - p[0]) / (2 * dt)
    d_narrow = (p[sub + sub // 2] - p[sub - sub // 2]) / dt
    dpdt = (4 * d_narrow - d_wide) / 3
    dTdq = grad_fd(lambda x: kinetic_energy(model, x, v), q)
    dVdq = grad_fd(lambda x: potential_energy(model, x), q)
    lhs = dpdt - dTdq + dVdq
    assert np.abs(dpdt).max() > 1e-2
    close(lhs, tau, 1e-7 * max(1.0, np.abs(dpdt).max() / np.abs(tau).max()), "Lagrange residual")


@pytest.mark.parametrize("key", ["double_pendulum", "two_link_arm", "all_5", "mixed_10"])
def test_hamilton_equations(key):
    """q̇ = ∂H/∂p and ṗ = −∂H/∂q + τ: Hamilton's form gives Lagrange's accelerations."""
    model = MODELS[key]
    q, v, _ = state(model, 12, vs=0.5)
    tau = np.random.default_rng(13).uniform(-1, 1, model.nv)
    M = arr(crba(model, q))
    p = M @ v
    dHdp = grad_fd(lambda x: hamiltonian(model, q, x), p)
    close(dHdp, v, 1e-7, "dH/dp vs v")
    dHdq = grad_fd(lambda x: hamiltonian(model, x, p), q)
    # ṗ = d/dt (M v) = Ṁ v + M a along the motion with a from the ABA
    a = arr(aba(model, q, v, tau))
    h = 1e-6
    Mdot = (arr(crba(model, q + h * v)) - arr(crba(model, q - h * v))) / (2 * h)
    pdot = Mdot @ v + M @ a
    assert np.abs(dHdq).max() > 1e-3
    close(-dHdq + tau, pdot, 1e-6, "-dH/dq + tau vs pdot")


# -- tier 7: conservation ----------------------------------------------------------------------------

@pytest.mark.parametrize("key", FLOATING)
def test_momentum_conserved_in_free_flight(key):
    model = MODELS[key]
    q0, v0, _ = state(model, 14, vs=0.5)
    zero = np.zeros(model.nv)
    h, n = 2e-3, 100
    traj = _rk4(model, q0, v0, zero, h, n, gravity=False)
    h0 = arr(momentum(model, q0, v0))
    scale = np.abs(h0).max()
    assert scale > 1e-2
    drift = max(np.abs(arr(momentum(model, q, v)) - h0).max() for q, v in traj[:: n // 5])
    assert drift <= 1e-10 * scale, f"momentum drift {drift:.2e}"
    # guard: the motion is not trivial (the configuration moved)
    assert np.abs(traj[-1][0] - q0).max() > 1e-2
    # with gravity the linear momentum grows by m g t and the test above would fail
    trajg = _rk4(model, q0, v0, zero, h, 20, gravity=True)
    dL = arr(momentum(model, *trajg[-1]))[:3] - h0[:3]
    close(dL, model.total_mass * model.gravity * 20 * h, 1e-8, "momentum change under gravity")


def _energy_drift(model, q0, v0, h, n):
    traj = _rk4(model, q0, v0, np.zeros(model.nv), h, n)
    E = [kinetic_energy(model, q, v) + potential_energy(model, q) for q, v in traj]
    scale = kinetic_energy(model, q0, v0) + abs(potential_energy(model, q0))
    return max(abs(e - E[0]) for e in E) / scale, traj


@pytest.mark.parametrize("key", ["double_pendulum", "planar_leg", "all_5", "mixed_4"])
def test_energy_conserved_and_drift_shrinks_as_h4(key):
    model = MODELS[key]
    q0, v0, _ = state(model, 15, qs=0.8, vs=2.0)
    T_end = 0.4
    d1, traj = _energy_drift(model, q0, v0, T_end / 200, 200)
    d2, _ = _energy_drift(model, q0, v0, T_end / 400, 400)
    assert np.abs(traj[-1][0] - q0).max() > 1e-2  # it moved
    assert d1 < 1e-6, f"energy drift {d1:.2e} over 200 steps"
    # RK4: global error O(h^4); halving h divides the drift by ~16 (allow 8 .. 32); the
    # drifts here (1e-11 .. 1e-10) are well above rounding (1e-15)
    assert d1 > 1e-13, f"drift {d1:.2e} at rounding level: the h^4 check would be vacuous"
    assert 8 < d1 / d2 < 32, f"drift ratio {d1 / d2:.1f} (drifts {d1:.2e}, {d2:.2e})"
