"""Peers for the benchmarks: the same tree in Pinocchio, in the same process."""

from __future__ import annotations

import timeit

import numpy as np
import pytest


def pinocchio_freeflyer(model):
    """The model's tree in Pinocchio with a free-flyer joint per body (its fastest form).

    The free-flyer's coordinates are a position and a unit quaternion (nq = 7, nv = 6 per
    joint): the same bodies, placements and inertias, another chart of the same SE(3).
    """
    pin = pytest.importorskip("pinocchio")
    pm = pin.Model()
    pm.gravity.linear = np.asarray(model.gravity)
    ids = []
    for i in range(model.nbody):
        par = int(model.body_parent[i])
        parent = 0 if par < 0 else ids[par]
        plc = pin.SE3(np.asarray(model.joint_rot[i]), np.asarray(model.joint_pos[i]))
        jid = pm.addJoint(parent, pin.JointModelFreeFlyer(), plc, model.joint_names[i])
        pm.appendBodyToJoint(jid, pin.Inertia(float(model.body_mass[i]), np.asarray(model.body_com[i]),
                                              np.asarray(model.body_inertia[i])), pin.SE3.Identity())
        ids.append(jid)
    return pm


def pinocchio_chain(model, tmp_path):
    """The model's own URDF export (chains of 1-DOF joints), loaded by Pinocchio."""
    pin = pytest.importorskip("pinocchio")
    from hbe_sym.io.export import to_urdf

    path = tmp_path / f"{model.name}.urdf"
    to_urdf(model, path, overwrite=True)
    pm = pin.buildModelFromUrdf(str(path))
    pm.gravity.linear = np.asarray(model.gravity)
    return pm


def best_time(fn, number=200, repeat=7) -> float:
    """Best mean seconds per call over ``repeat`` rounds of ``number`` calls."""
    fn()
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def report(benchmark, ours, peers: dict) -> None:
    """Time the peers in this process and store our/peer ratios in the benchmark's extra_info."""
    if benchmark.disabled:
        return
    t_ours = best_time(ours)
    benchmark.extra_info["hbe_us"] = round(t_ours * 1e6, 3)
    for name, fn in peers.items():
        t = best_time(fn)
        benchmark.extra_info[f"{name}_us"] = round(t * 1e6, 3)
        benchmark.extra_info[f"ratio_vs_{name}"] = round(t_ours / t, 3)
    print("\n" + ", ".join(f"{k}={v}" for k, v in benchmark.extra_info.items()))
