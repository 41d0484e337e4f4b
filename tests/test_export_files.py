"""Files others read (issue 12 §4): a run as CSV and OpenSim .sto / .mot, read back by OpenSim's
own readers (``opensim.TimeSeriesTable``, ``opensim.Storage``) with the same numbers; the
generalized forces are the prescribed ones, recovered through the recorded joint wrenches.

OpenSim runs in a child process: the opensim 4.6 wheel bundles its own CasADi (3.7) and loads
it globally, so CasADi (3.8, which hbe_sym uses) and opensim cannot both be imported in one
process (whichever comes second fails with undefined symbols).
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import hbe_sym
from hbe_sym import cli
from hbe_sym.body.examples import EXAMPLES
from hbe_sym.io.storage import QUANTITIES
from hbe_sym.sim.joint_forces import generalized_forces
from hbe_sym.sim import Environment, Simulator

# OpenSim's own readers are the oracle (a test dependency: pip install -e ".[test]")
if importlib.util.find_spec("opensim") is None:
    pytest.skip("the oracle is OpenSim's reader: pip install 'opensim>=4.6'", allow_module_level=True)

_READER = r"""
import json, sys
import numpy as np
import opensim as osim
paths, out = json.loads(sys.argv[1]), sys.argv[2]
arrays, docs = {}, []
for k, p in enumerate(paths):
    tab = osim.TimeSeriesTable(p)
    arrays[f"values{k}"] = np.array(tab.getMatrix().to_numpy(), copy=True)
    arrays[f"time{k}"] = np.array(tab.getIndependentColumn())
    sto = osim.Storage(p)
    docs.append({"labels": list(tab.getColumnLabels()),
                 "meta": {m: tab.getTableMetaDataAsString(m) for m in tab.getTableMetaDataKeys()},
                 "storage_in_degrees": bool(sto.isInDegrees()), "storage_rows": int(sto.getSize()),
                 "storage_labels": [sto.getColumnLabels().get(i) for i in range(sto.getColumnLabels().getSize())]})
np.savez(out, **arrays)
print(json.dumps(docs))
"""


def opensim_read(paths, tmp_path) -> list:
    """Per file, ``{"labels", "time", "values", "meta", "storage_*"}`` as OpenSim's
    TimeSeriesTable and Storage read it, in a child process."""
    out = tmp_path / "opensim_read.npz"
    run = subprocess.run([sys.executable, "-c", _READER, json.dumps([str(p) for p in paths]), str(out)],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)   # opensim.log lands there
    assert run.returncode == 0, run.stderr[-2000:]
    docs = json.loads(run.stdout.strip().splitlines()[-1])
    with np.load(out) as z:
        for k, d in enumerate(docs):
            d["values"], d["time"] = z[f"values{k}"], z[f"time{k}"]
    return docs


@pytest.fixture(scope="module")
def stand(full_body):
    sim = Simulator(full_body, integrator="implicit", dt=5e-4)
    return sim.run(0.03, environment=Environment.standing(), q0=full_body.standing_pose(), record_every=1e-3,
                   stimulation=0.05)


def rotations(names):
    return np.array([n.rsplit("_", 1)[1] in ("rx", "ry", "rz") for n in names])


def expected(res, what, cm, degrees):
    """The numbers a file must hold, straight from the Result's arrays."""
    names = list(res.coordinate_names)
    conv = np.where(rotations(names), 180 / np.pi, 1.0) if degrees else 1.0
    if what == "coordinates":
        return res.q * conv
    if what == "speeds":
        return res.v * conv
    if what == "states":
        return np.hstack([res.q * conv, res.v * conv])
    if what == "joint_wrenches":
        return res.joint_wrench.reshape(len(res), -1)
    if what == "contact_forces":
        return res.contact_force.reshape(len(res), -1)
    return generalized_forces(cm, res)


@pytest.fixture(scope="module")
def read_back(stand, full_body, tmp_path_factory):
    """{(what, ext): (path, what OpenSim read)} for every quantity as .sto and .mot."""
    d = tmp_path_factory.mktemp("opensim")
    paths = {}
    for what in QUANTITIES:
        paths[what, "sto"] = stand.to_sto(d / f"{what}.sto", what, model=full_body)
        paths[what, "mot"] = stand.to_mot(d / f"{what}.mot", what, model=full_body)
    docs = opensim_read(list(paths.values()), d)
    return {key: (p, doc) for (key, p), doc in zip(paths.items(), docs)}


@pytest.mark.parametrize("ext", ["sto", "mot"])
@pytest.mark.parametrize("what", QUANTITIES)
def test_opensim_reads_back_the_same_numbers(stand, full_body, read_back, what, ext):
    _, doc = read_back[what, ext]
    labels, t, values, meta = doc["labels"], doc["time"], doc["values"], doc["meta"]
    degrees = ext == "mot" and what in ("coordinates", "speeds", "states")
    # the header OpenSim documents, read by both of its readers
    assert meta["inDegrees"] == ("yes" if degrees else "no")
    assert doc["storage_in_degrees"] == degrees
    assert int(meta["nRows"]) == len(stand) == doc["storage_rows"]
    assert int(meta["nColumns"]) == len(labels) + 1
    assert doc["storage_labels"] == ["time"] + labels
    np.testing.assert_array_equal(t, stand.t)
    # every number bit for bit (17 significant digits)
    np.testing.assert_array_equal(values, expected(stand, what, full_body, degrees))
    # the column names: the model's coordinates, joints and points
    names = list(stand.coordinate_names)
    if what in ("coordinates", "speeds"):
        assert labels == names
    elif what == "states":
        assert labels[0] == "/jointset/pelvis/pelvis_tx/value"
        assert labels[-1] == f"/jointset/{names[-1][:-3]}/{names[-1]}/speed"
    elif what == "generalized_forces":
        assert labels[names.index("knee_r_ry")] == "knee_r_ry_moment" and labels[0] == "pelvis_tx_force"
    elif what == "joint_wrenches":
        k = list(stand.joint_names).index("knee_r")
        assert labels[6 * k: 6 * k + 6] == [f"knee_r_on_shank_r_in_knee_r_{c}" for c in ("fx", "fy", "fz", "mx", "my", "mz")]
    else:
        assert labels[:3] == ["l.heel_force_vx", "l.heel_force_vy", "l.heel_force_vz"]


def read_csv(path, sep=",", skip=0):
    """(labels, (T, n) values): the header line after ``skip`` lines, then numbers, by numpy's
    correctly rounded parser (an independent reader of the plain format)."""
    lines = path.read_text().splitlines()
    return lines[skip].split(sep), np.loadtxt(path, delimiter=sep, skiprows=skip + 1, ndmin=2)


def test_csv_reads_back(stand, tmp_path):
    labels, tab = read_csv(stand.to_csv(tmp_path / "q.csv", "states"))
    assert labels[0] == "time" and len(labels) == 1 + 2 * stand.q.shape[1]
    np.testing.assert_array_equal(tab[:, 0], stand.t)
    np.testing.assert_array_equal(tab[:, 1:], np.hstack([stand.q, stand.v]))
    # pandas reads the same table, labelled
    df = pd.read_csv(tmp_path / "q.csv")
    assert list(df.columns) == labels
    labels, deg = read_csv(stand.to_csv(tmp_path / "deg.csv", degrees=True))
    names = list(stand.coordinate_names)
    np.testing.assert_array_equal(deg[:, 1 + names.index("knee_r_ry")], np.degrees(stand.q[:, names.index("knee_r_ry")]))
    np.testing.assert_array_equal(deg[:, 1 + names.index("pelvis_tz")], stand.q[:, names.index("pelvis_tz")])


def test_generalized_forces_are_the_applied_ones(small_cache, tmp_path):
    # a tree of mixed joints (every rotation sequence's projection), random prescribed generalized
    # forces and motion: the joints transmit exactly those forces on their coordinates
    cm = hbe_sym.build(EXAMPLES["tree_mixed"](), cache=small_cache)
    m = cm.model
    rng = np.random.default_rng(1)
    tau = rng.normal(size=m.nv)
    res = Simulator(cm, integrator="rk4", dt=1e-4).run(0.05, q0=0.5 * rng.normal(size=m.nq), v0=rng.normal(size=m.nv),
                                                       tau=tau, record_every=1e-2)
    assert np.abs(res.joint_wrench).max() > 1.0       # the joints do carry loads
    (doc,) = opensim_read([res.to_sto(tmp_path / "id.sto", "generalized_forces", model=cm)], tmp_path)
    labels, values = doc["labels"], doc["values"]
    assert labels == [f"{c}_moment" if c[-2] == "r" else f"{c}_force" for c in m.coordinate_names]
    np.testing.assert_allclose(values, np.broadcast_to(tau, values.shape), rtol=0, atol=1e-12)


def test_bad_input(stand, tmp_path):
    with pytest.raises(ValueError, match="what = 'angles'"):
        stand.to_sto(tmp_path / "x.sto", "angles")
    with pytest.raises(ValueError, match="model="):
        stand.to_sto(tmp_path / "x.sto", "generalized_forces")
    stand.to_csv(tmp_path / "x.csv")
    with pytest.raises(FileExistsError, match="x.csv"):
        stand.to_csv(tmp_path / "x.csv")
    small = hbe_sym.load_model(EXAMPLES["pendulum"]())
    with pytest.raises(ValueError, match="coordinates are not the run's"):
        stand.to_csv(tmp_path / "y.csv", "generalized_forces", model=small)


def test_cli_export_result(stand, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    stand.save(run / "result.npz")
    assert cli.main(["export-result", str(run), "--format", "mot"]) == 0
    assert {p.name for p in run.glob("*.mot")} == {f"{w}.mot" for w in QUANTITIES}
    labels, q = read_csv(run / "coordinates.mot", sep="\t", skip=6)
    np.testing.assert_array_equal(q[:, 1:], stand.q * np.where(rotations(labels[1:]), 180 / np.pi, 1.0))
    # nothing is overwritten unless asked
    before = (run / "coordinates.mot").read_bytes()
    assert cli.main(["export-result", str(run), "--format", "mot", "--what", "coordinates"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (run / "coordinates.mot").read_bytes() == before
    # a result file, chosen quantities, another folder
    out = tmp_path / "csv"
    assert cli.main(["export-result", str(run / "result.npz"), "--format", "csv", "--what", "speeds",
                     "--out", str(out)]) == 0
    assert [p.name for p in out.iterdir()] == ["speeds.csv"]
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    assert cli.main(["export-result", str(tmp_path / "junk.npz"), "--format", "sto"]) == 2
    assert "junk.npz" in capsys.readouterr().err
    # the model export keeps its command
    assert cli.main(["export", "--urdf", str(tmp_path / "body.urdf")]) == 0
    assert (tmp_path / "body.urdf").read_text().startswith("<?xml")
