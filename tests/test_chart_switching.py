"""Switching charts inside the compiled run (docs/charts.md, "Switching inside a run").

The glenohumeral joints and the free root have two charts; the compiled simulator moves a joint
to its other chart between steps when the active chart's middle angle passes 60°, converting its
angles and rates exactly, and evaluates the per-coordinate laws (passive, range of motion,
muscles, prescribed forces) in the first chart's coordinates, so a switch changes no force.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

import hbe_sym
from hbe_sym.body import charts
from hbe_sym.sim import Environment, Simulator

G = 9.80665


@pytest.fixture(scope="module")
def subject_model():
    sub = pytest.importorskip("hbe_sym.body.subject")
    return sub.Subject().model()


@pytest.fixture(scope="module")
def arm(subject_model, small_cache):
    """The free left arm of the default subject: glenohumeral (two charts) and elbow."""
    m = subject_model.chained(["glenohumeral_l", "elbow_l"], free=[("rx", "ry", "rz"), ("ry",)])
    return hbe_sym.build(m, cache=small_cache)


def _chart_row(seq):
    p, e = charts._perm(seq)
    return np.array([*p, e], float)


def test_c_conversion_matches_python(arm):
    """The simulator's C conversion (templates/sim/charts.c.j2) equals body/charts.py's for every
    pair of sequences, with and without the whole-turn continuation."""
    _, dll = arm.library.raw["sim"]
    prefix = arm.library.manifest["functions"]["sim"]["symbol"][: -len("_sim")]
    fn = getattr(dll, prefix + "_chart_convert")
    dp = ctypes.POINTER(ctypes.c_double)
    fn.argtypes = [dp] * 7
    ptr = lambda a: a.ctypes.data_as(dp)  # noqa: E731
    rng = np.random.default_rng(3)
    worst = 0.0
    for a in charts.SEQUENCES:
        for b in charts.SEQUENCES:
            for _ in range(20):
                ang = rng.uniform(-1.4, 1.4, 3)
                rate = rng.normal(size=3)
                near = ang + rng.uniform(-9, 9, 3)
                for nr in (None, near):
                    want_a, want_r = charts.convert_chart(ang, rate, a, b, near=nr)
                    got_a, got_r = np.zeros(3), np.zeros(3)
                    fn(ptr(_chart_row(a)), ptr(_chart_row(b)), ptr(ang), ptr(rate),
                       ptr(nr) if nr is not None else None, ptr(got_a), ptr(got_r))
                    worst = max(worst, np.abs(got_a - want_a).max(), np.abs(got_r - want_r).max())
    assert worst < 1e-11


def _raise_and_lower(t):
    # generalized forces on the first chart's coordinates: flexion (-ry) raises the arm forward
    # overhead, +rz turns it externally; released at 0.8 s the arm falls back and untwists.
    # (1.6 N m of twist reaches 84 deg: the end-of-range law at the 90 deg external-rotation
    # limit lies on the first chart's singularity, where the laws evaluated in that chart are
    # singular too, docs/charts.md; 2 N m went there and diverged)
    return np.array([0.0, -14.0, 1.6, 0.0]) * (t < 0.8)


@pytest.fixture(scope="module")
def arm_runs(arm):
    sim = Simulator(arm, integrator="rk4", dt=2e-4)
    q0 = np.zeros(arm.nq)
    on = sim.run(2.0, q0=q0, tau=_raise_and_lower, record_every=1e-3)
    off = sim.run(2.0, q0=q0, tau=_raise_and_lower, record_every=1e-3, switch_charts=False)
    return on, off


def test_arm_raised_overhead_switches_and_back(arm, arm_runs):
    """The arm is raised forward overhead with an external rotation and lowered again: the
    glenohumeral joint moves to its second chart on the way up and back to its first on the way
    down; each switch moves no body (< 1e-9 m, checked inside the run), the world motion is the
    run without switching's (the laws act on the first chart's coordinates: the switch changes
    no force), the energy balance closes as well as without switching, q in the first chart is
    continuous, and the active chart stays well conditioned where the first chart is not."""
    on, off = arm_runs
    m = arm.model
    ch = on.charts[:, 0]
    up = np.flatnonzero(np.diff(ch) > 0)
    down = np.flatnonzero(np.diff(ch) < 0)
    assert len(up) >= 1 and len(down) >= 1 and up[0] < down[-1], (up, down)
    assert ch[0] == 0 and ch[-1] == 0
    assert on.info["chart_switches"] == len(up) + len(down)
    assert off.info["chart_switches"] == 0 and not off.charts.any()
    assert on.info["chart_switch_jump"] < 1e-9 and on.info["chart_switch_jump_rate"] < 1e-9
    # overhead: the elbow (the forearm's origin) well above the shoulder
    shoulder = arm.forward_kinematics(np.zeros(m.nq))[0][2, 3]
    elbow_z = [arm.forward_kinematics(q)[1][2, 3] for q in on.q_in_chart(0)[::20]]
    assert max(elbow_z) - shoulder > 0.2
    # the same world motion as the single-chart run (measured 6e-9 m over 2 s of RK4)
    assert np.abs(on.body_com - off.body_com).max() < 1e-7
    bal_on = np.abs(on.energy - on.energy[0] - on.work).max()
    bal_off = np.abs(off.energy - off.energy[0] - off.work).max()
    assert bal_on < 2.0 * bal_off + 1e-9 and bal_on < 1e-6 * on.energy[0]
    # q in one chart: continuous, while the recorded q jumps at the switches
    q0c = on.q_in_chart(0)
    assert np.abs(np.diff(q0c, axis=0)).max() < 0.03
    assert np.abs(np.diff(on.q, axis=0)).max() > 1.0
    np.testing.assert_allclose(q0c, off.q, atol=1e-6)
    # the records in the active chart and q in the first chart are the same bodies
    fk = arm.library.functions["fk"]
    for k in range(0, len(on), 10):
        p = m.param_vector(np.array([int(ch[k]), 0]))
        np.testing.assert_allclose(fk(on.q[k], p), fk(q0c[k], m.param_vector()), atol=1e-12)
    # conditioning: the active chart never below the switch rule's bound, the first chart far below
    seqs = (m.joint_sequence[0], m.joint_sequence_alt[0])
    sig_on = min(charts.rate_sigma_min(seqs[int(c)], q[:3]) for c, q in zip(ch, on.q))
    sig_off = min(charts.rate_sigma_min(seqs[0], q[:3]) for q in off.q)
    assert sig_on > 0.36 and sig_off < 0.25


def test_in_chart_round_trip(arm_runs):
    """Result.in_chart: the second chart throughout and back gives the records again."""
    on, _ = arm_runs
    q1, v1 = on.in_chart(1)
    back = type(on)(**{**on.__dict__, "q": q1, "v": v1, "charts": np.ones_like(on.charts)})
    q0, v0 = back.in_chart(0)
    np.testing.assert_allclose(q0, on.q_in_chart(0), atol=1e-9)
    with pytest.raises(ValueError, match="chart must be 0"):
        on.in_chart(2)


def test_starting_chart_and_bad_input(arm):
    """A run may start in the second chart (charts=...); a joint past its limit at the start
    switches before the first record; a bad limit or a joint without a second chart is named."""
    m = arm.model
    sim = Simulator(arm, integrator="rk4", dt=2e-4)
    q = np.radians([20.0, -30.0, 70.0, 10.0])  # middle angle 70° > 60°: switches at once
    r = sim.run(0.01, q0=q, record_every=1e-3)
    assert r.charts[0, 0] == 1
    np.testing.assert_allclose(r.q_in_chart(0)[0], q, atol=1e-12)
    q2, v2, _, _ = m.switch_charts(q, np.zeros(4), None)
    r2 = sim.run(0.01, q0=q2, record_every=1e-3, charts={"glenohumeral_l": 1})
    np.testing.assert_allclose(r2.q, r.q, atol=1e-12)
    with pytest.raises(ValueError, match="chart_limit"):
        sim.run(0.01, chart_limit=2.0)
    with pytest.raises(Exception, match="no second chart"):
        sim.run(0.01, charts={"elbow_l": 1})


# -- the full body ---------------------------------------------------------------------------------

def _summary(on, off, joint):
    k = on.info["charts"]["joints"].index(joint)
    ch = on.charts[:, k]
    return k, ch, np.abs(on.energy - on.energy[0] - on.work).max(), np.abs(off.energy - off.energy[0] - off.work).max()


def test_full_body_arm_raised_overhead_and_lowered(full_body):
    """The full body in free fall (no contacts): joint torques on the left glenohumeral joint raise
    the arm forward overhead with an external rotation, then pull it down forward. The joint
    switches to its second chart on the way up and back on the way down; no switch moves a body;
    the motion and the energy balance are those of the run without switching."""
    cm, m = full_body, full_body.model
    o = m.coordinate_id("glenohumeral_l_rx")

    def tau(t):
        out = np.zeros(m.nv)
        out[o: o + 3] = [0.0, -8.0, 2.6] if t < 0.8 else ([0.0, 10.0, 0.0] if t < 1.3 else [0.0, 0.0, 0.0])
        return out

    sim = Simulator(cm, integrator="implicit", dt=5e-4)
    kw = dict(environment=Environment.none(), tau=tau, record_every=5e-3)
    on, off = sim.run(2.0, **kw), sim.run(2.0, switch_charts=False, **kw)
    k, ch, bal_on, bal_off = _summary(on, off, "glenohumeral_l")
    print(f"\nfull body, arm: switches at t = {on.t[1:][np.diff(ch) != 0]}, balance residual {bal_on:.3g} J "
          f"(without switching {bal_off:.3g} J), |com - single chart| {np.abs(on.body_com - off.body_com).max():.2g} m")
    assert list(np.diff(ch)[np.diff(ch) != 0]) == [1.0, -1.0]
    assert on.info["chart_switch_jump"] < 1e-9 and on.info["chart_switch_jump_rate"] < 1e-9
    assert not on.charts[:, [j for j in range(on.charts.shape[1]) if j != k]].any()
    above = on.body_com[:, m.body_id("hand_l"), 2] - on.body_com[:, m.body_id("head"), 2]
    print(f"hand above the head's centre of mass by {above.max():.3f} m")
    assert above[0] < -0.5 and above.max() > 0.1  # overhead
    # both are ROS2 runs at 0.5 ms, the single-chart one through its chart's near-singularity
    # (σ_min 0.21 at 73° of axial rotation): they differ by their integration error (measured 7 mm after 2 s; the RK4 arm
    # above agrees to 6e-9 m)
    assert np.abs(on.body_com - off.body_com).max() < 0.02
    assert bal_on < 3.0 * bal_off and bal_on < 1e-3 * on.energy[0]


def test_full_body_falls_on_its_side_and_the_root_switches(full_body):
    """A passive body tipped sideways falls on its side: the free root's first chart (zxy, roll in
    the middle) passes 60° of roll and the root moves to zyx; no switch moves a body, and the
    energy balance is the run without switching's."""
    cm, m = full_body, full_body.model
    q0 = cm.standing_pose()
    q0[m.coordinate_id("pelvis_rx")] = 0.1
    sim = Simulator(cm, integrator="implicit", dt=2.5e-4)
    kw = dict(q0=q0, environment=Environment.lying(damping=20.0, friction=0.8), record_every=0.01)
    on, off = sim.run(4.0, **kw), sim.run(4.0, switch_charts=False, **kw)
    k, ch, bal_on, bal_off = _summary(on, off, "pelvis")
    roll = on.q_in_chart(0)[:, m.coordinate_id("pelvis_rx")]
    print(f"\nfull body, fall: root switches at t = {on.t[1:][np.diff(ch) != 0]}, roll {np.degrees(roll[-1]):.1f} deg, "
          f"balance residual {bal_on:.4g} J (without switching {bal_off:.4g} J)")
    # (with the end-of-range laws and measured strengths the body rolls to 65.6 deg and comes to
    # lie propped on its shoulder at 59 deg, still in the second chart: the rule's hysteresis)
    assert ch[0] == 0 and ch[-1] == 1 and np.abs(roll).max() > np.radians(60)
    assert on.info["chart_switch_jump"] < 1e-9 and on.info["chart_switch_jump_rate"] < 1e-9
    # until the first switch of any joint the two runs are one run; after it the fall is chaotic
    # (each landing on the ground's bottoming tissue amplifies the charts' different rounding) and
    # the runs land differently, so their worst energy residuals differ by what the landings
    # store (measured 134 J against 120 J; 123.2 against 123.4 J with the ground's plain law,
    # before the tissue's bottoming)
    first = np.flatnonzero(np.any(np.diff(on.charts, axis=0) != 0, axis=1))[0] + 1
    assert np.array_equal(on.q[:first], off.q[:first]) and np.array_equal(on.work[:first], off.work[:first])
    assert bal_on < 1.25 * bal_off
    # the root's active chart stays well conditioned; the first chart alone would not
    seqs = ("zxy", "zyx")
    r0 = m.coordinate_id("pelvis_rx")
    assert min(charts.rate_sigma_min(seqs[int(c)], q[r0: r0 + 3]) for c, q in zip(ch, on.q)) > 0.36
    assert min(charts.rate_sigma_min("zxy", q[r0: r0 + 3]) for q in on.q_in_chart(0)) < 0.36


def test_exported_files_are_in_the_first_chart(arm, arm_runs, tmp_path):
    """The files a run exports (Result.to_sto / to_mot / to_csv) hold a switching joint in its
    first chart: the switching run's coordinates and generalized forces are the single-chart
    run's (the same world motion, the same forces)."""
    from hbe_sym.io.storage import table
    from hbe_sym.sim.joint_forces import generalized_forces

    on, off = arm_runs
    assert on.charts.any()
    labels, q_on = table(on, "coordinates")
    np.testing.assert_allclose(q_on, off.q, atol=1e-6)
    f_on, f_off = generalized_forces(arm, on), generalized_forces(arm, off)
    scale = np.abs(f_off).max()
    assert scale > 1.0
    np.testing.assert_allclose(f_on, f_off, atol=1e-6 * scale)
    # the file holds the same numbers
    path = on.to_csv(tmp_path / "gf.csv", "generalized_forces", model=arm)
    np.testing.assert_allclose(np.loadtxt(path, delimiter=",", skiprows=1)[:, 1:], f_on, rtol=1e-15, atol=0)
