"""Movements on the ground, judged as a person watching them would.

A movement that scores 100 % in joint space can still end on the floor: the joint-space
efficiency (:func:`hbe_sym.control.tracking_efficiency`) cannot see the root. Every movement's
report here says, besides it, whether the body fell and when, how close its centre of mass came
to the edge of its support, how far a body part went into the ground, what ground forces the
movement needed (in body weights), what joint torques it needed against the subject's strengths,
and the share of the motion realised in the world (:func:`movement_report`).

Scenarios: :func:`stand` (quiet standing under noise, optionally pushed), and the shipped
reference motions :func:`squat`, :func:`step` and :func:`jump_kick` tracked by the cerebellar
controller with the root and the discs passive (no residual forces).

What counts as a fall (:data:`FALL_ROOT_SHARE`, :data:`FALL_TILT_DEG`, :data:`SINK_DEPTH`):
the pelvis below half its starting height, the trunk (pelvis to head) tilted more than 60° from
the vertical, or a body's centre of mass more than 5 cm below the ground (the body has passed
through the floor). These are this project's thresholds: they mark what nobody watching would
call standing, not a clinical definition.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import injury
from ..control import Balance, Reference, SpinalReflexes, Tracking, load_motion, tracking_efficiency
from ..sim import SimulationError, Simulator
from ..sim.environment import contact_sites, quiet_stance
from .impact import ScenarioResult, _subject

__all__ = ["movement_report", "support_margin", "stand", "squat", "step", "jump_kick",
           "FALL_ROOT_SHARE", "FALL_TILT_DEG", "SINK_DEPTH"]

G = injury.G
#: fell: the pelvis below this share of its starting height above the ground
FALL_ROOT_SHARE = 0.5
#: fell: the trunk (the pelvis-to-head line) tilted more than this from the vertical, deg
FALL_TILT_DEG = 60.0
#: fell: a body's centre of mass this far below the ground (m): it went through the floor
SINK_DEPTH = 0.05
#: a record is airborne when the ground carries less than this share of the weight
AIRBORNE_SHARE = 0.02
#: a contact point belongs to the support polygon when it carries this share of the weight
LOADED_SHARE = 0.005


def support_margin(point_xy, polygon_xy) -> float:
    """Signed distance (m) from ``point_xy`` to the edge of the convex hull of ``polygon_xy``
    (k, 2): positive inside, negative outside. One or two support points make a point or a
    segment, so the margin is minus the distance to it (never positive)."""
    p = np.asarray(point_xy, float)
    P = np.asarray(polygon_xy, float).reshape(-1, 2)
    if len(P) == 0:
        return float("nan")
    hull = _hull(P)
    if len(hull) == 1:
        return -float(np.linalg.norm(p - hull[0]))
    # the distance to each edge (a segment), and inside-ness from the edges' outward sides
    dists, inside = [], True
    n = len(hull) if len(hull) > 2 else 1
    for i in range(n):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        e = b - a
        s = np.clip(np.dot(p - a, e) / np.dot(e, e), 0.0, 1.0)
        dists.append(np.linalg.norm(p - (a + s * e)))
        # counter-clockwise hull: inside is to the left of every edge
        if len(hull) > 2 and e[0] * (p - a)[1] - e[1] * (p - a)[0] < 0:
            inside = False
    d = float(min(dists))
    return d if (inside and len(hull) > 2) else -d


def _hull(P: np.ndarray) -> np.ndarray:
    # the support's convex hull, counter-clockwise (Qhull through scipy); a point or a segment
    # when the points are fewer than three or collinear (its two extreme points)
    from scipy.spatial import ConvexHull, QhullError

    pts = np.unique(P, axis=0)
    if len(pts) <= 2:
        return pts
    try:
        return pts[ConvexHull(pts).vertices]
    except QhullError:
        u = pts - pts.mean(axis=0)
        d = np.linalg.svd(u, full_matrices=False)[2][0]
        s = u @ d
        return pts[[int(np.argmin(s)), int(np.argmax(s))]]


def _q_first_chart(res) -> np.ndarray:
    return res.q_in_chart(0) if res.charts is not None and np.size(res.charts) else res.q


def _strength_use(cm, res) -> tuple:
    """(largest |controller torque| / the strength of the muscle that pulls that way, its
    coordinate), over the records and tracked rotations of a torque-driven run; (nan, "")
    when the run has no controller torques."""
    from ..codegen import layout as L

    if res.control_torque is None or not np.size(res.control_torque) or not res.tracked_names:
        return float("nan"), ""
    m = cm.model
    _, mus, _ = L.coordinate_tables(m)
    coord, sign, F0 = (mus[:, L.MUS.col(c)] for c in ("coord", "sign", "F0"))
    best, where = 0.0, ""
    for j, name in enumerate(res.tracked_names):
        c = m.coordinate_id(name)
        if not m.coord_rotational[c]:
            continue
        tau = res.control_torque[:, j]
        for s in (1.0, -1.0):
            cap = F0[(coord == c) & (sign == s)]
            if not len(cap) or cap[0] <= 0:
                continue
            use = float(np.max(np.maximum(s * tau, 0.0)) / cap[0])
            if use > best:
                best, where = use, name
    return best, where


def _planted(cm, q_ref: np.ndarray, feet_world0: np.ndarray, feet: list) -> np.ndarray:
    """The reference poses (T, nq) with the root moved rigidly so that the stance foot's sole
    points sit where they started (a Kabsch fit in the world): both feet when they fit to 1 cm
    RMS, else the one foot whose fit leaves the other highest (a lifted foot, not one sunk into
    the ground)."""
    m = cm.model
    root = m.joint_names[0]
    out = q_ref.copy()
    oMi = cm.forward_kinematics(q_ref)
    sole = np.stack([oMi[:, m.body_id(b), :3, :3] @ p + oMi[:, m.body_id(b), :3, 3] for b, p in feet], axis=1)
    side = np.array([0] * (len(feet) // 2) + [1] * (len(feet) - len(feet) // 2))
    rid = [m.coordinate_id(f"{root}_{c}") for c in ("tx", "ty", "tz")]
    for k in range(len(q_ref)):
        # both feet planted when they fit to 1 cm; else the foot whose fit lifts the other one
        R, p = _kabsch(sole[k], feet_world0, np.ones(len(feet)))
        X = sole[k] @ R.T + p
        if np.sqrt(np.mean(np.sum((X - feet_world0) ** 2, axis=1))) > 0.01:
            best = None
            for s in (0, 1):
                Rs, ps = _kabsch(sole[k], feet_world0, (side == s).astype(float))
                Xs = sole[k] @ Rs.T + ps
                lift = float(np.min(Xs[side != s, 2] - feet_world0[side != s, 2]))
                if best is None or lift > best[0]:
                    best = (lift, Rs, ps)
            _, R, p = best
        # the root's pose composed with the fit (world translations first, then rotations)
        T = oMi[k, 0]
        Rn, pn = R @ T[:3, :3], R @ T[:3, 3] + p
        # the root joint: world pose = its placement (R_J, p_J) times (A, a)
        RJ, pJ = np.asarray(m.joint_rot[0]), np.asarray(m.joint_pos[0])
        out[k, rid] = RJ.T @ (pn - pJ)
        out[k] = _set_root_rotation(m, out[k], RJ.T @ Rn)
    return out


def _kabsch(A, B, w):
    # the rigid (R, p) minimising sum w |R a + p - b|^2 (Kabsch 1976, with the reflection fix)
    w = w / w.sum()
    ca, cb = w @ A, w @ B
    H = ((A - ca) * w[:, None]).T @ (B - cb)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, cb - R @ ca


def _set_root_rotation(m, q, R):
    # the root's three angles for rotation R in its sequence (A = R_a R_b R_c)
    from scipy.spatial.transform import Rotation

    root = m.joint_names[0]
    seq = m.joint_sequence[0] if m.joint_sequence is not None else "xyz"
    ang = Rotation.from_matrix(R).as_euler(seq.upper())  # intrinsic: R = R_a(α) R_b(β) R_c(γ)
    for c, a in zip(seq, ang):
        q[m.coordinate_id(f"{root}_r{c}")] = a
    return q


def movement_report(cm, res, reference: Reference | None = None, ground_height: float = 0.0) -> dict:
    """What a person watching the run would judge, as named figures (SI units).

    Keys: ``fell`` (bool), ``fell_time`` (s, or None), ``fell_reason``; ``root_height_min`` (m,
    the pelvis above the ground), ``trunk_tilt_max_deg``; ``com_margin_min`` (m, the centre of
    mass's horizontal distance to the edge of the support polygon of the loaded contact points,
    negative outside, over the records on the ground until a fall); ``penetration_max`` (m, the
    deepest contact point below the ground) and ``sink_max`` (m, the deepest body centre of mass
    below the ground); ``peak_grf_bw`` (the largest vertical ground force in body weights),
    ``airborne_s`` (s with less than 2 % of the weight on the ground); ``strength_use_max`` (the
    largest controller torque over the subject's strength that way, and
    ``strength_use_joint``, for a torque-driven run); ``saturated_share`` (for a muscle-driven
    run: :meth:`Result.saturated_share`); with a ``reference``: ``efficiency`` (the
    joint-space tracking efficiency, per cent) and ``efficiency_world`` (per cent: 100 (1 −
    ‖X − X_R‖ / ‖X_R − X_R(0)‖) over every body's centre of mass in the world, X_R the reference
    pose with its stance foot planted where it started, on the records where the body is on the
    ground; a motion with a flight phase is compared with its planted form there).
    """
    m = cm.model
    W = m.total_mass * G
    q = _q_first_chart(res)
    T = len(res.t)
    rep: dict[str, Any] = {}
    # the ground's vertical force and the loaded points
    fz = res.contact_force[:, :, 2] if np.size(res.contact_force) else np.zeros((T, 0))
    grf = fz.sum(axis=1)
    rep["peak_grf_bw"] = float(grf.max() / W) if T else float("nan")
    dt = np.diff(res.t, prepend=res.t[0])
    airborne = grf < AIRBORNE_SHARE * W
    rep["airborne_s"] = float(dt[airborne].sum())
    # world positions of the contact points and the bodies
    sites = contact_sites(m)
    oMi = cm.forward_kinematics(q)
    pts = []
    for n in res.point_names:
        if n in sites:
            b, p, r = sites[n]
            i = m.body_id(b)
            pts.append(np.einsum("tij,j->ti", oMi[:, i, :3, :3], p) + oMi[:, i, :3, 3] - np.array([0, 0, r]))
        else:
            pts.append(np.full((T, 3), np.nan))
    P = np.stack(pts, axis=1) if pts else np.zeros((T, 0, 3))
    com_b = res.body_com if res.body_com is not None and np.size(res.body_com) else \
        np.einsum("tbij,bj->tbi", oMi[..., :3, :3], m.body_com) + oMi[..., :3, 3]
    com = np.einsum("b,tbk->tk", m.body_mass, com_b) / m.total_mass
    rep["penetration_max"] = float(np.nanmax(ground_height - P[..., 2])) if P.size else 0.0
    sink = ground_height - com_b[..., 2]
    rep["sink_max"] = float(sink.max())
    # the fall: pelvis height, trunk tilt, sinking
    pelvis = oMi[:, 0, :3, 3]
    head = oMi[:, m.body_id("head"), :3, 3] if "head" in m.body_names else oMi[:, -1, :3, 3]
    h = pelvis[:, 2] - ground_height
    trunk = head - pelvis
    tilt = np.degrees(np.arccos(np.clip(trunk[:, 2] / np.linalg.norm(trunk, axis=1), -1.0, 1.0)))
    rep["fall_criteria"] = {"root_share": FALL_ROOT_SHARE, "tilt_deg": FALL_TILT_DEG, "sink_m": SINK_DEPTH}
    rep["root_height_min"] = float(h.min())
    rep["trunk_tilt_max_deg"] = float(tilt.max())
    reasons = [(h < FALL_ROOT_SHARE * h[0], f"the pelvis below {FALL_ROOT_SHARE:.0%} of its starting height"),
               (tilt > FALL_TILT_DEG, f"the trunk tilted past {FALL_TILT_DEG:.0f} deg"),
               (sink.max(axis=1) > SINK_DEPTH, f"a body {SINK_DEPTH * 100:.0f} cm into the ground")]
    first = [(int(np.argmax(mask)), why) for mask, why in reasons if mask.any()]
    if first:
        k, why = min(first)
        rep.update(fell=True, fell_time=float(res.t[k]), fell_reason=why)
        end = k
    else:
        rep.update(fell=False, fell_time=None, fell_reason="")
        end = T
    # the centre of mass over the support, on the ground, until a fall
    margins = np.full(T, np.nan)
    for k in range(end):
        if airborne[k]:
            continue
        loaded = fz[k] > LOADED_SHARE * W
        if loaded.any():
            margins[k] = support_margin(com[k, :2], P[k, loaded, :2])
    rep["com_margin_min"] = float(np.nanmin(margins)) if np.isfinite(margins).any() else float("nan")
    rep["com_margin"] = margins
    use, where = _strength_use(cm, res.slice(None, float(res.t[max(end, 1) - 1])) if end < T else res)
    rep["strength_use_max"], rep["strength_use_joint"] = use, where
    # muscle-driven tracking: the share of (record, output) pairs whose demand exceeded the muscles
    if 3 in (res.info.get("tracked_levels") or []):
        rep["saturated_share"] = res.saturated_share()
    if reference is not None and res.tracked_names:
        rep["efficiency"] = float(tracking_efficiency(res, reference))
        rep["efficiency_world"] = _world_efficiency(cm, res, reference, q, com_b, airborne, sites)
    return rep


def _world_efficiency(cm, res, reference, q, com_b, airborne, sites) -> float:
    m = cm.model
    names = list(res.coordinate_names)
    idx = [names.index(n) for n in res.tracked_names]
    qr = np.repeat(q[:1], len(res.t), axis=0)
    qr[:, idx] = reference(res.t)
    feet = [sites[f"{s}.{p}"][:2] for s in ("l", "r") for p in ("heel", "mt1", "mt5", "toe_tip")
            if f"{s}.{p}" in sites]
    if len(feet) < 4:
        return float("nan")
    oMi0 = cm.forward_kinematics(q[0])
    feet0 = np.array([oMi0[m.body_id(b), :3, :3] @ p + oMi0[m.body_id(b), :3, 3] for b, p in feet])
    qp = _planted(cm, qr, feet0, feet)
    oMi = cm.forward_kinematics(qp)
    X_R = np.einsum("tbij,bj->tbi", oMi[..., :3, :3], m.body_com) + oMi[..., :3, 3]
    on = ~airborne
    err = np.linalg.norm(com_b[on] - X_R[on])
    span = np.linalg.norm(X_R[on] - X_R[0])
    return float(100.0 * (1.0 - err / span)) if span > 0 else float("nan")


def _finish(name, cm, res, err, reference, options, extra=None) -> ScenarioResult:
    report: dict[str, Any] = {"not_computed": {}}
    if res is not None and len(res) > 2:
        report.update(movement_report(cm, res, reference))
        report.pop("com_margin")
        report["t_end"] = float(res.t[-1])
        if extra is not None:
            extra(res, report)
    else:
        report["not_computed"]["every figure"] = "the run recorded fewer than three samples"
    if err is not None:
        # a diverged run is a fall the integrator could not follow: the report says so
        report["not_computed"]["after the stop"] = str(err)
        report["fell"] = True
        if report.get("fell_time") is None:
            report["fell_time"] = float(res.t[-1]) if res is not None and len(res) else 0.0
            report["fell_reason"] = "the run diverged"
    return ScenarioResult(name, res, report, None, options, subject=_subject(cm))


def _track(cm, motion: str, duration, dt, omega, muscles, reflexes, record_every, progress, name, balance=False):
    m = cm.model
    if not (np.isfinite(omega) and omega > 0):
        raise ValueError(f"{name}: omega must be positive and finite, got {omega!r}")
    q0 = quiet_stance(cm, passive=True)
    ref, sel = load_motion(motion, m, q0=q0, coordinates="rotations")
    if duration is None:
        duration = float(ref._t1) + 0.5
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"{name}: duration must be positive and finite, got {duration!r}")
    options = dict(duration=duration, dt=dt, omega=omega, muscles=muscles, reflexes=reflexes, balance=balance)
    integrator = "rk4" if muscles else "implicit"
    sim = Simulator(cm, integrator=integrator, dt=dt)
    tr = Tracking.critically_damped(sel, ref, omega=omega, muscles=muscles,
                                    balance=Balance() if balance else None)
    try:
        res = sim.run(duration, q0=q0, tracking=tr,
                      reflexes=SpinalReflexes() if reflexes else None, record_every=record_every,
                      progress=progress)
        err = None
    except SimulationError as e:
        res, err = e.result, e
    return _finish(name, cm, res, err, ref, options)


def squat(model, duration: float = 0.0, dt: float = 1e-4, omega: float = 30.0, muscles: bool = False,
          reflexes: bool = True, balance: bool = False, record_every: float = 5e-3,
          progress: Any = None) -> ScenarioResult:
    """The shipped squat tracked by the cerebellar controller on the ground, root and discs
    passive (``duration`` 0: the motion's own length plus 0.5 s; ``muscles``: through the muscles,
    rk4 at ``dt``). Report: :func:`movement_report`."""
    return _track(model, "squat", duration or None, dt, omega, muscles, reflexes, record_every, progress, "squat",
                  balance)


def step(model, duration: float = 0.0, dt: float = 1e-4, omega: float = 30.0, muscles: bool = False,
         reflexes: bool = True, balance: bool = False, record_every: float = 5e-3,
         progress: Any = None) -> ScenarioResult:
    """The shipped step tracked by the cerebellar controller on the ground, root and discs
    passive (options as :func:`squat`). Report: :func:`movement_report`."""
    return _track(model, "step", duration or None, dt, omega, muscles, reflexes, record_every, progress, "step",
                  balance)


def jump_kick(model, duration: float = 0.0, dt: float = 1e-4, omega: float = 30.0, muscles: bool = False,
              reflexes: bool = True, balance: bool = False, record_every: float = 5e-3,
              progress: Any = None) -> ScenarioResult:
    """The paper's jump-kick (crouch, jump, a right front kick in flight, land) tracked by the
    cerebellar controller on the ground, root and discs passive (options as :func:`squat`).
    Report: :func:`movement_report`."""
    return _track(model, "jump_kick", duration or None, dt, omega, muscles, reflexes, record_every, progress,
                  "jump_kick", balance)


def stand(model, duration: float = 10.0, noise: float = 2.0, push: Any = None, dt: float = 2.5e-4,
          omega: float = 30.0, reflexes: bool = True, balance: bool = False, seed: int = 0,
          record_every: float = 0.01, progress: Any = None) -> ScenarioResult:
    """Quiet standing on the ground: the cerebellar controller holds the settled posture's
    rotations (torque-driven), the root and discs passive, in quiet stance
    (:func:`hbe_sym.sim.quiet_stance`: the centre of mass 5 cm in front of the ankles), under sway
    forces on the root (white noise of ``noise`` N s^½ along each axis), and ``push`` = ``(t, force_N, duration_s, direction)`` a horizontal
    force at the pelvis (direction: ``"forward"``, ``"backward"``, ``"left"``, ``"right"`` or an
    (x, y) vector).

    Report: :func:`movement_report`'s keys, and ``sway_rms`` (m, the centre of pressure's RMS
    distance from its mean, as posturography reports it) with ``com_sway_rms`` (the centre of
    mass's).
    """
    m = model.model
    for nm, v in (("duration", duration), ("omega", omega)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"stand: {nm} must be positive and finite, got {v!r}")
    if not (np.isfinite(noise) and noise >= 0):
        raise ValueError(f"stand: noise must be non-negative and finite, got {noise!r}")
    q0 = quiet_stance(model, passive=True)
    rot = [n for n in m.coordinate_names if n[-2] == "r" and not n.startswith(m.joint_names[0] + "_")]
    idx = [m.coordinate_id(n) for n in rot]
    ref = Reference(t=[0.0, duration], q=np.repeat(q0[idx][None], 2, axis=0), at_rest=True)
    tau = None
    seed = int(seed)
    options = dict(duration=duration, noise=noise, push=None if push is None else str(push), dt=dt, omega=omega,
                   reflexes=reflexes, balance=balance, seed=seed)
    if push is not None:
        tau = _push_table(m, push, duration)
    # the sway forces: white noise of ``noise`` N s^½ along each axis on the root (the pelvis).
    # Not on every coordinate: white torque noise on a light segment (the hand's, the toes', the
    # pelvis's own rotations within the servo bandwidth of the joints around it) feeds it energy
    # at sigma^2 / (2 I), watts for a few grams' inertia, which shakes rather than sways it
    root = m.joint_names[0]
    sway = {f"{root}_{c}": noise for c in ("tx", "ty", "tz")}
    sim = Simulator(model, integrator="implicit", dt=dt, noise=sway if noise > 0 else None)
    try:
        tr = Tracking.critically_damped(rot, ref, omega=omega, balance=Balance() if balance else None)
        res = sim.run(duration, q0=q0, tau=tau, tracking=tr,
                      reflexes=SpinalReflexes() if reflexes else None, record_every=record_every, seed=seed,
                      progress=progress)
        err = None
    except SimulationError as e:
        res, err = e.result, e

    def sway(res, report):
        fz = res.contact_force[:, :, 2]
        q = _q_first_chart(res)
        sites = contact_sites(m)
        oMi = model.forward_kinematics(q)
        P = np.stack([np.einsum("tij,j->ti", oMi[:, m.body_id(sites[n][0]), :3, :3], sites[n][1])
                      + oMi[:, m.body_id(sites[n][0]), :3, 3] for n in res.point_names], axis=1)
        on = fz.sum(axis=1) > 0.5 * m.total_mass * G
        cop = np.einsum("tp,tpk->tk", fz, P[..., :2])[on] / fz.sum(axis=1)[on, None]
        com = np.einsum("b,tbk->tk", m.body_mass, res.body_com)[:, :2] / m.total_mass
        report["sway_rms"] = float(np.sqrt(np.mean(np.sum((cop - cop.mean(axis=0)) ** 2, axis=1))))
        report["com_sway_rms"] = float(np.sqrt(np.mean(np.sum((com - com.mean(axis=0)) ** 2, axis=1))))

    return _finish("stand", model, res, err, None, options, extra=sway if err is None else None)


def _push_table(m, push, duration):
    if isinstance(push, str):
        # the command line's form: "t,force_N,duration_s,direction"
        parts = [x.strip() for x in push.split(",")]
        try:
            push = [float(x) for x in parts[:3]] + [parts[3] if len(parts) == 4 else ""]
        except ValueError:
            raise ValueError(f"stand: push {push!r}: give t,force_N,duration_s,direction") from None
    try:
        t0, force, span, direction = push
    except (TypeError, ValueError):
        raise ValueError(f"stand: push must be (t, force_N, duration_s, direction), got {push!r}") from None
    for nm, v in (("push time", t0), ("push force", force), ("push duration", span)):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"stand: {nm} must be non-negative and finite, got {v!r}")
    dirs = {"forward": (1.0, 0.0), "backward": (-1.0, 0.0), "left": (0.0, 1.0), "right": (0.0, -1.0)}
    if isinstance(direction, str):
        if direction not in dirs:
            raise ValueError(f"stand: push direction {direction!r}: use one of {sorted(dirs)} or an (x, y) vector")
        d = np.array(dirs[direction])
    else:
        d = np.asarray(direction, float).reshape(-1)[:2]
        if d.shape != (2,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
            raise ValueError(f"stand: push direction must be a name or a non-zero (x, y) vector, got {direction!r}")
        d = d / np.linalg.norm(d)
    # a force at the pelvis origin: the root's world translations take it directly
    root = m.joint_names[0]
    ix, iy = m.coordinate_id(f"{root}_tx"), m.coordinate_id(f"{root}_ty")
    eps = 1e-6
    t = np.array([0.0, t0, t0 + eps, t0 + span, t0 + span + eps, max(duration, t0 + span + 2 * eps)])
    on = np.array([0, 0, 1, 1, 0, 0], float)
    vals = np.zeros((len(t), m.nv))
    vals[:, ix], vals[:, iy] = force * d[0] * on, force * d[1] * on
    return (t, vals)
