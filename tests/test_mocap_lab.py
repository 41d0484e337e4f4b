"""Motion capture in, the lab's pipeline (issue 13 §2, second part): force plates read from a
C3D's own parameters (checked on a hand-made file with a known load at a known point, and
against ezc3d's own platform helper), ground reactions from an OpenSim .mot table, the plates'
wrench on a body (against ``CompiledModel.external_wrenches``), scaling a subject to a static
trial (known proportions recovered), and the whole pipeline (IK, filtering, differentiation,
inverse dynamics with the plates) on a synthetic trial whose moments are known."""

from __future__ import annotations

import numpy as np
import pytest

from hbe_sym.io.mocap import GroundReaction, c3d_ground_reactions, read_c3d, read_grf_mot, read_sto

ezc3d = pytest.importorskip("ezc3d")


def _rot(axis, ang):
    c, s = np.cos(ang), np.sin(ang)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i] = R[j, j] = c
    R[i, j], R[j, i] = -s, s
    return R


def _plate_c3d(path, F_lab, c_lab, Tz_lab, *, P, centre_mm, origin_mm, ptype=2, cal=None, scale=None,
               moment_unit="Nmm", T=8, arate=1000):
    """A C3D with one plate of axes P (plate -> lab; columns x, y, z) whose surface centre is
    ``centre_mm`` (lab, mm) and sensor origin ``origin_mm`` (plate axes, mm, from the sensor to the
    surface centre), loaded by a subject pushing with F_lab (N, lab) at c_lab (m, on the
    surface) with the free moment Tz_lab (N m about the lab vertical): the channels are what the
    plate measures, F and the moment about its sensor origin in plate axes."""
    n = T * arate // 100
    F_lab, c_lab = np.atleast_2d(F_lab), np.atleast_2d(c_lab)
    F_lab = np.broadcast_to(F_lab, (n, 3))
    c_lab = np.broadcast_to(c_lab, (n, 3))
    Tz = np.broadcast_to(np.asarray(Tz_lab, float), (n,))
    o_sensor = np.asarray(centre_mm) * 1e-3 - P @ (np.asarray(origin_mm, float) * 1e-3 * (1 if origin_mm[2] < 0 else -1))
    M_lab = np.cross(c_lab - o_sensor, F_lab) + np.outer(Tz, [0.0, 0.0, 1.0])
    Fp, Mp = F_lab @ P, M_lab @ P                     # lab -> plate axes: x_p = Pᵀ x_lab
    mfac = {"Nmm": 1e3, "Nm": 1.0}[moment_unit]
    S = np.hstack([Fp, Mp * mfac])
    if ptype == 4:
        S = S @ np.linalg.inv(cal).T                  # the raw signals the calibration maps back
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A",)
    c["data"]["points"] = np.ones((4, 1, T))
    c.add_parameter("POINT", "UNITS", "mm")
    c["parameters"]["ANALOG"]["RATE"]["value"] = [arate]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("EMG", "Fx", "Fy", "Fz", "Mx", "My", "Mz")
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ("V", "N", "N", "N", moment_unit, moment_unit, moment_unit)
    if scale is not None:
        c["parameters"]["ANALOG"]["SCALE"]["value"] = list(scale)
    an = np.zeros((1, 7, n))
    an[0, 1:] = S.T
    c["data"]["analogs"] = an
    fp = c["parameters"]["FORCE_PLATFORM"]
    fp["USED"]["value"], fp["TYPE"]["value"] = np.array([1]), np.array([ptype])
    half = np.array([[0.25, 0.2, 0.0], [-0.25, 0.2, 0.0], [-0.25, -0.2, 0.0], [0.25, -0.2, 0.0]])  # plate axes, m
    corners = (np.asarray(centre_mm) * 1e-3 + half @ P.T) * 1e3
    fp["CORNERS"]["value"] = corners.T.reshape(3, 4, 1)
    fp["ORIGIN"]["value"] = np.asarray(origin_mm, float).reshape(3, 1)
    fp["CHANNEL"]["value"] = np.arange(2, 8).reshape(6, 1)
    if ptype == 4:
        fp["CAL_MATRIX"]["value"] = np.asarray(cal, float).reshape(6, 6, 1)
    c.write(str(path))
    return path


# an AMTI-like plate: x along the lab's -y, z down (the surface's centre 40 mm above the sensor)
P_AMTI = np.column_stack([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
LOAD = dict(F_lab=[35.0, -12.0, -720.0], c_lab=[0.43, 0.27, 0.0], Tz_lab=-4.5)


@pytest.mark.parametrize("origin_z", [-40.0, 40.0])
def test_type2_plate_gives_the_known_load_back(tmp_path, origin_z):
    """A subject pushes down and forward-left at a known point with a known free moment: the
    reaction on the subject is minus the load, at that point, with minus the free moment, in SI
    (forces N, moments N mm and corners mm in the file); a positive ORIGIN z is the same plate."""
    path = _plate_c3d(tmp_path / "p.c3d", **LOAD, P=P_AMTI, centre_mm=[400.0, 300.0, 0.0],
                      origin_mm=[1.5, -2.0, origin_z])
    (g,) = c3d_ground_reactions(path)
    assert g.loaded.all()
    assert np.allclose(g.force, -np.array(LOAD["F_lab"]), atol=1e-3)
    assert np.allclose(g.cop, LOAD["c_lab"], atol=1e-6)
    assert np.allclose(g.moment, [0.0, 0.0, -LOAD["Tz_lab"]], atol=1e-4)
    assert np.allclose(g.corners.mean(axis=0), [0.4, 0.3, 0.0])
    # read_c3d carries the same reactions, and ezc3d's own helper agrees (its force is the load on
    # the plate, its centre of pressure in mm, its Tz the free moment on the plate in N mm)
    d = read_c3d(path)
    assert np.allclose(d.ground_reactions[0].force, g.force)
    p = d.platforms[0]
    assert np.allclose(p["force"], -g.force, atol=1e-3)
    assert np.allclose(p["center_of_pressure"] * 1e-3, g.cop, atol=1e-6)
    assert np.allclose(p["Tz"] * 1e-3, -g.moment, atol=1e-4)


def test_c3d_events_read(tmp_path):
    """A C3D's EVENT group (minutes and seconds) read as (context, label, time), sorted."""
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A",)
    c["data"]["points"] = np.ones((4, 1, 10))
    c.add_parameter("POINT", "UNITS", "mm")
    c.add_event([0, 0.52], context="Right", label="Foot Off")
    c.add_event([1, 0.25], context="Left", label="Foot Strike")
    c.add_event([0, 0.05], context="Right", label="Foot Strike")
    c.write(str(tmp_path / "e.c3d"))
    ev = read_c3d(tmp_path / "e.c3d").events
    assert [(a, b) for a, b, _ in ev] == [("Right", "Foot Strike"), ("Right", "Foot Off"), ("Left", "Foot Strike")]
    assert np.allclose([t for *_, t in ev], [0.05, 0.52, 60.25], atol=1e-6)
    assert read_c3d(_plate_c3d(tmp_path / "p.c3d", **LOAD, P=P_AMTI, centre_mm=[0.0, 0.0, 0.0],
                               origin_mm=[0.0, 0.0, -40.0])).events == ()


def test_type4_calibration_matrix_and_analog_scale(tmp_path):
    """A TYPE 4 plate whose channels are raw signals through a full (non-symmetric) calibration
    matrix, with ANALOG:SCALE factors and a surface 5 mm above the lab floor: the same load back,
    and ezc3d agrees. With the moments in N m (ANALOG:UNITS) the reaction is the same; ezc3d
    takes the moment unit to be the force unit times POINT:UNITS whatever the channels say, so
    it is the oracle only of the N mm file."""
    rng = np.random.default_rng(3)
    cal = np.eye(6) * 50.0 + rng.normal(0, 2.0, (6, 6))
    load = dict(LOAD, c_lab=[-0.17, 0.13, 0.005])
    kw = dict(P=P_AMTI, centre_mm=[-200.0, 100.0, 5.0], origin_mm=[0.0, 0.0, -35.0], ptype=4, cal=cal,
              scale=[1.0, 0.5, 0.5, 2.0, 1.0, 1.0, 0.25])
    for unit in ("Nmm", "Nm"):
        path = _plate_c3d(tmp_path / f"p4{unit}.c3d", **load, moment_unit=unit, **kw)
        (g,) = c3d_ground_reactions(path)
        assert np.allclose(g.force, -np.array(LOAD["F_lab"]), atol=1e-3)
        assert np.allclose(g.cop, load["c_lab"], atol=1e-6)
        assert np.allclose(g.moment, [0.0, 0.0, -LOAD["Tz_lab"]], atol=1e-4)
        if unit == "Nmm":
            p = read_c3d(path).platforms[0]
            assert np.allclose(p["force"], -g.force, atol=1e-3)
            assert np.allclose(p["center_of_pressure"] * 1e-3, g.cop, atol=1e-6)
            assert np.allclose(p["Tz"] * 1e-3, -g.moment, atol=1e-4)


def test_unloaded_plate_and_bad_plates_named(tmp_path):
    path = _plate_c3d(tmp_path / "z.c3d", F_lab=[0.0, 0.0, -5.0], c_lab=[0.4, 0.3, 0.0], Tz_lab=0.0, P=P_AMTI,
                      centre_mm=[400.0, 300.0, 0.0], origin_mm=[0.0, 0.0, -40.0])
    (g,) = c3d_ground_reactions(path)
    # below the threshold: no load, no NaN, the centre of pressure at the plate's centre
    assert not g.loaded.any() and np.all(g.force == 0) and np.allclose(g.cop, [0.4, 0.3, 0.0])
    with pytest.raises(ValueError, match="threshold"):
        c3d_ground_reactions(path, threshold=0.0)
    c = ezc3d.c3d(str(path))
    c["parameters"]["FORCE_PLATFORM"]["TYPE"]["value"] = np.array([3])
    with pytest.raises(ValueError, match="TYPE 3"):
        c3d_ground_reactions(c)


def _write_mot(path, t, cols):
    labels = ["time"] + list(cols)
    rows = np.column_stack([t] + [cols[k] for k in cols])
    text = f"grf.mot\nversion=1\nnRows={len(t)}\nnColumns={len(labels)}\ninDegrees=yes\nendheader\n"
    text += "\t".join(labels) + "\n" + "\n".join("\t".join(repr(float(v)) for v in r) for r in rows) + "\n"
    path.write_text(text)


def test_grf_mot_read_mapped_and_resampled(tmp_path):
    """OpenSim's GRF columns (Y up) mapped to z up; two prefixes; a free moment; resampled at
    other times the centre of pressure and free moment come back (the wrench is interpolated)."""
    t = np.arange(0, 1.0, 0.002)
    fy = 700 + 100 * np.sin(2 * np.pi * t)
    cols = {"ground_force_vx": 50 * t, "ground_force_vy": fy, "ground_force_vz": 10 + 0 * t,
            "ground_force_px": 0.1 + 0.3 * t, "ground_force_py": 0 * t, "ground_force_pz": 0.05 + 0 * t,
            "1_ground_force_vx": 0 * t, "1_ground_force_vy": np.where(t > 0.5, 600.0, 0.0),
            "1_ground_force_vz": 0 * t, "1_ground_force_px": 0.8 + 0 * t, "1_ground_force_py": 0 * t,
            "1_ground_force_pz": -0.1 + 0 * t,
            "ground_torque_x": 0 * t, "ground_torque_y": 3 + 0 * t, "ground_torque_z": 0 * t,
            "1_ground_torque_x": 0 * t, "1_ground_torque_y": 0 * t, "1_ground_torque_z": 0 * t}
    _write_mot(tmp_path / "g.mot", t, cols)
    a, b = read_grf_mot(tmp_path / "g.mot")
    assert a.name == "plate" and b.name == "1"
    # y up -> z up: x = X, y = -Z, z = Y
    assert np.allclose(a.force, np.column_stack([50 * t, -10 + 0 * t, fy]))
    assert np.allclose(a.cop, np.column_stack([0.1 + 0.3 * t, -0.05 + 0 * t, 0 * t]))
    assert np.allclose(a.moment, [0.0, 0.0, 3.0])
    assert b.loaded.sum() == (t > 0.5).sum() and np.all(b.force[~b.loaded] == 0)
    ts = np.linspace(0.1, 0.9, 17)
    r = a.at(ts)
    assert np.allclose(r.cop, np.column_stack([0.1 + 0.3 * ts, -0.05 + 0 * ts, 0 * ts]), atol=1e-4)
    assert np.allclose(r.moment, [0.0, 0.0, 3.0], atol=0.05)
    assert np.allclose(r.force[:, 2], np.interp(ts, t, fy))
    with pytest.raises(ValueError, match="outside"):
        a.at([0.0, 2.0])
    with pytest.raises(ValueError, match="ground_force_vx"):
        _write_mot(tmp_path / "x.mot", t, {"hip": 0 * t})
        read_grf_mot(tmp_path / "x.mot")
    assert isinstance(read_grf_mot(read_sto(tmp_path / "g.mot"))[0], GroundReaction)


# -- the lower body, scaling and the whole pipeline ---------------------------------------------
from hbe_sym import derive  # noqa: E402
from hbe_sym.body.lower_body import lower_body  # noqa: E402
from hbe_sym.body.subject import Subject  # noqa: E402
from hbe_sym.io.mocap import (LEG_SCALE_PARAMETERS, MarkerData, _body_wrench, lab_inverse_dynamics,  # noqa: E402
                              register_markers, scale_to_static)

#: the landmarks a lower-limb static trial has, as marker -> model point
LANDMARKS = {f"{S}{m}": f"landmark.{s}.{p}" for S, s in (("L", "l"), ("R", "r")) for m, p in (
    ("ASI", "asis"), ("PSI", "psis"), ("KNE", "knee_lateral"), ("KNM", "knee_medial"), ("ANK", "ankle_lateral"),
    ("ANM", "ankle_medial"), ("HEE", "heel"), ("TOE", "toe"))}
LANDMARKS.update({"LTIP": "contact.l.toe_tip", "RTIP": "contact.r.toe_tip"})


@pytest.fixture(scope="module")
def legs(small_cache):
    import hbe_sym

    return hbe_sym.build(lower_body(Subject()), cache=small_cache)


def test_lower_body_is_the_locked_full_body():
    """Lumping the trunk, head and arms into the pelvis and the toes into the feet is exact for
    a rigid upper body: the same generalized forces as the full 45-body tree with every other
    coordinate locked (numpy RNEA of both, random state), and the same mass."""
    s = Subject(height=1.82, mass=71.0, sex="female")
    lb = lower_body(s)
    full = s.model().locked(keep=lb.coordinate_names)
    assert full.coordinate_names == lb.coordinate_names and lb.nbody == 7
    assert np.isclose(sum(lb.body_mass), 71.0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q, v, a = (rng.uniform(-0.6, 0.6, lb.nq) for _ in range(3))
        t_full, t_lb = np.array(derive.rnea(full, q, v, a)), np.array(derive.rnea(lb, q, v, a))
        assert np.abs(t_full - t_lb).max() < 1e-9 * np.abs(t_full).max()
    # every landmark of the subject is on the lumped model, at the same world place at q = 0
    zero = np.zeros(lb.nq)
    for n in ("landmark.c7", "landmark.r.heel", "contact.l.toe_tip", "landmark.l.knee_lateral"):
        i, j = lb.site_names.index(n), full.site_names.index(n)
        fk_lb = derive.forward_kinematics(lb, zero)[lb.site_body[i]]
        fk_full = derive.forward_kinematics(full, zero)[full.site_body[j]]
        p_lb = np.asarray(fk_lb[1], float) + np.asarray(fk_lb[0], float) @ lb.site_pos[i]
        p_full = np.asarray(fk_full[1], float) + np.asarray(fk_full[0], float) @ full.site_pos[j]
        assert np.allclose(p_lb, p_full, atol=1e-12)


def test_plate_wrench_on_a_body_is_external_wrenches(legs):
    """The pipeline's own conversion of a world force at a centre of pressure with a free moment
    to the foot's body wrench equals CompiledModel.external_wrenches of the same ExternalForce."""
    from hbe_sym.api import ExternalForce

    rng = np.random.default_rng(2)
    q = rng.uniform(-0.4, 0.4, (5, legs.nq))
    F, c, T = rng.normal(0, 300, (5, 3)), rng.normal(0, 0.3, (5, 3)), rng.normal(0, 5, (5, 3))
    mine = _body_wrench(legs, q, "foot_r", F, c, T)
    ref = legs.external_wrenches(q, [ExternalForce("foot_r", F, c, T)])[:, legs.body_names.index("foot_r")]
    assert np.abs(ref).max() > 10 and np.allclose(mine, ref, rtol=1e-12, atol=1e-9)


def test_scaling_recovers_a_subject_of_other_proportions(legs):
    """Markers on the landmarks of a subject with other leg, foot and pelvis proportions (in a
    non-neutral static pose, 1 mm noise): the fit from the default subject gets its lengths back
    to 2 mm and the pose to 0.01 rad; without noise, exactly."""
    true = Subject().with_overrides({"segment.thigh_l.length": 0.46, "segment.thigh_r.length": 0.455,
                                     "segment.shank_l.length": 0.40, "segment.shank_r.length": 0.405,
                                     "segment.foot_l.length": 0.27, "segment.foot_r.length": 0.268,
                                     "segment.pelvis.inter_asis_width": 0.25, "segment.pelvis.depth": 0.17})
    cmt = legs.with_subject(lower_body(true))
    rng = np.random.default_rng(0)
    qs = np.zeros(legs.nq)
    qs[:6] = [0.3, -0.2, 0.01, 0.02, -0.03, 0.1]
    qs[6:] = rng.uniform(-0.08, 0.08, legs.nq - 6)
    X = cmt.point_positions(qs, list(LANDMARKS.values()))
    for noise, tol_len, tol_q in ((0.0, 1e-9, 1e-9), (1e-3, 2e-3, 1e-2)):
        T = 20
        static = MarkerData(np.arange(T) / 100, list(LANDMARKS), X + rng.normal(0, noise, (T,) + X.shape), 100.0)
        r = scale_to_static(legs, Subject(), static, LANDMARKS, model_of=lower_body)
        err = {k: abs(v - true.parameters.value(k)) for k, v in r.parameters.items()}
        start = {k: abs(Subject().parameters.value(k) - true.parameters.value(k)) for k in LEG_SCALE_PARAMETERS}
        assert min(start.values()) > 0.005, start        # the fit has something to do
        assert max(err.values()) < tol_len, err
        assert np.abs(r.q - qs).max() < tol_q
        assert r.rms < 3 * noise + 1e-9
        # the rest of the subject follows: the hip height from the fitted legs
        assert abs(r.subject.parameters.value("geometry.hip_height")
                   - true.parameters.value("geometry.hip_height")) < 2 * tol_len + 1e-12
    with pytest.raises(ValueError, match="model_of"):
        scale_to_static(legs, Subject(), static, LANDMARKS)
    with pytest.raises(ValueError, match="no parameters"):
        scale_to_static(legs, Subject(), static, LANDMARKS, parameters=["segment.thigh_l.lenght"], model_of=lower_body)


def _synthetic_walk(cm, rate=100.0, arate=1000.0, duration=1.2):
    """A slow single-support sway on the right foot: known q(t) (smooth, closed form), the
    markers on the model's landmarks, and the one ground reaction on the right foot that makes
    the root's residual zero (solved from the model's own inverse dynamics), at the analog rate."""
    def motion(t):
        t = np.asarray(t, float)[:, None]
        w = 2 * np.pi * 0.8
        q = np.zeros((len(t), cm.nq))
        d = np.zeros_like(q)
        dd = np.zeros_like(q)
        idx = {c: k for k, c in enumerate(cm.coordinate_names)}
        spec = {"pelvis_tx": (0.10, 0.05, 0.0), "pelvis_tz": (0.0, 0.02, 0.3), "pelvis_ry": (0.0, 0.05, 0.7),
                "pelvis_rx": (0.0, 0.03, 0.2), "hip_r_ry": (-0.1, 0.15, 0.0), "knee_r_ry": (0.25, 0.12, 0.4),
                "ankle_r_ry": (-0.05, 0.1, 0.9), "hip_l_ry": (-0.6, 0.2, 0.5), "knee_l_ry": (0.9, 0.2, 1.0),
                "hip_l_rx": (0.1, 0.0, 0.0), "hip_r_rz": (0.0, 0.05, 0.1)}
        for c, (m, amp, ph) in spec.items():
            k = idx[c]
            q[:, k:k + 1] = m + amp * np.sin(w * t + ph)
            d[:, k:k + 1] = amp * w * np.cos(w * t + ph)
            dd[:, k:k + 1] = -amp * w * w * np.sin(w * t + ph)
        return q, d, dd

    ta = np.arange(int(duration * arate) + 1) / arate
    q, v, a = motion(ta)
    tau0 = cm.inverse_dynamics(q, v, a)
    # the root's residual as a linear map of a world wrench (F, M about the world origin) on the foot
    G = np.empty((len(ta), 6, 6))
    for i in range(6):
        e = np.zeros((len(ta), 6))
        e[:, i] = 1.0
        f = np.zeros((len(ta), cm.nbody, 6))
        f[:, cm.body_names.index("foot_r")] = _body_wrench(cm, q, "foot_r", e[:, :3], np.zeros((len(ta), 3)), e[:, 3:])
        G[:, :, i] = tau0[:, :6] - cm.inverse_dynamics(q, v, a, f)[:, :6]
    w = np.linalg.solve(G, tau0[:, :6, None])[..., 0]       # F, M about the origin
    F, M = w[:, :3], w[:, 3:]
    cop = np.column_stack([-M[:, 1] / F[:, 2], M[:, 0] / F[:, 2], np.zeros(len(ta))])
    Tz = M[:, 2] - (cop[:, 0] * F[:, 1] - cop[:, 1] * F[:, 0])
    tm = np.arange(int(duration * rate) + 1) / rate
    qm, vm, am = motion(tm)
    X = cm.point_positions(qm, list(LANDMARKS.values()))
    return dict(ta=ta, F=F, cop=cop, Tz=Tz, tm=tm, q=qm, v=vm, a=am, X=X)


def test_lab_pipeline_recovers_known_moments(legs, tmp_path):
    """The whole pipeline on a synthetic trial written as one C3D (markers in mm, a TYPE 2 plate
    of z-down axes at 1 kHz carrying the one ground reaction the motion needs): the plate is
    assigned to the right foot, the root's residual loads vanish and the joint moments, powers
    and reactions are the model's own for the true motion, to 1 % of each one's range, away
    from the filter's ends; the DataFrame and the .sto hold them."""
    s = _synthetic_walk(legs)
    assert s["F"][:, 2].min() > 500                        # the foot carries the body throughout
    n = len(s["ta"])
    o_sensor = np.array([0.3, -0.1, 0.0]) - P_AMTI @ np.array([0.0, 0.0, -0.04])
    Fl = -s["F"]                                           # the load on the plate
    Ml = np.cross(s["cop"] - o_sensor, Fl) - np.outer(s["Tz"], [0.0, 0.0, 1.0])
    S = np.hstack([Fl @ P_AMTI, Ml @ P_AMTI * 1e3])
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(LANDMARKS)
    pts = np.ones((4, len(LANDMARKS), len(s["tm"]) - 1))
    pts[:3] = np.transpose(s["X"][:-1], (2, 1, 0)) * 1e3
    c["data"]["points"] = pts
    c.add_parameter("POINT", "UNITS", "mm")
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ("N", "N", "N", "Nmm", "Nmm", "Nmm")
    c["data"]["analogs"] = S[:10 * (len(s["tm"]) - 1)].T[None]
    fp = c["parameters"]["FORCE_PLATFORM"]
    fp["USED"]["value"], fp["TYPE"]["value"] = np.array([1]), np.array([2])
    half = np.array([[0.25, 0.2, 0.0], [-0.25, 0.2, 0.0], [-0.25, -0.2, 0.0], [0.25, -0.2, 0.0]])
    fp["CORNERS"]["value"] = ((np.array([0.3, -0.1, 0.0]) + half @ P_AMTI.T) * 1e3).T.reshape(3, 4, 1)
    fp["ORIGIN"]["value"] = np.array([[0.0], [0.0], [-40.0]])
    fp["CHANNEL"]["value"] = np.arange(1, 7).reshape(6, 1)
    c.write(str(tmp_path / "walk.c3d"))
    d = read_c3d(tmp_path / "walk.c3d")
    assert n > 1000 and len(d.ground_reactions) == 1
    res = lab_inverse_dynamics(legs, d, names=LANDMARKS, cutoff_hz=8.0)
    assert [(k.plate, k.body) for k in res.contacts] == [("plate1", "foot_r")]
    # the reference: the model's inverse dynamics of the true motion with the true reaction
    tm = res.t
    qt, vt, at = (s[k][:len(tm)] for k in ("q", "v", "a"))
    g = d.ground_reactions[0].at(tm)
    f = np.zeros((len(tm), legs.nbody, 6))
    f[:, legs.body_names.index("foot_r")] = _body_wrench(legs, qt, "foot_r", g.force, g.cop, g.moment)
    tau_ref = legs.inverse_dynamics(qt, vt, at, f)
    wr_ref = legs.joint_reactions(qt, vt, at, f)
    mid = slice(15, len(tm) - 15)
    assert np.abs(res.q[mid] - qt[mid]).max() < 2e-3
    for k, cname in enumerate(legs.coordinate_names[6:], start=6):
        rng_ = np.ptp(tau_ref[mid, k])
        if cname.startswith(("hip_r", "knee_r", "ankle_r")):
            assert rng_ > 5.0, cname                      # the moment has something to recover
        assert np.abs(res.tau[mid, k] - tau_ref[mid, k]).max() < 0.01 * rng_ + 0.05, cname
        pw = tau_ref[mid, k] * vt[mid, k]
        assert np.abs(res.power[mid, k] - pw).max() < 0.02 * np.ptp(pw) + 0.05, cname
    # the root's residual: the reaction explains the motion (N, N m, against the body weight)
    assert np.abs(res.tau[mid, :6]).max() < 0.01 * 9.81 * res.mass
    knee = legs.model.joint_names.index("knee_r")
    assert np.abs(res.joint_wrench[mid, knee] - wr_ref[mid, knee]).max() < 0.01 * np.ptp(wr_ref[mid, knee, 2]) + 0.5
    df = res.dataframe(degrees=True)
    kr, hr = legs.coordinate_names.index("knee_r_ry"), legs.coordinate_names.index("hip_r_ry")
    assert np.allclose(df["knee_r_ry_moment"].to_numpy(), res.tau[:, kr])
    assert np.allclose(df["knee_r_ry"].to_numpy(), np.degrees(res.q[:, kr]))
    assert np.allclose(df["knee_r_fz"].to_numpy(), res.joint_wrench[:, knee, 2])
    assert np.isfinite(df.to_numpy()).all()
    path = res.to_sto(tmp_path / "id.sto")
    back = read_sto(path)
    assert np.allclose(back.column("knee_r_ry_moment"), res.tau[:, kr])
    assert np.allclose(read_sto(res.to_sto(tmp_path / "p.sto", what="powers")).column("hip_r_ry_power"),
                       res.power[:, hr])


def test_lab_pipeline_bad_input_named(legs, tmp_path):
    s = _synthetic_walk(legs, duration=0.3)
    d = MarkerData(s["tm"], list(LANDMARKS), s["X"], 100.0)
    with pytest.raises(ValueError, match="no force plates"):
        lab_inverse_dynamics(legs, d, names=LANDMARKS)
    g = GroundReaction("p", s["ta"], s["F"], s["cop"], np.outer(s["Tz"], [0, 0, 1.0]), np.ones(len(s["ta"]), bool))
    with pytest.raises(ValueError, match="names no point"):
        lab_inverse_dynamics(legs, d, reactions=[g], names={**LANDMARKS, "RKNE": "landmark.r.kneee"})
    X = s["X"].copy()
    X[10:13, 2] = np.nan
    dg = MarkerData(s["tm"], list(LANDMARKS), X, 100.0)
    with pytest.raises(ValueError, match=r"gaps: LKNE frames 10\.\.12"):
        lab_inverse_dynamics(legs, dg, reactions=[g], names=LANDMARKS)
    # filled only when asked, and then no NaN anywhere
    r = lab_inverse_dynamics(legs, dg, reactions=[g], names=LANDMARKS, fill_gaps=0.05)
    assert np.isfinite(r.tau).all() and np.isfinite(r.joint_wrench).all()
    far = GroundReaction("p", s["ta"], s["F"], s["cop"] + [3.0, 0, 0], np.zeros((len(s["ta"]), 3)),
                         np.ones(len(s["ta"]), bool))
    with pytest.raises(ValueError, match="no foot is within"):
        lab_inverse_dynamics(legs, d, reactions=[far], names=LANDMARKS)
    short = GroundReaction("p", s["ta"][:100], s["F"][:100], s["cop"][:100], np.zeros((100, 3)), np.ones(100, bool))
    with pytest.raises(ValueError, match="outside"):
        lab_inverse_dynamics(legs, d, reactions=[short], names=LANDMARKS)
    with pytest.raises(ValueError, match="cutoff_hz"):
        lab_inverse_dynamics(legs, d, reactions=[g], names=LANDMARKS, cutoff_hz="winter")
    idle = GroundReaction("p", s["ta"], np.zeros((len(s["ta"]), 3)), s["cop"], np.zeros((len(s["ta"]), 3)),
                          np.zeros(len(s["ta"]), bool))
    with pytest.raises(ValueError, match="no plate is loaded"):
        lab_inverse_dynamics(legs, d, reactions=[idle], names=LANDMARKS)


def test_register_markers_puts_cluster_markers_back(legs):
    """Cluster markers placed on bodies at a static pose are registered to their body-frame
    places; IK of a trial with them (and the landmarks' mean) recovers the pose."""
    rng = np.random.default_rng(5)
    qs = rng.uniform(-0.2, 0.2, legs.nq)
    local = {"RTH1": ("thigh_r", (0.05, 0.06, -0.2)), "RTH2": ("thigh_r", (0.0, 0.08, -0.3)),
             "RSH1": ("shank_r", (0.04, 0.05, -0.15))}
    X = np.array([legs.body_pose(qs, b)[:3, :3] @ np.array(x) + legs.body_pose(qs, b)[:3, 3] for b, x in local.values()])
    static = MarkerData([0.0, 0.01], list(local), np.stack([X, X]), 100.0)
    reg = register_markers(legs, qs, static, {m: b for m, (b, _) in local.items()})
    for m, (b, x) in local.items():
        assert reg[m][0] == b and np.allclose(reg[m][1], x, atol=1e-12)
    with pytest.raises(ValueError, match="no body"):
        register_markers(legs, qs, static, {"RTH1": "femur_r"})
    from hbe_sym.io.mocap import inverse_kinematics

    names = {**LANDMARKS, **reg, "SACR": ("landmark.l.psis", "landmark.r.psis")}
    q = rng.uniform(-0.3, 0.3, legs.nq)
    pts = legs.point_positions(q, list(LANDMARKS.values()))
    extra = [legs.body_pose(q, b)[:3, :3] @ x + legs.body_pose(q, b)[:3, 3] for b, x in reg.values()]
    sacr = legs.point_positions(q, ["landmark.l.psis", "landmark.r.psis"]).mean(axis=0)
    allx = np.vstack([pts, extra, sacr])
    trial = MarkerData([0.0], list(names), allx[None], 100.0)
    ik = inverse_kinematics(legs, trial, names=names, q0=q + 0.05)
    assert np.abs(ik.q[0] - q).max() < 1e-8 and ik.residuals.max() < 1e-9


# -- the public trial: OpenSim's example gait data ---------------------------------------------
GAIT = __import__("pathlib").Path(__file__).parent / "data" / "opensim_gait10dof"
#: the subject of the trial (OpenSim's Gait2354 scale setup, subject01_Setup_Scale.xml)
GAIT_HEIGHT, GAIT_MASS = 1.8034, 72.6


def test_opensim_gait_trial_against_its_published_results(legs, small_cache, tmp_path, monkeypatch, capsys):
    """OpenSim's example walking trial (opensim-models, Pipelines/Gait10dof18musc; the subject's
    static trial, 2.5 s of walking at 60 Hz with two plates; trimmed copy in
    tests/data/opensim_gait10dof, see its NOTICE.md) through ``hbe mocap``: the lower body of a
    1.80 m, 72.6 kg subject scaled to the static trial's landmarks, the trial's markers
    registered on it (markers.toml: the map, with the weights of OpenSim's IK setup), IK, the
    6 Hz zero-lag filter of OpenSim's ID setup, inverse dynamics with the plates on the feet they
    are nearest. Its files against OpenSim's own IK and ID of the trial: sagittal hip flexion,
    knee flexion and ankle dorsiflexion of both legs, angles over the trial and moments (per kg)
    over each leg's stance, RMS difference as % of the reference's range (printed with -s).

    Bounds, and why they are not tighter: the models differ. Our pelvis frame puts the ASIS and
    PSIS level (the landmark model neglects pelvic tilt), OpenSim's does not; our feet and knees
    have their own neutral (a hinge knee at the epicondyles where gait10dof's knee centre
    slides); so the angles carry constant offsets of about 5 degrees (printed), while their
    shape agrees: the RMS less the offset is 3-7 % of the hip's and knee's ranges, and 10-15 % of
    the ankle's 20 degrees (2-3 degrees; our pelvis and hips are 3-D where the reference is
    planar, so the foot markers' out-of-plane motion is shared out differently). Our HAT is rigid
    on the pelvis (gait10dof has a lumbar joint with the torso swinging), our hip is a 3-DOF ball
    (theirs planar) and our segment inertias are de Leva's, not theirs: the hip moment, which
    carries the trunk, differs most (about 15 % of its range); the ankle moment, nearly all the
    ground reaction's, agrees to a few %. Asserted, with a margin over what is measured: angle
    offsets under 8 degrees, the angles within 20 % of range with the offset removed and 45 % with
    it (the ankle's small range makes its 5-6 degree offset a third of it), moments within 25 % of
    range and correlated above 0.85, the ankle moments within 6 %."""
    from hbe_sym.cli import main

    # the CLI builds the lower body in the session's cache, where the fixture already has it
    monkeypatch.setenv("HBE_SYM_CACHE", str(small_cache))
    out = tmp_path / "lab"
    rc = main(["mocap", str(GAIT / "subject01_walk.trc"), "--static", str(GAIT / "subject01_static.trc"),
               "--grf", str(GAIT / "subject01_walk_grf.mot"), "--markers", str(GAIT / "markers.toml"),
               "--height", str(GAIT_HEIGHT), "--mass", str(GAIT_MASS), "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    # the static fit: 1-2 cm per landmark (knee, ankle widths and the heel's height are generic)
    rms_static = float(text.split("RMS ", 1)[1].split(" mm", 1)[0])
    assert rms_static < 20
    # the plates go to the feet OpenSim's ExternalLoads file names (subject01_walk_grf.xml:
    # "ground_force" on calcn_r, "1_ground_force" on calcn_l), and only there
    assert "plate on foot_r" in text and "1 on foot_l" in text
    assert "plate on foot_l" not in text and "1 on foot_r" not in text
    ang, mom = read_sto(out / "angles.mot"), read_sto(out / "inverse_dynamics.sto")
    assert ang.in_degrees and mom.in_degrees is False
    table = __import__("pandas").read_csv(out / "lab.csv", index_col=0)
    assert np.allclose(table["knee_r_ry_moment"].to_numpy(), mom.column("knee_r_ry_moment"))
    assert np.isfinite(table.to_numpy()).all()
    ik = read_sto(GAIT / "subject01_walk_IK.mot")
    idr = read_sto(GAIT / "subject01_walk_ID.sto")
    grf = {g.name: g.at(ang.times) for g in read_grf_mot(GAIT / "subject01_walk_grf.mot")}
    stance = {"r": grf["plate"].loaded, "l": grf["1"].loaded}
    print("\nOpenSim gait10dof subject01_walk vs hbe mocap (HBE-Sym lower body, scaled; 6 Hz), "
          "RMS difference as % of the reference's range")
    rows = []
    for s in "rl":
        for ours, theirs in ((f"hip_{s}_ry", f"hip_flexion_{s}"), (f"knee_{s}_ry", f"knee_angle_{s}"),
                             (f"ankle_{s}_ry", f"ankle_angle_{s}")):
            # our y-axis rotations are extension, flexion and plantarflexion positive; OpenSim's
            # hip_flexion, knee_angle (extension positive) and ankle_angle (dorsiflexion) the
            # opposite: both sign conventions flip
            a, a_ref = -ang.column(ours), np.interp(ang.times, ik.times, ik.column(theirs))
            m = -mom.column(f"{ours}_moment")[stance[s]] / GAIT_MASS
            m_ref = np.interp(ang.times, idr.times, idr.column(f"{theirs}_moment"))[stance[s]] / GAIT_MASS
            d = a - a_ref
            rms_a = 100 * np.sqrt(np.mean(d ** 2)) / np.ptp(a_ref)
            rms_a0 = 100 * np.std(d) / np.ptp(a_ref)
            rms_m = 100 * np.sqrt(np.mean((m - m_ref) ** 2)) / np.ptp(m_ref)
            corr = np.corrcoef(m, m_ref)[0, 1]
            rows.append((theirs, rms_a, rms_a0, rms_m, corr, d.mean()))
            print(f"  {theirs:14s} angle {rms_a:5.1f} % of {np.ptp(a_ref):5.1f} deg (offset {d.mean():+5.1f} deg, "
                  f"{rms_a0:4.1f} % = {np.std(d):3.1f} deg without)   moment {rms_m:5.1f} % of {np.ptp(m_ref):4.2f} "
                  f"N m/kg, r = {corr:.3f}")
    for name, rms_a, rms_a0, rms_m, corr, offset in rows:
        assert rms_a < 45 and rms_a0 < 20 and abs(offset) < 8, name
        assert rms_m < 25 and corr > 0.85, name
    # the ankle moment is nearly all the ground reaction's: it agrees best
    assert max(r[3] for r in rows if r[0].startswith("ankle")) < 6


def test_marker_map_and_cli_bad_input(tmp_path, capsys):
    from hbe_sym.cli import main
    from hbe_sym.io.mocap import read_marker_map

    mm = read_marker_map(GAIT / "markers.toml")
    assert mm.landmarks["V.Sacral"] == ("landmark.l.psis", "landmark.r.psis")
    assert mm.bodies["R.Thigh.Upper"] == "thigh_r" and mm.weights["R.ASIS"] == 3.0
    (tmp_path / "m.toml").write_text('[landmarks]\n"A" = 3\n[bodies]\n"A" = "pelvis"\n')
    with pytest.raises(ValueError, match="landmark 'A'"):
        read_marker_map(tmp_path / "m.toml")
    (tmp_path / "n.toml").write_text('[landmark]\n"A" = "x"\n')
    with pytest.raises(ValueError, match="unknown tables"):
        read_marker_map(tmp_path / "n.toml")
    # a TRC trial has no plates: without --grf the moments cannot be had, said before any fit
    rc = main(["mocap", str(GAIT / "subject01_walk.trc"), "--static", str(GAIT / "subject01_static.trc"),
               "--markers", str(GAIT / "markers.toml"), "--out", str(tmp_path / "o")])
    assert rc == 2 and "no force plates" in capsys.readouterr().err
    rc = main(["mocap", str(tmp_path / "none.trc"), "--static", str(GAIT / "subject01_static.trc"),
               "--out", str(tmp_path / "o")])
    assert rc == 2 and "no such file" in capsys.readouterr().err


def test_residual_cutoff_in_the_pipeline(legs):
    """With cutoff_hz="residual" the cut-off is Winter's residual analysis of the fitted markers:
    on the synthetic sway (0.8 Hz) with 1 mm marker noise at 100 Hz it lands between the motion's
    band and the noise's, and the moments stay those of the true motion to a few % of range."""
    s = _synthetic_walk(legs, duration=1.2)
    rng = np.random.default_rng(7)
    d = MarkerData(s["tm"], list(LANDMARKS), s["X"] + rng.normal(0, 1e-3, s["X"].shape), 100.0)
    g = GroundReaction("p", s["ta"], s["F"], s["cop"], np.outer(s["Tz"], [0, 0, 1.0]), np.ones(len(s["ta"]), bool))
    r = lab_inverse_dynamics(legs, d, reactions=[g], names=LANDMARKS, cutoff_hz="residual")
    assert 1.5 < r.cutoff_hz < 15, r.cutoff_hz
    f = np.zeros((len(r.t), legs.nbody, 6))
    gt = g.at(r.t)
    f[:, legs.body_names.index("foot_r")] = _body_wrench(legs, s["q"][:len(r.t)], "foot_r", gt.force, gt.cop, gt.moment)
    ref = legs.inverse_dynamics(s["q"][:len(r.t)], s["v"][:len(r.t)], s["a"][:len(r.t)], f)
    mid = slice(15, len(r.t) - 15)
    for c in ("hip_r_ry", "knee_r_ry", "ankle_r_ry"):
        k = legs.coordinate_names.index(c)
        assert np.sqrt(np.mean((r.tau[mid, k] - ref[mid, k]) ** 2)) < 0.05 * np.ptp(ref[mid, k]), c
