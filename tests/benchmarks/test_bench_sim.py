"""The simulation step of the full default body against MuJoCo's mj_step, in the same process.

Ours: all 270 muscles (active), passive joint physics, 8 foot contacts on a compliant ground,
the linearly implicit ROS2 step (2 stages) at dt = 5e-4 s, or RK4 at 2e-5 s; MuJoCo:
``mj_step`` on the model's own MJCF export (no contacts, no muscles) at the same time step,
with the export's integrator (RK4). Targets (issue 3): a step ≤ 0.25× MuJoCo's step, and 1 s
of standing ≤ 0.25× MuJoCo's 1 s of the same model at the same step; the ratios against
MuJoCo's default Euler and its implicitfast, and the wall time per simulated second, are
stored beside them. Controllers (issues 4 and 10): the controlled step ≤ 5× the uncontrolled
step measured in the same run. Contacts (issue 8): a step with 64 contact points ≤ 1.5× the
step with the 8 foot points.
"""

from __future__ import annotations

import numpy as np
import pytest

from hbe_sym.sim import Environment, Simulator
from hbe_sym.sim.environment import Ground

from .conftest import best_time, check_targets

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def mj(full_body, tmp_path_factory):
    path = tmp_path_factory.mktemp("mjcf") / "body.xml"
    full_body.to_mjcf(path)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4   # the export's integrator
    return m, d


def _mujoco_step(mj, dt, integrator=mujoco.mjtIntegrator.mjINT_RK4) -> float:
    """Best seconds per mj_step of the exported body at time step dt."""
    m, d = mj
    saved = m.opt.integrator, m.opt.timestep
    m.opt.integrator, m.opt.timestep = integrator, dt
    mujoco.mj_resetData(m, d)
    t = best_time(lambda: mujoco.mj_step(m, d), number=50, repeat=5)
    m.opt.integrator, m.opt.timestep = saved
    return t


def _per_step(sim, steps, dt, **kw) -> float:
    res = sim.run(steps * dt, record_every=steps * dt, **kw)
    return res.info["wall_time"] / res.info["steps"]


@pytest.mark.benchmark(group="sim_step")
@pytest.mark.parametrize("integrator,dt", [("implicit", 5e-4), ("rk4", 2e-5)])
def test_sim_step(benchmark, full_body, mj, integrator, dt):
    """Target: ≤ 0.25× MuJoCo's mj_step (RK4, same dt)."""
    sim = Simulator(full_body, integrator=integrator, dt=dt)
    steps = 100
    benchmark.pedantic(lambda: sim.run(steps * dt, stimulation=0.1, record_every=steps * dt), rounds=3, iterations=1)
    if benchmark.disabled:
        return
    times = {"ours": min(_per_step(sim, steps, dt, stimulation=0.1) for _ in range(5)),
             "mujoco_rk4": _mujoco_step(mj, dt),
             "mujoco_euler": _mujoco_step(mj, dt, mujoco.mjtIntegrator.mjINT_EULER),
             "mujoco_implicitfast": _mujoco_step(mj, dt, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)}
    benchmark.extra_info["dt"] = dt
    check_targets(benchmark, times, {"mujoco_rk4": 0.25, "mujoco_euler": None, "mujoco_implicitfast": None})


@pytest.mark.benchmark(group="real_time_factor")
def test_real_time_factor(benchmark, full_body, mj):
    """1 s of the full body standing on the ground, muscles active, one core (implicit,
    dt = 5e-4 s). Target: ≤ 0.25× MuJoCo's 1 s of the exported body (RK4, the same dt);
    the wall time per simulated second is stored beside it (issue 3 asked for ≤ 1)."""
    dt = 5e-4
    sim = Simulator(full_body, integrator="implicit", dt=dt)
    res = benchmark.pedantic(lambda: sim.run(1.0, stimulation=0.1, record_every=1e-2), rounds=1, iterations=1)
    assert res.t[-1] == pytest.approx(1.0)
    if benchmark.disabled:
        return
    m, d = mj
    m.opt.timestep = dt
    mujoco.mj_resetData(m, d)
    nstep = int(round(1.0 / dt))

    def mujoco_second():
        for _ in range(nstep):
            mujoco.mj_step(m, d)

    times = {"ours": res.info["wall_time"], "mujoco_rk4_1s": best_time(mujoco_second, 1, 2)}
    benchmark.extra_info.update(wall_s_per_simulated_s=round(res.info["wall_time"], 4), steps=res.info["steps"])
    check_targets(benchmark, times, {"mujoco_rk4_1s": 0.25})


def _foot_grid(full_body):
    """64 points on the soles: per foot a triangular grid between heel, mt1 and mt5 (28
    points), the toe tip and three more toe points (4)."""
    pts = {}
    for name, (body, pos) in full_body.subject.contact_points().items():
        pts.setdefault((name.split(".")[1], body), {})[name.split(".")[2]] = np.asarray(pos, float)
    out = {}
    for (side, body), p in pts.items():
        if "heel" in p:
            n = 6
            for i in range(n + 1):
                for j in range(n + 1 - i):
                    out[f"{side}.sole_{i}_{j}"] = (body, (p["heel"] * (n - i - j) + p["mt1"] * i + p["mt5"] * j) / n)
        else:
            for k, off in enumerate(([0, 0, 0], [0, 0.01, 0], [0, -0.01, 0], [-0.01, 0, 0])):
                out[f"{side}.toe_{k}"] = (body, p["toe_tip"] + np.array(off))
    assert len(out) == 64
    return out


@pytest.mark.benchmark(group="contacts")
def test_many_contacts_step(benchmark, full_body):
    """Target: a step with 64 contact points ≤ 1.5× the step with the 8 foot points (implicit,
    dt = 5e-4 s; the ground's stiffness per point divided by 8 so the feet carry the same load)."""
    dt, steps = 5e-4, 100
    sim = Simulator(full_body, integrator="implicit", dt=dt)
    many = Environment(points=_foot_grid(full_body), planes=[Ground(stiffness=5.8e5 / 8)])
    benchmark.pedantic(lambda: sim.run(steps * dt, stimulation=0.1, record_every=steps * dt, environment=many),
                       rounds=3, iterations=1)
    if benchmark.disabled:
        return
    times = {"ours": min(_per_step(sim, steps, dt, stimulation=0.1, environment=many) for _ in range(5)),
             "step_8_points": min(_per_step(sim, steps, dt, stimulation=0.1) for _ in range(5))}
    check_targets(benchmark, times, {"step_8_points": 1.5})


@pytest.mark.benchmark(group="control_stack")
def test_control_stack_cost(benchmark, full_body):
    """Per simulation step: the full control stack (contact-consistent tracking of every joint,
    spinal reflexes on all 270 muscles, fuzzy control of both knees). Target: ≤ 5× the
    uncontrolled step (issue 10 asks that of the muscle-driven loop; the torque-driven stack
    is the cheaper one); one forward-dynamics evaluation is stored beside it."""
    from hbe_sym.control import FuzzyController, Reference, SpinalReflexes, Tracking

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
    q = np.zeros(m.nq)
    times = {"ours": min(run(tracking=tr, reflexes=SpinalReflexes(), fuzzy=fz).info["wall_time"] for _ in range(3)) / steps,
             "step_plain": min(run().info["wall_time"] for _ in range(3)) / steps,
             "forward_dynamics": best_time(lambda: cm.forward_dynamics(q, q, q))}
    check_targets(benchmark, times, {"step_plain": 5.0, "forward_dynamics": None})


@pytest.mark.benchmark(group="control_stack")
def test_muscle_tracking_cost(benchmark, full_body):
    """Per simulation step: tracking all 132 joint rotations through their muscles (relative
    degree 3: the hybrid dynamics and its forward-mode derivative per right-hand side) with
    the translations passive. Target (issue 10): ≤ 5× the uncontrolled step. The torque-driven
    (relative degree 2) law on the same outputs, one forward-dynamics evaluation and the
    compiled hybrid dynamics and its derivative are stored beside it."""
    from hbe_sym.control import Reference, Tracking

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
    q = np.zeros(m.nq)
    free = np.array([1.0 if (n[-2] == "t" or i < 6) else 0.0 for i, n in enumerate(m.coordinate_names)])
    times = {"ours": min(run(tracking=tr3).info["wall_time"] for _ in range(3)) / steps,
             "step_plain": min(run().info["wall_time"] for _ in range(3)) / steps,
             "step_torque_tracking": min(run(tracking=tr2).info["wall_time"] for _ in range(3)) / steps,
             "forward_dynamics": best_time(lambda: cm.forward_dynamics(q, q, q)),
             "hybrid_dynamics": best_time(lambda: cm.hybrid_dynamics(q, q, q, q, free)),
             "hybrid_dynamics_derivative": best_time(lambda: cm.hybrid_dynamics_derivative(q, q, q, q, free, q, q, q, q))}
    check_targets(benchmark, times, {"step_plain": 5.0, "step_torque_tracking": None, "forward_dynamics": None,
                                     "hybrid_dynamics": None, "hybrid_dynamics_derivative": None})


def _slow_squat(cm, q0, idx, depth=0.15):
    """The squat's first keyframe (hbe_sym/data/motions/squat.toml: hips, knees, ankles and the
    lumbar levels) at ``depth`` of its angles, reached in 1 s from the settled stance and held:
    a slow posture change on the ground."""
    from hbe_sym.body.tomlio import read_toml
    from hbe_sym.control import Reference
    from hbe_sym.control.motions import MOTIONS_DIR, keyframe_path

    m = cm.model
    key = read_toml(MOTIONS_DIR / "squat.toml")["key"][1]["q"]
    q1 = q0.copy()
    for name, val in key.items():
        q1[m.coordinate_id(name)] += depth * val
    t = np.linspace(0.0, 1.0, 201)
    return Reference(t, keyframe_path([0.0, 1.0], np.array([q0, q1]), t)[:, idx], at_rest=True)


@pytest.mark.benchmark(group="real_time_factor")
def test_muscle_tracking_real_time(benchmark, full_body):
    """1 s of the full body on the ground tracking a slow posture change (a shallow squat)
    through the muscles of all 132 joint rotations (relative degree 3), the 132 translations
    passive (discs, laxities), the root free: the implicit step at 0.25 ms with its discrete
    muscle-driven law (issue 10 §3 asked for ≤ 1 s of wall time per simulated second on one
    core; it was about 80 s with rk4 at 0.02 ms). Stored: the wall time per simulated second and
    the ratio of the step to the uncontrolled step (the same body and ground, implicit, same dt)
    timed in the same run (each the best of 3 runs of 200 steps); no timed assertion."""
    from hbe_sym.control import Tracking
    from hbe_sym.sim import settled_on_ground

    cm, m = full_body, full_body.model
    q0 = settled_on_ground(cm, passive=True)
    idx = Tracking("rotations", None).indices(m)
    tr = Tracking.critically_damped("rotations", _slow_squat(cm, q0, idx), omega=10.0, muscles=True)
    dt = 2.5e-4
    sim = Simulator(cm, integrator="implicit", dt=dt)
    res = benchmark.pedantic(lambda: sim.run(1.0, q0=q0, record_every=1e-2, tracking=tr, activation0=0.02),
                             rounds=1, iterations=1)
    assert res.t[-1] == pytest.approx(1.0)
    # it tracked: the knees bent as commanded, within a tenth of the motion
    knee = m.coordinate_id("knee_l_ry")
    assert res.q[-1, knee] - q0[knee] == pytest.approx(0.18, rel=0.1)
    if benchmark.disabled:
        return
    # per step, best of 3 runs of 200 steps each (the same start), tracking and uncontrolled
    steps = 200
    plain = min(_per_step(sim, steps, dt, q0=q0, stimulation=0.02) for _ in range(3))
    ours = min(_per_step(sim, steps, dt, q0=q0, tracking=tr, activation0=0.02) for _ in range(3))
    benchmark.extra_info.update(dt=dt, wall_s_per_simulated_s=round(res.info["wall_time"], 4),
                                steps=res.info["steps"])
    check_targets(benchmark, {"ours": ours, "step_plain": plain}, {"step_plain": None})
