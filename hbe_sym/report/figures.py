"""Figures of a run: the pulse, the head, the neck, the spine, the contacts, the energy.

Every function takes a :class:`hbe_sym.sim.Result` (and what else it names) and returns a
``matplotlib.figure.Figure`` built without pyplot (no global state, no display needed, safe in
threads and on a headless machine); given ``ax=`` (an Axes, or a sequence of as many Axes as
the figure has panels) it draws there and returns that Axes' figure. A figure whose channels
the run did not record returns None. :func:`scenario_figures` picks the figures a scenario's
report needs; :meth:`hbe_sym.sim.Result.plot` calls the same functions by name.
"""

from __future__ import annotations

import numpy as np

from .. import injury
from .limits import LIMITS

__all__ = ["pulse", "head_acceleration", "upper_neck", "spine_compression", "spine_peaks", "spine_jolt",
           "contact_forces", "energy_balance", "dri_response", "joint_coordinates", "reaction_forces", "spine_loads",
           "joint_jolts", "criterion", "CRITERIA", "MAIN_JOINTS", "standing", "scenario_figures"]

#: scenarios on the ground (hbe_sym.scenarios.movement): judged by :func:`standing`
MOVEMENTS = ("stand", "squat", "step", "jump-kick", "jump_kick")

G = injury.G
#: levels drawn over time (the rest appear in the per-level peaks)
SPINE_TRACES = ("L5_S1", "L3_L4", "L1_L2", "T12_L1", "T6_T7", "T1_T2", "C7_T1", "C0_C1")
LUMBAR_LEVELS = ("L5_S1", "L4_L5", "L3_L4", "L2_L3", "L1_L2")
#: the joints a scenario's report plots the angles and rates of (those the model has): their
#: sagittal rotation (about the joint frame's y axis, pointing left: flexion / extension)
MAIN_JOINTS = ("hip_r", "knee_r", "ankle_r", "L5_S1", "T12_L1", "C7_T1", "C0_C1", "glenohumeral_r", "elbow_r")
#: the contact points of a seated or standing body, grouped by what they touch (point names
#: of :mod:`hbe_sym.sim.environment`); the rest (belt points, other spheres) form "other"
REACTION_GROUPS = (
    ("feet (ground or foot plate)", ("heel", "mt1", "mt5", "toe_tip")),
    ("seat pan", ("ischium", "buttock", "thigh_back", "thigh_distal", "trochanter")),
    ("backrest", ("sacrum", "back.L3", "back.T12", "back.T8", "back.T4", "back.C7", "scapula", "flank")),
    ("headrest", ("head.occiput",)),
)
_ROTATIONS = ("rx", "ry", "rz")


def _figure(rows: int = 1, height: float = 3.2, ax=None):
    """A new figure of ``rows`` panels, or the given Axes (one, or a sequence of ``rows``)."""
    if ax is not None:
        axes = [ax] if hasattr(ax, "plot") else list(ax)
        if len(axes) != rows or not all(hasattr(a, "plot") for a in axes):
            raise ValueError(f"ax: this figure has {rows} panel(s); give {'an Axes' if rows == 1 else f'{rows} Axes'}, "
                             f"got {ax!r}")
        return axes[0].figure, axes
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, height * rows), layout="constrained")
    axes = fig.subplots(rows, 1, squeeze=False)[:, 0]
    return fig, axes


def _rate(res) -> float:
    return 1.0 / np.median(np.diff(res.t))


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


def _head_resultant(res):
    # the head's resultant proper acceleration (m/s²), CFC 1000 when the rate allows (as the report)
    a = injury.proper_acceleration(res, "head")
    return np.linalg.norm(injury.cfc(res.t, a, 1000) if _rate(res) >= 10000 else a, axis=1)


def head_acceleration(res, window: float = 0.015, ax=None):
    """The head's resultant proper acceleration (g, CFC 1000 when the rate allows) with the
    HIC window (15 ms, or ``window`` s) shaded."""
    if not np.size(res.body_com_acceleration) or "head" not in res.body_names:
        return None
    ar = _head_resultant(res)
    h = injury.hic(res.t, ar, window)
    fig, (ax,) = _figure(ax=ax)
    ax.plot(res.t, ar / G, color="k", lw=1.0, label="head resultant")
    ax.axvspan(h.t1, h.t2, color="tab:orange", alpha=0.25,
               label=f"HIC{window * 1e3:.0f} = {h.value:.0f} window")
    ax.set(xlabel="time (s)", ylabel="acceleration (g)", title="head acceleration (centre of mass)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def upper_neck(res, ax=None):
    """Upper-neck axial force (kN, tension positive) and flexion moment (N m), SAE J211 signs,
    with the FMVSS 208 tension and compression limits (two panels)."""
    if "C0_C1" not in res.joint_names:
        return None
    n = injury.upper_neck(res)
    fig, (ax1, ax2) = _figure(2, 2.6, ax)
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


def spine_compression(res, levels=None, ax=None):
    """Axial compression (kN, positive) at spinal levels over time (default: a choice along the
    column), with the lumbar limit."""
    levels = [lv for lv in (SPINE_TRACES if levels is None else levels) if lv in res.joint_names]
    if not levels:
        return None
    comp = injury.spine_compression(res, levels)
    fig, (ax,) = _figure(1, 3.6, ax)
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


def contact_forces(res, body_weight: float | None = None, ax=None):
    """The total contact force on the body (seat, belts, ground), resultant and vertical, in
    body weights when ``body_weight`` (N) is given, else kN."""
    if not np.size(res.contact_force):
        return None
    f = res.contact_force.sum(axis=1)
    scale, unit = (1.0 / body_weight, "body weights") if body_weight else (1e-3, "kN")
    fig, (ax,) = _figure(ax=ax)
    ax.plot(res.t, np.linalg.norm(f, axis=1) * scale, color="k", lw=1.0, label="resultant")
    ax.plot(res.t, f[:, 2] * scale, color="tab:blue", lw=1.0, ls="--", label="vertical")
    ax.plot(res.t, f[:, 0] * scale, color="tab:orange", lw=1.0, ls=":", label="forward (x)")
    ax.set(xlabel="time (s)", ylabel=unit, title="contact and belt forces on the body (total)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def energy_balance(res, ax=None):
    """The balance ``energy - energy[0]`` against ``work`` (J) and their difference."""
    fig, (ax,) = _figure(ax=ax)
    de = res.energy - res.energy[0]
    ax.plot(res.t, de, color="k", lw=1.0, label="energy - energy(0)")
    ax.plot(res.t, res.work, color="tab:green", lw=1.0, ls="--", label="work of non-gravitational forces")
    ax.plot(res.t, de - res.work, color="tab:red", lw=1.0, label="residual")
    ax.set(xlabel="time (s)", ylabel="J", title="energy balance")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def dri_response(t, a, ax=None):
    """The DRI model's response ω²δ/g to the seat acceleration along the spine."""
    fig, (ax,) = _figure(ax=ax)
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


def _coordinate_columns(res, joints) -> list:
    """Column indices of ``joints``: a joint's name gives its rotational coordinates, a
    coordinate's name that coordinate (a translation must be named as a coordinate)."""
    names = list(res.coordinate_names)
    if joints is None:
        joints = [f"{j}_ry" for j in MAIN_JOINTS if f"{j}_ry" in names]
        # a model without those joints: its first rotations
        joints = joints or [c for c in names if c.rsplit("_", 1)[-1] in _ROTATIONS][:12]
    elif isinstance(joints, str):
        joints = [joints]
    cols = []
    for j in joints:
        if j in names:
            cols.append(names.index(j))
            continue
        own = [k for k, c in enumerate(names) if c.rsplit("_", 1)[0] == j and c.rsplit("_", 1)[1] in _ROTATIONS]
        if not own:
            import difflib

            near = difflib.get_close_matches(str(j), list(res.joint_names) + names, n=3, cutoff=0.6)
            raise KeyError(f"joints: no joint with a free rotation, nor coordinate, named {j!r}"
                           + (f"; did you mean {', '.join(near)}?" if near else ""))
        cols += own
    return list(dict.fromkeys(cols))


def joint_coordinates(res, joints=None, rates: bool = False, ax=None):
    """Joint angles (deg) or their rates (deg/s) over time, one line per coordinate.

    ``joints``: joint names (each gives its rotational coordinates, e.g. ``"knee_r"``) or
    coordinate names (``"knee_r_ry"``; translations, ``"L5_S1_tz"``, are drawn in mm or mm/s
    on a panel of their own); default the flexion-extension (``_ry``) of :data:`MAIN_JOINTS`. A switching joint's angles are
    drawn in its first chart (:meth:`hbe_sym.sim.Result.in_chart`), so they run continuously.
    """
    cols = _coordinate_columns(res, joints)
    if not cols:
        return None
    q, v = res.in_chart(0) if np.size(res.charts) else (np.asarray(res.q), np.asarray(res.v))
    x = v if rates else q
    names = list(res.coordinate_names)
    rot = [k for k in cols if names[k].rsplit("_", 1)[1] in _ROTATIONS]
    tra = [k for k in cols if k not in rot]
    kinds = [(rot, np.degrees, "deg/s" if rates else "deg"), (tra, lambda y: y * 1e3, "mm/s" if rates else "mm")]
    kinds = [kd for kd in kinds if kd[0]]
    fig, axes = _figure(len(kinds), 3.2, ax)
    for a, (ks, conv, unit) in zip(axes, kinds):
        for k in ks:
            a.plot(res.t, conv(x[:, k]), lw=1.0, label=names[k])
        a.set(ylabel=unit)
        a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, ncol=1 + len(ks) // 14)
        a.grid(alpha=0.3)
    axes[0].set_title("joint " + ("rates" if rates else "angles"))
    axes[-1].set_xlabel("time (s)")
    return fig


def _point_group(name: str) -> str:
    base = name.split(".", 1)[1] if name[:2] in ("l.", "r.") else name
    for label, members in REACTION_GROUPS:
        if base in members:
            return label
    return "other (belts, other spheres)"


def reaction_forces(res, points=None, body_weight: float | None = None, ax=None):
    """The resultant reaction force on the body from each surface (the feet's ground or foot
    plate, the seat pan, the backrest, the headrest, the rest: belts and other spheres) and in
    total, over time; or, with ``points`` (names), each point's. A group sums the recorded
    forces of its points (:data:`REACTION_GROUPS`; a point's record is everything acting on
    it, a belt over it included). In body weights when ``body_weight`` (N) is given, else kN."""
    if not np.size(res.contact_force):
        return None
    names = list(res.point_names) or [f"point{i}" for i in range(res.contact_force.shape[1])]
    f = np.asarray(res.contact_force)
    if points is not None:
        points = [points] if isinstance(points, str) else list(points)
        for p in points:
            if p not in names:
                import difflib

                near = difflib.get_close_matches(p, names, n=3, cutoff=0.6)
                raise KeyError(f"points: no contact point {p!r}" + (f"; did you mean {', '.join(near)}?" if near else ""))
        groups = {p: [names.index(p)] for p in points}
    else:
        groups = {}
        for k, n in enumerate(names):
            groups.setdefault(_point_group(n), []).append(k)
    scale, unit = (1.0 / body_weight, "body weights") if body_weight else (1e-3, "kN")
    fig, (ax,) = _figure(ax=ax)
    for label, ks in groups.items():
        ax.plot(res.t, np.linalg.norm(f[:, ks].sum(axis=1), axis=1) * scale, lw=1.0, label=label)
    if points is None:
        ax.plot(res.t, np.linalg.norm(f.sum(axis=1), axis=1) * scale, color="k", lw=1.2, ls="--", label="total")
    ax.set(xlabel="time (s)", ylabel=unit, title="reaction forces on the body (resultant)")
    ax.legend(loc="upper right", fontsize=7)
    ax.grid(alpha=0.3)
    return fig


def spine_loads(res, levels=None, ax=None):
    """Per spinal level over time (:func:`hbe_sym.injury.spine_loads`): axial compression (kN,
    with the lumbar limit), shear (kN, resultant of the two) and bending moment (N m,
    resultant), three panels; default levels a choice along the column."""
    levels = [lv for lv in (SPINE_TRACES if levels is None else levels) if lv in res.joint_names]
    if not levels:
        return None
    loads = injury.spine_loads(res, levels)
    fig, (a1, a2, a3) = _figure(3, 2.6, ax)
    for lv in levels:
        a1.plot(res.t, loads[lv]["compression"] * 1e-3, lw=1.0, label=lv)
        a2.plot(res.t, loads[lv]["shear"] * 1e-3, lw=1.0, label=lv)
        a3.plot(res.t, loads[lv]["moment"], lw=1.0, label=lv)
    _limit_line(a1, "lumbar_load_peak", 1e-3)
    a1.set(ylabel="compression (kN)", title="spine per level: compression, shear, bending moment")
    a2.set(ylabel="shear (kN)")
    a3.set(ylabel="moment (N m)", xlabel="time (s)")
    a1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    for a in (a1, a2, a3):
        a.grid(alpha=0.3)
    return fig


def joint_jolts(res, joints=None, ax=None):
    """The SE(3)-jolt's magnitudes over time (``Result.joint_jolt``, when recorded): rotational
    (torque rate, kN m/s) and translational (force rate, kN/s), per joint (default: a choice of
    spinal levels), two panels."""
    if not np.size(res.joint_jolt):
        return None
    names = list(res.joint_names)
    if joints is None:
        joints = [j for j in SPINE_TRACES if j in names]
    joints = [joints] if isinstance(joints, str) else list(joints)
    for j in joints:
        if j not in names:
            import difflib

            near = difflib.get_close_matches(j, names, n=3, cutoff=0.6)
            raise KeyError(f"joints: no joint {j!r}" + (f"; did you mean {', '.join(near)}?" if near else ""))
    if not joints:
        return None
    jolt = np.asarray(res.joint_jolt)
    fig, (a1, a2) = _figure(2, 2.6, ax)
    for j in joints:
        k = names.index(j)
        a1.plot(res.t, np.linalg.norm(jolt[:, k, 3:], axis=1) * 1e-3, lw=1.0, label=j)
        a2.plot(res.t, np.linalg.norm(jolt[:, k, :3], axis=1) * 1e-3, lw=1.0, label=j)
    a1.set(ylabel="kN m/s", title="SE(3)-jolt per joint: rotational (torque rate)")
    a2.set(ylabel="kN/s", xlabel="time (s)", title="translational (force rate)")
    a1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    return fig


def _risk_panel(ax, risk, value: float, key: str, xmax: float, what: str, source: str):
    # the risk curve over the criterion's values, its limit, and the run's value and risk
    lim = LIMITS[key].limit
    x = np.linspace(0.0, xmax, 400)
    with np.errstate(over="ignore"):
        curve = risk(x)
    ax.plot(x, curve * 100.0, color="k", lw=1.0, label=f"risk of {what} ({source})")
    ax.axvline(lim, color="tab:red", ls="--", lw=1.0, label=f"limit {lim:g}")
    p = float(risk(value))
    ax.plot([value], [p * 100.0], "o", color="tab:blue", label=f"this run: {value:.3g}, risk {p * 100:.1f} %")
    ax.set(xlabel=LIMITS[key].label, ylabel="risk (%)", ylim=(0, 100))
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)


def _neck_channels(res):
    n = injury.upper_neck(res)
    return n, (600 if _rate(res) >= 6000 else None)


def _hic_figure(res, key, ax):
    if not np.size(res.body_com_acceleration) or "head" not in res.body_names:
        return None
    window = 0.015 if key == "HIC15" else 0.036
    fig, (a1, a2) = _figure(2, 2.8, ax)
    head_acceleration(res, window, ax=a1)
    value = injury.hic(res.t, _head_resultant(res), window).value
    form = "hic15" if key == "HIC15" else "nhtsa1995"
    src = "Eppinger et al. 1999" if key == "HIC15" else "NHTSA 1995, after Prasad & Mertz 1985"
    _risk_panel(a2, lambda h: injury.hic_ais3_risk(h, form), value, key, max(2500.0, 1.2 * value), "AIS 3+ head injury",
                src)
    return fig


def _nij_figure(res, ax):
    if "C0_C1" not in res.joint_names:
        return None
    n, cfc = _neck_channels(res)
    curve = injury.nij_history(res.t, n["fx"], n["fz"], n["my"], cfc=cfc)
    fig, (a1, a2) = _figure(2, 2.8, ax)
    a1.plot(res.t, curve, color="k", lw=1.0, label="Nij (the mode that holds)")
    _limit_line(a1, "Nij", 1.0)
    a1.set(xlabel="time (s)", ylabel="Nij", title="neck injury criterion" + (" (CFC 600)" if cfc else ""))
    a1.legend(loc="upper right", fontsize=8)
    a1.grid(alpha=0.3)
    value = float(np.max(curve))
    _risk_panel(a2, injury.nij_ais3_risk, value, "Nij", max(2.0, 1.2 * value), "AIS 3+ neck injury",
                "Eppinger et al. 1999")
    return fig


def _dri_figure(pulse_ta, ax):
    if pulse_ta is None:
        raise ValueError("criterion 'DRI': give the seat's acceleration along the spine, pulse=(t, a) (s, m/s²)")
    t, a = pulse_ta
    fig, (a1, a2) = _figure(2, 2.8, ax)
    dri_response(t, a, ax=a1)
    value = float(injury.dri(t, a))
    _risk_panel(a2, injury.dri_spinal_injury_risk, value, "DRI", max(30.0, 1.2 * value), "spinal injury",
                "log-normal through 5 % at 18, an estimate")
    return fig


#: criterion name -> what its figure shows
CRITERIA = {
    "HIC15": "head resultant acceleration with the HIC15 window; AIS 3+ risk curve with the limit 700",
    "HIC36": "head resultant acceleration with the HIC36 window; AIS 3+ risk curve with the limit 1000",
    "Nij": "Nij over time with the limit 1; AIS 3+ neck risk curve",
    "neck": "upper-neck axial force with the FMVSS 208 tension and compression limits, and the moment",
    "lumbar": "lumbar compression per level with the 6672 N limit",
    "DRI": "the DRI model's response with the limit 18; spinal-injury risk curve (needs pulse=(t, a))",
}


def criterion(res, name: str, pulse=None, ax=None):
    """One injury criterion's curve with its threshold and, where a published risk curve
    exists, the risk curve with the run's value marked (:data:`CRITERIA`); ``pulse`` the
    seat's acceleration ``(t, a)`` along the spine for ``"DRI"``."""
    if name not in CRITERIA:
        raise ValueError(f"criterion {name!r}: expected one of {', '.join(CRITERIA)}")
    if name in ("HIC15", "HIC36"):
        return _hic_figure(res, name, ax)
    if name == "Nij":
        return _nij_figure(res, ax)
    if name == "neck":
        return upper_neck(res, ax=ax)
    if name == "lumbar":
        return spine_compression(res, LUMBAR_LEVELS, ax=ax)
    return _dri_figure(pulse, ax)


def scenario_figures(name: str, res, report: dict, pulse_t=None, pulse_a=None, body_weight=None) -> dict:
    """{file stem: Figure} for a scenario's run (figures the run cannot give are left out)."""
    figs = {}
    if name in MOVEMENTS:
        figs["standing"] = standing(res, report)
        figs["joint_angles"] = joint_coordinates(res)
        figs["joint_rates"] = joint_coordinates(res, rates=True)
        figs["reaction_forces"] = reaction_forces(res, body_weight=body_weight)
        figs["joint_jolts"] = joint_jolts(res)
        figs["spine_loads"] = spine_loads(res)
        figs["contact_forces"] = contact_forces(res, body_weight)
        figs["energy_balance"] = energy_balance(res)
        return {k: f for k, f in figs.items() if f is not None}
    if pulse_t is not None:
        figs["pulse"] = pulse(pulse_t, pulse_a, "seat acceleration along the spine" if name == "ejection"
                              else "sled deceleration")
        if name == "ejection":
            figs["dri"] = criterion(res, "DRI", (pulse_t, pulse_a))
    figs["head_acceleration"] = criterion(res, "HIC15")
    if "HIC36" in report:
        figs["hic36"] = criterion(res, "HIC36")
    figs["nij"] = criterion(res, "Nij")
    figs["upper_neck"] = upper_neck(res)
    figs["spine_loads"] = spine_loads(res)
    figs["spine_peaks"] = spine_peaks(report.get("spine_compression_peak") or {})
    figs["spine_jolt"] = spine_jolt(report.get("spine_jolt_peak") or {})
    figs["joint_jolts"] = joint_jolts(res)
    figs["joint_angles"] = joint_coordinates(res)
    figs["joint_rates"] = joint_coordinates(res, rates=True)
    figs["reaction_forces"] = reaction_forces(res, body_weight=body_weight)
    figs["contact_forces"] = contact_forces(res, body_weight)
    figs["energy_balance"] = energy_balance(res)
    return {k: f for k, f in figs.items() if f is not None}
