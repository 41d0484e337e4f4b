"""Joint strengths from measurements (hbe_sym.body.strength, data/joint_strength.csv) and the torque-angle
term of the compiled muscle law.

Checks: the default man's hip, knee and ankle isometric peaks against Anderson, Madigan & Nussbaum 2007 Table 3
(C1 m g h with the paper's numbers, typed in here independently of the data file); scaling with mass and
height; the women's rows; the torque-angle term peaking at the source's optimal angle, in Python and in the
compiled law (which must agree with the Python reference to rounding); its derivative against finite
differences, and the jolt (which uses it) against central differences of the recorded wrench; Anderson's
velocity term as a Hill hyperbola; bad rows of the data file."""

from __future__ import annotations


import numpy as np
import pytest

import hbe_sym
from hbe_sym.body import strength as st
from hbe_sym.body.model import BodySpec, Model
from hbe_sym.body.subject import Subject
from hbe_sym.sim import Environment, Simulator

G = 9.81
# Anderson, Madigan & Nussbaum 2007 J Biomech 40:3105, Table 3, young (18-25) men: C1, C2, C3 (rad), C4, C5
# (rad/s); their convention: hip flexion, knee flexion, ankle dorsiflexion positive
ANDERSON_YOUNG_MEN = {
    ("hip", "extension"): (0.161, 0.958, 0.932, 1.578, 3.19),
    ("hip", "flexion"): (0.113, 0.738, -0.214, 2.095, 4.267),
    ("knee", "extension"): (0.163, 1.258, 1.133, 1.517, 3.952),
    ("knee", "flexion"): (0.087, 0.869, 0.522, 2.008, 5.233),
    ("ankle", "extension"): (0.095, 1.391, 0.408, 0.987, 3.558),
    ("ankle", "flexion"): (0.033, 1.51, -0.187, 0.699, 1.94),
}
# the model's equivalent muscle of each (left side): coordinate, direction, model angle = sign * Anderson angle
MODEL_MUSCLE = {
    ("hip", "extension"): ("hip_l_ry", "pos", -1), ("hip", "flexion"): ("hip_l_ry", "neg", -1),
    ("knee", "extension"): ("knee_l_ry", "neg", 1), ("knee", "flexion"): ("knee_l_ry", "pos", 1),
    ("ankle", "extension"): ("ankle_l_ry", "pos", -1), ("ankle", "flexion"): ("ankle_l_ry", "neg", -1),
}


@pytest.fixture(scope="module")
def man():
    return Subject()


def test_default_man_matches_anderson_table3(man):
    p = man.parameters
    assert man.sex == "male"
    for key, (c1, c2, c3, _, _) in ANDERSON_YOUNG_MEN.items():
        c, d, sign = MODEL_MUSCLE[key]
        for side_c in (c, c.replace("_l_", "_r_")):
            mu = f"muscle.{side_c}.{d}"
            # the isometric peak at the optimal angle: F0 fl(q_opt), fl(q_opt) = 1
            fl, _ = st.force_length(p[f"{mu}.q_opt"].value, int(p[f"{mu}.fl_kind"].value), p[f"{mu}.q_opt"].value,
                                    p[f"{mu}.fl_width"].value, p[f"{mu}.fl_min"].value)
            peak = p[f"{mu}.F0"].value * float(fl)
            assert peak == pytest.approx(c1 * man.mass * G * man.height, rel=0.01), (key, side_c)
            assert p[f"{mu}.q_opt"].value == pytest.approx(sign * c3, abs=1e-12)
            assert p[f"{mu}.fl_width"].value == pytest.approx(c2, abs=1e-12)
            assert p[f"{mu}.measured"].value == 1.0
            assert "Anderson" in p[f"{mu}.F0"].source


def test_strength_scales_with_mass_and_height(man):
    big = Subject(height=1.92, mass=95.0)
    ratio = (95.0 * 1.92) / (man.mass * man.height)
    names = [n for n in man.parameters if n.startswith("muscle.") and n.endswith(".F0")]
    assert len(names) == 270   # two per rotation
    for n in names:
        a, b = man.parameters[n].value, big.parameters[n].value
        assert b == pytest.approx(ratio * a, rel=1e-12, abs=1e-12), n
    # the angle and velocity terms do not scale
    for n in ("muscle.knee_l_ry.neg.q_opt", "muscle.knee_l_ry.neg.v_max", "muscle.knee_l_ry.neg.a_rel"):
        assert big.parameters[n].value == man.parameters[n].value


def test_women_use_the_womens_rows():
    w = Subject(height=1.65, mass=60.0, sex="female")
    p = w.parameters
    # Anderson et al. 2007 Table 3, young women, knee extension: C1 0.159, C3 1.274
    assert p["muscle.knee_l_ry.neg.F0"].value == pytest.approx(0.159 * 60.0 * G * 1.65, rel=1e-9)
    assert p["muscle.knee_l_ry.neg.q_opt"].value == pytest.approx(1.274)
    assert "women" in p["muscle.knee_l_ry.neg.F0"].source
    assert "sex_factor" not in p["muscle.knee_l_ry.neg.F0"].source
    # a man's row (the gymnast's elbow) carries the sex factor on top
    assert "strength.sex_factor_upper" in p["muscle.elbow_l_ry.neg.F0"].source


def test_anderson_velocity_term_is_a_hill_hyperbola():
    for key, (_, _, _, c4, c5) in ANDERSON_YOUNG_MEN.items():
        vmax, a, exact = st.hill_from_anderson(c4, c5, 0.25)

        def hill(w):
            x = w / vmax
            return (1 - x) / (1 + x / a)

        def anderson(w):
            return (2 * c4 * c5 + w * (c5 - 3 * c4)) / (2 * c4 * c5 + w * (2 * c5 - 4 * c4))

        assert hill(c4) == pytest.approx(0.75, rel=1e-12), key
        if exact:
            ws = np.linspace(0.0, 0.99 * vmax, 50)
            np.testing.assert_allclose(hill(ws), anderson(ws), rtol=1e-12, atol=1e-12)
            assert hill(c5) == pytest.approx(0.5, rel=1e-12)
        else:
            # Anderson's ankle extension: c5 > 3 c4, the fit never reaches zero
            assert c5 >= 3 * c4 and key == ("ankle", "extension")


@pytest.mark.parametrize("kind, width", [(1, 1.258), (2, 0.9)])
def test_force_length_peaks_at_the_optimum_and_its_slope_is_exact(kind, width):
    q_opt, fmin = 0.4, 0.1
    q = np.linspace(q_opt - 4.0, q_opt + 4.0, 8001)
    f, df = st.force_length(q, kind, q_opt, width, fmin)
    assert q[np.argmax(f)] == pytest.approx(q_opt, abs=1e-3)
    assert f.max() == pytest.approx(1.0, abs=1e-12)
    assert f.min() > fmin and f.min() < fmin * 1.05      # the floor, approached far out
    # the source's own curve where it is above twice the floor
    near = np.abs(q - q_opt) < 0.5 / width
    ref = np.cos(width * (q - q_opt)) if kind == 1 else np.exp(-(q - q_opt) ** 2 / (2 * width ** 2))
    np.testing.assert_allclose(f[near], ref[near], rtol=1e-14)
    # the derivative against central differences, across the hand-over to the floor (C1)
    h = 1e-6
    fp, _ = st.force_length(q + h, kind, q_opt, width, fmin)
    fm, _ = st.force_length(q - h, kind, q_opt, width, fmin)
    np.testing.assert_allclose(df, (fp - fm) / (2 * h), atol=1e-7)


# -- the compiled law --------------------------------------------------------------------------------------------
F0, Q_OPT, WIDTH, FMIN, VMAX, A_REL = 80.0, 0.5, 1.258, 0.1, 6.0, 0.25


@pytest.fixture(scope="module")
def spin(small_cache):
    m = Model.from_bodies([BodySpec("block", "world", "j", free=("rx",), mass=1.0,
                                    inertia=np.diag([0.01, 0.02, 0.03]))], name="spin_rx_fl", gravity=(0, 0, 0))
    return hbe_sym.build(m, cache=small_cache)


def _fl_passive(kind=1, **kw):
    d = {"F0_pos": F0, "F0_neg": 0.0, "b_pos": A_REL * VMAX, "v_max_pos": VMAX, "gamma_pos": 25.0,
         "fl_kind_pos": kind, "q_opt_pos": Q_OPT, "fl_width_pos": WIDTH, "fl_min_pos": FMIN}
    d.update(kw)
    return d


def _compiled_torque(cm, q, v=0.0, kind=1):
    sim = Simulator(cm, integrator="dopri5", passive=_fl_passive(kind))
    r = sim.run(1e-3, q0=[q], v0=[v], activation0=[1.0, 0.0], stimulation=[1.0, 0.0], record_every=1e-3,
                environment=Environment.none())
    return r.joint_wrench[0, 0, 3]


@pytest.mark.parametrize("kind", [1, 2])
def test_compiled_torque_angle_term_is_the_python_reference(spin, kind):
    qs = [Q_OPT - 2.5, Q_OPT - 1.2, Q_OPT - 0.3, Q_OPT, Q_OPT + 0.7, Q_OPT + 1.3, Q_OPT + 3.0]
    tq = np.array([_compiled_torque(spin, q, kind=kind) for q in qs])
    ref = F0 * st.force_length(np.array(qs), kind, Q_OPT, WIDTH, FMIN)[0]
    np.testing.assert_allclose(tq, ref, rtol=1e-12)
    assert np.argmax(tq) == qs.index(Q_OPT) and tq.max() == pytest.approx(F0, rel=1e-12)
    # with the Hill factor: at a shortening velocity both multiply
    x = 0.3
    assert _compiled_torque(spin, Q_OPT + 0.7, v=x * VMAX, kind=kind) == pytest.approx(
        ref[4] * (1 - x) / (1 + x / A_REL), rel=1e-12)


def test_jolt_with_the_torque_angle_term_equals_central_differences(spin):
    # the muscle moves through its torque-angle curve: the jolt's d tau/dt carries dfl/dq qdot
    H = 1e-5
    sim = Simulator(spin, integrator="rk4", dt=H, passive=_fl_passive(1, stiffness=2.0, damping=0.1))
    r = sim.run(0.02, q0=[Q_OPT + 0.6], v0=[-8.0], activation0=[0.6, 0.0], stimulation=[0.9, 0.0],
                record_every=H, environment=Environment.none(), record_jolt=True)
    W, J = r.joint_wrench[:, 0, 3], r.joint_jolt[:, 0, 3]
    # fourth-order central differences (the accelerations reach 5e3 rad/s^2 and Hill's curve bends hard)
    central = (-W[4:] + 8 * W[3:-1] - 8 * W[1:-3] + W[:-4]) / (12 * H)
    assert np.abs(central).max() > 100.0
    # differences are O(h) off where the second derivative jumps: Hill's branches meet at v = 0 and the
    # torque-angle curve meets its floor C1; leave those few samples out
    u1, _ = st.fl_tail(1, WIDTH, FMIN)
    v, u = r.v[:, 0], np.abs(r.q[:, 0] - Q_OPT) - u1
    kink = (np.sign(v[4:]) != np.sign(v[:-4])) | (np.sign(u[4:]) != np.sign(u[:-4]))
    assert kink.sum() < 20 and (~kink).sum() > 1900
    assert np.abs(J[2:-2] - central)[~kink].max() < 1e-4 * np.abs(central).max()
    # without the angle term's rate the jolt would miss by 30 x the tolerance
    f, df = st.force_length(r.q[:, 0], 1, Q_OPT, WIDTH, FMIN)
    assert np.abs(F0 * r.activation[:, 0] * df * r.v[:, 0]).max() > 30 * 1e-4 * np.abs(central).max()


def test_bad_torque_angle_term_is_refused(spin):
    with pytest.raises(ValueError, match=r"muscle j_rx.pos: torque-angle term .*fl_min"):
        Simulator(spin, passive=_fl_passive(1, fl_min_pos=0.7))


# -- the table, its listing, and bad data ----------------------------------------------------------------------
def test_strength_table_lists_sources_and_the_measured_share(man):
    t = st.strength_table(man)
    rows = {(r["coordinate"], r["direction"]): r for r in t.rows}
    hip = rows[("hip_l_ry", "pos")]
    assert hip["status"] == "measured" and "Anderson" in hip["source"] and hip["q_opt"] == pytest.approx(-0.932)
    assert rows[("C4_C5_ry", "neg")]["status"] == "measured" and "Fice" in rows[("C4_C5_ry", "neg")]["source"]
    assert rows[("sternoclavicular_l_rx", "pos")]["status"] == "estimated"
    assert all(r["source"] for r in t.rows) and all(r["F0"] > 0 for r in t.rows)
    n_meas = sum(r["status"] == "measured" for r in t.rows)
    assert t.measured_share == pytest.approx(n_meas / len(t.rows))
    assert 0.2 < t.measured_share < 0.6
    assert "measured:" in t.format()


def test_cli_info_strength(capsys):
    from hbe_sym.cli import main

    assert main(["info", "--strength", "--mass", "70"]) == 0
    out = capsys.readouterr().out
    assert "Anderson" in out and "measured:" in out and "knee_r_ry" in out


def _write_bad(tmp_path, edit):
    src = st.STRENGTH_CSV.read_text(encoding="utf-8").splitlines(keepends=True)
    i = next(k for k, ln in enumerate(src) if ln.startswith("knee,ry,neg,extension,male"))
    src[i] = edit(src[i])
    p = tmp_path / "joint_strength.csv"
    p.write_text("".join(src), encoding="utf-8")
    return p, i + 1


def test_negative_strength_names_the_row(tmp_path):
    p, line = _write_bad(tmp_path, lambda ln: ln.replace(",0.163,", ",-0.163,"))
    with pytest.raises(st.StrengthError, match=rf"line {line} \(knee.ry.neg, male\): C1 = -0.163 is negative"):
        st.read_strength_rows(p)
    p, line = _write_bad(tmp_path, lambda ln: "knee,ry,neg,extension,male,,-5,75,1.75,none,,,,,,,,measured,x\n")
    with pytest.raises(st.StrengthError, match=rf"line {line} .*peak_Nm = -5 N m is negative"):
        st.read_strength_rows(p)


def test_missing_source_names_the_row(tmp_path):
    p, line = _write_bad(tmp_path, lambda ln: ln[:ln.index(",measured,")] + ",measured,\n")
    with pytest.raises(st.StrengthError, match=rf"line {line} \(knee.ry.neg, male\): the source is missing"):
        st.read_strength_rows(p)


def test_the_shipped_table_is_valid():
    rows = st.read_strength_rows()
    assert all(r.source for r in rows.values())
    assert sum(r.measured for r in rows.values()) >= 30


def test_muscle_tracking_stays_exact_with_the_torque_angle_term(compiled_small):
    """The cerebellum's exact linearisation differentiates the muscle law, the torque-angle term included
    (dF/dq qdot in the known torque rates, F0 fl(q) f(v) gamma in the stimulation's gain): the error still
    obeys (d/dt + w)^3 e = 0 in closed form."""
    from hbe_sym.control import Reference, Tracking

    cm = compiled_small["double_pendulum"]
    t = np.linspace(0, 2, 201)
    ref = Reference(t, np.column_stack([0.3 * np.sin(2 * t), 0.2 * np.cos(3 * t)]))
    w = 10.0
    tr = Tracking.critically_damped("all", ref, omega=w, muscles=True)
    fl = {"fl_kind_pos": 1, "fl_kind_neg": 2, "q_opt_pos": 0.6, "q_opt_neg": -0.4, "fl_width_pos": 1.4,
          "fl_width_neg": 0.5, "fl_min_pos": 0.1, "fl_min_neg": 0.1}
    sim = Simulator(cm, integrator="rk4", dt=1e-3, passive={"F0_pos": 40.0, "F0_neg": 40.0, **fl})
    q0 = np.array([0.4, 0.0])
    # the muscles start at the activation that realises the reference's acceleration (settle_activation)
    tr.settle = True
    r = sim.run(2.0, q0=q0, environment=Environment.none(), record_every=0.01, tracking=tr, activation0=0.2)
    e, de = r.q - ref(r.t), r.v - ref(r.t, 1)
    dde0 = np.zeros(2)
    T = r.t[:, None]
    closed = (e[0] + (de[0] + w * e[0]) * T + 0.5 * (dde0 + 2 * w * de[0] + w ** 2 * e[0]) * T ** 2) * np.exp(-w * T)
    assert np.abs(e).max() > 0.1
    np.testing.assert_allclose(e, closed, atol=1e-7)
    # the torque-angle factor did vary along the motion
    f, _ = st.force_length(r.q, 2, -0.4, 0.5, 0.1)
    assert f.min() < 0.5
