"""The simulation step of the full default body against MuJoCo's mj_step, in the same process.

Ours: all 270 muscles (active), passive joint physics, 8 foot contacts on a compliant ground,
the linearly implicit ROS2 step (2 stages) at dt = 5e-4 s; MuJoCo: ``mj_step`` on the model's
own MJCF export (no contacts, no muscles), timed with MuJoCo's default Euler, its implicitfast
and RK4 integrators. Target (issue 3): at most 0.25× MuJoCo's step.
The real-time factor (1 s of standing, muscles active) is stored in ``extra_info``.
"""

from __future__ import annotations

import numpy as np
import pytest

from hbe_sym.sim import Environment, Simulator

from .conftest import best_time

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def mj(full_body, tmp_path_factory):
    path = tmp_path_factory.mktemp("mjcf") / "body.xml"
    full_body.to_mjcf(path)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    return m, d


def _per_step(sim, steps, dt, **kw):
    res = sim.run(steps * dt, stimulation=0.1, record_every=steps * dt, **kw)
    return res.info["wall_time"] / res.info["steps"], res


@pytest.mark.benchmark(group="sim_step")
@pytest.mark.parametrize("integrator,dt", [("implicit", 5e-4), ("rk4", 2e-5)])
def test_sim_step(benchmark, full_body, mj, integrator, dt):
    sim = Simulator(full_body, integrator=integrator, dt=dt)
    steps = 100
    benchmark.pedantic(lambda: sim.run(steps * dt, stimulation=0.1, record_every=steps * dt), rounds=3, iterations=1)
    if benchmark.disabled:
        return
    ours = min(_per_step(sim, steps, dt)[0] for _ in range(5))
    m, d = mj
    peers = {}
    # MuJoCo's default integrator (semi-implicit Euler), its implicitfast, and the RK4 the export sets
    for name, integ in (("euler", mujoco.mjtIntegrator.mjINT_EULER),
                        ("implicitfast", mujoco.mjtIntegrator.mjINT_IMPLICITFAST),
                        ("rk4", mujoco.mjtIntegrator.mjINT_RK4)):
        m.opt.integrator = integ
        mujoco.mj_resetData(m, d)
        peers[name] = best_time(lambda: mujoco.mj_step(m, d), number=50, repeat=5)
    benchmark.extra_info.update(hbe_step_us=round(ours * 1e6, 2), dt=dt)
    for name, t in peers.items():
        benchmark.extra_info[f"mujoco_{name}_step_us"] = round(t * 1e6, 2)
        benchmark.extra_info[f"ratio_vs_mujoco_{name}"] = round(ours / t, 3)
    print("\n", benchmark.extra_info)


@pytest.mark.benchmark(group="real_time_factor")
def test_real_time_factor(benchmark, full_body):
    """1 s of the full body standing on the ground, muscles active, one core."""
    sim = Simulator(full_body, integrator="implicit", dt=5e-4)
    res = benchmark.pedantic(lambda: sim.run(1.0, stimulation=0.1, record_every=1e-2), rounds=1, iterations=1)
    assert res.t[-1] == pytest.approx(1.0)
    benchmark.extra_info.update(wall_s_per_simulated_s=round(res.info["wall_time"], 4), steps=res.info["steps"])
    print("\n", benchmark.extra_info)


@pytest.mark.benchmark(group="control_stack")
def test_control_stack_cost(benchmark, full_body):
    """Per simulation step: the full control stack (contact-consistent tracking of every joint,
    spinal reflexes on all 270 muscles, fuzzy control of both knees) beside one forward-dynamics
    evaluation and the uncontrolled step."""
    from hbe_sym.control import FuzzyController, Reference, SpinalReflexes, Tracking

    from .conftest import best_time

    cm, m = full_body, full_body.model
    t = np.linspace(0, 1, 11)
    tr = Tracking.critically_damped("joints", Reference(t, np.zeros((len(t), m.nq - 6))), omega=30.0)
    fz = FuzzyController(["knee_l_ry", "knee_r_ry"], q_range=(-0.5, 1.5), v_range=(-5, 5), u_range=(-20, 20))
    dt = 2e-5  # small enough for the uncontrolled body's stiff joints with rk4
    sim = Simulator(cm, integrator="rk4", dt=dt)
    steps = 100
    run = lambda **kw: sim.run(steps * dt, record_every=steps * dt, stimulation=0.05, **kw)  # noqa: E731
    benchmark.pedantic(lambda: run(tracking=tr, reflexes=SpinalReflexes(), fuzzy=fz), rounds=3, iterations=1)
    if benchmark.disabled:
        return
    ctrl = min(run(tracking=tr, reflexes=SpinalReflexes(), fuzzy=fz).info["wall_time"] for _ in range(3)) / steps
    plain = min(run().info["wall_time"] for _ in range(3)) / steps
    q = np.zeros(m.nq)
    fd = best_time(lambda: cm.forward_dynamics(q, q, q))
    benchmark.extra_info.update(step_with_control_us=round(ctrl * 1e6, 1), step_plain_us=round(plain * 1e6, 1),
                                control_per_step_us=round((ctrl - plain) * 1e6, 1), forward_dynamics_us=round(fd * 1e6, 2))
    print("\n", benchmark.extra_info)


def test_muscle_tracking_cost(benchmark, full_body):
    """Per simulation step: tracking all 132 joint rotations through their muscles (relative
    degree 3: the hybrid dynamics and its forward-mode derivative per right-hand side) with
    the translations passive, beside the torque-driven (relative degree 2) law on the same
    outputs, one forward-dynamics evaluation, and the compiled hybrid dynamics and derivative."""
    from hbe_sym.control import Reference, Tracking

    from .conftest import best_time

    cm, m = full_body, full_body.model
    idx = Tracking("rotations", None).indices(m)
    t = np.linspace(0, 1, 11)
    ref = Reference(t, np.zeros((len(t), len(idx))))
    tr3 = Tracking.critically_damped("rotations", ref, omega=10.0, muscles=True)
    tr2 = Tracking.critically_damped("rotations", ref, omega=10.0)
    dt = 2e-5
    sim = Simulator(cm, integrator="rk4", dt=dt)
    steps = 50
    run = lambda **kw: sim.run(steps * dt, record_every=steps * dt, environment=Environment.none(), **kw)  # noqa: E731
    benchmark.pedantic(lambda: run(tracking=tr3), rounds=3, iterations=1)
    if benchmark.disabled:
        return
    r3 = min(run(tracking=tr3).info["wall_time"] for _ in range(3)) / steps
    r2 = min(run(tracking=tr2).info["wall_time"] for _ in range(3)) / steps
    plain = min(run().info["wall_time"] for _ in range(3)) / steps
    q = np.zeros(m.nq)
    free = np.array([1.0 if (n[-2] == "t" or i < 6) else 0.0 for i, n in enumerate(m.coordinate_names)])
    fd = best_time(lambda: cm.forward_dynamics(q, q, q))
    hd = best_time(lambda: cm.hybrid_dynamics(q, q, q, q, free))
    hd_dot = best_time(lambda: cm.hybrid_dynamics_derivative(q, q, q, q, free, q, q, q, q))
    benchmark.extra_info.update(step_muscle_tracking_us=round(r3 * 1e6, 1), step_torque_tracking_us=round(r2 * 1e6, 1),
                                step_plain_us=round(plain * 1e6, 1), forward_dynamics_us=round(fd * 1e6, 2),
                                hybrid_dynamics_us=round(hd * 1e6, 1), hybrid_dynamics_derivative_us=round(hd_dot * 1e6, 1))
    print("\n", benchmark.extra_info)
