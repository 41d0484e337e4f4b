"""The cost of the bounded allocation (issue 10 §2) in a muscle-driven tracking step.

The full default body holds its posture (every joint at zero) through the 132 joint rotations'
muscles (relative degree 3, RK4 at 2e-5 s, translations passive, root free, no ground),
starting with every muscle at 5 % activation instead of the activation that holds the posture
(``settle=False``): about 30 % of the outputs' demands (the spine, hips, knees, shoulder
girdle) exceed their muscles from the first step, so the allocation is solved at every
evaluation of the law (its H: one hybrid dynamics per muscle-driven output; its bounded least
squares: 132 variables). Ours: that step with ``allocation="bounded"``; peers, in the same run:
the same step with each output clipped on its own (``"clip"``), and the step of the settled
start (``settle=True``), where nothing saturates and the allocation is skipped. The saturated
shares and the solver's mean iterations per solve are stored beside the ratios; no target.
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
    dt, steps = 2e-5, 40
    sim = Simulator(cm, integrator="rk4", dt=dt)

    def run(alloc, settle=False):
        tr = Tracking.critically_damped("rotations", ref, omega=10.0, muscles=True, allocation=alloc, settle=settle)
        return sim.run(steps * dt, q0=np.zeros(m.nq), record_every=steps * dt / 4, environment=Environment.none(),
                       tracking=tr, activation0=0.05)

    benchmark.pedantic(lambda: run("bounded"), rounds=3, iterations=1)
    r = run("bounded")
    assert r.saturated_share() > 0.1 and r.info["allocation"]["capped"] == 0
    if benchmark.disabled:
        return
    best = lambda alloc, settle=False: min(run(alloc, settle).info["wall_time"] for _ in range(3)) / steps  # noqa: E731
    times = {"ours": best("bounded"), "step_clip": best("clip"), "step_unsaturated": best("bounded", True)}
    al = r.info["allocation"]
    benchmark.extra_info["saturated_share"] = round(r.saturated_share(), 4)
    benchmark.extra_info["saturated_share_clip"] = round(run("clip").saturated_share(), 4)
    benchmark.extra_info["iterations_per_solve"] = round(al["iterations"] / max(al["solves"], 1), 2)
    check_targets(benchmark, times, {"step_clip": None, "step_unsaturated": None})
