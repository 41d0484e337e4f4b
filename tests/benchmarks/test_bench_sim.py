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

from hbe_sym.sim import Simulator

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
