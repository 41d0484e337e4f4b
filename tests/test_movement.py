"""Movements judged in the world (hbe_sym.scenarios.movement): a fall is seen whatever the
joint-space efficiency says, the support margin has its closed forms, the planted reference
undoes a rigid move of the root, and the scenarios check their input."""

from __future__ import annotations

import numpy as np
import pytest

from hbe_sym import scenarios
from hbe_sym.control import Reference, SpinalReflexes, Tracking
from hbe_sym.scenarios import movement as mv
from hbe_sym.sim import Simulator, settled_on_ground

G = 9.80665


# -- the support polygon ------------------------------------------------------------------------
def test_support_margin_closed_forms():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [1, 0.5]])  # inner and edge points too
    assert mv.support_margin([0.5, 0.5], square) == pytest.approx(0.5)
    assert mv.support_margin([0.9, 0.5], square) == pytest.approx(0.1)
    assert mv.support_margin([2.0, 0.5], square) == pytest.approx(-1.0)
    assert mv.support_margin([2.0, 2.0], square) == pytest.approx(-np.sqrt(2.0))
    # one support point, and two (a segment): never inside
    assert mv.support_margin([3.0, 4.0], [[0.0, 0.0]]) == pytest.approx(-5.0)
    assert mv.support_margin([0.5, 1.0], [[0.0, 0.0], [1.0, 0.0]]) == pytest.approx(-1.0)
    assert mv.support_margin([0.5, 0.0], [[0.0, 0.0], [1.0, 0.0], [0.5, 0.0]]) == pytest.approx(0.0)
    assert np.isnan(mv.support_margin([0.0, 0.0], np.zeros((0, 2))))


def test_planted_reference_undoes_a_rigid_move_of_the_root(full_body):
    cm, m = full_body, full_body.model
    q0 = settled_on_ground(cm, passive=True)
    sites = mv.contact_sites(m)
    feet = [sites[f"{s}.{p}"][:2] for s in ("l", "r") for p in ("heel", "mt1", "mt5", "toe_tip")]
    o = cm.forward_kinematics(q0)
    f0 = np.array([o[m.body_id(b), :3, :3] @ p + o[m.body_id(b), :3, 3] for b, p in feet])
    qq = np.repeat(q0[None], 3, axis=0)
    qq[1, m.coordinate_id("pelvis_tz")] += 0.3
    qq[1, m.coordinate_id("pelvis_rz")] += 0.5
    qq[2, m.coordinate_id("pelvis_tx")] -= 0.2
    qq[2, m.coordinate_id("pelvis_ry")] += 0.2
    qp = mv._planted(cm, qq, f0, feet)
    assert np.abs(qp - q0).max() < 1e-12
    # a lifted foot is not the stance foot: with the left knee flexed the right foot stays put
    qk = q0.copy()
    qk[m.coordinate_id("hip_l_ry")] -= 0.6
    qk[m.coordinate_id("knee_l_ry")] += 1.0
    qp = mv._planted(cm, qk[None], f0, feet)[0]
    o = cm.forward_kinematics(qp)
    right = np.array([o[m.body_id(b), :3, :3] @ p + o[m.body_id(b), :3, 3] for b, p in feet[4:]])
    np.testing.assert_allclose(right, f0[4:], atol=1e-9)


# -- a fall is seen -----------------------------------------------------------------------------
def test_a_passive_body_falls_and_the_report_says_when(full_body):
    """No control: the body folds and drops; the report flags the fall, its time and reason,
    while a standing record before it has the centre of mass over the feet."""
    cm = full_body
    q0 = settled_on_ground(cm, passive=True)
    r = Simulator(cm, integrator="implicit", dt=5e-4).run(1.5, q0=q0, record_every=0.01)
    rep = mv.movement_report(cm, r)
    assert rep["fell"] is True and 0.05 < rep["fell_time"] < 1.5, rep
    assert rep["fell_reason"]
    # at the start it stands on both feet, the ground carrying its weight
    assert rep["com_margin"][0] > 0.01
    grf0 = r.contact_force[0, :, 2].sum() / (cm.model.total_mass * G)
    assert grf0 == pytest.approx(1.0, abs=0.02)


def test_held_posture_does_not_fall(full_body):
    """The cerebellar controller holding the settled posture (torque-driven, root and discs
    passive): 1 s on the ground without falling, the centre of mass inside the support, the
    ground carrying the weight, torques within the subject's strengths."""
    sc = scenarios.stand(full_body, duration=1.0, noise=0.0)
    rep = sc.report
    assert rep["fell"] is False, rep
    assert rep["com_margin_min"] > 0.01
    assert rep["peak_grf_bw"] == pytest.approx(1.0, abs=0.1)
    assert rep["strength_use_max"] < 1.0
    assert rep["sway_rms"] < 0.01 and rep["com_sway_rms"] < 0.01


def test_quiet_stance_survives_sway_noise_and_a_push(full_body):
    """Quiet stance (the centre of mass 5 cm in front of the ankles) held by the torque-driven
    posture tracking: 2 N s^½ of sway noise on the root and a 0.1 s forward push of 15 % of the
    body weight at the pelvis at 1 s; standing 3 s later. (From the standing pose itself, whose
    centre of mass lies 3 cm in front of the heels, the same noise topples it in 2 s.)"""
    cm = full_body
    W = cm.model.total_mass * G
    sc = scenarios.stand(cm, duration=4.0, noise=2.0, push=(1.0, 0.15 * W, 0.1, "forward"), seed=3)
    rep = sc.report
    print(f"\nstand 4 s, 2 N s^1/2 and a 15 % BW push: fell {rep['fell']}, com margin min "
          f"{rep['com_margin_min'] * 100:.1f} cm, COP sway RMS {rep['sway_rms'] * 1000:.1f} mm, "
          f"com sway RMS {rep['com_sway_rms'] * 1000:.1f} mm, torque/strength {rep['strength_use_max']:.2f} "
          f"({rep['strength_use_joint']})")
    assert rep["fell"] is False, rep
    assert rep["trunk_tilt_max_deg"] < 15.0
    assert rep["t_end"] == pytest.approx(4.0)


def test_quiet_stance_puts_the_centre_of_mass_ahead_of_the_ankles(full_body):
    from hbe_sym.sim import quiet_stance

    cm, m = full_body, full_body.model
    q = quiet_stance(cm, com_ahead=0.05)
    o = cm.forward_kinematics(q)
    ankle = o[[m.body_id("foot_l"), m.body_id("foot_r")], :3, 3].mean(axis=0)
    # settled (the discs loaded, the root pitched to put the pressure under the mass): within 5 mm
    assert cm.com(q)[0] - ankle[0] == pytest.approx(0.05, abs=0.005)
    assert q[m.coordinate_id("ankle_l_ry")] < -0.02   # dorsiflexed
    with pytest.raises(ValueError, match="com_ahead"):
        quiet_stance(cm, com_ahead=0.5)


def test_full_score_in_joint_space_but_fallen_in_the_world(full_body):
    """The README's jump-kick: the joint-space efficiency is ~100 % while the body falls over;
    the report must say it fell and give a world efficiency far below the joint one."""
    cm = full_body
    sc = scenarios.jump_kick(cm, duration=1.3)
    rep = sc.report
    print(f"\njump-kick, torque-driven: efficiency {rep['efficiency']:.2f} %, world {rep['efficiency_world']:.1f} %, "
          f"fell {rep['fell']} at {rep['fell_time']} s ({rep['fell_reason']}), peak GRF {rep['peak_grf_bw']:.1f} BW, "
          f"strength use {rep['strength_use_max']:.2f} ({rep['strength_use_joint']})")
    assert rep["efficiency"] > 99.0
    assert rep["fell"] is True
    assert rep["efficiency_world"] < rep["efficiency"] - 20


# -- input --------------------------------------------------------------------------------------
@pytest.mark.parametrize("push, what", [((0.5, 100.0, 0.1, "up"), "direction"),
                                        ((0.5, -100.0, 0.1, "forward"), "force"),
                                        ((0.5, 100.0), "push"),
                                        ("0.5,100,x,forward", "push"),
                                        ((0.5, 100.0, 0.1, (0.0, 0.0)), "direction")])
def test_stand_push_bad_input(full_body, push, what):
    with pytest.raises(ValueError, match=what):
        scenarios.stand(full_body, duration=0.1, push=push)


def test_push_table_is_a_force_at_the_pelvis(full_body):
    m = full_body.model
    t, vals = mv._push_table(m, "0.5,115,0.1,left", 2.0)
    iy = m.coordinate_id("pelvis_ty")
    on = (t > 0.5) & (t <= 0.6 + 1e-12)
    assert np.all(vals[on, iy] == 115.0) and np.all(vals[~on, iy] == 0.0)
    assert np.count_nonzero(vals[:, [i for i in range(m.nv) if i != iy]]) == 0


def test_movement_scenarios_are_listed():
    for name in ("stand", "squat", "step", "jump-kick"):
        assert name in scenarios.SCENARIOS


# -- the balance layer --------------------------------------------------------------------------
def test_balance_bad_input():
    from hbe_sym.control import Balance

    for kw, what in ((dict(ankle=-1.0), "ankle"), (dict(hip=float("nan")), "hip"), (dict(omega0=0.0), "omega0"),
                     (dict(target=(0.0, 0.0, 0.0)), "target")):
        with pytest.raises(ValueError, match=what):
            Balance(**kw)


def test_balance_shifts_the_ankle_references_by_the_capture_point_error(full_body):
    """A steady 40 N forward push at the pelvis for 1.4 s, the posture held by the torque-driven
    tracking with and without the capture-point layer: the layer shifts the ankles' references
    by gain x (xi - target), xi computed here from the recorded centre of mass and its velocity
    (exact records, not differenced), so at the quasi-static end the balanced run's ankles sit
    that much further plantar-flexed than the held run's (the servo's own error is common to
    both); at rest, with nothing pushing, the layer changes nothing. (What it does to the body:
    the centre of mass then ends further FORWARD, 8.6 mm against 2.7 mm: the heels rise with
    the plantar flexion instead of the body tilting back; docs/movement.md.)"""
    from hbe_sym.control import Balance
    from hbe_sym.sim import quiet_stance

    cm, m = full_body, full_body.model
    q0 = quiet_stance(cm, passive=True)
    rot = [n for n in m.coordinate_names if n[-2] == "r" and not n.startswith("pelvis_")]
    idx = [m.coordinate_id(n) for n in rot]
    ref = Reference(t=[0.0, 2.0], q=np.repeat(q0[idx][None], 2, axis=0), at_rest=True)
    t = np.array([0.0, 0.1, 0.1001, 2.0])
    tau = np.zeros((4, m.nv))
    tau[2:, m.coordinate_id("pelvis_tx")] = 40.0
    bal = Balance(ankle=0.3)
    runs = {}
    for on in (False, True):
        for push in (None, (t, tau)):
            tr = Tracking.critically_damped(rot, ref, omega=30.0, balance=bal if on else None)
            runs[on, push is not None] = Simulator(cm, integrator="implicit", dt=2.5e-4).run(
                1.5, q0=q0, tau=push, tracking=tr, reflexes=SpinalReflexes(), record_every=0.01)
    # at rest the layer is idle
    np.testing.assert_allclose(runs[True, False].q, runs[False, False].q, atol=1e-7)
    held, balanced = runs[False, True], runs[True, True]
    cfg = bal.config(cm, q0)
    _, gain = bal.feeds(cm, q0, [m.coordinate_id("ankle_l_ry")])
    M = m.total_mass
    c = np.einsum("b,bk->k", m.body_mass, balanced.body_com[-1]) / M
    cv = np.einsum("b,bk->k", m.body_mass, balanced.body_com_velocity[-1]) / M
    xi = c[0] + cv[0] / cfg["bal_omega0"]
    expect = gain[0] * (xi - cfg["bal_px"])
    ia = m.coordinate_id("ankle_l_ry")
    shift = balanced.q[-1, ia] - held.q[-1, ia]
    print(f"\n40 N push: ankle shift {np.degrees(shift):.3f} deg, gain x capture-point error {np.degrees(expect):.3f} deg")
    assert expect > 1e-3
    assert shift == pytest.approx(expect, rel=0.3)
