"""A lower-body tree of a subject, for gait-lab inverse dynamics (issue 13 §2).

:func:`lower_body` keeps the subject's pelvis, thighs, shanks and feet with their own joints,
coordinate names and numbers, and lumps the rest rigidly in the standing pose: the head, arms
and trunk (HAT: spine, head, shoulder girdles, arms, coccyx) into the pelvis and each side's
toes into its foot. What a marker set of the legs and pelvis can see is what stays free; a lab
that also tracks the trunk and arms fits the full body with more coordinates free instead.

The lumped body's mass is the sum, its centre of mass the mass-weighted mean and its inertia
about that centre the sum of the parts' inertias moved there by the parallel-axis theorem
(Steiner): I = Σ_i (I_i + m_i (|d_i|² 1 − d_i d_iᵀ)), d_i the part's centre of mass from the
lumped one. The default skeleton's frames all have world axes in the standing pose, so the parts
are placed by their joint offsets alone. The lumped parts' named points (landmarks, contact
sites) move onto the body they are lumped into.
"""

from __future__ import annotations

import numpy as np

from .model import BodySpec, Model
from .skeleton import SIDES, joint_charts

__all__ = ["lower_body", "LEG_BODIES"]

#: the bodies kept per side, proximal to distal, and the body the side's others lump into
LEG_BODIES = ("thigh", "shank", "foot")


def lower_body(subject, hip=("rx", "ry", "rz"), knee=("ry",), ankle=("ry",), root="all",
               name: str = "lower_body") -> Model:
    """The subject's pelvis and legs as a 7-body tree, the rest lumped rigidly (module docstring).

    Parameters
    ----------
    subject : a :class:`hbe_sym.body.subject.Subject`.
    hip, knee, ankle : the free coordinate suffixes of each side's joint (default a ball hip, a
        hinge knee and a hinge ankle, all with the default skeleton's rotation sequences, so
        ``hip_l_ry`` is the flexion angle of the full body's chart as well).
    root : the pelvis's free coordinates (``"all"``: floating).

    Returns
    -------
    Model with bodies ``pelvis``, ``thigh_l``, ``shank_l``, ``foot_l``, ``thigh_r``, ... on the
    joints ``pelvis``, ``hip_<s>``, ``knee_<s>``, ``ankle_<s>``, and every named point of the
    subject on the body it is kept on or lumped into.
    """
    specs = {sp.name: sp for sp in subject._body_specs}
    parent = {sp.name: sp.parent for sp in subject._body_specs}
    for sp in specs.values():
        if sp.joint_rot is not None and not np.allclose(sp.joint_rot, np.eye(3)):
            raise ValueError(f"lower_body: joint {sp.joint!r} is rotated in its parent; the lumping places "
                             f"parts by their offsets alone")
    # world origins of the bodies in the standing pose (every frame with world axes)
    origin = {}
    for sp in subject._body_specs:
        origin[sp.name] = np.asarray(sp.joint_pos, float) + (origin[parent[sp.name]] if sp.parent != "world"
                                                              else 0.0)
    kept = ["pelvis"] + [f"{b}_{s}" for s in SIDES for b in LEG_BODIES]

    def host(body):
        # the kept body a part lumps into: toes into the foot, the rest of the body into the pelvis
        b = body
        while b not in kept:
            b = parent[b]
            if b == "world":
                raise AssertionError(body)
        return b

    groups = {k: [] for k in kept}
    for sp in subject._body_specs:
        groups[host(sp.name)].append(sp.name)
    free = {"hip": hip, "knee": knee, "ankle": ankle}
    points = {k: {} for k in kept}
    for pname, (body, pos) in subject.points.items():
        h = host(body)
        xyz = origin[body] + np.asarray(pos, float) - origin[h]
        r = subject._radius.get(pname, 0.0)
        points[h][pname] = (xyz, r) if r > 0 else xyz
    out = []
    for k in kept:
        sp = specs[k]
        m = sum(specs[b].mass for b in groups[k])
        c = sum(specs[b].mass * (origin[b] + np.asarray(specs[b].com, float)) for b in groups[k]) / m - origin[k]
        inertia = np.zeros((3, 3))
        for b in groups[k]:
            d = origin[b] + np.asarray(specs[b].com, float) - origin[k] - c
            inertia += np.asarray(specs[b].inertia, float) + specs[b].mass * (d @ d * np.eye(3) - np.outer(d, d))
        joint = sp.joint
        base = joint[:-2] if joint.endswith(("_l", "_r")) else joint
        fr = root if joint == "pelvis" else free[base]
        out.append(BodySpec(k, sp.parent, joint, free=fr, joint_pos=tuple(sp.joint_pos), mass=m, com=tuple(c),
                            inertia=inertia, sequence=joint_charts(joint)[0], points=points[k]))
    return Model.from_bodies(out, name=name)
