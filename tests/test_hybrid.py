"""Hybrid dynamics (prescribed accelerations on some coordinates, given forces on the rest) and
its forward-mode derivative: the reference against ABA and RNEA, the compiled functions against
the reference, and the derivative against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from hbe_sym import derive

from conftest import SMALL_MODELS

NAMES = sorted(SMALL_MODELS)


def _state(m, seed):
    rng = np.random.default_rng(seed)
    q, v, a = (rng.uniform(-0.6, 0.6, m.nv) for _ in range(3))
    fext = rng.normal(size=(m.nbody, 6))
    return rng, q, v, a, fext


@pytest.mark.parametrize("name", NAMES)
def test_reference_spans_aba_and_rnea(name):
    """All free: the ABA; none free: the RNEA; any mask: both at once, consistently."""
    m = SMALL_MODELS[name]()
    rng, q, v, a, fext = _state(m, 1)
    tau = np.array(derive.rnea(m, q, v, a, f_ext=list(fext)))
    for free in (np.ones(m.nv), np.zeros(m.nv), *(rng.integers(0, 2, m.nv).astype(float) for _ in range(4))):
        # what the unknowns are given as must not matter
        a_in = np.where(free == 0, a, 1e3)
        t_in = np.where(free == 1, tau, -1e3)
        a_out, t_out = derive.hybrid_dynamics(m, q, v, a_in, t_in, free, f_ext=list(fext))
        np.testing.assert_allclose(a_out, a, atol=1e-10 * max(1, np.abs(a).max()))
        np.testing.assert_allclose(t_out, tau, atol=1e-10 * max(1, np.abs(tau).max()))
    # all free is the forward dynamics of the ABA on its own
    a_aba = derive.aba(m, q, v, tau, f_ext=list(fext))
    np.testing.assert_allclose(derive.hybrid_dynamics(m, q, v, 0 * a, tau, np.ones(m.nv), f_ext=list(fext))[0],
                               a_aba, atol=1e-10)


@pytest.mark.parametrize("name", NAMES)
def test_compiled_against_reference_and_finite_differences(compiled_small, name):
    cm = compiled_small[name]
    m = cm.model
    rng, q, v, a, fext = _state(m, 2)
    tau = cm.inverse_dynamics(q, v, a) - 0.0
    free = rng.integers(0, 2, m.nv).astype(float)
    free[0] = 1.0
    t_in = rng.normal(size=m.nv)
    a_ref, t_ref = derive.hybrid_dynamics(m, q, v, a, t_in, free, f_ext=list(fext))
    a_c, t_c = cm.hybrid_dynamics(q, v, a, t_in, free, fext)
    np.testing.assert_allclose(a_c, a_ref, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(t_c, t_ref, rtol=1e-11, atol=1e-11)
    # the forward-mode derivative against central differences along a random direction
    dq, dv, da, dt = (rng.normal(size=m.nv) for _ in range(4))
    dfe = rng.normal(size=(m.nbody, 6))
    da_c, dt_c = cm.hybrid_dynamics_derivative(q, v, a, t_in, free, dq, dv, da, dt, fext, dfe)
    h = 1e-6
    plus = cm.hybrid_dynamics(q + h * dq, v + h * dv, a + h * da, t_in + h * dt, free, fext + h * dfe)
    minus = cm.hybrid_dynamics(q - h * dq, v - h * dv, a - h * da, t_in - h * dt, free, fext - h * dfe)
    fd_a, fd_t = (plus[0] - minus[0]) / (2 * h), (plus[1] - minus[1]) / (2 * h)
    # non-trivial: the derivative is not zero, and not the value itself
    assert np.abs(da_c).max() > 1e-3 and np.abs(dt_c).max() > 1e-3
    assert not np.allclose(da_c, a_c) and not np.allclose(dt_c, t_c)
    np.testing.assert_allclose(da_c, fd_a, rtol=1e-6, atol=1e-6 * max(1, np.abs(fd_a).max()))
    np.testing.assert_allclose(dt_c, fd_t, rtol=1e-6, atol=1e-6 * max(1, np.abs(fd_t).max()))
    # on the prescribed coordinates the derivative of a is the given da, on the free ones of tau the given dtau
    np.testing.assert_allclose(da_c[free == 0], da[free == 0], atol=1e-12)
    np.testing.assert_allclose(dt_c[free == 1], dt[free == 1], atol=1e-9)


def test_full_body_hybrid(full_body):
    """270 coordinates: rotations prescribed, translations and the root free (the split of the
    muscle-driven controller) against inverse dynamics, and the derivative along the flow."""
    cm, m = full_body, full_body.model
    rng = np.random.default_rng(4)
    q, v, a = (rng.uniform(-0.2, 0.2, m.nv) for _ in range(3))
    free = np.array([1.0 if (n[-2] == "t" or i < 6) else 0.0 for i, n in enumerate(m.coordinate_names)])
    tau = cm.inverse_dynamics(q, v, a)
    a_out, t_out = cm.hybrid_dynamics(q, v, np.where(free == 0, a, 0.0), np.where(free == 1, tau, 0.0), free)
    np.testing.assert_allclose(a_out, a, atol=1e-7 * np.abs(a).max())
    np.testing.assert_allclose(t_out, tau, atol=1e-8 * np.abs(tau).max())
    da = rng.normal(size=m.nv)
    dt = rng.normal(size=m.nv)
    d = cm.hybrid_dynamics_derivative(q, v, a, tau, free, v, a, da, dt)
    h = 1e-6
    p = cm.hybrid_dynamics(q + h * v, v + h * a, a + h * da, tau + h * dt, free)
    mi = cm.hybrid_dynamics(q - h * v, v - h * a, a - h * da, tau - h * dt, free)
    np.testing.assert_allclose(d[1], (p[1] - mi[1]) / (2 * h), rtol=1e-5, atol=1e-5 * np.abs(d[1]).max())
    np.testing.assert_allclose(d[0], (p[0] - mi[0]) / (2 * h), rtol=1e-5, atol=1e-5 * np.abs(d[0]).max())


@pytest.mark.parametrize("name", NAMES)
def test_rate_against_forward_mode_of_the_hybrid_dynamics(compiled_small, name):
    """The compiled rate (hd_rate: the RNEA's forward mode at the hybrid dynamics' accelerations,
    then one hybrid solve without velocities or gravity) against the forward mode of the whole
    hybrid dynamics graph, what the library compiled before (CasADi's jtimes, evaluated here),
    to 1e-10; along the flow and along a random tangent."""
    import casadi as ca

    from hbe_sym.backend import get_backend

    cm = compiled_small[name]
    m = cm.model
    n, nb = m.nv, m.nbody
    rng, q, v, a, fext = _state(m, 5)
    free = rng.integers(0, 2, n).astype(float)
    free[0] = 1.0
    t_in = rng.normal(size=n)
    # the forward mode of the whole graph, symbolically
    sym = {k: ca.SX.sym(k, size) for k, size in (("q", n), ("v", n), ("a", n), ("t", n), ("f", 6 * nb),
                                                  ("dq", n), ("dv", n), ("da", n), ("dt", n), ("df", 6 * nb))}
    lst = lambda x: [x[i] for i in range(x.numel())]  # noqa: E731
    fe = [lst(sym["f"])[6 * i: 6 * i + 6] for i in range(nb)]
    a_hd, t_hd = derive.hybrid_dynamics(m, lst(sym["q"]), lst(sym["v"]), lst(sym["a"]), lst(sym["t"]), list(free),
                                        list(cm.params), bk=get_backend("casadi"), f_ext=fe)
    out = ca.vertcat(*a_hd, *t_hd)
    x = ca.vertcat(sym["q"], sym["v"], sym["a"], sym["t"], sym["f"])
    dx = ca.vertcat(sym["dq"], sym["dv"], sym["da"], sym["dt"], sym["df"])
    old = ca.Function("hd_dot", [x, dx], [ca.jtimes(out, x, dx)])
    a_out, _ = cm.hybrid_dynamics(q, v, a, t_in, free, fext)
    for along_flow in (True, False):
        dq, dv = (v, a_out) if along_flow else (rng.normal(size=n), rng.normal(size=n))
        da, dt = rng.normal(size=n), rng.normal(size=n)
        dfe = rng.normal(size=(nb, 6))
        ref = np.array(old(np.concatenate([q, v, a, t_in, fext.ravel()]),
                           np.concatenate([dq, dv, da, dt, dfe.ravel()]))).ravel()
        da_c, dt_c = cm.hybrid_dynamics_derivative(q, v, a, t_in, free, dq, dv, da, dt, fext, dfe)
        # non-trivial: both parts of the derivative are not zero
        assert np.abs(ref[:n]).max() > 1e-3 and np.abs(ref[n:]).max() > 1e-3
        scale = np.abs(ref).max()
        np.testing.assert_allclose(da_c, ref[:n], rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(dt_c, ref[n:], rtol=0, atol=1e-10 * scale)
