"""The impact scenarios' time budget (issue 9): each of the ejection and the frontal crash runs
0.3 s of simulated impact on the full default body (settled in the seat, muscles at tone,
reflexes on, the implicit step at its default dt, jolt and body kinematics recorded) in at most
10 s on one core. The budget is absolute (there is no peer that runs this occupant), so the
figure is the process's CPU time for the whole scenario call, settle and criteria included,
which the machine's other load disturbs less than wall time; the wall time is stored beside it.
"""

from __future__ import annotations

import time

import pytest

from hbe_sym.scenarios import SCENARIOS

#: seconds of one core for 0.3 s of simulated impact
BUDGET_S = 10.0
#: the impact scenarios (the movements on the ground have no impact budget)
IMPACT = ("ejection", "frontal-crash")


def test_the_impact_scenarios_are_registered():
    assert set(IMPACT) <= set(SCENARIOS)


@pytest.mark.benchmark(group="scenarios")
@pytest.mark.parametrize("name", IMPACT)
def test_scenario_time_budget(benchmark, full_body, name):
    fn, _ = SCENARIOS[name]
    if benchmark.disabled:
        # the default run: the call works (a few milliseconds of impact)
        sr = benchmark(fn, full_body, run_time=0.005)
        assert sr.report["checks"]["energy_balance"]["passed"]
        return
    cpu, wall = [], []

    def once():
        c0, w0 = time.process_time(), time.perf_counter()
        sr = fn(full_body, run_time=0.3)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
        return sr

    sr = benchmark.pedantic(once, rounds=2, iterations=1)
    simulated = float(sr.result.t[-1] - sr.result.t[0])
    benchmark.extra_info.update(simulated_s=round(simulated, 4), cpu_s=round(min(cpu), 2), wall_s=round(min(wall), 2),
                                steps=sr.result.info.get("steps"), budget_s=BUDGET_S)
    print("\n", name, benchmark.extra_info)
    assert simulated >= 0.3
    assert min(cpu) <= BUDGET_S, f"{name}: {min(cpu):.1f} s of CPU for 0.3 s of impact (budget {BUDGET_S} s)"
