"""Motion capture in (issue 13 §2, first part): TRC and C3D reading with units and axes mapped,
gaps reported and filled only on request, the zero-lag Butterworth filter with Winter's
double-pass correction, Winter's residual analysis, and marker-based inverse kinematics on a
small compiled leg (known joint angles back to 1e-8 rad; residuals that are the noise's)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import freqz

import hbe_sym
from hbe_sym.io.mocap import (Y_UP, MarkerData, _butter, double_pass_correction, inverse_kinematics, lowpass,
                              read_c3d, read_sto, read_trc, residual_cutoff)

LEG = """
[model]
name = "mocap_leg"

[[body]]
name = "pelvis_frame"
parent = "world"
free = []
mass = 0
joint_pos = [0.0, 0.0, 1.0]

[[body]]
name = "thigh"
parent = "pelvis_frame"
joint = "hip"
free = ["rx", "ry"]
mass = 7.0
com = [0.0, 0.0, -0.18]
inertia = [0.1, 0.1, 0.02, 0.0, 0.0, 0.0]
points = {thigh_lat = [0.0, 0.08, -0.2], thigh_front = [0.06, 0.0, -0.25], knee_lat = [0.0, 0.05, -0.42]}

[[body]]
name = "shank"
parent = "thigh"
joint = "knee"
free = ["ry"]
joint_pos = [0.0, 0.0, -0.42]
mass = 3.3
com = [0.0, 0.0, -0.19]
inertia = [0.05, 0.05, 0.004, 0.0, 0.0, 0.0]
points = {tibia = [0.05, 0.0, -0.2], ankle_lat = [0.0, 0.04, -0.43], ankle_med = [0.0, -0.04, -0.43]}
"""


@pytest.fixture(scope="module")
def leg(small_cache, tmp_path_factory):
    path = tmp_path_factory.mktemp("mocap_leg") / "leg.toml"
    path.write_text(LEG)
    return hbe_sym.build(path, cache=small_cache)


def _write_trc(path, times, names, X, units="mm"):
    """A TRC file as OpenSim writes it (tabs; NaN samples written as empty fields)."""
    T, M = len(times), len(names)
    rate = 1.0 / (times[1] - times[0])
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"{rate:.2f}\t{rate:.2f}\t{T}\t{M}\t{units}\t{rate:.2f}\t1\t{T}",
             "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t",
             "\t\t" + "\t".join(f"X{k + 1}\tY{k + 1}\tZ{k + 1}" for k in range(M)),
             ""]
    for i in range(T):
        f = [str(i + 1), repr(float(times[i]))] + ["" if np.isnan(v) else repr(float(v)) for v in X[i].ravel()]
        lines.append("\t".join(f))
    path.write_text("\n".join(lines) + "\n")


# -- reading ------------------------------------------------------------------------------------
def test_trc_read_back_with_mm_and_y_up_mapped(tmp_path):
    rng = np.random.default_rng(0)
    t = np.arange(20) / 100.0
    Xf = rng.uniform(-1000, 1000, (20, 3, 3))          # mm, OpenSim's Y-up lab axes
    Xf[5:8, 1] = np.nan
    _write_trc(tmp_path / "a.trc", t, ["RASI", "LASI", "RKNE"], Xf)
    d = read_trc(tmp_path / "a.trc")
    assert d.names == ("RASI", "LASI", "RKNE") and d.rate == 100.0 and d.units == "mm"
    assert np.array_equal(d.times, t)
    # x = X, y = -Z, z = Y, in metres: exactly (repr round-trips the floats)
    want = np.stack([Xf[..., 0], -Xf[..., 2], Xf[..., 1]], axis=-1) * 1e-3
    assert np.array_equal(np.isnan(d.positions), np.isnan(want))
    assert np.allclose(d.positions, want, rtol=1e-15, atol=0, equal_nan=True)
    assert np.allclose(d.positions, Xf @ Y_UP.T * 1e-3, rtol=1e-15, atol=0, equal_nan=True)
    # a file already in metres and Z-up: unchanged
    _write_trc(tmp_path / "b.trc", t, ["A", "B", "C"], Xf * 1e-3, units="m")
    e = read_trc(tmp_path / "b.trc", rotation="z_up")
    assert np.array_equal(e.positions, Xf * 1e-3, equal_nan=True)


def test_c3d_written_by_ezc3d_read_back(tmp_path):
    ezc3d = pytest.importorskip("ezc3d")
    rng = np.random.default_rng(1)
    T, M = 30, 2
    pts = np.ones((4, M, T))
    pts[:3] = rng.uniform(-800, 800, (3, M, T))        # mm, Z-up lab
    pts[:3, 1, 10:13] = np.nan
    an = rng.normal(size=(1, 3, T * 10))
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [200]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("LHEE", "LTOE")
    c["parameters"]["ANALOG"]["RATE"]["value"] = [2000]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fx1", "Fy1", "Fz1")
    c.add_parameter("POINT", "UNITS", "mm")
    c["data"]["points"] = pts
    c["data"]["analogs"] = an
    c.write(str(tmp_path / "t.c3d"))
    d = read_c3d(tmp_path / "t.c3d")
    assert d.names == ("LHEE", "LTOE") and d.rate == 200.0 and d.positions.shape == (T, M, 3)
    assert np.allclose(d.times, np.arange(T) / 200.0)
    want = np.transpose(pts[:3], (2, 1, 0)) * 1e-3    # stored as float32 by the file
    assert np.array_equal(np.isnan(d.positions), np.isnan(want))
    assert np.allclose(d.positions, want, rtol=1e-6, atol=1e-7, equal_nan=True)
    assert d.analog_names == ("Fx1", "Fy1", "Fz1") and d.analog_rate == 2000.0
    assert np.allclose(d.analogs, an[0].T, rtol=1e-6, atol=1e-6)
    # the same file read as a Y-up lab
    y = read_c3d(tmp_path / "t.c3d", rotation="y_up")
    assert np.allclose(y.positions, want @ Y_UP.T, rtol=1e-6, atol=1e-7, equal_nan=True)
    assert [(g.marker, g.start, g.stop) for g in d.gaps()] == [("LTOE", 10, 13)]
    # no plate in use: none reported
    assert d.force_plates == {} and d.platforms == []


def test_c3d_force_plate_passed_through_raw(tmp_path):
    """A type-2 plate (six channels Fx..Mz) whose corners put its axes on the lab's: the plate is
    reported, its raw parameters kept, and ezc3d's force is the analog channels (the moments and
    centre of pressure are ezc3d's, passed on in the file's units and axes, not checked here)."""
    ezc3d = pytest.importorskip("ezc3d")
    T = 10
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A",)
    c["data"]["points"] = np.ones((4, 1, T))
    c.add_parameter("POINT", "UNITS", "mm")
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ("N", "N", "N", "Nmm", "Nmm", "Nmm")
    an = np.zeros((1, 6, 10 * T))
    an[0, 0], an[0, 2], an[0, 3], an[0, 4] = 20.0, 700.0, 1000.0, -3000.0
    c["data"]["analogs"] = an
    fp = c["parameters"]["FORCE_PLATFORM"]
    fp["USED"]["value"], fp["TYPE"]["value"] = np.array([1]), np.array([2])
    fp["CORNERS"]["value"] = np.array([[300, 200, 0], [-300, 200, 0], [-300, -200, 0], [300, -200, 0]],
                                      float).T.reshape(3, 4, 1)
    fp["ORIGIN"]["value"] = np.array([[0.0], [0.0], [-40.0]])
    fp["CHANNEL"]["value"] = np.arange(1, 7).reshape(6, 1)
    c.write(str(tmp_path / "fp.c3d"))
    d = read_c3d(tmp_path / "fp.c3d")
    assert int(d.force_plates["USED"].ravel()[0]) == 1 and len(d.platforms) == 1
    p = d.platforms[0]
    assert p["force"].shape == (10 * T, 3) and p["unit_force"] == "N"
    assert np.allclose(p["force"], [20.0, 0.0, 700.0])
    assert np.allclose(d.analogs[:, :3], p["force"])


def test_gaps_reported_and_filled_only_on_request():
    t = np.arange(50) / 100.0
    X = np.stack([np.stack([np.sin(t), np.cos(t), t ** 2], axis=-1)] * 2, axis=1)
    Xg = X.copy()
    Xg[10:13, 0] = np.nan       # 3 frames: 0.04 s between the neighbours
    Xg[20:35, 0, 2] = np.nan    # 15 frames: 0.16 s
    Xg[0:2, 1] = np.nan         # at the start: never interpolated
    d = MarkerData(t, ["a", "b"], Xg, 100.0)
    gaps = d.gaps()
    assert [(g.marker, g.start, g.stop, g.interior) for g in gaps] == [("a", 10, 13, True), ("a", 20, 35, True),
                                                                      ("b", 0, 2, False)]
    assert gaps[1].frames == 15 and abs(gaps[1].t_start - 0.20) < 1e-12 and abs(gaps[1].t_end - 0.34) < 1e-12
    # reading keeps NaN; filling is asked for and bounded
    assert np.isnan(d.positions).sum() == Xg.size - np.isfinite(Xg).sum()
    f = d.fill_gaps(0.05)
    assert np.isnan(d.positions[10:13, 0]).all()          # the original is untouched
    assert np.abs(f.positions[10:13, 0] - X[10:13, 0]).max() < 1e-6   # smooth signal, cubic spline
    assert [(g.marker, g.start) for g in f.gaps()] == [("a", 20), ("b", 0)]
    g = d.fill_gaps(0.2)
    assert [(x.marker, x.start) for x in g.gaps()] == [("b", 0)]
    with pytest.raises(ValueError, match="max_gap_s"):
        d.fill_gaps(-1)


# -- filtering ----------------------------------------------------------------------------------
@pytest.mark.parametrize("order", [2, 4, 6])
def test_butterworth_minus_3db_at_the_corrected_cutoff(order):
    """Closed form: the digital Butterworth of order n has |H|² = 1 / (1 + (tan(πf/fs) /
    tan(πf_d/fs))^(2n)); two passes give |H|⁴, which is 1/2 at fc exactly when
    tan(πf_d/fs) = tan(πfc/fs) / C, C = (√2 − 1)^(1/(2n)): Winter's 0.802 for n = 2."""
    fs, fc = 100.0, 6.0
    if order == 4:
        assert abs(double_pass_correction(4) - 0.802) < 5e-4
    b, a = _butter(fs, fc, order, "test")
    _, h = freqz(b, a, worN=[fc], fs=fs)
    assert abs(np.abs(h[0]) ** 2 - 1 / np.sqrt(2)) < 1e-10
    # without the correction each pass is -3 dB at fc, so the two passes are -6 dB there
    from scipy.signal import butter
    b0, a0 = butter(order // 2, fc, fs=fs)
    assert abs(np.abs(freqz(b0, a0, worN=[fc], fs=fs)[1][0]) ** 4 - 0.25) < 1e-10
    # filtfilt of a sine at fc: amplitude 1/√2, no phase shift (away from the ends)
    t = np.arange(4000) / fs
    y = lowpass(t, np.sin(2 * np.pi * fc * t), fc, order)
    mid = slice(1000, 3000)
    A = np.linalg.lstsq(np.stack([np.sin(2 * np.pi * fc * t[mid]), np.cos(2 * np.pi * fc * t[mid])], 1),
                        y[mid], rcond=None)[0]
    assert abs(np.hypot(*A) - 1 / np.sqrt(2)) < 1e-6
    assert abs(np.arctan2(A[1], A[0])) < 1e-6


def test_lowpass_is_phase_free_and_checks_input():
    fs = 200.0
    t = np.arange(1000) / fs
    x = np.sin(2 * np.pi * 2.0 * t)
    y = lowpass(t, np.stack([x, 2 * x], 1), 10.0)
    # the pass band passes unshifted
    assert np.abs(y[200:800, 0] - x[200:800]).max() < 2e-3 and np.allclose(y[:, 1], 2 * y[:, 0])
    with pytest.raises(ValueError, match="NaN"):
        lowpass(t, np.where(t > 1, np.nan, x), 10.0)
    with pytest.raises(ValueError, match="even"):
        lowpass(t, x, 10.0, order=3)
    with pytest.raises(ValueError, match="Nyquist"):
        lowpass(t, x, 100.0)
    with pytest.raises(ValueError, match="uniformly"):
        lowpass(np.r_[t[:-1], t[-1] + 1], x, 10.0)


def test_residual_analysis_picks_the_cutoff_near_the_best():
    """A signal with content up to 5 Hz plus white noise: the residual's tail is a line whose
    intercept is about the noise RMS, and the picked cut-off gives close to the least RMS error
    against the noise-free signal (the independent check)."""
    rng = np.random.default_rng(3)
    fs = 200.0
    t = np.arange(2000) / fs
    s = 0.1 * np.sin(2 * np.pi * 1.0 * t) + 0.03 * np.sin(2 * np.pi * 3.0 * t + 1) + 0.01 * np.sin(2 * np.pi * 5 * t)
    sigma = 2e-3
    x = s + rng.normal(0, sigma, len(t))
    r = residual_cutoff(t, x)
    assert abs(r.intercept - sigma) < 0.15 * sigma
    err = {fc: np.sqrt(np.mean((lowpass(t, x, fc) - s)[200:-200] ** 2)) for fc in np.arange(3.0, 30.0, 0.5)}
    best = min(err, key=err.get)
    got = np.sqrt(np.mean((lowpass(t, x, r.cutoff_hz) - s)[200:-200] ** 2))
    assert 4.0 < r.cutoff_hz < 15.0, (r.cutoff_hz, best)
    assert got < 1.5 * err[best], (r.cutoff_hz, best, got, err[best])


# -- inverse kinematics -------------------------------------------------------------------------
def _trial(leg, T=40, seed=0):
    t = np.arange(T) / 100.0
    Q = np.stack([0.2 * np.sin(2 * np.pi * t), 0.6 * np.sin(2 * np.pi * t + 0.3), -0.4 - 0.5 * np.sin(np.pi * t)], 1)
    names = leg.point_names()
    X = leg.point_positions(Q, names)
    return t, Q, names, X


def test_ik_recovers_known_angles(leg):
    t, Q, names, X = _trial(leg)
    assert leg.nq == 3
    r = inverse_kinematics(leg, MarkerData(t, names, X, 100.0))
    assert r.converged.all() and r.q.shape == Q.shape and r.residuals.shape == (len(t), len(names))
    assert np.abs(r.q - Q).max() < 1e-8
    assert np.abs(r.residuals).max() < 1e-9
    # a subset, weighted, mapped from lab labels to the model's points
    d = MarkerData(t, ["RTHI", "RKNE", "RANK", "RTIB"], X[:, [0, 2, 4, 3]], 100.0)
    m = {"RTHI": "thigh_lat", "RKNE": "knee_lat", "RANK": "ankle_lat", "RTIB": "tibia"}
    r2 = inverse_kinematics(leg, d, weights={"RANK": 3.0}, names=m, q0=Q[0])
    assert np.abs(r2.q - Q).max() < 1e-8 and r2.points == ("thigh_lat", "knee_lat", "ankle_lat", "tibia")
    # a marker 5 cm off, weighted 0: not fitted (q exact), its residual the 5 cm
    d.positions[:, 3, 1] += 0.05
    r3 = inverse_kinematics(leg, d, weights={"RTIB": 0.0}, names=m)
    assert np.abs(r3.q - Q).max() < 1e-8 and np.abs(r3.residuals[:, 3] - 0.05).max() < 1e-9
    # weighted 1 it pulls the fit off the truth
    assert np.abs(inverse_kinematics(leg, d, names=m).q - Q).max() > 1e-3
    # an integer weight is that many copies of the marker: weight 3 on the displaced RTIB gives
    # the fit of RTIB three times at weight 1 (mapped to the same model point)
    r4 = inverse_kinematics(leg, d, weights={"RTIB": 3.0}, names=m)
    d3 = MarkerData(t, d.names + ("RTIB2", "RTIB3"), np.concatenate([d.positions, d.positions[:, [3, 3]]], 1), 100.0)
    r5 = inverse_kinematics(leg, d3, names={**m, "RTIB2": "tibia", "RTIB3": "tibia"})
    assert np.abs(r4.q - r5.q).max() < 1e-8 and np.abs(r4.q - r3.q).max() > 1e-3


def test_ik_residuals_are_the_noise(leg):
    """With white noise σ on every marker coordinate, the fitted residual's sum of squares per
    frame is σ² (3M − nq) in expectation (the noise's part orthogonal to the Jacobian's range)."""
    rng = np.random.default_rng(5)
    t, Q, names, X = _trial(leg, T=200)
    sigma = 2e-3
    r = inverse_kinematics(leg, MarkerData(t, names, X + rng.normal(0, sigma, X.shape), 100.0))
    dof = 3 * len(names) - leg.nq
    s2 = np.sum(r.residuals ** 2) / (len(t) * dof)
    assert abs(s2 / sigma ** 2 - 1) < 0.1, s2 / sigma ** 2
    assert 0.5 * sigma < np.median(r.residuals) < 2 * sigma
    assert np.abs(r.q - Q).max() < 20 * sigma      # angles near the truth, rad (lever arms ~0.1-0.4 m)
    # a missing marker is left out of its frame and its residual is NaN there, not hidden
    Xg = X.copy()
    Xg[3, 1] = np.nan
    r3 = inverse_kinematics(leg, MarkerData(t, names, Xg, 100.0))
    assert np.isnan(r3.residuals[3, 1]) and np.isfinite(np.delete(r3.residuals, 1, axis=1)).all()
    assert np.abs(r3.q - Q).max() < 1e-8


def test_ik_bad_input_named(leg):
    t, Q, names, X = _trial(leg, T=3)
    d = MarkerData(t, list(names[:-1]) + ["LFOO"], X, 100.0)
    with pytest.raises(ValueError, match="'LFOO'"):
        inverse_kinematics(leg, d)
    with pytest.raises(ValueError, match="no markers \\['RKNE'\\]"):
        inverse_kinematics(leg, d, names={"RKNE": "knee_lat"})
    with pytest.raises(ValueError, match="weights"):
        inverse_kinematics(leg, MarkerData(t, names, X, 100.0), weights=-np.ones(len(names)))
    with pytest.raises(ValueError, match="q0"):
        inverse_kinematics(leg, MarkerData(t, names, X, 100.0), q0=[0.0])
    Xn = X.copy()
    Xn[1] = np.nan
    with pytest.raises(ValueError, match="frame 1"):
        inverse_kinematics(leg, MarkerData(t, names, Xn, 100.0))


def test_reader_bad_input_named(tmp_path):
    p = tmp_path / "x.trc"
    p.write_text("hello\n")
    with pytest.raises(ValueError, match="not a TRC file"):
        read_trc(p)
    t = np.arange(5) / 100.0
    _write_trc(p, t, ["A"], np.zeros((5, 1, 3)), units="furlong")
    with pytest.raises(ValueError, match="furlong"):
        read_trc(p)
    with pytest.raises(ValueError, match="rotation"):
        read_trc(p, rotation=2 * np.eye(3))
    with pytest.raises(ValueError, match="unique"):
        MarkerData(t, ["A", "A"], np.zeros((5, 2, 3)), 100.0)


def test_point_positions_batched_rows_are_the_single_calls(leg):
    """A batch of poses gives (N, npoint, 3), each row the single call's (the batched call once
    returned the point and pose axes swapped)."""
    _, Q, names, X = _trial(leg, T=5)
    assert X.shape == (5, len(names), 3)
    for k in range(5):
        assert np.array_equal(X[k], leg.point_positions(Q[k], names))


def test_mot_read_back(tmp_path):
    """An OpenSim 3 .mot (IK output style: inDegrees=yes, tab-separated) read back exactly."""
    rng = np.random.default_rng(7)
    t = np.arange(6) / 100.0
    V = rng.normal(size=(6, 3)) * 30
    lines = ["ik.mot", "version=1", "nRows=6", "nColumns=4", "inDegrees=yes", "endheader",
             "time\thip_flexion_r\tknee_angle_r\tankle_angle_r"]
    lines += ["\t".join(repr(float(x)) for x in [t[i], *V[i]]) for i in range(6)]
    (tmp_path / "ik.mot").write_text("\n".join(lines) + "\n")
    m = read_sto(tmp_path / "ik.mot")
    assert m.labels == ("hip_flexion_r", "knee_angle_r", "ankle_angle_r") and m.in_degrees is True
    assert np.array_equal(m.times, t) and np.array_equal(m.values, V) and m.header["nRows"] == "6"
    assert np.array_equal(m.column("knee_angle_r"), V[:, 1])
    with pytest.raises(ValueError, match="no column 'knee'"):
        m.column("knee")
    (tmp_path / "bad.mot").write_text("\n".join(lines[:6] + [lines[6], "0.0\t1.0"]) + "\n")
    with pytest.raises(ValueError, match="row 1 has 2 values, expected 4"):
        read_sto(tmp_path / "bad.mot")
    (tmp_path / "nohead.mot").write_text("time\tx\n0\t1\n")
    with pytest.raises(ValueError, match="endheader"):
        read_sto(tmp_path / "nohead.mot")
