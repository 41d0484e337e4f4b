"""Compiled dynamics of the default 270-DOF body against Pinocchio, in the same process.

Run timed with ``python -m pytest tests/benchmarks --benchmark-enable``; each of our
benchmarks stores in ``extra_info`` the peer's best time and the ratio ours / peer.
Targets (issue 2): forward dynamics ≤ 0.5× Pinocchio's best ABA; inverse dynamics and mass
matrix no slower than Pinocchio's RNEA and CRBA; Python overhead ≤ 3 µs per call.
"""

from __future__ import annotations

import numpy as np
import pytest

from .conftest import pinocchio_chain, pinocchio_freeflyer, report

pin = pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def state(full_body):
    rng = np.random.default_rng(0)
    q, v, tau = (rng.uniform(-0.3, 0.3, full_body.nv) for _ in range(3))
    return q, v, tau


@pytest.fixture(scope="module")
def peer_ff(full_body):
    pm = pinocchio_freeflyer(full_body.model)
    pd = pm.createData()
    rng = np.random.default_rng(1)
    q = pin.randomConfiguration(pm, -0.3 * np.ones(pm.nq), 0.3 * np.ones(pm.nq))
    q = pin.normalize(pm, q)
    v, tau = rng.uniform(-0.3, 0.3, pm.nv), rng.uniform(-0.3, 0.3, pm.nv)
    return pm, pd, q, v, tau


@pytest.fixture(scope="module")
def peer_chain(full_body, tmp_path_factory):
    pm = pinocchio_chain(full_body.model, tmp_path_factory.mktemp("urdf"))
    pd = pm.createData()
    rng = np.random.default_rng(2)
    q, v, tau = (rng.uniform(-0.3, 0.3, pm.nv) for _ in range(3))
    return pm, pd, q, v, tau


@pytest.mark.benchmark(group="forward_dynamics")
def test_forward_dynamics(benchmark, full_body, state, peer_ff, peer_chain):
    q, v, tau = state
    benchmark(full_body.forward_dynamics, q, v, tau)
    fm, fd, fq, fv, ft = peer_ff
    cm, cd, cq, cv, ct = peer_chain
    report(benchmark, lambda: full_body.forward_dynamics(q, v, tau), {
        "pinocchio_aba_freeflyer": lambda: pin.aba(fm, fd, fq, fv, ft),
        "pinocchio_aba_chain": lambda: pin.aba(cm, cd, cq, cv, ct),
    })


@pytest.mark.benchmark(group="inverse_dynamics")
def test_inverse_dynamics(benchmark, full_body, state, peer_ff, peer_chain):
    q, v, a = state
    benchmark(full_body.inverse_dynamics, q, v, a)
    fm, fd, fq, fv, fa = peer_ff
    cm, cd, cq, cv, ca = peer_chain
    report(benchmark, lambda: full_body.inverse_dynamics(q, v, a), {
        "pinocchio_rnea_freeflyer": lambda: pin.rnea(fm, fd, fq, fv, fa),
        "pinocchio_rnea_chain": lambda: pin.rnea(cm, cd, cq, cv, ca),
    })


@pytest.mark.benchmark(group="mass_matrix")
def test_mass_matrix(benchmark, full_body, state, peer_ff, peer_chain):
    q = state[0]
    benchmark(full_body.mass_matrix, q)
    fm, fd, fq, _, _ = peer_ff
    cm, cd, cq, _, _ = peer_chain
    report(benchmark, lambda: full_body.mass_matrix(q), {
        "pinocchio_crba_freeflyer": lambda: pin.crba(fm, fd, fq),
        "pinocchio_crba_chain": lambda: pin.crba(cm, cd, cq),
    })


@pytest.mark.benchmark(group="overhead")
def test_python_overhead(benchmark, compiled_small):
    """Python-to-C overhead: a 1-DOF model's forward dynamics is almost all call overhead."""
    pend = compiled_small["pendulum"]
    q = np.zeros(1)
    benchmark(pend.forward_dynamics, q, q, q)
    if not benchmark.disabled:
        from .conftest import best_time

        raw = pend.library["fd"]
        out = (np.empty(1),)
        args = (q, q, q, pend.params)
        benchmark.extra_info["api_call_us"] = round(best_time(lambda: pend.forward_dynamics(q, q, q), 20000) * 1e6, 3)
        benchmark.extra_info["preallocated_call_us"] = round(best_time(lambda: raw.call_into(args, out), 20000) * 1e6, 3)
        benchmark.extra_info["empty_lambda_us"] = round(best_time(lambda: None, 20000) * 1e6, 3)
        print("\n", benchmark.extra_info)


@pytest.mark.benchmark(group="batched")
def test_batched_forward_dynamics(benchmark, full_body):
    """Many states in one call: the loop runs in C; per-state cost in extra_info."""
    rng = np.random.default_rng(4)
    n = 256
    Q, V, T = (rng.uniform(-0.3, 0.3, (n, full_body.nv)) for _ in range(3))
    out = benchmark(full_body.forward_dynamics, Q, V, T)
    assert out.shape == (n, full_body.nv)
    if not benchmark.disabled:
        from .conftest import best_time

        benchmark.extra_info["per_state_us"] = round(best_time(lambda: full_body.forward_dynamics(Q, V, T), 5) / n * 1e6, 3)
        print("\n", benchmark.extra_info)
