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
