"""The linearly implicit ROS2 step: order, stiffness, the full body on the ground."""

from __future__ import annotations

import numpy as np
import pytest

import hbe_sym
from hbe_sym.body.model import BodySpec, Model
from hbe_sym.sim import Environment, SimulationError, Simulator


@pytest.fixture(scope="module")
def slider(small_cache):
    """A 2 kg block on one translational coordinate, no gravity."""
    m = Model.from_bodies([BodySpec("block", "world", "slide", free=("tz",), mass=2.0, inertia=np.eye(3) * 0.01)],
                          name="slider", gravity=(0.0, 0.0, 0.0))
    return hbe_sym.build(m, cache=small_cache)


def closed_form(k, c, m, t, x0=1.0):
    w0 = np.sqrt(k / m)
    z = c / (2 * np.sqrt(k * m))
    wd = w0 * np.sqrt(1 - z * z)
    return np.exp(-z * w0 * t) * x0 * (np.cos(wd * t) + z * w0 / wd * np.sin(wd * t))


def test_second_order_on_a_damped_oscillator(slider):
    k, c = 50.0, 1.0
    errs = []
    for dt in (1e-2, 5e-3, 2.5e-3):
        r = Simulator(slider, integrator="implicit", dt=dt, passive={"stiffness": k, "damping": c}).run(
            2.0, q0=[1.0], environment=Environment.none(), record_every=0.1)
        errs.append(np.abs(r.q[:, 0] - closed_form(k, c, 2.0, r.t)).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[-1] < 2e-3
    assert np.all((orders > 1.8) & (orders < 2.2)), orders


def test_stiff_where_explicit_fails(slider):
    """A disc-like spring-damper (k = 2e6 N/m, c = 1e4 N s/m on 2 kg: eigenvalues ≈ −200 and −5000 1/s)."""
    passive = {"stiffness": 2e6, "damping": 1e4}
    with pytest.raises(SimulationError, match="non-finite"):
        Simulator(slider, integrator="rk4", dt=2e-3, passive=passive).run(
            0.2, q0=[1e-3], environment=Environment.none(), record_every=2e-3)
    r = Simulator(slider, integrator="implicit", dt=2e-3, passive=passive).run(
        0.2, q0=[1e-3], environment=Environment.none(), record_every=2e-3)
    # over-damped: decays monotonically to rest, like the exact solution
    ref = Simulator(slider, integrator="dopri5", rtol=1e-10, atol=1e-14, passive=passive).run(
        0.2, q0=[1e-3], environment=Environment.none(), record_every=2e-3)
    assert np.all(np.diff(r.q[:, 0]) <= 1e-15)
    # the fast mode (5000 1/s) is not resolved at this step, the slow one is: a few per cent
    np.testing.assert_allclose(r.q[:, 0], ref.q[:, 0], atol=0.05 * 1e-3)


def test_full_body_on_the_ground_converges(full_body):
    """Muscles active, passive joints, 8 foot contacts: ROS2 against tight Dormand-Prince."""
    ref = Simulator(full_body, integrator="dopri5", rtol=1e-8, atol=1e-10).run(0.04, stimulation=0.05,
                                                                                record_every=0.01)
    errs = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        r = Simulator(full_body, integrator="implicit", dt=dt).run(0.04, stimulation=0.05, record_every=0.01)
        errs.append(np.abs(r.q - ref.q).max())
    assert errs[0] < 1e-3
    assert errs[1] < errs[0] / 2.2 and errs[2] < errs[1] / 2.2, errs
    # the ground carries the body from the first contact on
    assert ref.contact_force[-1, :, 2].sum() > 0.3 * 77.7 * 9.81


def test_joint_wrench_of_a_hanging_pendulum(compiled_small):
    """At rest the pivot carries m g upwards and no moment about the pivot axis."""
    cm = compiled_small["pendulum"]
    r = Simulator(cm, integrator="rk4", dt=1e-3).run(0.01, environment=Environment.none(), record_every=1e-3)
    w = r.joint_wrench[:, 0]
    np.testing.assert_allclose(w[:, 2], 1.0 * 9.81, rtol=1e-12)
    np.testing.assert_allclose(w[:, [0, 1, 3, 4, 5]], 0.0, atol=1e-12)
    np.testing.assert_allclose(r.energy, r.energy[0], atol=1e-12)


def test_rotor_inertia_joins_the_mass_matrix(compiled_small):
    """A motor's rotor inertia J on the pendulum's pivot: (I + J) θ̈ = −m g l sin θ + i."""
    from hbe_sym.sim import DCMotor

    cm = compiled_small["pendulum"]
    I = cm.mass_matrix(np.zeros(1))[0, 0]
    J = 0.7
    mot = DCMotor("pivot_rx", inductance=1e-3, resistance=2.0, back_emf=0.0, damping=0.0, rotor_inertia=J)
    for integ in ("rk4", "implicit"):
        r = Simulator(cm, integrator=integ, dt=1e-4, motors=[mot]).run(
            0.3, q0=[0.4], environment=Environment.none(), record_every=1e-2, motor_voltage=0.0)
        # the same pendulum with its inertia raised by J, no motor
        heavy = cm.model.replace(body_inertia=cm.model.body_inertia + np.diag([J, J, 0.0]))
        ref = Simulator(cm.with_subject(heavy), integrator="rk4", dt=1e-4).run(
            0.3, q0=[0.4], environment=Environment.none(), record_every=1e-2)
        assert abs(I + J - cm.with_subject(heavy).mass_matrix(np.zeros(1))[0, 0]) < 1e-12
        tol = 1e-9 if integ == "rk4" else 1e-5
        np.testing.assert_allclose(r.q[:, 0], ref.q[:, 0], atol=tol)
        assert np.abs(r.q[:, 0] - r.q[0, 0]).max() > 0.05


def test_time_dependent_noise(slider):
    """B(t) switched on at t = 0.5 s: before it the motion is deterministic, after it is not."""
    table = (np.array([0.0, 0.5, 0.5 + 1e-9, 1.0]), np.array([[0.0], [0.0], [3.0], [3.0]]))
    runs = [Simulator(slider, integrator="heun", dt=1e-3, noise=table).run(
        1.0, q0=[0.0], environment=Environment.none(), record_every=1e-2, seed=s) for s in (1, 2)]
    before = runs[0].t <= 0.5
    np.testing.assert_array_equal(runs[0].v[before], 0.0)
    assert np.abs(runs[0].v[~before] - runs[1].v[~before]).max() > 1e-3
    with pytest.raises(ValueError, match="noise"):
        Simulator(slider, integrator="heun", noise=-1.0).run(0.1, environment=Environment.none())
