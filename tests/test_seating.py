"""Seats, harnesses and the seated settle on the default body (issue 8, section 3).

Checks: the settle is a static equilibrium (the cushions, foot plate and belts carry the weight
exactly in the static problem); sitting still for 1 s with the settled muscle tone, the seat,
foot plate and belts carry the weight within 2 % and the pelvis moves less than 5 mm; a 5 g
upward seat pulse transmits m (g + a) through the seat within 3 % once the cushion has settled;
a 3-point belt holds the body against a 10 g forward deceleration (the torso's excursion is
reported); bad input and a settle that cannot converge raise, naming the culprit.
"""

from __future__ import annotations

import numpy as np
import pytest

from hbe_sym.sim import (Anchor, Belt, Environment, EnvironmentError, HARNESSES, MovingFrame, Simulator,
                         settled_in_seat)
from hbe_sym.sim.environment import contact_sites
from hbe_sym.sim.seating import static_point_forces

G0 = 9.81


def _site_world(cm, q, name):
    m = cm.model
    b, p, _ = contact_sites(m)[name]
    T = cm.forward_kinematics(q)[m.body_id(b)]
    return T[:3, :3] @ p + T[:3, 3]


@pytest.fixture(scope="module")
def car(full_body):
    env = Environment.seated(full_body, seat="car", harness="3-point")
    return env, settled_in_seat(full_body, env)


def test_settle_is_a_static_equilibrium(full_body, car):
    cm, m = full_body, full_body.model
    env, st = car
    W = m.total_mass * G0
    assert st.residual < 1e-7
    _, _, F, loads = static_point_forces(env, cm, st.q)
    # the root's balance: every support together carries the weight, no net horizontal force
    np.testing.assert_allclose(F.sum(axis=0), [0.0, 0.0, W], atol=1e-6 * W)
    # the seat pan (with its side bolsters) carries most of it, the feet some, the backrest
    # holds the reclined trunk, the bolsters squeeze alike from both sides
    pan = loads["seat_pan"] + loads["pan_bolster_l"] + loads["pan_bolster_r"]
    assert pan[2] > 0.5 * W
    assert abs(pan[1]) < 0.02 * W
    assert 0.05 * W < loads["foot_plate"][2] < 0.4 * W
    assert loads["backrest"][0] > 0.0
    assert loads["lap"] == pytest.approx(10.0) and loads["shoulder"] == pytest.approx(10.0)
    # the muscles can hold the pose
    assert st.effort < 1.0


def test_sitting_still(full_body, car):
    """1 s in the car seat with the settled tone: the seat, foot plate and belts carry the weight
    within 2 % at every record, the pelvis moves less than 5 mm."""
    cm, m = full_body, full_body.model
    env, st = car
    W = m.total_mass * G0
    sim = Simulator(cm, integrator="implicit", dt=5e-4)
    r = sim.run(1.0, q0=st.q, activation0=st.activation, stimulation=st.activation, environment=env,
                record_every=0.01)
    total = r.contact_force.sum(axis=1)
    np.testing.assert_allclose(total[:, 2], W, rtol=0.02)
    pelvis = np.array([_site_world(cm, q, "sacrum") for q in r.q])
    moved = np.linalg.norm(pelvis - pelvis[0], axis=1).max()
    assert moved < 5e-3, f"the pelvis moved {moved * 1e3:.2f} mm"


def test_sitting_still_after_a_nudge(full_body, car):
    """The seated equilibrium is stable: nudged forward and sideways at 3 cm/s, the body settles
    back into the seat (the supports carry the weight within 2 % over the last half second, the
    pelvis within 5 mm of where it sat) and every coordinate comes to rest, the arms held by
    their stretch reflexes (SeatedState.arm_reflexes)."""
    cm, m = full_body, full_body.model
    env, st = car
    W = m.total_mass * G0
    v0 = np.zeros(m.nv)
    v0[m.coordinate_id("pelvis_tx")] = v0[m.coordinate_id("pelvis_ty")] = 0.03
    r = Simulator(cm, integrator="implicit", dt=5e-4).run(1.0, q0=st.q, v0=v0, activation0=st.activation,
                                                        stimulation=st.activation, environment=env,
                                                        record_every=0.01, reflexes=st.arm_reflexes())
    late = r.t >= 0.5
    np.testing.assert_allclose(r.contact_force[late].sum(axis=1)[:, 2], W, rtol=0.02)
    pelvis = np.array([_site_world(cm, q, "sacrum") for q in r.q])
    assert np.linalg.norm(pelvis - pelvis[0], axis=1).max() < 5e-3
    # every coordinate comes to rest, the arms included (measured 0.03 rad/s between 0.8 and
    # 1.0 s with the default gains; without the arm reflexes the glenohumeral axial rotation
    # drifts at 1.5 rad/s after 1 s)
    assert np.abs(r.v[-1]).max() < 0.1


def test_seat_pulse_transmits_m_g_plus_a(full_body):
    """An ejection seat driven 5 g upward (a 60 ms raised-cosine onset from t = 0.05 s, then a
    plateau), the pilot braced for it (SeatedState.braced: the settled holding activations scaled
    with the load factor) with the forearms on the seat's armrests: once the occupant has
    settled into the cushion (from 0.19 s, 80 ms into the plateau), the seat (pan, bolsters,
    back, armrests, foot plate and harness, all on the seat frame) transmits m (g + a): within 3 %
    on average over the plateau, every record within 6 % (measured: mean +1.5 %, records
    1.002-1.040). Unbraced, held by its 1 g tone, the occupant does not move with the seat: its
    arms and head drop and are caught late (mean +5.5 %, records 0.96-1.43; docs/seating.md)."""
    cm, m = full_body, full_body.model
    a = 5 * G0
    t = np.linspace(0.0, 0.4, 801)
    onset = np.clip((t - 0.05) / 0.06, 0.0, 1.0)
    acc = a * 0.5 * (1.0 - np.cos(np.pi * onset))
    frame = MovingFrame("seat", t=t, acceleration=np.c_[0 * t, 0 * t, acc])
    env = Environment.seated(cm, seat="ejection", harness="5-point", frame=frame, armrests=True)
    assert {"armrest_l", "armrest_r"} <= {p.name for p in env.planes}
    st = settled_in_seat(cm, env)
    ts, S = st.braced(env)
    # the brace: the tone before the pulse, the holding activations times 6 on the plateau
    np.testing.assert_allclose(S[0], st.activation, atol=1e-3)
    late = np.searchsorted(ts, 0.2)
    np.testing.assert_allclose(S[late], np.clip(st.activation + 5.0 * st.holding, 0, 1), atol=2e-3)
    target = m.total_mass * (G0 + a)
    W = m.total_mass * G0
    settled = None
    for label, stim in (("braced", (ts, S)), ("unbraced", st.activation)):
        r = Simulator(cm, integrator="implicit", dt=5e-4).run(0.35, q0=st.q, activation0=st.activation,
                                                            stimulation=stim, environment=env,
                                                            record_every=2e-3, reflexes=st.arm_reflexes())
        fz = r.contact_force.sum(axis=1)[:, 2]
        assert fz[0] == pytest.approx(W, rel=0.02)
        settled = (r.t >= 0.19) & (r.t <= 0.35)
        ratio = fz[settled] / target
        print(f"\n5 g seat pulse, {label}: the seat's force over m (g + a) from 0.19 s: mean {ratio.mean():.4f}, "
              f"records {ratio.min():.3f}-{ratio.max():.3f}")
        if label == "braced":
            assert ratio.mean() == pytest.approx(1.0, abs=0.03)
            np.testing.assert_allclose(ratio, 1.0, atol=0.06)
        else:
            # the unbraced occupant lags the seat: the check above would fail
            assert abs(ratio.mean() - 1.0) > 0.03 or np.abs(ratio - 1.0).max() > 0.06


def test_braced_refuses_a_pulse_across_gravity(full_body, car):
    env, st = car
    frame = MovingFrame.pulse("seat", peak=10 * G0, duration=0.1, direction=(-1.0, 0.0, 0.0), shape="rect",
                              start=0.02, total=0.2)
    env2 = Environment.seated(full_body, seat="car", harness="3-point", frame=frame)
    with pytest.raises(ValueError, match="not along gravity"):
        st.braced(env2)
    with pytest.raises(ValueError, match="no frame 'sled'"):
        st.braced(env2, frame="sled")
    with pytest.raises(ValueError, match="lead"):
        st.braced(env2, lead=-1.0)
    with pytest.raises(ValueError, match="seat 'car' has no armrests"):
        Environment.seated(full_body, seat="car", armrests=True)
    assert not any(p.name.startswith("armrest") for p in Environment.seated(full_body, seat="ejection").planes)


def test_three_point_belt_holds_against_10g(full_body, car):
    """A car decelerating at 10 g for 0.1 s from 35 km/h: the 3-point belt holds the occupant; the
    torso's (sternum's) forward excursion relative to the seat is reported."""
    cm, m = full_body, full_body.model
    _, st0 = car
    v0 = 35 / 3.6
    frame = MovingFrame.pulse("seat", peak=10 * G0, duration=0.1, direction=(-1.0, 0.0, 0.0), shape="rect",
                              start=0.02, total=0.2, velocity0=(v0, 0.0, 0.0))
    env = Environment.seated(cm, seat="car", harness="3-point", frame=frame)
    st = settled_in_seat(cm, env, q=st0.q)
    v_init = np.zeros(m.nv)
    v_init[m.coordinate_id("pelvis_tx")] = v0
    r = Simulator(cm, integrator="implicit", dt=2.5e-4).run(0.25, q0=st.q, v0=v_init, activation0=st.activation,
                                                          stimulation=st.activation, environment=env,
                                                          record_every=2e-3)
    seat_x = np.array([env.frame_state("seat", t)[0][0] for t in r.t])
    chest = np.array([_site_world(cm, q, "sternum")[0] for q in r.q]) - seat_x
    pelvis = np.array([_site_world(cm, q, "sacrum")[0] for q in r.q]) - seat_x
    excursion = float(np.max(chest - chest[0]))
    print(f"\n10 g, 0.1 s, 3-point belt: torso (sternum) forward excursion {excursion * 100:.1f} cm, "
          f"pelvis {np.max(pelvis - pelvis[0]) * 100:.1f} cm")
    # held: the torso moves forward into the belt, but stays within a belted occupant's range
    assert 0.02 < excursion < 0.35
    assert np.max(pelvis - pelvis[0]) < 0.15
    # and it was stopped with the car: 0.15 s after the pulse the pelvis moves with the seat up
    # to a rebound far below the impact speed
    vx = r.v[-1, m.coordinate_id("pelvis_tx")]
    assert abs(vx - (v0 - 10 * G0 * 0.1)) < 0.1 * v0
    # the belts carried the load: the shoulder belt's via points took kilonewtons
    k = r.point_names.index("l.clavicle")
    assert np.max(np.linalg.norm(r.contact_force[:, k], axis=1)) > 1e3


def test_seated_bad_input(full_body):
    cm = full_body
    for h in HARNESSES:
        assert Environment.seated(cm, harness=h).belts
    with pytest.raises(ValueError, match="harness '4-point'"):
        Environment.seated(cm, harness="4-point")
    # a belt over a point of a body the model does not have
    env = Environment.seated(cm, harness="lap")
    env.belts.append(Belt(path=[Anchor((0.0, 0.0, 1.0)), "ghost"], name="extra"))
    env.points = {"ghost": ("tail", (0.0, 0.0, 0.0)),
                  **{n: (b, p, r) if r > 0 else (b, p) for n, (b, p, r) in contact_sites(cm.model).items()}}
    with pytest.raises(ValueError, match="'tail'"):
        settled_in_seat(cm, env)


def test_settle_that_cannot_converge_says_so(full_body):
    """Without pan and foot plate nothing carries the body: the settle raises with its residual."""
    cm = full_body
    env = Environment.seated(cm, seat="car", harness=None)
    env.planes = [p for p in env.planes if p.name in ("backrest", "headrest")]
    with pytest.raises(EnvironmentError, match="did not converge: residual"):
        settled_in_seat(cm, env, max_nfev=20)
