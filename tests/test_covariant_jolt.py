"""The paper's covariant jolt (hbe_sym.injury.covariant_jolt): the joint-local generalized
forces are the inverse dynamics' forces at the joints' coordinates; their plain rate is exact
on a force ramp; the connection term equals the contraction of the explicit Christoffel
symbols of the second kind, is non-zero for rotations and vanishes for a tree of translations
(constant mass matrix); the symbolic form is printed by ``hbe inspect``."""

from __future__ import annotations

import numpy as np
import pytest

import hbe_sym
from hbe_sym.body.examples import random_tree
from hbe_sym.derive.geometry import christoffel
from hbe_sym.injury import covariant_jolt
from hbe_sym.injury.covariant import _coords, _joint_functions
from hbe_sym.sim import Simulator


@pytest.fixture(scope="module")
def tree(small_cache):
    # every joint free, each in a random rotation sequence (24 coordinates)
    return hbe_sym.build(random_tree(4, 31, "all", sequences="random"), cache=small_cache)


def _ramp_run(cm, seed=1, duration=0.05):
    m = cm.model
    rng = np.random.default_rng(seed)
    q0, v0 = rng.uniform(-0.5, 0.5, m.nv), rng.uniform(-1.0, 1.0, m.nv)
    a0, slope = rng.uniform(-3.0, 3.0, m.nv), rng.uniform(-40.0, 40.0, m.nv)
    # the ramp's table runs past the end (a table's last value holds after it)
    t = np.array([0.0, 2 * duration])
    r = Simulator(cm, integrator="rk4", dt=1e-4).run(duration, q0=q0, v0=v0,
                                                     tau=(t, np.c_[a0, a0 + slope * 2 * duration].T),
                                                     record_every=1e-3, record_jolt=True)
    return r, a0, slope


def _flat(cj_part, idx):
    out = np.zeros(cj_part.shape[:-2] + (int(idx.max()) + 1,))
    on = idx >= 0
    out[..., idx[on]] = cj_part[..., on]
    return out


def test_force_and_plain_rate_on_a_ramp(tree):
    r, a0, slope = _ramp_run(tree)
    cj = covariant_jolt(tree, r)
    idx = _coords(tree.model)
    # no contact, no springs: the force each joint transmits in its coordinates is the applied one
    F = _flat(cj.force, idx)
    np.testing.assert_allclose(F, a0 + np.outer(r.t, slope), atol=1e-10 * np.abs(slope).max())
    # and its plain rate is the ramp's slope, exactly
    np.testing.assert_allclose(_flat(cj.plain, idx), np.broadcast_to(slope, F.shape), atol=1e-9 * np.abs(slope).max())


def test_connection_is_the_christoffel_contraction(tree):
    r, _, _ = _ramp_run(tree, seed=2)
    cj = covariant_jolt(tree, r)
    m, idx = tree.model, _coords(tree.model)
    F, C = _flat(cj.force, idx), _flat(cj.connection, idx)
    for k in (5, 25, 45):
        G = christoffel(m, r.q[k], bk="numpy", kind=2)        # G[nu, lam, mu] = Γ^ν_λμ
        ref = np.einsum("nlm,l,n->m", G, r.v[k], F[k])
        assert np.abs(ref).max() > 0.1                          # the test sees something
        np.testing.assert_allclose(C[k], ref, atol=1e-9 * np.abs(ref).max())
    # the covariant jolt differs from the plain rate by it (non-zero, not identical)
    assert np.abs(cj.covariant - cj.plain).max() > 1e-3 * np.abs(cj.plain).max()
    np.testing.assert_array_equal(cj.covariant, cj.plain - cj.connection)


def test_translations_have_no_connection(small_cache):
    # a tree of translations only: the mass matrix is constant, every Γ is zero
    base = random_tree(4, 32, "all")
    keep = [c for c in base.coordinate_names if c.rsplit("_", 1)[1] in ("tx", "ty", "tz")]
    cm = hbe_sym.build(base.locked(keep=keep), cache=small_cache)
    r, _, _ = _ramp_run(cm, seed=3)
    cj = covariant_jolt(cm, r)
    assert np.abs(cj.plain).max() > 1.0
    assert np.abs(cj.connection).max() <= 1e-12 * np.abs(cj.force).max()


def test_full_body_joint_forces_are_the_inverse_dynamics(full_body):
    # every chart of the default skeleton: S̃ᵀ f of the compiled joint wrench is the compiled
    # inverse dynamics with external forces at the joint's coordinates
    m = full_body.model
    joint = _joint_functions(m)
    idx = _coords(m)
    rng = np.random.default_rng(0)
    q, v, a = (rng.uniform(-0.4, 0.4, m.nv) for _ in range(3))
    fext = rng.uniform(-20.0, 20.0, m.nv)
    P = m.param_vector()
    W = np.asarray(full_body.library["joint_wrench"](q, v, a, fext, P)).reshape(m.nbody, 6)
    tau = np.asarray(full_body.library["id_ext"](q, v, a, fext, P))
    for i in range(m.nbody):
        F, _ = joint[i](q[idx[i]], W[i], np.zeros(6), np.zeros(6))
        np.testing.assert_allclose(np.asarray(F).ravel(), tau[idx[i]], atol=1e-9 * max(1.0, np.abs(tau).max()),
                                   err_msg=m.joint_names[i])


def test_refuses_a_run_without_jolt(tree):
    r = Simulator(tree, integrator="rk4", dt=1e-4).run(0.002, record_every=1e-3)
    with pytest.raises(ValueError, match="record_jolt"):
        covariant_jolt(tree, r)


def test_inspect_prints_the_symbolic_form(capsys):
    from hbe_sym import cli

    assert cli.main(["inspect", "--model", "double_pendulum", "--what", "covariant_jolt"]) == 0
    text = capsys.readouterr().out
    assert "DF_1/dt" in text and "Fdot_1" in text and "w_2" in text
    # a single pendulum has a constant inertia: no connection term
    assert cli.main(["inspect", "--model", "pendulum", "--what", "covariant_jolt"]) == 0
    assert "DF_1/dt = Fdot_1\n" in capsys.readouterr().out


def test_symbolic_form_matches_the_numeric_christoffel_contraction():
    import sympy as sp

    from hbe_sym.body.examples import EXAMPLES
    from hbe_sym.equations import equations

    m = EXAMPLES["double_pendulum"]()
    eq = equations(m)
    F, Fd, w, D = eq.covariant_jolt()
    rng = np.random.default_rng(4)
    q, qd, f, fd = (rng.uniform(-1.0, 1.0, m.nv) for _ in range(4))
    M = np.array(eq.lambdify("mass")(q))
    wv = np.linalg.solve(M, f)
    subs = {**dict(zip(eq.q, q)), **dict(zip(eq.qd, qd)), **dict(zip(F, f)), **dict(zip(Fd, fd)),
            **dict(zip(w, wv))}
    got = np.array([float(sp.sympify(eq.subs_values(d)).xreplace(subs)) for d in D])
    G = christoffel(m, q, bk="numpy", kind=2)
    np.testing.assert_allclose(got, fd - np.einsum("nlm,l,n->m", G, qd, f), rtol=1e-12, atol=1e-12)
