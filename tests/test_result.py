"""Result: slicing, per-coordinate access, summary, DataFrames and the hbe-sym-result file format."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from hbe_sym.sim.result import FORMAT_NAME, FORMAT_VERSION, Result, ResultFormatError

T, NQ, NMUS, NJ, NPT, NMOT = 50, 6, 4, 3, 2, 1
COORDS = ("hip_l_rx", "hip_l_ry", "hip_l_rz", "knee_l_rx", "knee_l_ry", "knee_l_rz")
JOINTS = ("pelvis", "hip_l", "knee_l")
MUSCLES = ("hip_l_rx.pos", "hip_l_rx.neg", "knee_l_rx.pos", "knee_l_rx.neg")
POINTS = ("contact.l.heel", "contact.l.toe_tip")


def make_result(seed=0, nmot=NMOT) -> Result:
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 0.49, T)
    work = np.cumsum(rng.normal(size=T))
    work -= work[0]
    energy = 100.0 + work
    return Result(t=t, q=rng.normal(size=(T, NQ)), v=rng.normal(size=(T, NQ)),
                  activation=rng.uniform(size=(T, NMUS)), joint_wrench=rng.normal(size=(T, NJ, 6)),
                  contact_force=rng.normal(size=(T, NPT, 3)), energy=energy, work=work,
                  motor_current=rng.normal(size=(T, nmot)), coordinate_names=COORDS, joint_names=JOINTS,
                  muscle_names=MUSCLES, point_names=POINTS,
                  info={"integrator": "rk4", "steps": 490, "rejected": 0, "seed": 7, "wall_time": 0.01,
                        "status": 0, "nested": {"a": [1, 2.5, None]}, "dt": 1e-3})


ARRAYS = ("t", "q", "v", "activation", "joint_wrench", "contact_force", "energy", "work", "motor_current")


def assert_same(a: Result, b: Result):
    for k in ARRAYS:
        x, y = getattr(a, k), getattr(b, k)
        assert x.dtype == y.dtype and x.shape == y.shape, k
        assert x.tobytes() == y.tobytes(), k                  # bit for bit
    for k in ("coordinate_names", "joint_names", "muscle_names", "point_names"):
        assert tuple(getattr(a, k)) == tuple(getattr(b, k))
    assert a.info == b.info


# -- files ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("compress", [False, True])
def test_save_load_round_trip_bit_for_bit(tmp_path, compress):
    r = make_result()
    r.q[3, 2] = np.nan          # special values survive too
    r.v[4, 1] = -0.0
    r.contact_force[5, 0, 2] = np.inf
    p = tmp_path / "run.npz"
    r.save(p, compress=compress)
    back = Result.load(p)
    assert_same(r, back)
    assert isinstance(back.coordinate_names, tuple)
    assert np.signbit(back.v[4, 1])


def test_file_is_documented_npz_without_pickle(tmp_path):
    r = make_result(nmot=0)
    p = tmp_path / "run.hbe"            # the path is used as given (no suffix appended)
    r.save(p)
    assert p.exists() and not (tmp_path / "run.hbe.npz").exists()
    with zipfile.ZipFile(p) as z:
        assert sorted(z.namelist()) == sorted(f"{k}.npy" for k in ARRAYS + ("meta",))
    with np.load(p, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"][()]))
        assert z["meta"].dtype.kind == "U"
        assert z["joint_wrench"].shape == (T, NJ, 6) and z["motor_current"].shape == (T, 0)
    assert meta["format"] == FORMAT_NAME == "hbe-sym-result" and meta["version"] == FORMAT_VERSION == 1
    assert meta["coordinate_names"] == list(COORDS) and meta["point_names"] == list(POINTS)
    assert meta["info"]["integrator"] == "rk4"
    assert Result.load(p).motor_current.shape == (T, 0)


def test_refuses_to_overwrite(tmp_path):
    p = tmp_path / "run.npz"
    make_result(0).save(p)
    before = p.read_bytes()
    with pytest.raises(FileExistsError, match="overwrite=True"):
        make_result(1).save(p)
    assert p.read_bytes() == before
    make_result(1).save(p, overwrite=True)
    assert_same(Result.load(p), make_result(1))
    assert [x.name for x in tmp_path.iterdir()] == ["run.npz"]     # no temporaries left


def test_numpy_info_values_are_converted(tmp_path):
    r = make_result()
    r.info = {"seed": np.int64(3), "x": np.float32(0.5), "arr": np.arange(3)}
    r.save(tmp_path / "a.npz")
    assert Result.load(tmp_path / "a.npz").info == {"seed": 3, "x": 0.5, "arr": [0, 1, 2]}
    r.info = {"bad": object()}
    with pytest.raises(TypeError, match="JSON"):
        r.save(tmp_path / "b.npz")
    assert not (tmp_path / "b.npz").exists()


def _write_npz(path, meta, **arrays):
    with open(path, "wb") as f:
        np.savez(f, meta=np.array(json.dumps(meta) if not isinstance(meta, str) else meta), **arrays)


def test_wrong_format_errors(tmp_path):
    good = tmp_path / "good.npz"
    make_result().save(good)
    with np.load(good) as z:
        arrays = {k: z[k] for k in ARRAYS}
        meta = json.loads(str(z["meta"][()]))

    with pytest.raises(FileNotFoundError):
        Result.load(tmp_path / "nothing.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(ResultFormatError, match="not an hbe-sym-result archive"):
        Result.load(tmp_path / "text.npz")
    np.save(tmp_path / "single.npy", np.zeros(3))
    with pytest.raises(ResultFormatError, match="single .npy"):
        Result.load(tmp_path / "single.npy")
    with open(tmp_path / "nometa.npz", "wb") as f:
        np.savez(f, **arrays)
    with pytest.raises(ResultFormatError, match="no 'meta'"):
        Result.load(tmp_path / "nometa.npz")
    _write_npz(tmp_path / "badjson.npz", "{not json", **arrays)
    with pytest.raises(ResultFormatError, match="JSON"):
        Result.load(tmp_path / "badjson.npz")
    _write_npz(tmp_path / "other.npz", dict(meta, format="other-format"), **arrays)
    with pytest.raises(ResultFormatError, match="format 'other-format'"):
        Result.load(tmp_path / "other.npz")
    _write_npz(tmp_path / "v2.npz", dict(meta, version=2), **arrays)
    with pytest.raises(ResultFormatError, match="version 2"):
        Result.load(tmp_path / "v2.npz")
    partial = {k: v for k, v in arrays.items() if k != "work"}
    _write_npz(tmp_path / "partial.npz", meta, **partial)
    with pytest.raises(ResultFormatError, match="missing array.*work"):
        Result.load(tmp_path / "partial.npz")
    _write_npz(tmp_path / "shape.npz", meta, **dict(arrays, q=arrays["q"][:-1]))
    with pytest.raises(ResultFormatError, match="q has shape"):
        Result.load(tmp_path / "shape.npz")
    _write_npz(tmp_path / "labels.npz", dict(meta, joint_names=["a"]), **arrays)
    with pytest.raises(ResultFormatError, match="joint_names has 1 labels"):
        Result.load(tmp_path / "labels.npz")
    # object arrays would need a pickle: refused on load
    with open(tmp_path / "pickle.npz", "wb") as f:
        np.savez(f, meta=np.array(json.dumps(meta)), **dict(arrays, t=np.array([None] * T, dtype=object)))
    with pytest.raises(ResultFormatError):
        Result.load(tmp_path / "pickle.npz")


# -- access --------------------------------------------------------------------------------------

def test_coordinate():
    r = make_result()
    t, q, v = r.coordinate("knee_l_rx")
    assert t is r.t and np.array_equal(q, r.q[:, 3]) and np.array_equal(v, r.v[:, 3])
    with pytest.raises(KeyError, match="did you mean"):
        r.coordinate("knee_l_xr")


def test_slice():
    r = make_result()
    s = r.slice(0.1, 0.2)
    keep = (r.t >= 0.1) & (r.t <= 0.2)
    assert len(s) == keep.sum() > 0
    assert np.array_equal(s.t, r.t[keep]) and np.array_equal(s.joint_wrench, r.joint_wrench[keep])
    assert np.array_equal(s.contact_force, r.contact_force[keep])
    assert np.allclose(s.energy - s.energy[0], s.work)            # the balance still holds
    assert s.work[0] == 0.0
    assert s.info["slice"] == [0.1, 0.2] and "slice" not in r.info
    s.q[:] = 0                                                     # copies, not views
    assert np.any(r.q != 0)
    assert len(r.slice(None, 0.1)) == (r.t <= 0.1).sum()
    assert len(r.slice(0.3)) == (r.t >= 0.3).sum()
    with pytest.raises(ValueError, match="no samples"):
        r.slice(5.0, 6.0)


def test_summary():
    r = make_result()
    text = r.summary()
    assert text.startswith(f"Result: {T} samples")
    assert "nq = 6" in text and "muscles = 4" in text and "joints = 3" in text
    assert "integrator = rk4" in text and "peak joint force" in text
    assert len(text.splitlines()) <= 8


def test_check():
    r = make_result()
    r.check()
    r.joint_wrench = r.joint_wrench[:, :, :3]
    with pytest.raises(ResultFormatError, match="njoint, 6"):
        r.check()


# -- DataFrames ----------------------------------------------------------------------------------

def test_dataframes_labels_and_shapes():
    pd = pytest.importorskip("pandas")
    r = make_result()
    q = r.to_dataframe()
    assert q.shape == (T, NQ) and list(q.columns) == list(COORDS) and q.columns.name == "coordinate"
    assert q.index.name == "t" and np.array_equal(q.index.to_numpy(), r.t)
    assert np.array_equal(q.to_numpy(), r.q)
    assert np.array_equal(r.to_dataframe("v")["knee_l_rx"].to_numpy(), r.v[:, 3])
    a = r.to_dataframe("activation")
    assert list(a.columns) == list(MUSCLES) and a.columns.name == "muscle"

    w = r.to_dataframe("joint_wrench")
    assert w.shape == (T, NJ * 6) and isinstance(w.columns, pd.MultiIndex)
    assert list(w.columns.names) == ["joint", "component"]
    assert list(w["knee_l"].columns) == ["fx", "fy", "fz", "mx", "my", "mz"]
    assert np.array_equal(w[("hip_l", "mz")].to_numpy(), r.joint_wrench[:, 1, 5])

    c = r.to_dataframe("contact_force")
    assert c.shape == (T, NPT * 3) and list(c.columns.names) == ["point", "axis"]
    assert np.array_equal(c[("contact.l.toe_tip", "z")].to_numpy(), r.contact_force[:, 1, 2])

    e = r.to_dataframe("energy")
    assert e.shape == (T, 1) and np.array_equal(e["energy"].to_numpy(), r.energy)
    m = r.to_dataframe("motor_current")
    assert list(m.columns) == ["motor0"]

    wide = r.to_dataframe("all")
    ncol = 2 * NQ + NMUS + 6 * NJ + 3 * NPT + 2 + NMOT
    assert wide.shape == (T, ncol)
    assert list(wide.columns.names) == ["quantity", "name", "component"]
    assert list(wide.columns.get_level_values("quantity").unique()) == [
        "q", "v", "activation", "joint_wrench", "contact_force", "energy", "work", "motor_current"]
    assert np.array_equal(wide[("q", "knee_l_rx", "")].to_numpy(), r.q[:, 3])
    assert np.array_equal(wide[("joint_wrench", "knee_l", "fz")].to_numpy(), r.joint_wrench[:, 2, 2])
    assert np.array_equal(wide[("energy", "", "")].to_numpy(), r.energy)
    assert wide["contact_force"].shape == (T, NPT * 3)


def test_dataframe_without_labels_and_errors():
    pytest.importorskip("pandas")
    r = make_result(nmot=0)
    r.coordinate_names, r.joint_names = (), ()
    assert list(r.to_dataframe("q").columns) == [f"q{i}" for i in range(NQ)]
    assert r.to_dataframe("joint_wrench").columns[0] == ("joint0", "fx")
    assert r.to_dataframe("motor_current").shape == (T, 0)
    assert "motor_current" not in r.to_dataframe("all").columns.get_level_values("quantity")
    with pytest.raises(ValueError, match="expected one of"):
        r.to_dataframe("torque")


def test_dataframe_without_pandas(monkeypatch):
    import builtins

    real = builtins.__import__

    def fake(name, *a, **kw):
        if name == "pandas" or name.startswith("pandas."):
            raise ImportError("No module named 'pandas'")
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(ImportError, match="needs pandas.*pip install"):
        make_result().to_dataframe()
