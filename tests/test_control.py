"""Neural control in the compiled simulator: tracking, spinal reflexes, fuzzy cortex."""

from __future__ import annotations

import numpy as np
import pytest

from hbe_sym.control import FuzzyController, Reference, SpinalReflexes, Tracking, default_fam, mamdani
from hbe_sym.sim import Environment, Simulator

NONE = Environment.none()


def test_tracking_error_follows_the_prescribed_dynamics(compiled_small):
    """e'' + 20 e' + 100 e = 0 (critically damped): e = (e0 + (e0' + 10 e0) t) e^{-10 t}."""
    cm = compiled_small["double_pendulum"]
    t = np.linspace(0, 2, 201)
    both = Reference(t, np.column_stack([0.3 * np.sin(2 * t), 0.2 * np.cos(3 * t)]))
    first = Reference(t, 0.3 * np.sin(2 * t))
    for coords, ref in (("all", both), (["j1_rx", "j2_rx"], both), (["j1_rx"], first), (["j2_rx"], Reference(t, 0.2 * np.cos(3 * t)))):
        tr = Tracking.critically_damped(coords, ref, omega=10.0)
        r = Simulator(cm, integrator="rk4", dt=1e-3).run(2.0, q0=np.array([0.5, -0.3]), environment=NONE,
                                                           record_every=0.01, tracking=tr)
        j = 0 if coords != ["j2_rx"] else 1
        e = r.q[:, j] - ref(r.t)[:, 0 if coords == ["j2_rx"] else j]
        e0 = r.q[0, j] - ref(0.0)[0 if coords == ["j2_rx"] else j]
        de0 = -ref(0.0, 1)[0 if coords == ["j2_rx"] else j]
        closed = (e0 + (de0 + 10 * e0) * r.t) * np.exp(-10 * r.t)
        assert np.abs(e).max() > 0.1  # the start is off the reference
        np.testing.assert_allclose(e, closed, atol=5e-5)
        assert r.control_torque.shape == (len(r.t), 2 if coords in ("all", ["j1_rx", "j2_rx"]) else 1)
        # the energy balance still closes with the controller's work
        np.testing.assert_allclose(r.energy - r.energy[0], r.work, atol=5e-5)


def test_tracking_through_muscles_follows_third_order_dynamics(compiled_small):
    """Relative degree 3 (stimulation -> excitation dynamics -> Hill force -> motion): the error
    obeys (d/dt + ω)³ e = 0, e = (e₀ + (e₀′ + ω e₀) t + ½ (e₀″ + 2ω e₀′ + ω² e₀) t²) e^{−ωt},
    with the stimulation inside [0, 1] all along."""
    cm = compiled_small["double_pendulum"]
    t = np.linspace(0, 2, 201)
    ref = Reference(t, np.column_stack([0.3 * np.sin(2 * t), 0.2 * np.cos(3 * t)]))
    w = 10.0
    tr = Tracking.critically_damped("all", ref, omega=w, muscles=True)
    assert (tr.c0, tr.c1, tr.c2) == (w**3, 3 * w**2, 3 * w)
    sim = Simulator(cm, integrator="rk4", dt=1e-3, passive={"F0_pos": 40.0, "F0_neg": 40.0})
    q0 = np.array([0.4, 0.0])
    T = None
    for settle in (False, True):
        tr.settle = settle
        r = sim.run(2.0, q0=q0, environment=NONE, record_every=0.01, tracking=tr, activation0=0.2)
        e, de = r.q - ref(r.t), r.v - ref(r.t, 1)
        if settle:
            # the muscles start at the activation that realises the reference's acceleration
            dde0 = np.zeros(2)
        else:
            # the given co-contraction cancels (v = 0): the acceleration is gravity's
            dde0 = cm.forward_dynamics(q0, np.zeros(2), np.zeros(2)) - ref(0.0, 2)
        T = r.t[:, None]
        closed = (e[0] + (de[0] + w * e[0]) * T + 0.5 * (dde0 + 2 * w * de[0] + w**2 * e[0]) * T**2) * np.exp(-w * T)
        assert np.abs(e).max() > 0.1
        np.testing.assert_allclose(e, closed, atol=1e-7)
    # the controller drove the muscles (both directions), inside their limits
    assert r.stimulation.max() < 1.0 and r.stimulation.max() > 0.05
    assert r.activation.min() >= 0.0
    # the recorded control is the muscles' torque on each output; the energy balance closes
    assert r.control_torque.shape == (len(r.t), 2)
    np.testing.assert_allclose(r.energy - r.energy[0], r.work, atol=5e-5)


def test_weak_muscles_saturate_and_track_worse(compiled_small):
    """Muscles too weak for the commanded motion: the stimulation saturates at 1 and the
    tracking efficiency falls below the strong muscles' (the 90 % target is then meaningful)."""
    from hbe_sym.control import tracking_efficiency

    cm = compiled_small["pendulum"]
    t = np.linspace(0, 2, 201)
    ref = Reference(t, 0.8 * np.sin(3 * t) ** 3)  # starts at rest: no initial error
    tr = Tracking.critically_damped("all", ref, omega=15.0, muscles=True)
    effs = {}
    for F0 in (200.0, 6.0):
        r = Simulator(cm, integrator="rk4", dt=1e-3, passive={"F0_pos": F0, "F0_neg": F0}).run(
            2.0, environment=NONE, record_every=0.01, tracking=tr)
        effs[F0] = tracking_efficiency(r, ref)
        print(F0, effs[F0], r.stimulation.max())
        if F0 == 6.0:
            assert r.stimulation.max() == 1.0
            assert np.abs(r.control_torque).max() <= 6.0 * 1.8 + 1e-9  # never beyond F0 × the eccentric plateau
    assert effs[200.0] > 99.0
    assert effs[6.0] < effs[200.0] - 5.0


def test_muscle_tracking_errors(compiled_small):
    cm = compiled_small["pendulum"]
    t = np.linspace(0, 1, 11)
    ref = Reference(t, 0 * t)
    sim = Simulator(cm, integrator="rk4", dt=1e-3)
    with pytest.raises(ValueError, match="no pair of muscles"):
        sim.run(0.1, environment=NONE, tracking=Tracking.critically_damped("all", ref, 10.0, muscles=True))
    sim = Simulator(cm, integrator="rk4", dt=1e-3, passive={"F0_pos": 10.0, "F0_neg": 10.0})
    with pytest.raises(ValueError, match="Hurwitz"):
        sim.run(0.1, environment=NONE, tracking=Tracking("all", ref, c0=100.0, c1=1.0, c2=1.0, muscles=True))
    with pytest.raises(ValueError, match="adaptive"):
        sim.run(0.1, environment=NONE, tracking=Tracking.critically_damped("all", ref, 10.0, muscles=True,
                                                                          adaptation=1.0))
    with pytest.raises(ValueError, match="unknown coordinate set"):
        sim.run(0.1, environment=NONE, tracking=Tracking("everything", ref))


def test_full_body_tracking_with_residual_root_effort(full_body):
    """All 270 coordinates track a small squat-like motion; the root's forces are the residual."""
    m = full_body.model
    t = np.linspace(0, 1, 101)
    q_ref = np.zeros((len(t), m.nq))
    for side in ("l", "r"):
        q_ref[:, m.coordinate_id(f"hip_{side}_ry")] = -0.3 * np.sin(np.pi * t) ** 2
        q_ref[:, m.coordinate_id(f"knee_{side}_ry")] = 0.6 * np.sin(np.pi * t) ** 2
        q_ref[:, m.coordinate_id(f"ankle_{side}_ry")] = -0.3 * np.sin(np.pi * t) ** 2
    tr = Tracking.critically_damped("all", Reference(t, q_ref), omega=20.0)
    r = Simulator(full_body, integrator="rk4", dt=1e-3).run(1.0, environment=NONE, record_every=0.01, tracking=tr,
                                                              stimulation=0.05)
    err = np.abs(r.q - Reference(t, q_ref)(r.t)).max()
    assert err < 1e-4
    assert np.abs(r.q[:, m.coordinate_id("knee_l_ry")]).max() > 0.55
    # holding the body in the air takes the weight at the root (pelvis_tz), as residual actuation
    np.testing.assert_allclose(r.control_torque[0, m.coordinate_id("pelvis_tz")], 77.7 * 9.81, rtol=0.05)


@pytest.fixture(scope="module")
def muscled(compiled_small):
    """The pendulum with two 20 N m muscles on its pivot."""
    return compiled_small["pendulum"], {"F0_pos": 20.0, "F0_neg": 20.0}


def test_stretch_reflex_acts_after_its_delay(muscled):
    cm, passive = muscled
    delay = 0.02
    rfx = SpinalReflexes(k_length=5.0, k_velocity=0.5, k_golgi=0.0, threshold=0.0, delay=delay)
    # a torque step drives the pivot positive: that stretches the negative muscle
    tau = (np.array([0.0, 0.05, 0.05 + 1e-9, 1.0]), np.array([[0.0], [0.0], [5.0], [5.0]]))
    sim = Simulator(cm, integrator="rk4", dt=1e-4, passive=passive)
    r = sim.run(0.2, environment=Environment.none(), record_every=1e-3, reflexes=rfx, tau=tau)
    neg = list(r.muscle_names).index("pivot_rx.neg")
    pos = list(r.muscle_names).index("pivot_rx.pos")
    before = r.t < 0.05 + delay - 1e-3
    assert np.all(r.stimulation[before, neg] == 0.0)
    assert r.stimulation[r.t > 0.05 + delay + 2e-3, neg].max() > 0.05
    assert np.all(r.stimulation[:, pos] == 0.0)  # the shortened muscle is not excited
    # the opposing (negative) muscle torque builds up only after the delay
    assert np.all(r.activation[before, neg] == 0.0)
    assert r.activation[-1, neg] > 0.05
    # and the reflex resists the push: less excursion than without it
    free = sim.run(0.2, environment=Environment.none(), record_every=1e-3, tau=tau)
    assert r.q[-1, 0] < free.q[-1, 0] - 0.01


def test_golgi_reflex_lowers_a_high_force(muscled):
    cm, passive = muscled
    heavy = cm.with_subject(cm.model.replace(body_inertia=cm.model.body_inertia * 1e6, body_mass=cm.model.body_mass * 1e6))
    stim = {"pivot_rx.pos": 1.0}
    sim = Simulator(heavy, integrator="rk4", dt=1e-4, passive=passive)
    plain = sim.run(0.3, environment=Environment.none(), record_every=1e-3, stimulation=stim)
    golgi = sim.run(0.3, environment=Environment.none(), record_every=1e-3, stimulation=stim,
                    reflexes=SpinalReflexes(k_length=0.0, k_velocity=0.0, k_golgi=0.5, delay=0.01))
    pos = list(plain.muscle_names).index("pivot_rx.pos")
    assert plain.activation[-1, pos] > 0.99
    # with Golgi feedback S = 1 - 0.5 F/F0 settles where mu = S: mu = 1 / 1.5
    assert golgi.activation[-1, pos] == pytest.approx(1 / 1.5, abs=0.01)
    assert golgi.stimulation[5, pos] == 1.0  # before the delay, the command alone


def test_fuzzy_controller_matches_the_hand_inference(compiled_small):
    cm = compiled_small["pendulum"]
    fz = FuzzyController(["pivot_rx"], q_range=(-0.5, 0.5), v_range=(-2, 2), u_range=(-30, 30))
    for q0, v0 in ((0.1, 0.3), (-0.3, 1.5), (0.45, -1.9), (0.7, 3.0)):
        r = Simulator(cm, integrator="rk4", dt=1e-3).run(1e-3, q0=[q0], v0=[v0], environment=NONE,
                                                          record_every=1e-3, fuzzy=fz)
        assert r.fuzzy_torque[0, 0] == pytest.approx(mamdani(q0, v0, (-0.5, 0.5), (-2, 2), (-30, 30)), abs=1e-10)
    # with the canonical momentum p = I q̇ as the second input (the paper's (q̂, p̂) space)
    I = cm.mass_matrix(np.zeros(1))[0, 0]
    fzp = FuzzyController(["pivot_rx"], q_range=(-0.5, 0.5), v_range=(-2 * I, 2 * I), u_range=(-30, 30), momentum=True)
    r = Simulator(cm, integrator="rk4", dt=1e-3).run(1e-3, q0=[0.1], v0=[0.3], environment=NONE, record_every=1e-3,
                                                      fuzzy=fzp)
    assert r.fuzzy_torque[0, 0] == pytest.approx(mamdani(0.1, 0.3 * I, (-0.5, 0.5), (-2 * I, 2 * I), (-30, 30)), abs=1e-10)
    # the reference inference itself, checked by hand at the centre: all rule sets symmetric -> 0
    assert mamdani(0.0, 0.0, (-1, 1), (-1, 1), (-10, 10)) == pytest.approx(0.0, abs=1e-12)
    # a positive angle and rate call for a negative command
    assert mamdani(0.3, 0.5, (-1, 1), (-1, 1), (-10, 10)) < -1.0
    assert default_fam()[8, 8] == 0 and default_fam()[0, 0] == 8 and default_fam()[4, 4] == 4


def test_fuzzy_controller_stabilises_an_inverted_pendulum(compiled_small):
    cm = compiled_small["pendulum"]
    fz = FuzzyController(["pivot_rx"], q_range=(np.pi - 0.6, np.pi + 0.6), v_range=(-3, 3), u_range=(-40, 40))
    ctrl = Simulator(cm, integrator="rk4", dt=1e-3).run(3.0, q0=[np.pi + 0.2], environment=NONE,
                                                        record_every=1e-2, fuzzy=fz)
    free = Simulator(cm, integrator="rk4", dt=1e-3).run(3.0, q0=[np.pi + 0.2], environment=NONE, record_every=1e-2)
    assert abs(ctrl.q[-1, 0] - np.pi) < 1e-3
    assert np.abs(free.q[:, 0] - np.pi).max() > 2.0


def test_controller_errors(compiled_small):
    cm = compiled_small["pendulum"]
    t = np.linspace(0, 1, 11)
    with pytest.raises(ValueError, match="fixed-step"):
        Simulator(cm, integrator="dopri5").run(0.1, environment=NONE, reflexes=SpinalReflexes())
    with pytest.raises(ValueError, match="at least one step"):
        Simulator(cm, integrator="rk4", dt=1e-3).run(0.1, environment=NONE, reflexes=SpinalReflexes(delay=1e-4))
    with pytest.raises(ValueError, match="Hurwitz"):
        Simulator(cm, integrator="rk4", dt=1e-3).run(0.1, environment=NONE,
                                                     tracking=Tracking("all", Reference(t, 0 * t), c0=-1.0))
    with pytest.raises(ValueError, match="unknown coordinates"):
        Simulator(cm, integrator="rk4", dt=1e-3).run(0.1, environment=NONE,
                                                     tracking=Tracking(["nope"], Reference(t, 0 * t)))
    with pytest.raises(ValueError, match="fam"):
        Simulator(cm, integrator="rk4", dt=1e-3).run(0.1, environment=NONE,
                                                     fuzzy=FuzzyController(["pivot_rx"], fam=np.zeros((3, 3))))


def _elbow_off_its_posture(cm, w: float = 10.0):
    # the settled standing posture held through all its rotations' muscles (critically damped at
    # w), one elbow started 0.05 rad off it: (q0, tracked indices, tracking, q start, elbow, w)
    from hbe_sym.sim import settled_on_ground

    m = cm.model
    q0 = settled_on_ground(cm, passive=True)
    idx = Tracking("rotations", None).indices(m)
    t = np.linspace(0, 1, 11)
    tr = Tracking.critically_damped("rotations", Reference(t, np.tile(q0[idx], (len(t), 1))), omega=w, muscles=True)
    qs = q0.copy()
    el = m.coordinate_id("elbow_r_ry")
    qs[el] += 0.05
    return q0, idx, tr, qs, el, w


def test_full_body_tracking_through_muscles(full_body):
    """All 132 joint rotations driven through their 264 muscles (relative degree 3), the 132
    joint translations left to the passive discs and laxities, the root free, standing on the
    ground: one elbow starts 0.05 rad off its posture. Exact linearization decouples the
    outputs, the contacts included (through their rate along the flow), so the elbow error is
    (d/dt + ω)³-closed-form, e = e₀ (1 + ωt + ½ ω² t²) e^{−ωt}, and every other rotation stays
    on its reference; the muscles start holding the posture (settled activation) and the
    passive translations start loaded (settled_on_ground(passive=True))."""
    cm, m = full_body, full_body.model
    q0, idx, tr, qs, el, w = _elbow_off_its_posture(cm)
    assert len(idx) == 132 and all(m.coordinate_names[i][-2] == "r" for i in idx)
    # explicit steps resolve the passive discs (damping rates up to 2e4 1/s)
    r = Simulator(full_body, integrator="rk4", dt=2e-5).run(0.05, q0=qs, record_every=1e-3, tracking=tr,
                                                             activation0=0.02)
    closed = q0[el] + 0.05 * (1 + w * r.t + 0.5 * (w * r.t) ** 2) * np.exp(-w * r.t)
    np.testing.assert_allclose(r.q[:, el], closed, atol=1e-9)
    others = [i for i in idx if i != el]
    assert np.abs(r.q[:, others] - q0[others]).max() < 1e-9
    # the body reacted on its contacts (the root is free), and the muscles did the work
    assert np.abs(r.q[:, :6] - q0[:6]).max() > 1e-7
    assert r.contact_force[:, :, 2].sum(axis=1).mean() == pytest.approx(77.7 * 9.81, rel=0.01)
    assert 0.0 < r.stimulation.max() < 1.0
    assert r.control_torque.shape == (len(r.t), 132)


def test_full_body_tracking_through_muscles_implicit(full_body):
    """The case above with the implicit step at 0.25 ms (12.5x rk4's step), whose discrete law
    holds the stimulation over each step and sets it so that the step ends on the order-3 error
    dynamics (templates/sim/cerebellum.c.j2, cerebellum_step), against rk4 at 0.02 ms with the
    continuous law. The elbow follows the closed form within 5 % of its motion (the law's
    one-step discretisation of the error dynamics: measured 6e-6 rad of 7e-4). The other 131
    rotations, exactly still under the continuous law (2e-10 rad), move a little: inside each
    step the held stimulation leaves the body open-loop, and its light, stiff joints (the
    shoulder girdle's) ring there; measured 1.1e-4 rad at 2.5e-4 s and 7e-5 rad at 1e-4 s after
    0.05 s. So the bound is 0.5 % of the initial error (0.05 rad), and the difference must
    shrink with the step."""
    cm = full_body
    q0, idx, tr, qs, el, w = _elbow_off_its_posture(cm)
    runs = {(name, dt): Simulator(cm, integrator=name, dt=dt).run(0.05, q0=qs, record_every=5e-3, tracking=tr,
                                                                   activation0=0.02)
            for name, dt in (("rk4", 2e-5), ("implicit", 2.5e-4), ("implicit", 1e-4))}
    ref, r = runs[("rk4", 2e-5)], runs[("implicit", 2.5e-4)]
    closed = q0[el] + 0.05 * (1 + w * r.t + 0.5 * (w * r.t) ** 2) * np.exp(-w * r.t)
    moved = 0.05 - (closed[-1] - q0[el])
    assert moved > 5e-4
    assert np.abs(r.q[:, el] - closed).max() < 0.05 * moved
    dq = {k: np.abs(x.q - ref.q).max() for k, x in runs.items() if k[0] == "implicit"}
    assert dq[("implicit", 2.5e-4)] < 0.005 * 0.05
    assert dq[("implicit", 1e-4)] < dq[("implicit", 2.5e-4)]
    # the muscles did it: stimulation inside (0, 1), the contacts carry the weight
    assert 0.0 < r.stimulation.max() < 1.0
    assert r.contact_force[:, :, 2].sum(axis=1).mean() == pytest.approx(77.7 * 9.81, rel=0.01)


def test_settled_with_loaded_discs_is_static(full_body):
    """settled_on_ground(passive=True): the passive translations, the contacts and gravity balance,
    so the body with every rotation held starts and stays at rest (the rigid settle does not:
    its unloaded discs first sag)."""
    from hbe_sym.sim import settled_on_ground

    cm, m = full_body, full_body.model
    idx = Tracking("rotations", None).indices(m)
    t = np.linspace(0, 1, 11)
    out = {}
    for passive in (False, True):
        q0 = settled_on_ground(cm, passive=passive)
        tr = Tracking.critically_damped("rotations", Reference(t, np.tile(q0[idx], (len(t), 1))), omega=10.0)
        r = Simulator(cm, integrator="rk4", dt=2e-5).run(0.01, q0=q0, record_every=1e-3, tracking=tr)
        out[passive] = np.abs(r.v).max()
    assert out[True] < 1e-7
    assert out[False] > 1e-3
    # the discs carry the trunk: the lumbar discs are compressed (negative z) under the load
    q0 = settled_on_ground(cm, passive=True)
    assert q0[m.coordinate_id("L4_L5_tz")] < 0.0


def test_implicit_step_with_passive_translations_matches_explicit(full_body):
    """Rotations tracked by generalized forces, translations passive, the root free on the
    ground, a push on the pelvis: the implicit step at 0.25 ms (its linear solve holds the
    tracked coordinates, as the closed loop does) against rk4 at 0.02 ms, which resolves the
    discs explicitly."""
    from hbe_sym.sim import settled_on_ground

    cm, m = full_body, full_body.model
    q0 = settled_on_ground(cm, passive=True)
    idx = Tracking("rotations", None).indices(m)
    t = np.linspace(0, 1, 11)
    tr = Tracking.critically_damped("rotations", Reference(t, np.tile(q0[idx], (len(t), 1))), omega=10.0)
    push = {"pelvis_tx": lambda s: 60.0 if 0.05 < s < 0.15 else 0.0}
    runs = {name: Simulator(cm, integrator=name, dt=dt).run(0.2, q0=q0, record_every=0.01, tracking=tr, tau=push)
            for name, dt in (("implicit", 2.5e-4), ("rk4", 2e-5))}
    dq = np.abs(runs["implicit"].q - runs["rk4"].q).max()
    moved = np.abs(runs["rk4"].q - q0).max()
    assert moved > 1e-3
    assert dq < 1e-3 * moved
    # the push is a disturbance the controller does not model: the rotations give a little
    assert np.abs(runs["rk4"].q[:, idx] - q0[idx]).max() > 1e-5


def test_quiet_standing_ten_seconds(full_body):
    """The full body on the ground for 10 s: gravity, stochastic sway forces on the root,
    spinal reflexes on, every joint rotation tracked to the resting posture, and nothing else
    actuated: the floating root and the 132 translations (discs, laxities) are left to the
    dynamics, so there are no residual forces anywhere. The centre of mass stays above the
    support polygon."""
    from scipy.spatial import Delaunay

    from hbe_sym.sim import settled_on_ground

    cm, m = full_body, full_body.model
    q0 = settled_on_ground(cm, passive=True)
    idx = Tracking("rotations", None).indices(m)
    t = np.linspace(0, 10, 11)
    tr = Tracking.critically_damped("rotations", Reference(t, np.tile(q0[idx], (len(t), 1))), omega=30.0)
    # sway forces on the root: 0.2 N s^1/2 along each axis, 0.05 N m s^1/2 about each
    noise = {f"pelvis_{s}": (0.2 if s[0] == "t" else 0.05) for s in ("tx", "ty", "tz", "rx", "ry", "rz")}
    r = Simulator(cm, integrator="implicit", dt=2.5e-4, noise=noise).run(
        10.0, q0=q0, record_every=0.05, tracking=tr, reflexes=SpinalReflexes(), stimulation=0.02, seed=11)
    assert r.t[-1] == pytest.approx(10.0)
    # the perturbation acted; only rotations were actuated; the discs moved under it
    assert np.abs(r.v[:, :6]).max() > 1e-4
    assert r.control_torque.shape[1] == 132 and all(n[-2] == "r" for n in r.tracked_names)
    trans = [i for i, n in enumerate(m.coordinate_names) if n[-2] == "t" and i >= 6]
    assert np.ptp(r.q[:, trans], axis=0).max() > 1e-5
    # centre of mass over the convex hull of the foot points, all the time
    points = [(m.body_id(b), np.asarray(p)) for b, p in m.subject.contact_points().values()]
    oMi = cm.forward_kinematics(r.q)
    com = cm.com(r.q)
    for k in range(len(r.t)):
        feet = np.array([oMi[k, b, :3, :3] @ p + oMi[k, b, :3, 3] for b, p in points])[:, :2]
        assert Delaunay(feet).find_simplex(com[k, :2]) >= 0, f"centre of mass left the support at t = {r.t[k]}"
    # the ground carries the weight on average
    assert r.contact_force[:, :, 2].sum(axis=1).mean() == pytest.approx(77.7 * 9.81, rel=0.02)
    assert np.abs(r.q[:, idx] - q0[idx]).max() < 0.05


def test_target_movements_and_the_jump_kick(full_body):
    """The shipped movements load. The jump-kick is tracked contact-consistently (the root and
    the 132 passive translations unactuated: no residual forces) by a controller whose model
    is the 77.7 kg default subject while the body is an 85 kg subject, with spinal reflexes on;
    efficiency ≥ 90 % (the model error makes it less than 100 %), and the body leaves the
    ground. With the root tracked too and no ground, the residual root effort is reported."""
    from hbe_sym.body.subject import Subject
    from hbe_sym.control import load_motion, motion_names, tracking_efficiency
    from hbe_sym.sim import settled_on_ground

    assert {"step", "squat", "jump_kick"} <= set(motion_names())
    cm, m = full_body, full_body.model
    body = cm.with_subject(Subject(mass=85.0))
    q0 = settled_on_ground(body, passive=True)
    ref, sel = load_motion("jump_kick", m, q0=q0, coordinates="rotations")
    assert ref.m == 132
    tr = Tracking.critically_damped(sel, ref, omega=30.0, model=cm)
    r = Simulator(body, integrator="implicit", dt=1e-4).run(1.2, q0=q0, record_every=1e-3, tracking=tr,
                                                            reflexes=SpinalReflexes())
    eff = tracking_efficiency(r, ref)
    print(f"jump-kick tracking efficiency {eff:.2f} % (85 kg body, 77.7 kg model)")
    assert 90.0 <= eff < 99.9
    flight = r.contact_force[:, :, 2].sum(axis=1) == 0.0
    assert flight.any() and r.q[:, m.coordinate_id("pelvis_tz")].max() > q0[2] + 0.05
    # the right hip reached the kick
    assert r.q[:, m.coordinate_id("hip_r_ry")].min() < -1.2
    # tracking every coordinate without a ground, the root held still: the residual root force
    # holds the body up; over the whole movement (which ends at rest where it began) its mean is
    # the weight (impulse = change of momentum = 0)
    q0 = settled_on_ground(cm)
    ref_all, _ = load_motion("jump_kick", m, q0=q0, coordinates="all")
    ra = Simulator(cm, integrator="rk4", dt=2.5e-4).run(2.0, q0=q0, record_every=1e-3, environment=NONE,
                                                        tracking=Tracking.critically_damped("all", ref_all, omega=30.0))
    assert tracking_efficiency(ra, ref_all) >= 90.0
    fz = ra.control_torque[:, m.coordinate_id("pelvis_tz")]
    mean_fz = np.trapezoid(fz, ra.t) / ra.t[-1] if hasattr(np, "trapezoid") else np.trapz(fz, ra.t) / ra.t[-1]
    print(f"residual root effort: vertical force rms {np.sqrt((fz ** 2).mean()):.0f} N, peak {np.abs(fz).max():.0f} N, "
          f"mean {mean_fz:.1f} N (weight {77.7 * 9.81:.1f} N)")
    assert mean_fz == pytest.approx(77.7 * 9.81, rel=0.01)
    with pytest.raises(ValueError, match="no movement"):
        load_motion("moonwalk", m)


def test_motions_stay_inside_the_ranges_of_motion(full_body, tmp_path):
    """Every shipped movement stays inside the subject's ranges of motion (keyframes and spline),
    and a movement that leaves one is refused with the coordinate, time and excess named."""
    from hbe_sym.control import load_motion, motion_names

    m = full_body.model
    for name in motion_names():
        load_motion(name, m)
    bad = tmp_path / "lean.toml"
    bad.write_text("[[key]]\nt = 0.0\n[key.q]\n[[key]]\nt = 1.0\n[key.q]\nL5_S1_ry = 0.3\n")
    with pytest.raises(ValueError, match=r"L5_S1_ry = 0.300 rad at t = 1.000 s leaves its range of motion"):
        load_motion(bad, m)
    ref, _ = load_motion(bad, m, check_range=False)
    assert ref(1.0).max() == pytest.approx(0.3)


def test_adaptive_tracking_rejects_an_unmodelled_load(compiled_small):
    """A constant push d (the run's prescribed tau, unknown to the controller): the rigid law
    keeps a steady error, the adaptive form estimates d and the error vanishes; its Lyapunov
    function V = xᵀ P x + |θ̃|² / Γ never increases."""
    cm = compiled_small["double_pendulum"]
    t = np.linspace(0, 20, 401)
    ref = Reference(t, np.column_stack([0.3 * np.sin(t), 0.2 * np.cos(0.7 * t)]))
    d = np.array([2.0, -1.0])
    sim = Simulator(cm, integrator="rk4", dt=1e-3)
    run = lambda tr: sim.run(20.0, q0=np.array([0.0, 0.2]), environment=NONE, record_every=0.05, tracking=tr, tau=d)  # noqa: E731
    rigid = run(Tracking.critically_damped("all", ref, omega=5.0))
    gamma = 5000.0
    tr = Tracking.critically_damped("all", ref, omega=5.0, adaptation=gamma)
    adapt = run(tr)
    late = rigid.t > 18.0
    assert np.abs(rigid.q[late] - ref(rigid.t[late])).max() > 0.1
    assert np.abs(adapt.q[late] - ref(adapt.t[late])).max() < 1e-3
    np.testing.assert_allclose(adapt.adaptive_estimate[-1], d, rtol=0.02)
    # V along the run
    c0, c1 = tr.c0, tr.c1
    p12 = 1 / (2 * c0)
    p22 = (p12 + 0.5) / c1
    p11 = c0 * p22 + c1 * p12
    e = adapt.q - ref(adapt.t)
    de = adapt.v - ref(adapt.t, 1)
    th = d - adapt.adaptive_estimate
    V = (p11 * e**2 + 2 * p12 * e * de + p22 * de**2).sum(axis=1) + (th**2).sum(axis=1) / gamma
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert V[-1] < 0.5 * V[0]
    with pytest.raises(ValueError, match="adaptation gain"):
        run(Tracking("all", ref, adaptation=-1.0))


def test_adaptive_inertia_of_an_unknown_payload(compiled_small):
    """The controller's model has link 2 at its nominal inertia; the simulated body carries a
    payload that triples it. The rigid law keeps a large error; adapting link 2's inertia
    scale (its ten linear parameters m, h, I_O scaled together, Y regressor by reverse mode)
    drives the error to zero and the estimate to the true 3, and V = Σ xᵀPx + s̃²/Γ never
    increases."""
    cm = compiled_small["double_pendulum"]
    m = cm.model
    scale = np.array([1.0, 3.0])
    heavy = cm.with_subject(m.replace(body_mass=m.body_mass * scale, body_inertia=m.body_inertia * scale[:, None, None]))
    t = np.linspace(0, 20, 401)
    ref = Reference(t, np.column_stack([0.5 * np.sin(1.3 * t), 0.4 * np.cos(0.9 * t) + 0.2 * np.sin(2.1 * t)]))
    sim = Simulator(heavy, integrator="rk4", dt=1e-3)
    run = lambda tr: sim.run(20.0, q0=np.array([0.0, 0.4]), environment=NONE, record_every=0.01, tracking=tr)  # noqa: E731
    rigid = run(Tracking.critically_damped("all", ref, omega=5.0, model=cm))
    gamma = 50.0
    tr = Tracking.critically_damped("all", ref, omega=5.0, model=cm, adaptation=gamma, adapt_bodies=["link2"])
    adapt = run(tr)
    late = rigid.t > 15.0
    assert np.abs(rigid.q[late] - ref(rigid.t[late])).max() > 0.3
    assert np.abs(adapt.q[late] - ref(adapt.t[late])).max() < 1e-5
    assert adapt.info["adaptive_names"] == ["link2.scale"]
    assert adapt.adaptive_estimate[0, 0] == 1.0
    assert adapt.adaptive_estimate[-1, 0] == pytest.approx(3.0, rel=1e-4)
    c0, c1 = tr.c0, tr.c1
    p12 = 1 / (2 * c0)
    p22 = (p12 + 0.5) / c1
    p11 = c0 * p22 + c1 * p12
    e, de = adapt.q - ref(adapt.t), adapt.v - ref(adapt.t, 1)
    V = (p11 * e**2 + 2 * p12 * e * de + p22 * de**2).sum(axis=1) + (adapt.adaptive_estimate[:, 0] - 3.0) ** 2 / gamma
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert V[-1] < 1e-6 * V[0]
    # a perfect model started on the reference makes no error, so nothing adapts
    same = Simulator(cm, integrator="rk4", dt=1e-3).run(2.0, q0=ref(0.0), v0=ref(0.0, 1), environment=NONE,
                                                         record_every=0.01, tracking=tr)
    assert np.abs(same.adaptive_estimate[:, 0] - 1.0).max() < 1e-9
    with pytest.raises(ValueError, match="adaptation gain"):
        run(Tracking("all", ref, model=cm, adapt_bodies=["link2"]))
    with pytest.raises(ValueError, match="no body"):
        run(Tracking("all", ref, model=cm, adaptation=1.0, adapt_bodies=["hand"]))
    with pytest.raises(ValueError, match="every coordinate"):
        run(Tracking(["j1_rx"], Reference(t, 0 * t), model=cm, adaptation=1.0, adapt_bodies=["link2"]))
