"""The progress callback's cost (issue 12, "Speed"): target < 1 % of a run.

The same simulation (the full default body released standing on the ground, ROS2 at dt = 5e-4 s, 4 s
simulated, all muscles active) runs with and without a progress callback, interleaved in this
process; the callback is what ``hbe run`` shows: a tqdm bar (here into a string buffer, since
the benchmark has no terminal). The compiled loop calls its hook every 32 steps whether or not
a callback is given (for Ctrl-C and streaming); the hook calls the callback at most every
0.2 s of wall time, so the callback's cost is bounded by its rate, not by the step count.
``extra_info`` holds the best wall times, their ratio (with / without), the calls, and the
callback's own CPU time as a share of the run's (the overhead net of timing noise: on a shared
machine the wall-time ratio moves by a few per cent from run to run either way).
Reported, not asserted (no timed assertions).
"""

from __future__ import annotations

import io
import time

import numpy as np
import pytest

from hbe_sym.sim import Environment, Simulator

DURATION = 4.0
TARGET = 0.01


def _bar_callback(duration: float):
    """A tqdm bar's reporter, as :func:`hbe_sym.sim.simulator._progress` builds it, into a
    buffer; it counts its calls and the time spent in it."""
    from tqdm import tqdm

    bar = tqdm(total=duration, file=io.StringIO(), mininterval=0.0,
               bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s simulated [{elapsed}<{remaining}]")
    stats = {"calls": 0, "cpu": 0.0}

    def report(t, steps, wall):
        # CPU time of this thread: a share the other loads of the machine do not inflate
        t0 = time.thread_time()
        if t is None:
            bar.close()
        else:
            bar.update(t - bar.n)
        stats["calls"] += 1
        stats["cpu"] += time.thread_time() - t0
        return False

    return report, stats


@pytest.mark.benchmark(group="progress")
def test_progress_callback_cost(benchmark, full_body):
    """Target: a run with the progress callback ≤ 1.01× the same run without (reported)."""
    sim = Simulator(full_body, integrator="implicit", dt=5e-4)
    # (every contact sphere against the ground: the unheld body tips over and lies down; on its
    # foot points alone it would fall through the floor)
    kw = dict(environment=Environment.lying(), q0=full_body.standing_pose(), stimulation=0.05, record_every=0.01)

    def run(progress):
        t0, c0 = time.perf_counter(), time.thread_time()
        res = sim.run(DURATION, progress=progress, **kw)
        run.cpu = time.thread_time() - c0
        return time.perf_counter() - t0, res

    # the callback does not change the run
    cb, stats = _bar_callback(DURATION)
    _, plain = run(None)
    _, shown = run(cb)
    np.testing.assert_array_equal(shown.q, plain.q)
    assert stats["calls"] >= 2                   # the first hook call reports, and the close
    benchmark.pedantic(lambda: run(_bar_callback(DURATION)[0]), rounds=1, iterations=1)
    if benchmark.disabled:
        return
    # interleaved: without, with, without, with ... (the machine's drift hits both alike)
    without, with_cb, share = [], [], []
    for _ in range(5):
        without.append(run(None)[0])
        cb, stats = _bar_callback(DURATION)
        w, _ = run(cb)
        with_cb.append(w)
        share.append(stats["cpu"] / run.cpu)
    ratio = min(with_cb) / min(without)
    benchmark.extra_info.update({
        "without_s": round(min(without), 5), "with_s": round(min(with_cb), 5),
        "ratio_with_vs_without": round(ratio, 4), "median_ratio": round(float(np.median(np.divide(with_cb, without))), 4),
        "callback_calls_per_run": stats["calls"], "callback_cpu_share_median": float(f"{np.median(share):.3g}"),
        "callback_cpu_share_max": float(f"{max(share):.3g}"),
        "target_overhead": TARGET})
    print("\n" + ", ".join(f"{k}={v}" for k, v in benchmark.extra_info.items()))
