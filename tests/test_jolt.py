"""The SE(3)-jolt (the joint wrenches' time rate) and the recorded body accelerations.

Both are exact forward-mode derivatives along the flow inside the compiled run; here they meet
(i) a closed form (a body under a force ramp: the jolt is the ramp's slope) and (ii) central
differences of the recorded wrenches and velocities at 1e-5 s, on small models with passive
forces, muscles, prescribed forces and contacts, and on the full body."""

from __future__ import annotations

import numpy as np
import pytest

import hbe_sym
from hbe_sym.body.model import BodySpec, Model
from hbe_sym.sim import ContactPlane, Environment, Simulator

H = 1e-5


def _central(x, h=H):
    return (x[2:] - x[:-2]) / (2 * h)


def _rel(a, b):
    scale = np.abs(b).max()
    assert scale > 0, "vacuous comparison: the reference is zero"
    return np.abs(a - b).max() / scale


@pytest.fixture(scope="module")
def slider(small_cache):
    # one body on a vertical slider: the joint passes exactly the applied force
    m = Model.from_bodies([BodySpec("block", "world", "slide", free=("tz",), mass=2.0,
                                    inertia=np.diag([0.01, 0.02, 0.03]))], name="slider_tz")
    return hbe_sym.build(m, cache=small_cache)


def test_jolt_of_a_force_ramp_is_its_slope(slider):
    slope = 40.0  # N/s
    sim = Simulator(slider, integrator="rk4", dt=1e-4)
    r = sim.run(0.2, q0=np.zeros(1), record_every=1e-3, environment=Environment.none(), record_jolt=True,
                tau=(np.array([0.0, 0.2]), np.array([[0.0], [slope * 0.2]])))
    jz = r.joint_jolt[:, 0, 2]
    # force along the slider: the applied force; its rate: the slope, at every record inside the ramp
    assert np.abs(r.joint_wrench[:, 0, 2] - slope * r.t).max() < 1e-9 * slope
    assert np.allclose(jz[:-1], slope, rtol=1e-12, atol=0)
    # the other components carry no load and no rate
    assert np.abs(r.joint_jolt[:, 0, [0, 1, 3, 4, 5]]).max() < 1e-9


@pytest.fixture(scope="module")
def leg(compiled_small):
    return compiled_small["planar_leg"]


def _leg_run(cm, contact: bool, **kw):
    m = cm.model
    rot = m.coord_rotational
    passive = {"stiffness": np.where(rot, 5.0, 2e4), "damping": np.where(rot, 0.5, 50.0),
               "F0_pos": 40.0, "F0_neg": 30.0}
    sim = Simulator(cm, integrator="rk4", dt=H, passive=passive)
    q0 = np.array([0.3, 0.0, -0.6, 0.25])
    stim = (np.array([0.0, 0.02]), np.array([np.full(sim.nmuscle, 0.05), np.linspace(0.1, 0.6, sim.nmuscle)]))
    tau = (np.array([0.0, 0.02]), np.array([np.zeros(m.nv), [3.0, 0.0, -2.0, 1.0]]))
    env = Environment.none()
    if contact:
        # the foot's sole point pressed into a compliant wall in front of it
        oMi = cm.forward_kinematics(q0)
        foot = m.body_id("foot")
        r_loc = np.array([0.1, 0.0, -0.02])
        x = oMi[foot][:3, :3] @ r_loc + oMi[foot][:3, 3]
        env = Environment(points={"sole": ("foot", r_loc)},
                          planes=[ContactPlane("wall", origin=x + [-0.003, 0.0, 0.0], normal=(-1.0, 0.0, 0.0),
                                               stiffness=2e5, damping=0.5, friction=0.5)])
    return sim.run(0.02, q0=q0, record_every=H, environment=env, stimulation=stim, tau=tau, record_jolt=True,
                   activation0=0.05, **kw)


@pytest.mark.parametrize("contact", [False, True], ids=["free", "contact"])
def test_jolt_equals_central_differences_of_the_wrench(leg, contact):
    r = _leg_run(leg, contact)
    if contact:
        assert np.abs(r.contact_force).max() > 10.0, "the contact must carry load for the test to mean anything"
    J, W = r.joint_jolt, r.joint_wrench
    assert np.abs(J).max() > 1.0 and not np.allclose(J, W)
    assert _rel(J[1:-1], _central(W)) < 1e-4


def test_body_accelerations_are_exact(leg):
    r = _leg_run(leg, True)
    # against central differences at 1e-5 s (their own error, O(h²), is about 1e-5 here: the
    # stiff contact; halving h quarters it)
    assert _rel(r.body_com_acceleration[1:-1], _central(r.body_com_velocity)) < 1e-4
    assert _rel(r.body_angular_acceleration[1:-1], _central(r.body_angular_velocity)) < 1e-4
    assert _rel(r.body_com_velocity[1:-1], _central(r.body_com)) < 1e-5
    # the recorded COM is the model's own
    k = len(r) // 2
    com = np.array([leg.forward_kinematics(r.q[k])[i][:3, :3] @ leg.model.body_com[i]
                    + leg.forward_kinematics(r.q[k])[i][:3, 3] for i in range(leg.model.nbody)])
    assert np.abs(com - r.body_com[k]).max() < 1e-12
    mot = r.body_motion("foot")
    assert mot["com_acceleration"].shape == (len(r), 3)
    with pytest.raises(KeyError, match="did you mean"):
        r.body_motion("fot")


def test_jolt_refuses_force_rates_it_does_not_derive(leg):
    from hbe_sym.control import Reference, Tracking

    m = leg.model
    ref = Reference([0.0, 1.0], np.zeros((2, 1)), at_rest=True)
    sim = Simulator(leg, integrator="rk4", dt=1e-4)
    with pytest.raises(ValueError, match="force-driven tracking"):
        sim.run(0.01, tracking=Tracking([m.coordinate_names[0]], ref), record_jolt=True,
                environment=Environment.none())


def test_result_with_jolt_saves_and_loads(leg, tmp_path):
    from hbe_sym.sim import Result

    r = _leg_run(leg, False).slice(0.0, 0.001)
    r.save(tmp_path / "r.npz")
    back = Result.load(tmp_path / "r.npz")
    assert np.array_equal(back.joint_jolt, r.joint_jolt) and np.array_equal(back.body_com_acceleration,
                                                                              r.body_com_acceleration)
    assert back.body_names == r.body_names


@pytest.mark.slow
def test_full_body_jolt_equals_central_differences(full_body):
    # the body starts with unloaded discs, whose kHz transient makes the wrench change by a
    # quarter in 1e-5 s: record at 1e-6 s and compare with Richardson-extrapolated central
    # differences (fourth order)
    cm, h = full_body, 1e-6
    sim = Simulator(cm, integrator="rk4", dt=h)
    r = sim.run(5e-4, q0=cm.standing_pose(), record_every=h, environment=Environment.none(), stimulation=0.2,
                activation0=0.05, record_jolt=True)
    J, W = r.joint_jolt, r.joint_wrench
    assert np.abs(J).max() > 10.0

    def d4(x):
        return (4 * (x[3:-1] - x[1:-3]) / (2 * h) - (x[4:] - x[:-4]) / (4 * h)) / 3

    assert _rel(J[2:-2], d4(W)) < 1e-4
    # the head's acceleration, as HIC reads it
    head = r.body_motion("head")
    assert _rel(head["com_acceleration"][2:-2], d4(head["com_velocity"])) < 1e-4
