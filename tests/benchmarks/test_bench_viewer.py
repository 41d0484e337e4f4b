"""Writing the viewer page (hbe_sym.viewer.write_view, docs/viewer.md) for 10 s of recorded motion
at 100 Hz (1001 records) of the default 45-body subject standing on its foot points, every one
of them carrying a force. Target (issue 12): under 2 s; the figure is reported in
``extra_info`` (``write_s``), not asserted (no timed assertions)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hbe_sym.api import load_model
from hbe_sym.sim import Environment, Result


def _ten_seconds(m):
    # a swaying, squatting body: every rotation moves, the feet carry the weight
    T = 1001
    t = np.linspace(0.0, 10.0, T)
    rot = [i for i, n in enumerate(m.coordinate_names) if "_r" in n[-3:]]
    q = np.zeros((T, m.nq))
    q[:, rot] = 0.1 * np.sin(2 * np.pi * 0.5 * t[:, None] + np.arange(len(rot))[None, :])
    env = Environment.standing()
    pts = env.resolve_points(m)
    npt = len(pts)
    F = np.zeros((T, npt, 3))
    F[:, :, 2] = m.total_mass * 9.81 / npt * (1 + 0.2 * np.sin(t))[:, None]
    z = np.zeros(T)
    return Result(t=t, q=q, v=np.zeros_like(q), activation=np.zeros((T, 0)), joint_wrench=np.zeros((T, m.nbody, 6)),
                  contact_force=F, energy=z, work=z, motor_current=np.zeros((T, 0)),
                  coordinate_names=m.coordinate_names, joint_names=m.joint_names, point_names=tuple(pts),
                  info={"environment": env.describe(m)})


@pytest.mark.benchmark(group="viewer")
def test_write_view_ten_seconds_at_100_hz(benchmark, tmp_path):
    from hbe_sym.viewer import write_view

    m = load_model()
    res = _ten_seconds(m)
    out = tmp_path / "view.html"
    benchmark.pedantic(lambda: write_view(res, m, out), rounds=3, iterations=1)
    if benchmark.disabled:
        assert out.stat().st_size > 1e6
        return
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        write_view(res, m, out)
        best = min(best, time.perf_counter() - t0)
    benchmark.extra_info.update(write_s=round(best, 3), target_s=2.0, records=len(res),
                                page_MB=round(out.stat().st_size / 1e6, 2))
    print("\n", benchmark.extra_info)
