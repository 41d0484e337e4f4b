"""The bounded allocation of muscle-driven tracking (templates/sim/boxls.c.j2 and the cerebellum):
the bounded least-squares solver against SciPy's, and the closed loop with muscles too weak for
the demand."""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

from hbe_sym.codegen.build import _compiler, _find_templates

_DRIVER = r"""
#include <math.h>
#include <string.h>
#include <stddef.h>
{src}
int run_boxls(int m, int n, const double* A, const double* b, const double* lo, const double* hi,
              double* x, double* ws, double* work) {{
  return boxls(m, n, A, b, lo, hi, x, ws, work);
}}
"""


@pytest.fixture(scope="module")
def boxls(tmp_path_factory):
    """The compiled simulator's solver, built alone from its template (it is plain C)."""
    cc = _compiler()
    if shutil.which(cc) is None:
        pytest.skip(f"no C compiler ({cc})")
    d = tmp_path_factory.mktemp("boxls")
    src = (_find_templates() / "sim" / "boxls.c.j2").read_text()
    assert "{{" not in src and "{%" not in src  # no template constructs: the C is the template
    (d / "boxls.c").write_text(_DRIVER.format(src=src))
    subprocess.run([cc, "-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC", "-o", str(d / "boxls.so"),
                    str(d / "boxls.c"), "-lm"], check=True, capture_output=True)
    lib = ctypes.CDLL(str(d / "boxls.so"))
    dp = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    lib.run_boxls.argtypes = [ctypes.c_int, ctypes.c_int, dp, dp, dp, dp, dp, dp, dp]
    lib.run_boxls.restype = ctypes.c_int

    def solve(A, b, lo, hi, x0=None, ws=None):
        m, n = A.shape
        x = np.zeros(n) if x0 is None else np.array(x0, float)
        w = np.zeros(n) if ws is None else np.array(ws, float)
        it = lib.run_boxls(m, n, np.asfortranarray(A).ravel(order="F").copy(), np.ascontiguousarray(b, float),
                           np.ascontiguousarray(lo, float), np.ascontiguousarray(hi, float), x, w,
                           np.zeros(m * m + m * n + 2 * m + 4 * n))
        return x, w, it

    return solve


def _kkt(A, b, lo, hi, x):
    """The largest violation of the optimality conditions of min |Ax - b|² over the box:
    the projected gradient's norm, relative to the gradient's scale."""
    g = A.T @ (A @ x - b)
    pg = np.where(x <= lo, np.minimum(g, 0.0), np.where(x >= hi, np.maximum(g, 0.0), g))
    return np.abs(pg).max() / (np.abs(A).max() * (np.abs(A @ x).max() + np.abs(b).max()) + 1e-300)


def test_boxls_matches_scipy_on_random_problems(boxls):
    """Random well-posed problems (1 to 12 variables, tall or square), some bounds active, some
    not: the same minimiser as scipy.optimize.lsq_linear (BVLS, Stark & Parker 1995) to 1e-10,
    and every warm start (any working set, any point) gives it too."""
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(7)
    nact = 0
    for trial in range(300):
        n = int(rng.integers(1, 13))
        m = n + int(rng.integers(0, 4))
        A = rng.normal(size=(m, n)) + 0.3 * np.eye(m, n) * rng.uniform(0, 3)
        b = rng.normal(size=m) * rng.uniform(0.5, 5.0)
        lo = -rng.uniform(0.05, 1.5, n)
        hi = rng.uniform(0.05, 1.5, n)
        ref = lsq_linear(A, b, bounds=(lo, hi), method="bvls", tol=1e-15, lsq_solver="exact").x
        x, ws, it = boxls(A, b, lo, hi)
        assert it >= 0
        assert np.abs(x - ref).max() < 1e-10, (trial, x, ref)
        assert np.all(x >= lo) and np.all(x <= hi)
        # the working set names the active bounds
        np.testing.assert_array_equal(x[ws < 0], lo[ws < 0])
        np.testing.assert_array_equal(x[ws > 0], hi[ws > 0])
        nact += int(np.count_nonzero(ws))
        # a warm start from a random working set and point reaches the same minimiser
        x2, _, it2 = boxls(A, b, lo, hi, x0=rng.normal(size=n), ws=rng.integers(-1, 2, n))
        assert it2 >= 0 and np.abs(x2 - ref).max() < 1e-10
        # ... and from the optimum's own working set it needs no step
        x3, _, it3 = boxls(A, b, lo, hi, x0=x, ws=ws)
        assert it3 <= 1 and np.abs(x3 - ref).max() < 1e-10
    assert nact > 300  # bounds were active, often


def test_boxls_interior_all_active_and_degenerate(boxls):
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(3)
    n = 6
    A = rng.normal(size=(n, n)) + 2 * np.eye(n)
    lo, hi = -np.ones(n), np.ones(n)
    # interior: the unconstrained solution, exactly (no bound active)
    xs = rng.uniform(-0.5, 0.5, n)
    x, ws, _ = boxls(A, A @ xs, lo, hi)
    np.testing.assert_allclose(x, xs, atol=1e-13)
    assert not ws.any()
    # all active: a diagonal problem whose target lies beyond every bound is the target clipped
    D = np.diag(rng.uniform(0.5, 2.0, n))
    t = np.where(rng.random(n) < 0.5, -3.0, 3.0)
    x, ws, _ = boxls(D, D @ t, lo, hi)
    np.testing.assert_array_equal(x, np.clip(t, lo, hi))
    np.testing.assert_array_equal(ws, np.sign(t))
    # a coupled problem with every bound active at the optimum (a vertex), as scipy finds
    b = A @ (5 * np.sign(rng.normal(size=n)))
    ref = lsq_linear(A, b, bounds=(lo, hi), method="bvls", tol=1e-15).x
    x, ws, _ = boxls(A, b, lo, hi)
    np.testing.assert_allclose(x, ref, atol=1e-10)
    # degenerate: the unconstrained optimum sits exactly on a bound (zero multiplier there)
    xs = rng.uniform(-0.5, 0.5, n)
    xs[2] = hi[2]
    x, ws, _ = boxls(A, A @ xs, lo, hi, ws=np.ones(n))
    np.testing.assert_allclose(x, xs, atol=1e-12)
    # fixed variables (lo == hi) stay at their value; the rest is optimal
    lo2, hi2 = lo.copy(), hi.copy()
    lo2[[1, 4]] = hi2[[1, 4]] = [0.25, -0.5]
    b = rng.normal(size=n) * 3
    fixed = lo2 == hi2
    ref = lsq_linear(A[:, ~fixed], b - A[:, fixed] @ lo2[fixed], bounds=(lo2[~fixed], hi2[~fixed]), method="bvls",
                     tol=1e-15).x
    x, ws, _ = boxls(A, b, lo2, hi2)
    np.testing.assert_allclose(x[~fixed], ref, atol=1e-10)
    assert x[1] == 0.25 and x[4] == -0.5
    # a zero right-hand side inside the box: zero; badly scaled columns (1e-4 to 1e4) still solve
    x, _, _ = boxls(A, np.zeros(n), lo, hi)
    assert np.abs(x).max() < 1e-15
    S = np.diag(10.0 ** np.linspace(-4, 4, n))
    As = A @ S
    b = rng.normal(size=n) * 10
    ref = lsq_linear(As, b, bounds=(lo, hi), method="bvls", tol=1e-15).x
    x, _, _ = boxls(As, b, lo, hi)
    assert _kkt(As, b, lo, hi, x) < 1e-12
    np.testing.assert_allclose(x, ref, atol=1e-8)


# -- the closed loop ------------------------------------------------------------------------------

from hbe_sym.control import Reference, Tracking, tracking_efficiency  # noqa: E402
from hbe_sym.sim import Environment, Simulator  # noqa: E402

NONE = Environment.none()
_T = np.linspace(0, 2, 201)
#: a swing of both links of the double pendulum, starting and ending at rest
_REF = Reference(_T, np.column_stack([0.8 * np.sin(3 * _T) ** 3, -0.6 * np.sin(3 * _T) ** 3]))


def _run(cm, F0, **kw):
    tr = Tracking.critically_damped("all", _REF, omega=15.0, muscles=True, **kw)
    return Simulator(cm, integrator="rk4", dt=1e-3, passive={"F0_pos": F0, "F0_neg": F0}).run(
        2.0, environment=NONE, record_every=0.01, tracking=tr)


@pytest.fixture(scope="module")
def capacity(compiled_small):
    """The muscles' strength F0 at which the swing is just feasible: the strong muscles' run is
    exact, so the same motion with muscles k times weaker needs k times the activation and the
    stimulation (both linear in 1/F0 along a fixed motion): F0_cap = F0 max S."""
    cm = compiled_small["double_pendulum"]
    strong = _run(cm, 400.0)
    assert strong.saturated_share() == 0.0
    return cm, strong, 400.0 * strong.stimulation.max()


def test_feasible_demand_is_the_exact_linearisation_bit_for_bit(capacity):
    """While no output saturates the bounded allocation is not solved: the run is today's
    clipping law's, record for record, and its error the closed form's."""
    cm, strong, F0c = capacity
    clip = _run(cm, 400.0, allocation="clip")
    for k in ("q", "v", "stimulation", "activation", "control_torque"):
        np.testing.assert_array_equal(getattr(strong, k), getattr(clip, k))
    assert not strong.saturated.any() and strong.saturated.shape == (len(strong.t), 2)
    assert np.abs(strong.q - _REF(strong.t)).max() < 2e-6
    # just above the capacity still nothing saturates (the capacity is right), just below it does
    assert _run(cm, 1.02 * F0c).saturated_share() == 0.0
    assert _run(cm, 0.9 * F0c).saturated_share() > 0.0


def test_twice_the_capacity_degrades_smoothly(capacity):
    """Demands of 1.25 to 4 times what the muscles can give: every run completes with a bounded
    error that grows smoothly with the demand ratio; at twice the capacity the bounded allocation
    tracks far better than clipping each output on its own (whose others assume its demand met)."""
    cm, _, F0c = capacity
    ratios = np.array([1.25, 1.5, 2.0, 2.5, 3.0, 4.0])
    err, share = [], []
    for k in ratios:
        r = _run(cm, F0c / k)
        err.append(np.abs(r.q - _REF(r.t)).max())
        share.append(r.saturated_share())
        assert r.stimulation.max() <= 1.0 and r.stimulation.min() >= 0.0
        if k == 2.0:
            eff = tracking_efficiency(r, _REF)
            clip = _run(cm, F0c / k, allocation="clip")
            eff_clip = tracking_efficiency(clip, _REF)
            print(f"twice the capacity: efficiency {eff:.1f} % (clipping: {eff_clip:.1f} %), saturated share "
                  f"{share[-1]:.3f}, largest error {err[-1]:.3f} rad")
            assert eff > 85.0 and eff > eff_clip + 15.0
    err, share = np.array(err), np.array(share)
    print("demand ratio", ratios, "largest error (rad)", err.round(4), "saturated share", share.round(3))
    # bounded, growing with the demand, without a jump (no divergence, no cascade)
    assert err.max() < 0.6
    assert np.all(np.diff(err) > 0) and np.all(np.diff(share) >= 0)
    assert np.all(np.diff(err) / np.diff(ratios) < 0.4)


def test_weights_set_the_priority(capacity):
    """A heavy weight on an output's jerk error keeps it nearer its reference than the other, at
    the other's expense; the default (the mass each joint carries) favours the proximal joint."""
    cm, _, F0c = capacity
    e = {}
    for name, w in (("first", {"j1_rx": 1.0, "j2_rx": 0.01}), ("second", {"j1_rx": 0.01, "j2_rx": 1.0}),
                    ("default", None)):
        r = _run(cm, F0c / 2, weights=w)
        e[name] = np.abs(r.q - _REF(r.t)).max(axis=0)
        print(f"weights {name}: largest errors {e[name].round(4)} rad")
    assert e["first"][0] < 0.5 * e["second"][0] and e["second"][1] < 0.5 * e["first"][1]
    m = cm.model
    w = Tracking("all", _REF, muscles=True).allocation_weights(m, np.arange(2))
    np.testing.assert_allclose(w, [1.0, m.body_mass[1] / m.body_mass.sum()])
    assert e["default"][0] < e["second"][0]


def test_allocation_bad_input(compiled_small):
    cm = compiled_small["double_pendulum"]
    sim = Simulator(cm, integrator="rk4", dt=1e-3, passive={"F0_pos": 40.0, "F0_neg": 40.0})
    bad = [(dict(allocation="qp"), "allocation 'qp'"), (dict(weights={"knee_*": 1.0}), "match no tracked"),
           (dict(weights=[1.0]), "one per tracked"), (dict(weights={"j1_rx": 0.0}), "positive and finite")]
    for kw, msg in bad:
        with pytest.raises(ValueError, match=msg):
            sim.run(0.01, environment=NONE, tracking=Tracking.critically_damped("all", _REF, 15.0, muscles=True, **kw))


def test_with_a_force_driven_output(compiled_small):
    """A planar leg whose knee translation is tracked by a generalized force (prescribed in the
    allocation's H, the hybrid dynamics' columns) and its three rotations through weak muscles:
    the run completes with a bounded error, better than clipping, and nothing saturates with
    strong muscles (the runs are then the clipping law's, bit for bit)."""
    cm = compiled_small["planar_leg"]
    t = np.linspace(0, 2, 201)
    s = np.sin(3 * t) ** 3
    ref = Reference(t, np.column_stack([0.5 * s, 0.0 * s, -0.8 * s, 0.4 * s]))
    names = ["hip_ry", "knee_tz", "knee_ry", "ankle_ry"]
    out = {}
    for F0 in (400.0, 15.0):
        for alloc in ("bounded", "clip"):
            tr = Tracking.critically_damped(names, ref, omega=15.0, muscles=True, allocation=alloc)
            r = Simulator(cm, integrator="rk4", dt=1e-3, passive={"F0_pos": F0, "F0_neg": F0}).run(
                2.0, environment=NONE, record_every=0.01, tracking=tr)
            out[F0, alloc] = r
    strong = out[400.0, "bounded"]
    assert strong.saturated_share() == 0.0 and strong.info["tracked_levels"] == [3, 2, 3, 3]
    np.testing.assert_array_equal(strong.q, out[400.0, "clip"].q)
    weak, clip = out[15.0, "bounded"], out[15.0, "clip"]
    rot = [0, 2, 3]
    e_b = np.abs(weak.q[:, rot] - ref(weak.t)[:, rot]).max()
    e_c = np.abs(clip.q[:, rot] - ref(clip.t)[:, rot]).max()
    print(f"planar leg, weak muscles: saturated share {weak.saturated_share():.3f}, largest error {e_b:.4f} rad "
          f"(clipping {e_c:.4f}), solves {weak.info['allocation']}")
    assert weak.saturated_share() > 0.05 and weak.info["allocation"]["solves"] > 0
    assert weak.info["allocation"]["capped"] == 0
    assert e_b < e_c and e_b < 0.5
    # the force-driven output is never saturated and still tracks (its force is unbounded)
    assert not weak.saturated[:, 1].any()
