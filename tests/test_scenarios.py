"""The impact scenarios on the full default body: a 15 g ejection and a 70 km/h frontal crash.

Checks: the report's figures exist and are finite; the ejection's DRI is that of its seat pulse
(closed form of a long rectangular pulse); the lumbar compression lies in the band the DRI
implies (mass above the level × g × DRI, ±50 %: the SDOF spine model's peak spring force,
with the arms and the seat back sharing the load), is larger at L5 than at T1, and grows with
peak g; the crash's head excursion is that of a belted occupant without an airbag; the energy
balance closes; no rotation passes its range of motion by more than 5 deg; bad options are refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _helpers import mass_above

from hbe_sym import scenarios
from hbe_sym.injury import DRI_ZETA, G

pytestmark = pytest.mark.slow

#: no rotation may pass its anatomical range by more than this (deg): the spine's end-of-range
#: rows put the segments' failure moments 3-6 deg past the range (docs/passive.md)
ROM_BOUND_DEG = 5.0


def _within_ranges(rep):
    over = rep["rom_overshoot_deg"]
    assert rep["rom_overshoot_max_deg"] == (max(over.values()) if over else 0.0)
    assert rep["rom_overshoot_max_deg"] <= ROM_BOUND_DEG, (rep["rom_overshoot_joint"],
                                                          {k: round(v, 2) for k, v in list(over.items())[:8]})




@pytest.fixture(scope="module")
def ejection15(full_body):
    return scenarios.ejection(full_body, peak_g=15.0)


def test_ejection_report(ejection15, full_body):
    rep = ejection15.report
    for k in ("DRI", "spine_compression_peak", "spine_jolt_peak", "lumbar_load_peak", "neck_tension_peak", "Nij",
              "HIC15"):
        assert k in rep, k
    assert not rep["not_computed"]
    # DRI of a rectangular pulse longer than the SDOF's first peak: (a/g)(1 + exp(-ζπ/√(1-ζ²)))
    closed = 15.0 * (1.0 + math.exp(-DRI_ZETA * math.pi / math.sqrt(1.0 - DRI_ZETA ** 2)))
    assert rep["DRI"] == pytest.approx(closed, rel=2e-3)
    m = full_body.model
    comp = rep["spine_compression_peak"]
    band = mass_above(m, "L5") * G * rep["DRI"]
    assert 0.5 * band < comp["L5_S1"] < 1.5 * band, (comp["L5_S1"], band)
    assert comp["L5_S1"] > comp["T1_T2"]
    rot, trans = rep["spine_jolt_peak"]["L5_S1"]
    assert rot > 0 and trans > 0
    # the implicit step's numerical dissipation at dt = 5e-5 s (it shrinks with dt; 2 % needs 2.5e-5 s)
    assert rep["energy_balance_residual"] < 0.05
    _within_ranges(rep)


def test_ejection_lumbar_load_grows_with_peak_g(ejection15, full_body):
    low = scenarios.ejection(full_body, peak_g=8.0, run_time=0.12)
    assert low.report["lumbar_load_peak"] < ejection15.report["lumbar_load_peak"]


@pytest.fixture(scope="module")
def crash70(full_body):
    return scenarios.frontal_crash(full_body)


def test_frontal_crash_report(crash70):
    rep = crash70.report
    for k in ("HIC15", "HIC36", "Nij", "neck_tension_peak", "chest_3ms", "head_excursion", "spine_compression_peak",
              "spine_jolt_peak", "lumbar_load_peak"):
        assert k in rep and np.all(np.isfinite(rep[k] if not isinstance(rep[k], dict) else list(rep[k].values()))), k
    # belted occupants without an airbag: the head travels forward some 0.45 - 0.65 m relative to
    # the sled at 40-56 km/h (PMHS and Hybrid III; recalled, docs/injury.md); 70 km/h goes further
    assert 0.45 < rep["head_excursion"] < 0.9, rep["head_excursion"]
    assert rep["energy_balance_residual"] < 0.05
    _within_ranges(rep)
    # the 70 km/h crash's head figure lies within what belted, airbag-free dummies showed in the
    # first NHTSA NCAP tests at 56 km/h (52 vehicles of 1979-80: driver HIC 547-4611, passenger
    # 429-2858; docs/injury.md); a faster crash sits high in that range, not beyond it
    assert 429 < rep["HIC36"] < 2858, rep["HIC36"]


def test_frontal_crash_at_the_ncap_speed_against_the_ncap_tests(full_body, crash70):
    """At the NCAP speed (56 km/h, 35 mph) the belted, airbag-free occupant's HIC and chest 3 ms
    lie within one standard deviation of the mean of the thirteen 1979 NCAP barrier tests of
    lap-shoulder belted dummies (driver HIC 1099 ± 381, chest 55.7 ± 16.1 g; right-front
    passenger HIC 1179 ± 555, chest 47.2 ± 14.6 g; Traffic Injury Prevention 2024,
    doi:10.1080/15389588.2024.2315892, abstract re-read); the head's forward excursion lies in
    the belted PMHS/Hybrid III range; and every head figure grows with the speed."""
    fast = crash70.report
    rep = scenarios.frontal_crash(full_body, speed_kmh=56.0).report
    g = 9.80665
    print(f"\n56 km/h: HIC15 {rep['HIC15']:.0f}, HIC36 {rep['HIC36']:.0f}, chest 3 ms {rep['chest_3ms'] / g:.1f} g, "
          f"head excursion {rep['head_excursion']:.3f} m, neck tension {rep['neck_tension_peak']:.0f} N; "
          f"70 km/h: HIC36 {fast['HIC36']:.0f}, chest {fast['chest_3ms'] / g:.1f} g")
    # the driver's and the passenger's mean +- 1 SD (the model has no steering wheel: both apply)
    for lo, hi in ((1099 - 381, 1099 + 381), (1179 - 555, 1179 + 555)):
        assert lo < rep["HIC36"] < hi, rep["HIC36"]
    for lo, hi in ((55.7 - 16.1, 55.7 + 16.1), (47.2 - 14.6, 47.2 + 14.6)):
        assert lo < rep["chest_3ms"] / g < hi, rep["chest_3ms"] / g
    assert 0.45 < rep["head_excursion"] < 0.65, rep["head_excursion"]
    for k in ("HIC15", "HIC36", "chest_3ms", "head_excursion", "neck_tension_peak"):
        assert rep[k] < fast[k], k
    assert rep["energy_balance_residual"] < 0.05


def test_bad_options_are_refused(full_body):
    with pytest.raises(ValueError, match="speed_kmh"):
        scenarios.frontal_crash(full_body, speed_kmh=-5.0)
    with pytest.raises(ValueError, match="harness"):
        scenarios.frontal_crash(full_body, harness="4-point")
    with pytest.raises(ValueError, match="increase"):
        scenarios.ejection(full_body, shape=([0.0, 0.1, 0.05], [0.0, 100.0, 0.0]))
    with pytest.raises(ValueError, match="finite"):
        scenarios.ejection(full_body, shape=([0.0, 0.1], [0.0, float("nan")]))
    with pytest.raises(ValueError, match="peak_g"):
        scenarios.ejection(full_body, peak_g=0.0)


def test_a_diverging_scenario_keeps_its_records_and_says_what_is_missing(full_body):
    # 300 g at a 2 ms implicit step: the run blows up within a few records
    from hbe_sym.sim import SimulationError

    with pytest.raises(SimulationError) as info:
        scenarios.ejection(full_body, peak_g=300.0, dt=2e-3, record_every=2e-3, run_time=0.1)
    e = info.value
    assert e.result is not None and len(e.result) >= 3
    rep = e.report
    assert "after the stop" in rep["not_computed"] and "non-finite" in rep["not_computed"]["after the stop"]
    # the figures of the finite records are there; each one that is not says why
    assert rep["DRI"] == pytest.approx(300.0 * 1.4857, rel=2e-3)
    assert np.isfinite(rep["HIC15"]) and rep["t_end"] < 0.1
    for label, why in rep["not_computed"].items():
        assert isinstance(why, str) and why, label
