"""The cost of the bounded allocation (issue 10 §2) in a muscle-driven tracking step.

The full default body tracks its 132 joint rotations through their muscles (relative degree 3,
RK4 at 2e-5 s, translations passive, root free, no ground) from a start with both elbows and
glenohumeral joints 0.4 rad off the reference: the demand exceeds the arms' muscles from the first
step, so the allocation is solved at every evaluation of the law (its H: one hybrid dynamics
per muscle-driven output; its bounded least squares: 132 variables). Ours: the step with
``allocation="bounded"``; peer: the same step with each output clipped on its own
(``"clip"``), in the same run, and the same run with no output saturated (the allocation then
skipped). The saturated share of each run is stored beside the ratios; no target (the ratio is
reported).
"""

from __future__ import annotations

import numpy as np
import pytest

from hbe_sym.sim import Environment, Simulator

from .conftest import check_targets


@pytest.mark.benchmark(group="control_stack")
def test_bounded_allocation_cost(benchmark, full_body):
    from hbe_sym.control import Reference, Tracking

    cm, m = full_body, full_body.model
    idx = Tracking("rotations", None).indices(m)
    t = np.linspace(0, 1, 11)
    ref = Reference(t, np.zeros((len(t), len(idx))))
    q0 = np.zeros(m.nq)
    for side in ("l", "r"):
        for c in (f"elbow_{side}_ry", f"glenohumeral_{side}_ry"):
            q0[m.coordinate_id(c)] = 0.4
    dt, steps = 2e-5, 40
    sim = Simulator(cm, integrator="rk4", dt=dt)

    def run(alloc, start):
        tr = Tracking.critically_damped("rotations", ref, omega=10.0, muscles=True, allocation=alloc, settle=False)
        return sim.run(steps * dt, q0=start, record_every=steps * dt / 4, environment=Environment.none(),
                       tracking=tr, activation0=0.05)

    benchmark.pedantic(lambda: run("bounded", q0), rounds=3, iterations=1)
    r = run("bounded", q0)
    assert r.saturated_share() > 0.0
    if benchmark.disabled:
        return
    best = lambda alloc, start: min(run(alloc, start).info["wall_time"] for _ in range(3)) / steps  # noqa: E731
    times = {"ours": best("bounded", q0), "step_clip": best("clip", q0),
             "step_unsaturated": best("bounded", np.zeros(m.nq))}
    benchmark.extra_info["saturated_share"] = round(r.saturated_share(), 4)
    benchmark.extra_info["saturated_share_clip"] = round(run("clip", q0).saturated_share(), 4)
    check_targets(benchmark, times, {"step_clip": None, "step_unsaturated": None})
