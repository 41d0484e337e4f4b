"""What the viewer draws, as arrays: body placements over a run, the segments' capsules, the
force arrows, the planes and the belts (numpy only; :mod:`hbe_sym.viewer.page` turns them into
the page).

Kinematics: the world placement of body i is ``oMi = oMparent · (joint_rot, joint_pos) ·
(A(q_r), a(q_t))``, A the product of the joint's elementary rotations in its sequence (the chart
a record is in, ``Result.charts``), a the joint's translations: the Model's own definition
(``hbe_sym/body/model.py``), evaluated here on whole runs at once. The tests check it against
the compiled ``forward_kinematics`` and against the centres of mass the run recorded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.model import Model

__all__ = ["Segment", "body_placements", "segments", "point_geometry", "ViewerError"]

#: a segment shorter than this is not drawn (m)
MIN_LENGTH = 0.005
#: radii of the drawn segments are kept within (m)
RADIUS_RANGE = (0.008, 0.25)


class ViewerError(ValueError):
    """A result and a model that do not belong together, or a page that cannot be written."""


@dataclass(frozen=True)
class Segment:
    """One capsule in a body's frame: from ``start`` to ``end`` (m), cross-section semi-axes
    ``radii`` (m) along the unit vectors ``axes`` (2, 3), both perpendicular to the segment."""

    body: int
    start: np.ndarray
    end: np.ndarray
    radii: tuple
    axes: np.ndarray


def _elementary(axis: int, angle: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations by ``angle`` (T,) about the coordinate axis ``axis``."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def _joint_rotation(seq: str, angles: np.ndarray) -> np.ndarray:
    """(T, 3, 3) A = R_a(q_ra) R_b(q_rb) R_c(q_rc) of the chart ``seq`` = "abc"; ``angles``
    (T, 3) are [q_rx, q_ry, q_rz]."""
    ax = ["xyz".index(c) for c in seq]
    R = _elementary(ax[0], angles[:, ax[0]])
    R = R @ _elementary(ax[1], angles[:, ax[1]])
    return R @ _elementary(ax[2], angles[:, ax[2]])


def _record_sequences(model: Model, result, T: int) -> list:
    """Per body, the rotation sequence of every record: a string (one chart throughout) or a
    (T,) array of strings (a joint that switched charts during the run)."""
    seqs = [str(s) for s in model.joint_sequence]
    info = (getattr(result, "info", None) or {}).get("charts") or {}
    charts = np.asarray(getattr(result, "charts", np.zeros((T, 0))))
    out = list(seqs)
    for k, (name, seq, alt) in enumerate(zip(info.get("joints", ()), info.get("sequence", ()),
                                             info.get("sequence_alt", ()))):
        if name not in model.joint_names or charts.ndim != 2 or charts.shape[1] <= k:
            continue
        j = model.joint_names.index(name)
        which = charts[:, k].astype(int)
        out[j] = seq if not which.any() else np.where(which == 0, seq, alt)
    return out


def body_placements(model: Model, q: np.ndarray, result=None) -> np.ndarray:
    """World placements (T, nbody, 4, 4) of every body over the records ``q`` (T, nq), each
    joint in the chart its record is in (``result.charts``, ``result.info["charts"]``; without
    a result, every joint in its first chart)."""
    q = np.asarray(q, float)
    if q.ndim == 1:
        q = q[None]
    if q.ndim != 2 or q.shape[1] != model.nq:
        raise ViewerError(f"q has shape {q.shape}; the model {model.name!r} has nq = {model.nq}")
    T = len(q)
    seqs = _record_sequences(model, result, T) if result is not None else [str(s) for s in model.joint_sequence]
    out = np.zeros((T, model.nbody, 4, 4))
    out[:, :, 3, 3] = 1.0
    for i in range(model.nbody):
        # the six slots of the joint: locked ones are zero
        q6 = np.zeros((T, 6))
        k = int(model.joint_qadr[i])
        for slot in range(6):
            if model.joint_dofmask[i, slot]:
                q6[:, slot] = q[:, k]
                k += 1
        seq = seqs[i]
        if isinstance(seq, str):
            A = _joint_rotation(seq, q6[:, 3:])
        else:
            A = np.empty((T, 3, 3))
            for s in np.unique(seq):
                rows = seq == s
                A[rows] = _joint_rotation(str(s), q6[rows, 3:])
        # the joint frame in the parent, then the joint's motion
        Rj = model.joint_rot[i] @ A
        pj = model.joint_pos[i] + q6[:, :3] @ model.joint_rot[i].T
        par = int(model.body_parent[i])
        if par < 0:
            out[:, i, :3, :3] = Rj
            out[:, i, :3, 3] = pj
        else:
            Rp, pp = out[:, par, :3, :3], out[:, par, :3, 3]
            out[:, i, :3, :3] = Rp @ Rj
            out[:, i, :3, 3] = pp + np.einsum("tij,tj->ti", Rp, pj)
    return out


def _equivalent_ellipsoid(model: Model, i: int) -> tuple:
    """(semi-axes (3,), principal axes (3, 3) as columns) of the uniform solid ellipsoid with the
    body's mass and inertia about its centre of mass: I_k = m (a_j² + a_l²) / 5."""
    m = float(model.body_mass[i])
    if m <= 0:
        return np.zeros(3), np.eye(3)
    ev, V = np.linalg.eigh(np.asarray(model.body_inertia[i], float))
    a2 = 2.5 / m * (ev.sum() - 2.0 * ev)
    return np.sqrt(np.clip(a2, 0.0, None)), V


def _perpendicular(u: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) perpendicular to the unit vector u and to each other."""
    e = np.eye(3)[int(np.argmin(np.abs(u)))]
    w1 = np.cross(u, e)
    w1 /= np.linalg.norm(w1)
    return np.array([w1, np.cross(u, w1)])


def segments(model: Model, sites: dict | None = None) -> list:
    """The capsules that draw the body, in each body's frame (:class:`Segment`).

    A body's capsules run from its joint to each child's joint; a body without children runs to
    its farthest contact site (or twice its centre of mass). Cross-sections come from what the
    model knows of the segment: a body with contact spheres (``sites``: ``contact_sites(model)``)
    whose capsule is longer than it is wide, or that ends the chain (head, hands), takes the
    envelope of its spheres about the capsule's axis (the farthest sphere surface); every other body (the spine's slices, the neck, the
    clavicles) takes the section of its equivalent inertia ellipsoid across the capsule.
    """
    sites = sites or {}
    spheres = {}
    for name, (body, pos, r) in sites.items():
        if body in model.body_names:
            spheres.setdefault(model.body_names.index(body), []).append((np.asarray(pos, float), float(r)))
    out = []
    for i in range(model.nbody):
        ends = [np.asarray(model.joint_pos[c], float) for c in range(model.nbody) if int(model.body_parent[c]) == i]
        leaf = not ends
        if leaf:
            own = spheres.get(i, [])
            if own:
                ends = [max((p for p, _ in own), key=np.linalg.norm)]
            else:
                ends = [2.0 * np.asarray(model.body_com[i], float)]
        semi, V = _equivalent_ellipsoid(model, i)
        # the ellipsoid's quadratic form E = V diag(a²) Vᵀ, its extent along w is sqrt(wᵀ E w)
        E = V @ np.diag(semi ** 2) @ V.T
        for end in ends:
            L = float(np.linalg.norm(end))
            if L < MIN_LENGTH:
                continue
            u = end / L
            P = _perpendicular(u)
            # the section's principal directions in the plane ⟂ u
            lam, W = np.linalg.eigh(P @ E @ P.T)
            axes = W.T @ P
            radii = np.sqrt(np.clip(lam, 0.0, None))
            own = [(p, r) for p, r in spheres.get(i, []) if r > 0]
            if own and (L > max(radii) or leaf):
                # the capsule: the points within its radius of the segment
                env = max(np.linalg.norm(p - np.clip(p @ u, 0.0, L) * u) + r for p, r in own)
                radii = np.array([env, env])
            radii = np.clip(np.maximum(radii, 0.04 * L), *RADIUS_RANGE)
            out.append(Segment(i, np.zeros(3), end, (float(radii[0]), float(radii[1])), axes))
    return out


def point_geometry(model: Model, point_names, described: dict | None = None) -> dict:
    """name -> (body index, (3,) position in the body frame, radius) of the result's points: from
    the run's described environment (``info["environment"]["points"]``) when it names them,
    else from the model's sites ``contact.<name>`` and ``belt.<name>``; points found in neither
    are left out."""
    described = described or {}
    site = {}
    for n, b, p, r in zip(model.site_names, model.site_body, model.site_pos, model.site_radius):
        for prefix in ("contact.", "belt."):
            if n.startswith(prefix):
                site.setdefault(n[len(prefix):], (int(b), np.asarray(p, float), float(r)))
    out = {}
    for name in point_names:
        if name in described:
            body, pos, r = described[name]
            if body in model.body_names:
                out[name] = (model.body_names.index(body), np.asarray(pos, float), float(r))
        elif name in site:
            out[name] = site[name]
    return out
