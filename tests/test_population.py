"""Population studies (hbe_sym.population): a short ejection over 8 subjects of one topology.

Checks: a 2-worker LocalCluster gives the serial run's frame bit for bit, each worker loading
the build once; a worker killed mid-run has its subject rerun, none lost or doubled; a subject
whose run raises SimulationError is a failed row with the error, the others unchanged; each row
holds what the scenario itself reports for that subject; the summary's figures agree with
numpy and its bootstrap CI with the normal-theory interval; seeds depend on the subject only;
bad input is refused naming it; the ``hbe population`` command writes the same rows."""

from __future__ import annotations

import math
import os
import signal

import numpy as np
import pandas as pd
import pytest
from threadpoolctl import threadpool_limits

from hbe_sym import population, scenarios
from hbe_sym.body.subject import Subject
from hbe_sym.cli import main

#: a short ejection: 10 ms of a 5 ms pulse after the 20 ms settle (about 0.5 s of wall a subject)
SHORT = dict(run_time=0.01, duration=0.005, dt=1e-4, record_every=2e-4)
#: the columns that say where and how long a row ran (not part of its report)
PROVENANCE = ["worker", "wall_s"]


def _table():
    # 8 subjects of the default skeleton: 2 heights x 2 masses x 2 sexes
    return population.sweep(height=[1.62, 1.88], mass=[58.0, 92.0], sex=["male", "female"])


def _bits(df):
    # every float of the frame as its bit pattern, the other columns as they are
    out = df.drop(columns=[c for c in PROVENANCE if c in df.columns]).copy()
    for c in out.columns:
        if out[c].dtype.kind == "f":
            out[c] = out[c].to_numpy().view(np.uint64)
    return out


@pytest.fixture(scope="module")
def serial(full_body):
    # full_body: the library is compiled (or loaded) once by the session; nothing builds here
    return population.run("ejection", _table(), client="serial", progress=False, **SHORT)


@pytest.fixture(scope="module")
def client(full_body):
    import logging

    # the cluster tests need Dask (in the [test] extra); the rest run without it
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                       silence_logs=logging.CRITICAL)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_serial_rows(serial):
    assert list(serial.index) == list(range(8)) and serial.index.name == "subject"
    assert (serial["status"] == "ok").all() and (serial["error"] == "").all()
    # the inputs come first, in the table's order
    pd.testing.assert_frame_equal(serial[["height", "mass", "sex"]].reset_index(drop=True), _table())
    assert serial["seed"].nunique() == 8
    # heavier subjects load their lumbar spine more, at either height and sex
    light, heavy = serial[serial["mass"] == 58.0], serial[serial["mass"] == 92.0]
    assert (heavy["lumbar_load_peak"].to_numpy() > light["lumbar_load_peak"].to_numpy()).all()


def test_row_is_the_scenarios_own_report(serial, full_body):
    # subject 5 run directly through the scenario: the row holds its report, figure for figure
    r = serial.loc[5]
    s = Subject(r["height"], r["mass"], r["sex"])
    # (a study runs each subject on one BLAS thread, as Dask's workers do: the same here)
    with threadpool_limits(limits=1):
        rep = scenarios.ejection(full_body.with_subject(s), **SHORT).report
    assert r["lumbar_load_peak"] == rep["lumbar_load_peak"] and r["HIC15"] == rep["HIC15"]
    for lv, f in rep["spine_compression_peak"].items():
        assert r[f"spine_compression_peak.{lv}"] == f
    for lv, (rot, tr) in rep["spine_jolt_peak"].items():
        assert r[f"spine_jolt_peak.{lv}.rotational"] == rot and r[f"spine_jolt_peak.{lv}.translational"] == tr
    assert r["check.energy_balance"] == rep["checks"]["energy_balance"]["value"]
    assert r["check.energy_balance.passed"] == rep["checks"]["energy_balance"]["passed"]
    assert r["Nij_mode"] == rep["Nij_mode"] and r["not_computed"] == ""
    # every scalar of the report is a column
    for k, v in rep.items():
        if isinstance(v, (int, float, str)):
            assert r[k] == v, k


def test_dask_gives_the_serial_frame_bit_for_bit(serial, client):
    df = population.run("ejection", _table(), client=client, progress=False, **SHORT)
    pd.testing.assert_frame_equal(_bits(df), _bits(serial), check_exact=True)
    # both workers ran subjects, none of them in this process
    workers = set(df["worker"])
    assert len(workers) == 2 and not any(w.endswith(f":{os.getpid()}") for w in workers)

    # each worker loaded the compiled build once, however many subjects it ran
    def loads():
        from hbe_sym import population as p

        return p._LOADS

    assert sorted(client.run(loads).values()) == [1, 1]


def test_a_killed_worker_loses_no_subject(serial, client, tmp_path):
    marker = tmp_path / "killed"
    victim = 3

    def ejection_that_kills_once(model, **kw):
        # the first attempt at the victim kills its own worker process; the rerun goes through
        s = model.subject
        if (s.height, s.mass, s.sex) == (1.62, 92.0, "female") and not marker.exists():
            marker.write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
        return scenarios.ejection(model, **kw)

    assert tuple(serial.loc[victim, ["height", "mass", "sex"]]) == (1.62, 92.0, "female")
    table = _table().iloc[:4]
    df = population.run(ejection_that_kills_once, table, client=client, progress=False, **SHORT)
    assert marker.exists(), "the victim's first attempt did not run"
    # each subject exactly once, in order, ok, with the serial run's report
    assert list(df.index) == list(range(4)) and (df["status"] == "ok").all()
    pd.testing.assert_frame_equal(_bits(df), _bits(serial.iloc[:4]), check_exact=True)
    # the victim ran again on a live worker, not the one it killed
    assert not df.loc[victim, "worker"].endswith(f":{marker.read_text()}")


def test_a_failed_run_is_a_row(serial):
    # the heavy subjects take 300 g at a 2 ms step: the run blows up (a real SimulationError)
    def ejection_or_blow_up(model, **kw):
        if model.subject.mass > 90.0:
            return scenarios.ejection(model, peak_g=300.0, dt=2e-3, record_every=2e-3, run_time=0.1)
        return scenarios.ejection(model, **kw)

    table = _table().iloc[[0, 2]]  # 1.62 m males: 58 kg, then 92 kg
    df = population.run(ejection_or_blow_up, table, client="serial", progress=False, **SHORT)
    assert list(df["status"]) == ["ok", "failed"]
    assert df.loc[1, "error"].startswith("SimulationError") and "non-finite" in df.loc[1, "error"]
    # the stopped run keeps the figures of its finite records and says which it could not give
    assert "after the stop" in df.loc[1, "not_computed"] and np.isfinite(df.loc[1, "HIC15"])
    # the other subject is untouched: the serial study's row, bit for bit
    ok = df.loc[[0], [c for c in serial.columns if c not in PROVENANCE]]
    pd.testing.assert_frame_equal(_bits(ok), _bits(serial.loc[[0]]), check_exact=True)
    # the summary is over the runs that are ok
    summ = population.summarize(df)
    assert summ.loc["HIC15", "n"] == 1 and summ.loc["HIC15", "mean"] == df.loc[0, "HIC15"]
    assert math.isnan(summ.loc["HIC15", "sd"]) and math.isnan(summ.loc["HIC15", "ci_low"])


def test_cli_writes_the_rows(serial, tmp_path, capsys):
    table = tmp_path / "subjects.csv"
    _table().iloc[[2, 7]].to_csv(table, index=False)
    out, summ = tmp_path / "results.csv", tmp_path / "summary.csv"
    opts = ["--run-time", "0.01", "--duration", "0.005", "--dt", "1e-4", "--record-every", "2e-4"]
    assert main(["population", "ejection", "--subjects", str(table), "--out", str(out), "--summary", str(summ),
                 "--serial", "--no-progress", *opts]) == 0
    assert "2 subjects" in capsys.readouterr().out
    # the CSV holds every float in full (read back exactly, by Python's own parser)
    got = pd.read_csv(out, index_col="subject", dtype=str)
    want = serial.iloc[[2, 7]]
    for c in ("lumbar_load_peak", "HIC15", "spine_compression_peak.L5_S1", "seed"):
        assert [float(x) for x in got[c]] == [float(x) for x in want[c]], c
    assert list(pd.read_csv(summ, index_col="figure").columns) == ["n", "mean", "sd", "p5", "p50", "p95",
                                                                     "ci_low", "ci_high"]
    # an existing output is not replaced; a table without a sex column is refused, naming it
    assert main(["population", "ejection", "--subjects", str(table), "--out", str(out), "--serial"]) == 2
    _table()[["height", "mass"]].to_csv(table, index=False)
    assert main(["population", "ejection", "--subjects", str(table), "--out", str(tmp_path / "x.csv"),
                 "--serial"]) == 2
    err = capsys.readouterr().err
    assert "exists" in err and "missing column sex" in err


# -- no simulation: the tables, the seeds, the summaries, bad input ------------------------------

def _fake_scenario(model, seed, scale=1.0):
    # a stand-in scenario: figures from the subject, its seed and the global generators
    report = {"m": float(model.model.total_mass) * scale, "own": float(np.random.default_rng(seed).random()),
              "glob": float(np.random.random()), "not_computed": {}}
    return scenarios.ScenarioResult("fake", None, report)


def test_seeds_follow_the_subject_not_its_place(full_body):
    table = population.sweep(height=[1.7, 1.8], mass=70.0)
    np.random.seed(123)
    before = np.random.random()
    np.random.seed(123)
    a = population.run(_fake_scenario, table, client="serial", progress=False)
    b = population.run(_fake_scenario, table.iloc[::-1], client="serial", progress=False)
    # the caller's global generator is left where it was
    assert np.random.random() == before
    assert list(a["seed"]) == list(b["seed"])[::-1] and a["seed"].nunique() == 2
    for c in ("own", "glob"):
        assert list(a[c]) == list(b[c])[::-1]
    assert a.loc[0, "seed"] == population.subject_seed({"height": 1.7, "mass": 70.0, "sex": "male"})
    # a study's own seed: each subject's is derived from it and the subject, as reproducibly
    c, d = (population.run(_fake_scenario, table, client="serial", progress=False, seed=5) for _ in range(2))
    assert list(c["own"]) == list(d["own"]) and not set(c["seed"]) & set(a["seed"])
    assert c.loc[1, "seed"] == population.subject_seed({"height": 1.8, "mass": 70.0, "sex": "male"}, 5)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        population.run(_fake_scenario, table, client="serial", seed=-1)
    assert a.loc[0, "m"] == pytest.approx(70.0, rel=1e-12)


def _nested_scenario(model, **kw):
    # a stand-in report with every kind of figure a scenario gives
    heavy = model.model.total_mass > 65.0
    report = {"lumbar_load_peak": 900.0, "Nij_mode": "NCF", "spine_compression_peak": {"L5_S1": 1.5, "T1_T2": 0.5},
              "spine_jolt_peak": {"L5_S1": (3.0, 4.0)}, "rom_overshoot_deg": {"knee_l_ry": 2.5} if heavy else {},
              "checks": {"energy_balance": {"value": 0.01, "limit": 0.05, "passed": True, "meaning": "m"}},
              "not_computed": {"HIC15": "too short"} if heavy else {}}
    return scenarios.ScenarioResult("nested", None, report)


def test_flatten_report_scalars_vectors_series_and_none():
    flat = population.flatten_report({"fell_time": None, "com_margin": np.arange(100.0), "grf": np.array([1.0, 2.0]),
                                      "peak": np.float64(3.0), "fell": np.bool_(False), "not_computed": {}})
    assert flat == {"fell_time": None, "grf.0": 1.0, "grf.1": 2.0, "peak": 3.0, "fell": False, "not_computed": ""}


def test_nested_figures_become_columns(full_body):
    df = population.run(_nested_scenario, population.sweep(mass=[60.0, 80.0]), client="serial", progress=False)
    assert list(df.columns[df.columns.get_loc("error") + 1:]) == [
        "lumbar_load_peak", "Nij_mode", "spine_compression_peak.L5_S1", "spine_compression_peak.T1_T2",
        "spine_jolt_peak.L5_S1.rotational", "spine_jolt_peak.L5_S1.translational", "rom_overshoot_deg.knee_l_ry",
        "check.energy_balance", "check.energy_balance.passed", "not_computed", "worker", "wall_s"]
    assert list(df["spine_jolt_peak.L5_S1.translational"]) == [4.0, 4.0]
    # a range-of-motion overshoot lists only the coordinates that pass: absent is 0 deg
    assert list(df["rom_overshoot_deg.knee_l_ry"]) == [0.0, 2.5]
    assert list(df["not_computed"]) == ["", "HIC15: too short"]
    assert df["check.energy_balance.passed"].dtype == bool
    # the results are a subject table of the same subjects
    assert population.subject_table(df) == population.subject_table(population.sweep(mass=[60.0, 80.0]))
    assert list(population.summarize(df).index) == [
        "lumbar_load_peak", "spine_compression_peak.L5_S1", "spine_compression_peak.T1_T2",
        "spine_jolt_peak.L5_S1.rotational", "spine_jolt_peak.L5_S1.translational", "rom_overshoot_deg.knee_l_ry",
        "check.energy_balance"]


def test_serial_without_dask(full_body, monkeypatch):
    monkeypatch.setattr(population, "_dask", lambda: None)
    df = population.run(_fake_scenario, [Subject(1.7, 60.0)], progress=False, scale=2.0)
    assert df.loc[0, "worker"].endswith(f":{os.getpid()}") and df.loc[0, "m"] == pytest.approx(120.0)


def test_tables_sweeps_and_fuzzy_samples(tmp_path):
    from hbe_sym.body.fuzzy import FuzzySet

    sw = population.sweep(height=[1.6, 1.8], mass=[60.0, 80.0, 100.0], **{"segment.head.mass": [4.0, 5.0]})
    assert sw.shape == (12, 4) and list(sw.iloc[1]) == [1.6, 60.0, "male", 5.0]
    specs = population.subject_table(sw)
    assert specs[1]["overrides"] == {"segment.head.mass": 5.0}
    # a CSV with an empty override cell keeps the subject's own value
    path = tmp_path / "t.csv"
    path.write_text("label,height,mass,sex,segment.head.mass\na,1.7,70,female,\nb,1.8,80,male,5.5\n")
    specs = population.subject_table(path)
    assert [s["overrides"] for s in specs] == [{}, {"segment.head.mass": 5.5}]
    assert [s["label"] for s in specs] == ["a", "b"] and specs[0]["sex"] == "female"
    # fuzzy samples: the same seed gives the same table, and the values are FuzzySet.sample's
    base = Subject()
    fs = FuzzySet.relative({"segment.thigh_*.mass": 0.1}, base)
    t1, t2 = population.fuzzy(fs, base, 5, seed=7), population.fuzzy(fs, base, 5, seed=7)
    pd.testing.assert_frame_equal(t1, t2, check_exact=True)
    assert t1[list(fs)].to_dict("records") == fs.sample(5, seed=7)
    subs = fs.subjects(base, 2, seed=7)
    assert [s["overrides"] for s in population.subject_table(subs)] == [s.overrides for s in subs]


def test_summary_against_numpy_and_the_normal_interval():
    rng = np.random.default_rng(3)
    x = rng.normal(10.0, 2.0, 400)
    df = pd.DataFrame({"height": 1.7, "mass": 70.0, "sex": "male", "seed": 0, "status": "ok", "error": "",
                       "f": x, "const": 5.0, "txt": "a", "worker": "w", "wall_s": 1.0})
    df.loc[0, "status"] = "failed"
    df.loc[0, "f"] = 1e9  # a failed run's figure is left out
    s = population.summarize(df, seed=1)
    assert list(s.index) == ["f", "const"]
    y = x[1:]
    r = s.loc["f"]
    assert r["n"] == 399 and r["mean"] == pytest.approx(y.mean(), rel=1e-14)
    assert r["sd"] == pytest.approx(y.std(ddof=1), rel=1e-14)
    assert [r["p5"], r["p50"], r["p95"]] == pytest.approx(list(np.percentile(y, [5, 50, 95])), rel=1e-14)
    # the bootstrap CI of the mean of 399 normal draws: mean -+ 1.96 sd / sqrt(n), within 10 %
    half = 1.959964 * y.std(ddof=1) / math.sqrt(len(y))
    assert r["ci_low"] == pytest.approx(y.mean() - half, abs=0.1 * half)
    assert r["ci_high"] == pytest.approx(y.mean() + half, abs=0.1 * half)
    assert s.loc["const", "ci_low"] == s.loc["const", "ci_high"] == 5.0 and s.loc["const", "sd"] == 0.0
    # reproducible
    pd.testing.assert_frame_equal(population.summarize(df, seed=1), s, check_exact=True)
    with pytest.raises(ValueError, match="'nope'"):
        population.summarize(df, columns=["nope"])
    with pytest.raises(ValueError, match="'txt' is not numeric"):
        population.summarize(df, columns=["f", "txt"])


def test_bad_input_is_refused_naming_it(tmp_path):
    ok = population.sweep(height=1.7, mass=70.0)
    with pytest.raises(ValueError, match="unknown scenario 'ejectoin'.*ejection, frontal-crash"):
        population.run("ejectoin", ok, client="serial")
    with pytest.raises(ValueError, match="empty"):
        population.run("ejection", [], client="serial")
    with pytest.raises(ValueError, match="empty"):
        population.run("ejection", ok.iloc[:0], client="serial")
    with pytest.raises(ValueError, match="missing column sex"):
        population.run("ejection", ok[["height", "mass"]], client="serial")
    bad = pd.DataFrame({"height": [1.7, 0.2], "mass": [70.0, 70.0], "sex": ["male", "male"]})
    with pytest.raises(ValueError, match="row 1: height 0.2 m is outside"):
        population.run("ejection", bad, client="serial")
    bad = pd.DataFrame({"height": [1.7], "mass": ["heavy"], "sex": ["male"]})
    with pytest.raises(ValueError, match="row 0: mass must be a number, got 'heavy'"):
        population.run("ejection", bad, client="serial")
    bad = pd.DataFrame({"height": [1.7], "mass": [70.0], "sex": ["m"]})
    with pytest.raises(ValueError, match="row 0: sex must be 'male' or 'female', got 'm'"):
        population.run("ejection", bad, client="serial")
    with pytest.raises(ValueError, match="column 'segment.head.mas'.*segment.head.mass"):
        population.run("ejection", ok.assign(**{"segment.head.mas": 4.0}), client="serial")
    with pytest.raises(ValueError, match="segment.head.mass"):
        population.run("ejection", ok.assign(**{"segment.head.mass": -4.0}), client="serial")
    with pytest.raises(ValueError, match="unknown option 'peak'.*peak_g"):
        population.run("ejection", ok, client="serial", peak=3.0)
    with pytest.raises(ValueError, match="scenario frontal-crash: unknown option 'peak_g'"):
        population.run("frontal_crash", ok, client="serial", peak_g=3.0)
    with pytest.raises(ValueError, match="option 'model' is set by population.run"):
        population.run("ejection", ok, client="serial", model=None)
    with pytest.raises(ValueError, match="no such file"):
        population.run("ejection", tmp_path / "none.csv", client="serial")
    with pytest.raises(ValueError, match="client must be"):
        population.run(_fake_scenario, ok, client="cluster")
    with pytest.raises(ValueError, match="workers"):
        population.run("ejection", ok, workers=0)
