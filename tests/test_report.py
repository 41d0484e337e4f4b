"""A scenario's output folder and the ``hbe run`` / ``hbe report`` commands: the files are
written, readable and self-contained, the figures' verdicts follow the limits, nothing of an
earlier run is overwritten unless asked, the energy balance is a checked invariant."""

from __future__ import annotations

import json
import math
import re
import warnings

import numpy as np
import pytest

from hbe_sym import cli, report, scenarios
from hbe_sym.report import limits
from hbe_sym.sim import Result

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def short_ejection(full_body):
    # 20 ms of a 10 g pulse: enough for every channel, fast
    return scenarios.ejection(full_body, peak_g=10.0, duration=0.05, run_time=0.02)


def test_write_folder(short_ejection, full_body, tmp_path):
    out = tmp_path / "run"
    page = short_ejection.save(out, build=full_body.build_info)
    assert page == out / "report.html"
    names = {p.name for p in out.iterdir()}
    assert {"result.npz", "report.json", "report.html", "pulse.csv", "figures"} <= names
    assert not [n for n in names if n.startswith(".hbe-report-")]
    # the result reads back equal
    res = Result.load(out / "result.npz")
    np.testing.assert_array_equal(res.q, short_ejection.result.q)
    np.testing.assert_array_equal(res.joint_jolt, short_ejection.result.joint_jolt)
    # the report document holds the report's numbers and the inputs
    doc = report.load_report(out)
    assert doc["scenario"] == "ejection" and doc["options"]["peak_g"] == 10.0
    assert doc["report"]["DRI"] == pytest.approx(short_ejection.report["DRI"], rel=1e-15)
    assert doc["subject"]["mass_kg"] == pytest.approx(full_body.model.total_mass)
    assert doc["build"]["path"] == full_body.build_info["path"]
    # the pulse table is the one the frame followed
    tab = np.loadtxt(out / "pulse.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(tab[:, 1], short_ejection.pulse[1], rtol=1e-15)
    # each figure is a PNG
    figs = sorted((out / "figures").glob("*.png"))
    # the figures issue 12 lists: joint angles and rates, reaction forces, spine compression,
    # shear and moment, jolts, the criteria's curves with their thresholds and risk
    assert {"head_acceleration", "nij", "upper_neck", "spine_loads", "spine_peaks", "joint_jolts", "joint_angles",
            "joint_rates", "reaction_forces", "energy_balance", "dri"} <= {f.stem for f in figs}
    for f in figs:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_page_is_self_contained(short_ejection, tmp_path):
    page = short_ejection.save(tmp_path / "run").read_text()
    # no script, no link or image from the network: every image is embedded
    assert "<script" not in page.lower()
    srcs = re.findall(r"src='([^']*)'", page) + re.findall(r'src="([^"]*)"', page)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert not re.search(r"(href|src)=['\"]?https?:", page)
    # the verdicts: the DRI at 10 g rectangular is 14.9 (< 18), the table says so
    assert "Dynamic Response Index" in page and "pass" in page
    assert short_ejection.report["checks"]["energy_balance"]["passed"]


def test_nothing_is_overwritten(short_ejection, tmp_path):
    out = tmp_path / "run"
    short_ejection.save(out)
    before = (out / "report.json").read_bytes()
    with pytest.raises(FileExistsError, match="report.json"):
        short_ejection.save(out)
    assert (out / "report.json").read_bytes() == before
    # a user's own file in the folder is kept when the run is replaced
    (out / "notes.txt").write_text("mine")
    short_ejection.save(out, overwrite=True)
    assert (out / "notes.txt").read_text() == "mine"
    with pytest.raises(FileExistsError, match="file"):
        short_ejection.save(out / "notes.txt")


def test_render_again(short_ejection, tmp_path):
    out = tmp_path / "run"
    short_ejection.save(out)
    (out / "report.html").unlink()
    for f in (out / "figures").iterdir():
        f.unlink()
    page = report.render(out)
    assert page.is_file() and "HBE-Sym report: ejection" in page.read_text()
    assert len(list((out / "figures").glob("*.png"))) >= 6
    with pytest.raises(report.ReportError, match="report.json"):
        report.render(tmp_path)
    (out / "report.json").write_text("{")
    with pytest.raises(report.ReportError, match="JSON"):
        report.render(out)


def test_judge_follows_the_limits():
    rows = {r[0]: r for r in limits.judge({"HIC15": 700.0, "Nij": 1.2, "chest_3ms": 30 * 9.80665,
                                           "head_excursion": 0.5, "spine_compression_peak": {"L5_S1": 1.0}})}
    assert rows["HIC15"][5] == "pass"                       # at the limit passes
    assert rows["Nij"][5] == "exceeds"
    assert rows["chest_3ms"][2] == pytest.approx(30.0) and rows["chest_3ms"][4] == pytest.approx(60.0)
    assert rows["head_excursion"][5] == "" and rows["head_excursion"][4] is None
    assert "spine_compression_peak" not in rows             # dicts are not judged as one figure


def test_energy_balance_is_a_checked_invariant(short_ejection, monkeypatch):
    from hbe_sym.scenarios import impact

    res = short_ejection.result
    c = impact._checks(impact._energy_residual(res))["energy_balance"]
    assert c["passed"] and c["value"] == pytest.approx(short_ejection.report["energy_balance_residual"])
    # a run whose work integral leaks 10 %: the check fails and a warning says so
    leaky = Result(**{**{k: getattr(res, k) for k in ("t", "q", "v", "activation", "joint_wrench", "contact_force",
                                                      "energy", "motor_current")}, "work": res.work * 0.9})
    assert not impact._checks(impact._energy_residual(leaky))["energy_balance"]["passed"]
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        impact._finish("x", leaky, type("S", (), {"residual": 0.0})(), None, None, {}, [])
    assert any("energy_balance" in str(x.message) for x in w)


def test_cli_run_and_report(full_body, tmp_path, capsys):
    out = tmp_path / "cli"
    rc = cli.main(["run", "ejection", "--peak-g", "8", "--duration", "0.1", "--run-time", "0.01", "--no-progress",
                   "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert f"report: {out / 'report.html'}" in text
    assert re.search(r"Dynamic Response Index\s+11\.\d+", text)   # 8 g x 1.4857
    doc = json.loads((out / "report.json").read_text())
    assert doc["options"]["peak_g"] == 8.0 and doc["options"]["run_time"] == 0.01
    assert math.isclose(doc["report"]["DRI"], 8.0 * 1.4857, rel_tol=2e-3)
    # the viewer page: the seat's patches and the harness's belts are drawn, the belts pull
    assert f"viewer: {out / 'view.html'}" in text
    view = (out / "view.html").read_text()
    data = json.loads(re.search(r'id="hbe-view-data">(.*?)</script>', view, re.S).group(1))
    assert data["planes"] >= 3 and data["belts"] >= 1 and data["arrows"] > 0
    assert data["records"] == len(Result.load(out / "result.npz"))
    # the same folder again is refused, and nothing changes
    before = (out / "report.json").read_bytes()
    assert cli.main(["run", "ejection", "--run-time", "0.01", "--out", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (out / "report.json").read_bytes() == before
    assert cli.main(["report", str(out)]) == 0
    assert "report.html" in capsys.readouterr().out
    assert cli.main(["report", str(tmp_path / "nothing")]) == 2


def test_cli_run_list_and_bad_input(tmp_path, capsys):
    assert cli.main(["run", "--list"]) == 0
    text = capsys.readouterr().out
    for name in scenarios.SCENARIOS:
        assert f"{name}:" in text
    assert "--peak-g" in text and "--speed-kmh" in text
    # a pulse table from a CSV file with decreasing times is refused with the scenario's message
    bad = tmp_path / "pulse.csv"
    bad.write_text("t_s,acceleration_m_s2\n0.0,0\n0.1,10\n0.05,0\n")
    assert cli.main(["run", "ejection", "--shape", str(bad), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert "increase" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["run", "ejection", "--peak-g", "lots", "--out", str(tmp_path / "o")])
    with pytest.raises(SystemExit):
        cli.main(["run", "ejection"])          # --out is required
