"""Whole-body contact geometry: spheres against planes and bounded patches, friction at the
contact point, belts over several body points, frames that move on past their tables, and a
passive body that falls and comes to rest lying on the ground.

Closed forms: a sphere's static Hertz penetration, a spinning ball that starts to roll
(v = s ω, ω = I ω0 / (I + m s²)), a weight hanging from a belt through a via point, a frame
moving on at its end velocity.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

import hbe_sym
from hbe_sym.body.model import BodySpec, Model
from hbe_sym.sim import Anchor, Belt, ContactPlane, Environment, Ground, MovingFrame, Simulator
from hbe_sym.sim.environment import contact_sites
from hbe_sym.sim.seating import _passive_law

G = 9.81
R_BALL, M_BALL = 0.1, 1.0
I_BALL = 0.4 * M_BALL * R_BALL ** 2


def _body(name, free, mass=1.0, inertia=(0.01, 0.02, 0.03)):
    return Model.from_bodies([BodySpec("block", "world", "j", free=free, mass=mass, com=(0.0, 0.0, 0.0),
                                       inertia=np.diag(inertia))], name=name, gravity=(0.0, 0.0, -G))


@pytest.fixture(scope="module")
def small(small_cache):
    build = lambda m: hbe_sym.build(m, cache=small_cache)  # noqa: E731
    return {"ball": build(_body("ball6", "all", mass=M_BALL, inertia=(I_BALL,) * 3)),
            "slide_g": build(_body("slide_tz_g", ("tz",), mass=2.0))}


def _hertz_depth(weight, k=5.8e5, e=1.5):
    return (weight / k) ** (1 / e)


# -- spheres on planes --------------------------------------------------------------------------
def test_sphere_rests_at_its_hertz_depth(small):
    """A sphere's surface, not its centre, meets the plane: the centre rests at r - d."""
    cm = small["ball"]
    env = Environment(points={"ball": ("block", (0.0, 0.0, 0.0), R_BALL)}, planes=[Ground(damping=20.0)])
    d = _hertz_depth(M_BALL * G)
    q0 = np.array([0.0, 0.0, R_BALL - d + 1e-3, 0.0, 0.0, 0.0])
    r = Simulator(cm, integrator="dopri5", rtol=1e-8, atol=1e-10).run(1.0, q0=q0, environment=env,
                                                                        record_every=0.01)
    assert r.q[-1, 2] == pytest.approx(R_BALL - d, rel=1e-4)
    assert r.contact_force[-1, 0, 2] == pytest.approx(M_BALL * G, rel=1e-4)


def test_tissue_bottoms_out_on_the_ground(small):
    """Pressed past the ground's bottom depth h (8 mm), a sphere meets the stiff law
    k (h^e + K_b (d - h)^e): a block pushed down with 800 N rests at the closed-form depth, the
    compiled law and ContactPlane.spring agree, and spring_energy is spring's integral."""
    cm = small["slide_g"]
    ground = Ground(damping=20.0)
    assert ground.bottom == pytest.approx(0.008) and ground.bottom_stiffness == 20.0
    load = 2.0 * G + 800.0
    k, e, h = ground.stiffness, ground.exponent, ground.bottom
    assert load > k * h ** e  # past the bottom depth
    d = h + ((load / k - h ** e) / ground.bottom_stiffness) ** (1 / e)
    env = Environment(points={"p": ("block", (0.0, 0.0, 0.0), 0.05)}, planes=[ground])
    r = Simulator(cm, integrator="dopri5", rtol=1e-9, atol=1e-11).run(1.0, q0=[0.05 - d + 1e-4], environment=env,
                                                                        tau=[-800.0], record_every=0.01)
    assert 0.05 - r.q[-1, 0] == pytest.approx(d, rel=1e-5)
    assert r.contact_force[-1, 0, 2] == pytest.approx(load, rel=1e-5)
    assert float(ground.spring(d)) == pytest.approx(load, rel=1e-12)
    # without the bottoming, the same load goes 2.6 mm deeper
    assert (load / k) ** (1 / e) - d > 2e-3
    # the energy's derivative is the force (checked non-zero on both sides of h)
    for x in (0.5 * h, 1.5 * h):
        fd = (ground.spring_energy(x + 1e-7) - ground.spring_energy(x - 1e-7)) / 2e-7
        assert float(ground.spring(x)) > 0 and fd == pytest.approx(float(ground.spring(x)), rel=1e-6)
    with pytest.raises(ValueError, match="bottom"):
        Simulator(cm, integrator="rk4", dt=1e-3).run(0.01, q0=[0.0], environment=Environment(
            points={"p": ("block", (0, 0, 0), 0.05)}, planes=[Ground(bottom=-0.01)]))
    with pytest.raises(ValueError, match="bottom_stiffness"):
        Ground(bottom_stiffness=0.0).spring(0.01)


@pytest.mark.parametrize("integrator", ["dopri5", "implicit"])
def test_spinning_ball_starts_to_roll(small, integrator):
    """Friction acts at the contact point: a ball spun about x on the ground accelerates until it
    rolls, v = s ω with ω = I ω0 / (I + m s²), s = r - d the centre's height (with the force at
    the centre it would spin in place forever); the energy lost is the work of friction."""
    cm = small["ball"]
    env = Environment(points={"ball": ("block", (0.0, 0.0, 0.0), R_BALL)}, planes=[Ground(damping=5.0)])
    d = _hertz_depth(M_BALL * G)
    s = R_BALL - d
    w0 = 10.0
    q0 = np.array([0.0, 0.0, s, 0.0, 0.0, 0.0])
    v0 = np.array([0.0, 0.0, 0.0, w0, 0.0, 0.0])
    kw = dict(rtol=1e-9, atol=1e-11) if integrator == "dopri5" else dict(dt=1e-4)
    r = Simulator(cm, integrator=integrator, **kw).run(1.0, q0=q0, v0=v0, environment=env, record_every=0.01)
    w = I_BALL * w0 / (I_BALL + M_BALL * s ** 2)
    # rolls along -y (omega x (-s z) = +s w y at the contact point must vanish)
    assert r.v[-1, 1] == pytest.approx(-s * w, rel=2e-3)
    assert r.v[-1, 3] == pytest.approx(w, rel=2e-3)
    # the energy balance closes with the friction's moment in the power
    lost = r.energy[0] - r.energy[-1]
    assert lost == pytest.approx(0.5 * I_BALL * w0 ** 2 - 0.5 * (I_BALL + M_BALL * s ** 2) * w ** 2, rel=0.02)
    assert np.max(np.abs(r.energy - r.energy[0] - r.work)) < 1e-3 * lost


def test_bounded_patch_and_depth(small):
    """A patch touches only the points over it; past its depth its cushion bottoms out on a rigid shell."""
    cm = small["slide_g"]
    m = cm.model.total_mass
    sim = Simulator(cm, integrator="dopri5", rtol=1e-8, atol=1e-10)
    over = ContactPlane(name="pad", origin=(0.0, 0.0, 0.0), extent=(0.1, 0.1), depth=0.02, damping=20.0)
    beside = ContactPlane(name="pad", origin=(0.3, 0.0, 0.0), extent=(0.1, 0.1), depth=0.02, damping=20.0)
    pts = {"p": ("block", (0.0, 0.0, 0.0))}
    held = sim.run(0.5, q0=[0.0], environment=Environment(points=pts, planes=[over]), record_every=0.01)
    assert held.contact_force[-1, 0, 2] == pytest.approx(m * G, rel=1e-3)
    missed = sim.run(0.5, q0=[0.0], environment=Environment(points=pts, planes=[beside]), record_every=0.01)
    assert np.all(missed.contact_force == 0.0)
    assert missed.q[-1, 0] == pytest.approx(-0.5 * G * 0.5 ** 2, rel=1e-6)
    # a point deeper than the patch is not caught (it passed under the edge)
    deep = sim.run(0.2, q0=[-0.05], environment=Environment(points=pts, planes=[over]), record_every=0.01)
    assert np.all(deep.contact_force == 0.0)
    # pressed past the cushion (3/4 of the depth) it bottoms out on the shell: k h^e + 20 k (d - h)^e
    k = over.stiffness
    h, d = 0.015, 0.018
    bottom = sim.run(1e-4, q0=[-d], environment=Environment(points=pts, planes=[over]), record_every=1e-4)
    assert bottom.contact_force[0, 0, 2] == pytest.approx(k * (h ** 1.5 + 20.0 * (d - h) ** 1.5), rel=1e-9)


# -- belts ------------------------------------------------------------------------------------------
def test_belt_through_a_via_point(small):
    """A weight hanging in a V of webbing through a via point on it: one tension T along the path,
    2 T z / l = m g with l the half length, T = k (2 l - L0) (a closed form solved by brentq)."""
    cm = small["slide_g"]
    m = cm.model.total_mass
    a, h, k = 0.3, 0.5, 2.0e4
    belt = Belt(path=[Anchor((-a, 0.0, h)), "eye", Anchor((a, 0.0, h))], stiffness=k, damping=50.0)
    env = Environment(points={"eye": ("block", (0.0, 0.0, 0.0))}, belts=[belt])
    L0 = 2 * np.hypot(a, h)
    r = Simulator(cm, integrator="dopri5", rtol=1e-9, atol=1e-11).run(3.0, q0=[0.0], environment=env,
                                                                        record_every=0.01)

    def balance(z):  # z: the drop below the start
        l = np.hypot(a, h + z)
        return 2 * k * (2 * l - L0) * (h + z) / l - m * G

    z = brentq(balance, 0.0, 0.1)
    assert -r.q[-1, 0] == pytest.approx(z, rel=1e-5)
    np.testing.assert_allclose(r.contact_force[-1, 0], [0.0, 0.0, m * G], atol=1e-5 * m * G)


def test_belt_pretension_and_slack(small):
    cm = small["slide_g"]
    sim = Simulator(cm, integrator="rk4", dt=1e-4)
    up = lambda **kw: Environment(points={"eye": ("block", (0.0, 0.0, 0.0))},  # noqa: E731
                                  belts=[Belt(path=["eye", Anchor((0.0, 0.0, 0.5))], **kw)])
    r = sim.run(1e-3, q0=[0.0], environment=up(pretension=30.0, strain_stiffness=1e5), record_every=1e-3)
    assert r.contact_force[0, 0, 2] == pytest.approx(30.0, rel=1e-9)
    loose = sim.run(1e-3, q0=[0.0], environment=up(slack=0.01), record_every=1e-3)
    assert loose.contact_force[0, 0, 2] == 0.0


# -- moving frames -------------------------------------------------------------------------------
def test_pulse_start_and_continuation(small):
    """A pulse from ``start`` on; past the table's end the frame moves on at its end velocity,
    position and velocity consistent (a block riding on it keeps rising with it)."""
    cm = small["slide_g"]
    m = cm.model.total_mass
    a, start, dur = 2 * G, 0.1, 0.05
    frame = MovingFrame.pulse("lift", peak=a, duration=dur, shape="rect", start=start, total=dur)
    t, pos, vel = frame.tables()
    assert np.all(vel[t < start - 1e-3] == 0.0)
    assert vel[-1, 2] == pytest.approx(a * dur, rel=2e-3)
    plane = ContactPlane(name="floor", frame="lift", damping=30.0)
    env = Environment(points={"p": ("block", (0.0, 0.0, 0.0))}, planes=[plane], frames=[frame])
    d = _hertz_depth(m * G)
    T = 0.6
    r = Simulator(cm, integrator="dopri5", rtol=1e-8, atol=1e-10, h_max=1e-3).run(
        T, q0=[-d], environment=env, record_every=1e-3)
    # before the pulse nothing moves
    assert np.max(np.abs(r.q[r.t < start - 2e-3, 0] + d)) < 1e-9
    # long after the table ends the block rides the frame, which moves on at its end velocity
    v_end = vel[-1, 2]
    expect = pos[-1, 2] + v_end * (T - t[-1]) - d
    assert r.v[-1, 0] == pytest.approx(v_end, rel=1e-3)
    assert r.q[-1, 0] == pytest.approx(expect, abs=2e-4)
    assert r.contact_force[-1, 0, 2] == pytest.approx(m * G, rel=0.02)


# -- bad input -----------------------------------------------------------------------------------
def test_bad_contact_input(small):
    cm = small["slide_g"]
    sim = Simulator(cm, integrator="rk4", dt=1e-3)
    with pytest.raises(ValueError, match="radius"):
        sim.run(0.01, q0=[0.0], environment=Environment(points={"p": ("block", (0, 0, 0), 0.0)}, planes=[Ground()]))
    with pytest.raises(ValueError, match="radius"):
        sim.run(0.01, q0=[0.0], environment=Environment(points={"p": ("block", (0, 0, 0), -0.01)}, planes=[Ground()]))
    with pytest.raises(ValueError, match="'thorax'"):
        sim.run(0.01, q0=[0.0], environment=Environment(points={"p": ("thorax", (0, 0, 0))}))
    belt = Belt(path=[Anchor((0, 0, 1)), "nowhere"])
    with pytest.raises(ValueError, match="nowhere"):
        sim.run(0.01, q0=[0.0], environment=Environment(points={"p": ("block", (0, 0, 0))}, belts=[belt]))
    with pytest.raises(ValueError, match="extent"):
        sim.run(0.01, q0=[0.0], environment=Environment(points={"p": ("block", (0, 0, 0))},
                                                         planes=[ContactPlane(extent=(0.1, -1.0))]))
    with pytest.raises(ValueError, match="start"):
        MovingFrame.pulse("f", peak=1.0, duration=0.1, start=-1.0)
    with pytest.raises(ValueError, match="harness 'belt'"):
        Environment.seated(cm, harness="belt")
    with pytest.raises(ValueError, match="seat 'sofa'"):
        Environment.seated(cm, seat="sofa")


# -- the default body ------------------------------------------------------------------------------
def test_default_subject_has_contact_spheres_on_every_body(full_body):
    m = full_body.model
    sites = contact_sites(m)
    assert len(sites) >= 60
    bodies = {b for b, _, _ in sites.values()}
    for b in ("pelvis", "head", "T8", "L3", "scapula_l", "upper_arm_r", "forearm_l", "hand_r", "thigh_l",
              "shank_r", "foot_l", "toes_r"):
        assert b in bodies, b
    for name in ("l.heel", "r.mt1", "l.mt5", "r.toe_tip", "l.knee", "r.ischium", "sacrum", "back.T8", "l.scapula",
                 "r.elbow", "l.hand", "l.shoulder", "head.occiput", "head.forehead", "head.chin", "r.thigh_back"):
        assert name in sites, name
    radii = np.array([r for _, _, r in sites.values()])
    assert np.sum(radii > 0) >= 50 and np.all(radii >= 0) and radii.max() < 0.1
    # sized from the subject: a taller subject has larger spheres
    from hbe_sym.body.subject import Subject
    tall = contact_sites(Subject(height=1.95).model())
    assert tall["head.occiput"][2] == pytest.approx(sites["head.occiput"][2] * 1.95 / 1.75, rel=1e-9)


def test_passive_body_falls_and_lies_on_the_ground(full_body):
    """A passive body (no muscles) dropped from standing tips over and comes to rest lying on the
    ground: no contact sphere more than 1 cm into it at any record, the energy falls (beyond the
    friction and damping work's small rounding), and at rest the ground carries the weight."""
    cm, m = full_body, full_body.model
    env = Environment.lying(damping=20.0, friction=0.8)
    q0 = cm.standing_pose()
    # a small forward lean starts the fall
    q0[m.coordinate_id("pelvis_ry")] = 0.05
    sim = Simulator(cm, integrator="implicit", dt=5e-4)
    r = sim.run(3.0, q0=q0, environment=env, record_every=0.01)
    names = r.point_names
    sites = contact_sites(m)
    rad = np.array([sites[n][2] for n in names])
    body = np.array([m.body_id(sites[n][0]) for n in names])
    pos = np.array([sites[n][1] for n in names])
    # the total energy: kinetic + gravitational (Result.energy) + the elastic energy of the passive
    # joint springs (each a function of its own coordinate: -int_0^q f(s) ds by Gauss-Legendre)
    # and of the contacts (k d^(e+1) / (e+1))
    law = _passive_law(cm)
    xg, wg = np.polynomial.legendre.leggauss(16)
    worst, total = 0.0, []
    for k in range(len(r.t)):
        q = r.q[k]
        oMi = cm.forward_kinematics(q)
        P = np.einsum("nij,nj->ni", oMi[body, :3, :3], pos) + oMi[body, :3, 3]
        worst = max(worst, float(np.max(rad - P[:, 2])))
        joints = -sum(0.5 * wk * (law(0.5 * (xk + 1) * q) * q).sum() for xk, wk in zip(xg, wg))
        total.append(r.energy[k] + joints + env.planes[0].spring_energy(rad - P[:, 2]).sum())
    # (without the tissue's bottoming out at 8 mm (Ground) the left fifth metatarsal head went
    # 1.04 cm in at 0.64 s, as the body pivots over its stiff legs)
    print(f"\nfalling body: deepest contact {worst * 100:.2f} cm")
    assert worst < 0.010, f"a body surface went {worst * 100:.2f} cm into the ground"
    # it fell: the pelvis is low, and it lies on many spheres
    assert r.q[-1, m.coordinate_id("pelvis_tz")] < 0.35
    loaded = np.sum(r.contact_force[-1, :, 2] > 1.0)
    assert loaded >= 6
    # the energy decreases at every record (dampers, contact damping and friction only take
    # energy; the springs only store it), and the fall released at least m g 0.5 m
    total = np.array(total)
    assert np.all(np.diff(total) < 1e-6 * total[0]), f"energy rose by {np.diff(total).max():.3g} J"
    assert total[-1] < total[0] - 0.5 * m.total_mass * G * 0.5
    # at rest: the ground carries the weight
    W = m.total_mass * G
    # (measured 0.06 rad/s after 3 s with the charts' skeleton: the arms still settling)
    assert np.max(np.abs(r.v[-1])) < 0.1
    np.testing.assert_allclose(r.contact_force[-20:].sum(axis=1)[:, 2], W, rtol=0.03)
