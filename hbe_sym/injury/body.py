"""The criteria's channels from a simulated run (a :class:`hbe_sym.sim.Result`).

Sign conventions of ``Result.joint_wrench[:, j]`` (docs/injury.md, "Channels from a run"): the
wrench the parent body applies to the child body of joint ``j`` (force, then torque), at the
child's origin, in the joint frame's axes (x forward, y left, z up in the neutral pose; on the
spine z runs cranially along the column). So at a spinal level:

* ``fz > 0``: the level below pushes the one above up its axis: **compression**;
  :func:`spine_compression` returns it with that sign (compression positive);
* ``fx``, ``fy``: anterior and lateral shear on the upper vertebra.

The upper neck (joint ``C0_C1``, at the occipital condyles): the load the head applies to the
neck is minus that wrench; in the joint's axes it has SAE J211's signs for the upper-neck load
cell: ``Fz > 0`` tension, ``My > 0`` flexion, and ``Fx`` the shear in which the condyle
transfer My_oc = My − D Fx holds. :func:`upper_neck` returns it, moved from the condyles down
to a Hybrid III load cell (by D) so that :func:`hbe_sym.injury.nij`'s transfer recovers the
condyle moment exactly.

Accelerations for HIC and the chest 3 ms criterion are what an accelerometer fixed to the body
reads: the proper acceleration a − g (at rest it reads 1 g upward).
"""

from __future__ import annotations

import numpy as np

from .neck import NIJ_DUMMIES

__all__ = ["spine_compression", "spine_loads", "upper_neck", "proper_acceleration", "SPINE_LEVELS"]

#: the spinal joints of the default skeleton, caudal to cranial (without the coccyx)
SPINE_LEVELS = ("L5_S1", "L4_L5", "L3_L4", "L2_L3", "L1_L2", "T12_L1", "T11_T12", "T10_T11", "T9_T10", "T8_T9",
                "T7_T8", "T6_T7", "T5_T6", "T4_T5", "T3_T4", "T2_T3", "T1_T2", "C7_T1", "C6_C7", "C5_C6",
                "C4_C5", "C3_C4", "C2_C3", "C1_C2", "C0_C1")


def _joint(result, name: str) -> int:
    names = list(result.joint_names)
    if name not in names:
        import difflib

        near = difflib.get_close_matches(name, names, n=3)
        raise KeyError(f"the run has no joint {name!r}" + (f"; did you mean {near}?" if near else ""))
    return names.index(name)


def spine_compression(result, levels=None) -> dict:
    """{level: (T,) N} the axial force at each spinal level, compression positive."""
    levels = [lv for lv in SPINE_LEVELS if lv in result.joint_names] if levels is None else list(levels)
    return {lv: np.asarray(result.joint_wrench[:, _joint(result, lv), 2]) for lv in levels}


def spine_loads(result, levels=None) -> dict:
    """{level: {"compression", "shear", "moment", "torsion"}} each (T,) at each spinal level, on
    the upper vertebra in the joint's axes: compression ``fz`` (N, positive), shear the
    resultant of ``fx`` and ``fy`` (N), moment the resultant bending moment of ``mx`` and ``my``
    (N m), torsion ``mz`` (N m, about the column's axis)."""
    levels = [lv for lv in SPINE_LEVELS if lv in result.joint_names] if levels is None else list(levels)
    out = {}
    for lv in levels:
        w = np.asarray(result.joint_wrench[:, _joint(result, lv)])
        out[lv] = {"compression": w[:, 2], "shear": np.hypot(w[:, 0], w[:, 1]),
                   "moment": np.hypot(w[:, 3], w[:, 4]), "torsion": w[:, 5]}
    return out


def upper_neck(result, joint: str = "C0_C1", dummy: str = "hybrid3-50m") -> dict:
    """The upper-neck channels in J211 signs: ``{"fx", "fz", "my", "my_oc"}`` (N, N m), ``my`` at
    a load cell D below the condyles (``my_oc`` at the condyles)."""
    w = np.asarray(result.joint_wrench[:, _joint(result, joint)])
    # the head's load on the neck, joint axes
    fx, fz, my_oc = -w[:, 0], -w[:, 2], -w[:, 4]
    d = NIJ_DUMMIES[dummy][4]
    return {"fx": fx, "fz": fz, "my": my_oc + d * fx, "my_oc": my_oc}


def proper_acceleration(result, body: str, gravity=None) -> np.ndarray:
    """(T, 3) m/s² what an accelerometer at the body's centre of mass reads (world axes): a − g,
    with the run's gravity (``result.info["gravity"]``) unless ``gravity`` is given."""
    a = result.body_motion(body)["com_acceleration"]
    g = result.info.get("gravity") if gravity is None else gravity
    if g is None:
        raise ValueError("proper_acceleration: the run does not record its gravity; pass gravity=(gx, gy, gz)")
    return np.asarray(a) - np.asarray(g, float)
