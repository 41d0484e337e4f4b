"""Figures of a run: the pulse, the head, the neck, the spine, the contacts, the energy.

Every function takes a :class:`hbe_sym.sim.Result` (and what else it names) and returns a
``matplotlib.figure.Figure`` built without pyplot (no global state, no display needed, safe in
threads and on a headless machine). A figure whose channels the run did not record returns
None. :func:`scenario_figures` picks the figures a scenario's report needs.
"""

from __future__ import annotations

import numpy as np

from .. import injury
from .limits import LIMITS

__all__ = ["pulse", "head_acceleration", "upper_neck", "spine_compression", "spine_peaks", "spine_jolt",
           "contact_forces", "energy_balance", "dri_response", "standing", "scenario_figures"]

#: scenarios on the ground (hbe_sym.scenarios.movement): judged by :func:`standing`
MOVEMENTS = ("stand", "squat", "step", "jump-kick", "jump_kick")

G = injury.G
#: levels drawn over time (the rest appear in the per-level peaks)
SPINE_TRACES = ("L5_S1", "L3_L4", "L1_L2", "T12_L1", "T6_T7", "T1_T2", "C7_T1", "C0_C1")


def _figure(rows: int = 1, height: float = 3.2):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, height * rows), layout="constrained")
    axes = fig.subplots(rows, 1, squeeze=False)[:, 0]
    return fig, axes


def _limit_line(ax, key: str, scale: float, sign: float = 1.0):
    lim = LIMITS[key]
    if lim.limit is not None:
        ax.axhline(sign * lim.limit * scale, color="tab:red", ls="--", lw=1.0,
                   label=f"limit {lim.limit * lim.scale:.3g} {lim.unit}".rstrip())


def pulse(t, a, title: str = "seat acceleration"):
    """The frame's acceleration pulse (g) over time."""
    fig, (ax,) = _figure()
    ax.plot(t, np.asarray(a) / G, color="k")
    ax.set(xlabel="time (s)", ylabel="acceleration (g)", title=title)
    ax.grid(alpha=0.3)
    return fig


def head_acceleration(res):
    """The head's resultant proper acceleration (g, CFC 1000 when the rate allows) with the
    HIC15 window shaded."""
    if not np.size(res.body_com_acceleration) or "head" not in res.body_names:
        return None
    a = injury.proper_acceleration(res, "head")
    fs = 1.0 / np.median(np.diff(res.t))
    ar = np.linalg.norm(injury.cfc(res.t, a, 1000) if fs >= 10000 else a, axis=1)
    h = injury.hic15(res.t, ar)
    fig, (ax,) = _figure()
    ax.plot(res.t, ar / G, color="k", lw=1.0, label="head resultant")
    ax.axvspan(h.t1, h.t2, color="tab:orange", alpha=0.25, label=f"HIC15 = {h.value:.0f} window")
    ax.set(xlabel="time (s)", ylabel="acceleration (g)", title="head acceleration (centre of mass)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def upper_neck(res):
    """Upper-neck axial force (kN, tension positive) and flexion moment (N m), SAE J211 signs,
    with the FMVSS 208 tension and compression limits."""
    if "C0_C1" not in res.joint_names:
        return None
    n = injury.upper_neck(res)
    fig, (ax1, ax2) = _figure(2, 2.6)
    ax1.plot(res.t, n["fz"] * 1e-3, color="k", lw=1.0, label="Fz")
    _limit_line(ax1, "neck_tension_peak", 1e-3)
    _limit_line(ax1, "neck_compression_peak", 1e-3, sign=-1.0)
    ax1.set(ylabel="axial force (kN)", title="upper neck (J211: tension +)")
    ax1.legend(loc="upper right", fontsize=8)
    ax2.plot(res.t, n["my"], color="tab:blue", lw=1.0, label="My at the load cell")
    ax2.plot(res.t, n["my_oc"], color="tab:green", lw=1.0, ls=":", label="My at the condyles")
    ax2.set(xlabel="time (s)", ylabel="moment (N m)")
    ax2.legend(loc="upper right", fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    return fig


def spine_compression(res):
    """Axial compression (kN, positive) at chosen spinal levels over time, with the lumbar limit."""
    levels = [lv for lv in SPINE_TRACES if lv in res.joint_names]
    if not levels:
        return None
    comp = injury.spine_compression(res, levels)
    fig, (ax,) = _figure(1, 3.6)
    for lv in levels:
        ax.plot(res.t, comp[lv] * 1e-3, lw=1.0, label=lv)
    _limit_line(ax, "lumbar_load_peak", 1e-3)
    ax.set(xlabel="time (s)", ylabel="compression (kN)", title="spine: axial compression per level")
    ax.legend(loc="upper right", fontsize=7, ncol=3)
    ax.grid(alpha=0.3)
    return fig


def spine_peaks(peaks: dict):
    """Peak compression (kN) per level, caudal to cranial, with the lumbar limit."""
    if not peaks:
        return None
    levels = list(peaks)
    fig, (ax,) = _figure(1, 3.4)
    vals = np.array([peaks[lv] for lv in levels]) * 1e-3
    colors = ["tab:red" if lv.startswith("L") and v * 1e3 > LIMITS["lumbar_load_peak"].limit else "tab:gray"
              for lv, v in zip(levels, vals)]
    ax.bar(range(len(levels)), vals, color=colors)
    ax.set_xticks(range(len(levels)), levels, rotation=60, fontsize=7)
    _limit_line(ax, "lumbar_load_peak", 1e-3)
    ax.set(ylabel="peak compression (kN)", title="spine: peak compression per level")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    return fig


def spine_jolt(jolts: dict):
    """Peak rotational (kN m/s) and translational (kN/s) jolt per spinal level."""
    if not jolts:
        return None
    levels = list(jolts)
    rot = np.array([jolts[lv][0] for lv in levels]) * 1e-3
    tra = np.array([jolts[lv][1] for lv in levels]) * 1e-3
    fig, (ax1, ax2) = _figure(2, 2.6)
    ax1.bar(range(len(levels)), rot, color="tab:purple")
    ax1.set(ylabel="kN m/s", title="SE(3)-jolt peaks per level: rotational (torque rate)")
    ax2.bar(range(len(levels)), tra, color="tab:brown")
    ax2.set(ylabel="kN/s", title="translational (force rate)")
    for ax in (ax1, ax2):
        ax.set_xticks(range(len(levels)), levels, rotation=60, fontsize=7)
        ax.grid(alpha=0.3, axis="y")
    return fig


def contact_forces(res, body_weight: float | None = None):
    """The total contact force on the body (seat, belts, ground), resultant and vertical, in
    body weights when ``body_weight`` (N) is given, else kN."""
    if not np.size(res.contact_force):
        return None
    f = res.contact_force.sum(axis=1)
    scale, unit = (1.0 / body_weight, "body weights") if body_weight else (1e-3, "kN")
    fig, (ax,) = _figure()
    ax.plot(res.t, np.linalg.norm(f, axis=1) * scale, color="k", lw=1.0, label="resultant")
    ax.plot(res.t, f[:, 2] * scale, color="tab:blue", lw=1.0, ls="--", label="vertical")
    ax.plot(res.t, f[:, 0] * scale, color="tab:orange", lw=1.0, ls=":", label="forward (x)")
    ax.set(xlabel="time (s)", ylabel=unit, title="contact and belt forces on the body (total)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def energy_balance(res):
    """The balance ``energy - energy[0]`` against ``work`` (J) and their difference."""
    fig, (ax,) = _figure()
    de = res.energy - res.energy[0]
    ax.plot(res.t, de, color="k", lw=1.0, label="energy - energy(0)")
    ax.plot(res.t, res.work, color="tab:green", lw=1.0, ls="--", label="work of non-gravitational forces")
    ax.plot(res.t, de - res.work, color="tab:red", lw=1.0, label="residual")
    ax.set(xlabel="time (s)", ylabel="J", title="energy balance")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def dri_response(t, a):
    """The DRI model's response ω²δ/g to the seat acceleration along the spine."""
    fig, (ax,) = _figure()
    d = injury.dri_history(t, a)
    ax.plot(t, d, color="k", lw=1.0, label=f"DRI = {np.max(d):.1f}")
    _limit_line(ax, "DRI", 1.0)
    ax.set(xlabel="time (s)", ylabel="ω²δ/g", title="Dynamic Response Index (spinal model)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def standing(res, report: dict | None = None):
    """Did the body stay up: the pelvis's height and the trunk's tilt (pelvis to head, from the
    vertical) over time with the report's ``fall_criteria`` (:mod:`hbe_sym.scenarios.movement`), and the
    fall's time when there was one."""
    if res.body_com is None or not np.size(res.body_com) or "head" not in res.body_names:
        return None
    crit = (report or {}).get("fall_criteria") or {}
    FALL_ROOT_SHARE, FALL_TILT_DEG = crit.get("root_share", 0.5), crit.get("tilt_deg", 60.0)
    pelvis = res.body_com[:, 0]
    trunk = res.body_com[:, list(res.body_names).index("head")] - pelvis
    tilt = np.degrees(np.arccos(np.clip(trunk[:, 2] / np.linalg.norm(trunk, axis=1), -1.0, 1.0)))
    fig, (a1, a2) = _figure(2, 2.6)
    a1.plot(res.t, pelvis[:, 2], color="k", lw=1.0, label="pelvis centre of mass")
    a1.axhline(FALL_ROOT_SHARE * pelvis[0, 2], color="tab:red", ls="--", lw=1.0,
               label=f"fall: below {FALL_ROOT_SHARE:.0%} of the start")
    a1.axhline(0.0, color="0.5", lw=0.8)
    a1.set(ylabel="height (m)", title="pelvis height")
    a2.plot(res.t, tilt, color="k", lw=1.0, label="trunk tilt")
    a2.axhline(FALL_TILT_DEG, color="tab:red", ls="--", lw=1.0, label=f"fall: {FALL_TILT_DEG:.0f} deg")
    a2.set(xlabel="time (s)", ylabel="deg", title="trunk tilt from the vertical")
    ft = (report or {}).get("fell_time")
    for ax in (a1, a2):
        if ft is not None:
            ax.axvline(ft, color="tab:red", lw=0.8, alpha=0.6)
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3)
    return fig


def scenario_figures(name: str, res, report: dict, pulse_t=None, pulse_a=None, body_weight=None) -> dict:
    """{file stem: Figure} for a scenario's run (figures the run cannot give are left out)."""
    figs = {}
    if name in MOVEMENTS:
        figs["standing"] = standing(res, report)
        figs["contact_forces"] = contact_forces(res, body_weight)
        figs["energy_balance"] = energy_balance(res)
        return {k: f for k, f in figs.items() if f is not None}
    if pulse_t is not None:
        figs["pulse"] = pulse(pulse_t, pulse_a, "seat acceleration along the spine" if name == "ejection"
                              else "sled deceleration")
        if name == "ejection":
            figs["dri"] = dri_response(pulse_t, pulse_a)
    figs["head_acceleration"] = head_acceleration(res)
    figs["upper_neck"] = upper_neck(res)
    figs["spine_compression"] = spine_compression(res)
    figs["spine_peaks"] = spine_peaks(report.get("spine_compression_peak") or {})
    figs["spine_jolt"] = spine_jolt(report.get("spine_jolt_peak") or {})
    figs["contact_forces"] = contact_forces(res, body_weight)
    figs["energy_balance"] = energy_balance(res)
    return {k: f for k, f in figs.items() if f is not None}
