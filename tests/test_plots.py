"""Result.plot and the report's figures: each plotted line is the recorded channel (or the
criterion's curve computed by hbe_sym.injury), each threshold is drawn at its published value,
the risk marker sits on the published risk curve at the run's value."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

from dataclasses import replace  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from hbe_sym import injury  # noqa: E402
from hbe_sym.report import figures  # noqa: E402
from hbe_sym.report.limits import LIMITS  # noqa: E402
from hbe_sym.sim import Environment, Simulator  # noqa: E402


@pytest.fixture(scope="module")
def stand(full_body):
    # 50 ms of standing on the ground with the jolt recorded: every channel the plots read
    sim = Simulator(full_body, integrator="implicit", dt=5e-4)
    return sim.run(0.05, environment=Environment.standing(), q0=full_body.standing_pose(), record_every=1e-3,
                   record_jolt=True, stimulation=0.05)


def lines(ax) -> dict:
    return {ln.get_label(): ln for ln in ax.get_lines()}


def hlines(ax) -> list:
    # horizontal reference lines (axhline): constant y over the axes' x range in axes coordinates
    return [ln for ln in ax.get_lines() if ln.get_xdata()[0] == 0 and ln.get_xdata()[-1] == 1
            and ln.get_ydata()[0] == ln.get_ydata()[-1]]


def test_angles_and_rates_are_the_recorded_coordinates(stand):
    names = list(stand.coordinate_names)
    fig = stand.plot("angles", joints=["knee_r", "hip_l_rx"])
    (ax,) = fig.axes
    got = lines(ax)
    # a joint's name gives its rotations; a coordinate's name that coordinate
    want = [c for c in names if c.startswith("knee_r_r")] + ["hip_l_rx"]
    assert list(got) == want
    for c in want:
        np.testing.assert_array_equal(got[c].get_xdata(), stand.t)
        np.testing.assert_allclose(got[c].get_ydata(), np.degrees(stand.q[:, names.index(c)]), rtol=1e-15)
    assert ax.get_ylabel() == "deg"
    # rates, and a translation on a panel of its own, in mm/s
    fig = stand.plot("rates", joints=["knee_r_ry", "L5_S1_tz"])
    a1, a2 = fig.axes
    np.testing.assert_allclose(lines(a1)["knee_r_ry"].get_ydata(), np.degrees(stand.v[:, names.index("knee_r_ry")]))
    np.testing.assert_allclose(lines(a2)["L5_S1_tz"].get_ydata(), 1e3 * stand.v[:, names.index("L5_S1_tz")])
    assert (a1.get_ylabel(), a2.get_ylabel()) == ("deg/s", "mm/s")


def test_reaction_forces_sum_the_points_of_each_surface(stand):
    f = stand.contact_force
    feet = [k for k, n in enumerate(stand.point_names) if n.split(".", 1)[1] in ("heel", "mt1", "mt5", "toe_tip")]
    assert feet and len(feet) == len(stand.point_names)   # standing: the foot points only
    got = lines(stand.plot("reactions").axes[0])
    np.testing.assert_allclose(got["feet (ground or foot plate)"].get_ydata(),
                               1e-3 * np.linalg.norm(f[:, feet].sum(axis=1), axis=1), rtol=1e-14)
    np.testing.assert_allclose(got["total"].get_ydata(), 1e-3 * np.linalg.norm(f.sum(axis=1), axis=1), rtol=1e-14)
    # one point's force, in body weights
    one = lines(stand.plot("reactions", points="l.heel", body_weight=700.0).axes[0])["l.heel"]
    np.testing.assert_allclose(one.get_ydata(), np.linalg.norm(f[:, 0], axis=1) / 700.0, rtol=1e-14)
    with pytest.raises(KeyError, match="l.heel"):
        stand.plot("reactions", points="l.hell")


def scrambled(res, seed=0):
    """The run with random joint wrenches and jolts: every component differs from every other,
    so a plot that mixes them up shows."""
    rng = np.random.default_rng(seed)
    return replace(res, joint_wrench=rng.normal(size=res.joint_wrench.shape),
                   joint_jolt=rng.normal(size=res.joint_jolt.shape))


def test_spine_loads_and_the_lumbar_limit(stand):
    res = scrambled(stand)
    fig = res.plot("spine", levels=["L5_S1", "T12_L1"])
    a1, a2, a3 = fig.axes
    w = res.joint_wrench[:, list(res.joint_names).index("L5_S1")]
    np.testing.assert_allclose(lines(a1)["L5_S1"].get_ydata(), 1e-3 * w[:, 2], rtol=1e-15)
    np.testing.assert_allclose(lines(a2)["L5_S1"].get_ydata(), 1e-3 * np.hypot(w[:, 0], w[:, 1]), rtol=1e-15)
    np.testing.assert_allclose(lines(a3)["L5_S1"].get_ydata(), np.hypot(w[:, 3], w[:, 4]), rtol=1e-15)
    # 14 CFR 25.562(c)(7): 1500 lbf = 6672 N, in kN
    (lim,) = hlines(a1)
    assert lim.get_ydata()[0] == pytest.approx(6.6723, abs=1e-4)


def test_jolts_are_the_recorded_rates(stand):
    res = scrambled(stand)
    fig = res.plot("jolts", joints=["C0_C1"])
    a1, a2 = fig.axes
    j = res.joint_jolt[:, list(res.joint_names).index("C0_C1")]
    np.testing.assert_allclose(lines(a1)["C0_C1"].get_ydata(), 1e-3 * np.linalg.norm(j[:, 3:], axis=1), rtol=1e-15)
    np.testing.assert_allclose(lines(a2)["C0_C1"].get_ydata(), 1e-3 * np.linalg.norm(j[:, :3], axis=1), rtol=1e-15)
    no_jolt = stand.slice(0.0, 0.01)
    no_jolt.joint_jolt = np.zeros((len(no_jolt), 0, 6))
    with pytest.raises(ValueError, match="record_jolt"):
        no_jolt.plot("jolts")


def _risk_marker(ax):
    (m,) = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    return float(m.get_xdata()[0]), float(m.get_ydata()[0])


def _vline(ax) -> float:
    (v,) = [ln for ln in ax.get_lines() if list(ln.get_ydata()) == [0, 1]]
    return float(v.get_xdata()[0])


def test_nij_curve_threshold_and_risk(stand):
    fig = stand.plot("Nij")
    a1, a2 = fig.axes
    neck = injury.upper_neck(stand)
    curve = injury.nij_history(stand.t, neck["fx"], neck["fz"], neck["my"], cfc=None)   # 1 kHz: no CFC 600
    np.testing.assert_allclose(lines(a1)["Nij (the mode that holds)"].get_ydata(), curve, rtol=1e-15)
    peak = injury.nij(stand.t, neck["fx"], neck["fz"], neck["my"], cfc=None).value
    assert curve.max() == pytest.approx(peak, rel=1e-15)
    (lim,) = hlines(a1)
    assert lim.get_ydata()[0] == 1.0 == LIMITS["Nij"].limit
    # the risk panel: the limit, and the run on Eppinger's curve
    assert _vline(a2) == 1.0
    x, p = _risk_marker(a2)
    assert x == pytest.approx(peak, rel=1e-15) and p == pytest.approx(100 * injury.nij_ais3_risk(peak), rel=1e-12)


def test_hic_window_limit_and_risk(stand):
    for key, window, limit in (("HIC15", 0.015, 700.0), ("HIC36", 0.036, 1000.0)):
        a1, a2 = stand.plot(key).axes
        ar = np.linalg.norm(injury.proper_acceleration(stand, "head"), axis=1)   # 1 kHz: unfiltered
        np.testing.assert_allclose(lines(a1)["head resultant"].get_ydata(), ar / injury.G, rtol=1e-15)
        h = injury.hic(stand.t, ar, window)
        (span,) = a1.patches
        x0, x1 = span.get_x(), span.get_x() + span.get_width()
        assert (x0, x1) == pytest.approx((h.t1, h.t2), abs=1e-15)
        assert _vline(a2) == limit
        x, p = _risk_marker(a2)
        form = "hic15" if key == "HIC15" else "nhtsa1995"
        assert x == pytest.approx(h.value, rel=1e-12)
        assert p == pytest.approx(100 * injury.hic_ais3_risk(h.value, form), rel=1e-9, abs=1e-12)


def test_dri_needs_the_pulse_and_marks_its_risk(stand):
    with pytest.raises(ValueError, match="pulse"):
        stand.plot("DRI")
    t = np.linspace(0.0, 0.2, 2001)
    a = np.where((t > 0.02) & (t < 0.12), 15 * injury.G, 0.0)
    a1, a2 = stand.plot("DRI", pulse=(t, a)).axes
    (ln,) = [ln for ln in a1.get_lines() if ln.get_label().startswith("DRI")]
    np.testing.assert_allclose(ln.get_ydata(), injury.dri_history(t, a), rtol=1e-15)
    assert hlines(a1)[0].get_ydata()[0] == 18.0 and _vline(a2) == 18.0
    x, p = _risk_marker(a2)
    assert x == pytest.approx(injury.dri(t, a), rel=1e-12)
    assert p == pytest.approx(100 * injury.dri_spinal_injury_risk(x), rel=1e-12)


def test_neck_limits(stand):
    a1, _ = stand.plot("neck").axes
    # FMVSS 208 S6.6(b), (c): 4170 N tension, 4000 N compression, in kN
    assert sorted(ln.get_ydata()[0] for ln in hlines(a1)) == pytest.approx([-4.0, 4.17])


def test_draws_into_given_axes_and_refuses_bad_input(stand):
    from matplotlib.figure import Figure

    fig = Figure()
    ax = fig.subplots()
    assert stand.plot("energy", ax=ax) is fig
    np.testing.assert_allclose(lines(ax)["residual"].get_ydata(),
                               stand.energy - stand.energy[0] - stand.work, rtol=1e-15)
    # a two-panel figure wants two axes
    with pytest.raises(ValueError, match="2 panel"):
        stand.plot("Nij", ax=ax)
    a, b = Figure().subplots(2)
    assert stand.plot("Nij", ax=[a, b]) is a.figure
    with pytest.raises(ValueError, match="what = 'angle'"):
        stand.plot("angle")
    with pytest.raises(KeyError, match="knee_r"):
        stand.plot("angles", joints="kne_r")


def test_scenario_figures_use_the_same_functions(stand):
    figs = figures.scenario_figures("frontal_crash", stand, {"HIC36": 1.0}, body_weight=700.0)
    want = {"head_acceleration", "hic36", "nij", "upper_neck", "spine_loads", "joint_jolts", "joint_angles",
            "joint_rates", "reaction_forces", "contact_forces", "energy_balance"}
    assert want <= set(figs)
    # the report's joint angles: the main joints' rotations
    got = lines(figs["joint_angles"].axes[0])
    names = list(stand.coordinate_names)
    assert "knee_r_ry" in got and all(c.rsplit("_", 1)[1] in ("rx", "ry", "rz") for c in got)
    np.testing.assert_allclose(got["knee_r_ry"].get_ydata(), np.degrees(stand.q[:, names.index("knee_r_ry")]))
