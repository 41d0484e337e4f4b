"""The injury figures a report judges, with their limits and sources.

Each entry maps a scenario report key to how the report shows it: a label, the display unit
and scale, the limit (in the report's SI unit) and the document that sets it. A figure passes
when it does not exceed its limit. The limits are those of :mod:`hbe_sym.injury` (see
docs/injury.md for the criteria and their sources); this table only names them for display.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import injury

__all__ = ["Limit", "LIMITS", "judge"]


@dataclass(frozen=True)
class Limit:
    """How a report shows one figure: ``value * scale`` in ``unit``; ``limit`` in SI (None: no
    published limit, shown without a verdict)."""

    label: str
    unit: str
    scale: float
    limit: float | None
    source: str


#: report key -> Limit (SI limits; the 50th-percentile male dummy's where they differ by size)
LIMITS = {
    "HIC15": Limit("HIC15", "", 1.0, 700.0, "FMVSS 208 S6.2(b) (49 CFR 571.208), 50th male"),
    "HIC36": Limit("HIC36", "", 1.0, 1000.0, "FMVSS 208 S6.2(a), former 36 ms limit"),
    "Nij": Limit("Nij", "", 1.0, 1.0, "FMVSS 208 S6.6(a), 50th male intercepts"),
    "neck_tension_peak": Limit("upper-neck tension", "kN", 1e-3, 4170.0, "FMVSS 208 S6.6(b), 50th male"),
    "neck_compression_peak": Limit("upper-neck compression", "kN", 1e-3, 4000.0, "FMVSS 208 S6.6(c), 50th male"),
    "chest_3ms": Limit("chest 3 ms clip", "g", 1.0 / injury.G, float(injury.CHEST_3MS_LIMIT),
                       "FMVSS 208 S6.3 (60 g)"),
    "lumbar_load_peak": Limit("lumbar compression peak", "kN", 1e-3, float(injury.LUMBAR_LIMIT),
                              "14 CFR 25.562(c)(7) (1500 lb)"),
    "DRI": Limit("Dynamic Response Index", "", 1.0, 18.0,
                 "about 5 % spinal injury in operational ejections: Brinkley & Shaffer 1971, AGARD-AR-330, MIL-S-9479"),
    "head_excursion": Limit("head forward excursion", "m", 1.0, None, "no regulatory limit for an adult"),
    "head_acceleration_peak": Limit("head acceleration peak", "g", 1.0 / injury.G, None, ""),
    # movements on the ground (hbe_sym.scenarios.movement): what a person watching would judge
    "efficiency": Limit("tracking efficiency (joints)", "%", 1.0, None, "the joint-space share of the commanded motion"),
    "efficiency_world": Limit("efficiency in the world", "%", 1.0, None,
                              "every body's centre of mass against the reference with its stance foot planted"),
    "com_margin_min": Limit("centre of mass to support edge, least", "cm", 100.0, None,
                            "negative: outside the support polygon"),
    "trunk_tilt_max_deg": Limit("trunk tilt, largest", "deg", 1.0, 60.0, "this project's fall threshold"),
    "sink_max": Limit("deepest body below the ground", "cm", 100.0, 0.05, "this project's fall threshold"),
    "peak_grf_bw": Limit("vertical ground force peak", "BW", 1.0, None, "body weights"),
    "strength_use_max": Limit("joint torque over the subject's strength", "", 1.0, 1.0,
                              "the measured maximal torque that way (hbe info --strength)"),
    "sway_rms": Limit("centre-of-pressure sway RMS", "mm", 1e3, None, "quiet standing"),
}


def judge(report: dict) -> list:
    """Rows ``(key, label, shown value, unit, shown limit or None, verdict, source)`` for the
    report's figures that :data:`LIMITS` knows, in its order; verdict is ``"pass"``,
    ``"exceeds"`` or ``""`` (no limit)."""
    rows = []
    for key, lim in LIMITS.items():
        if key not in report or not isinstance(report[key], (int, float)):
            continue
        val = float(report[key])
        shown_lim = None if lim.limit is None else lim.limit * lim.scale
        verdict = "" if lim.limit is None else ("pass" if val <= lim.limit else "exceeds")
        rows.append((key, lim.label, val * lim.scale, lim.unit, shown_lim, verdict, lim.source))
    return rows
