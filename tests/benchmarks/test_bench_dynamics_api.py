"""The lab's dynamics API on the default 270-DOF body (issue 13 §1), in the same process.

``inverse_dynamics`` with external wrenches against the same call without them (the issue asks
for today's inverse dynamics plus the cost of the wrench transforms) and against Pinocchio's
RNEA with ``fext`` (free-flyer joints, its fastest form, and the URDF chain); the force-plate
path (two ``ExternalForce`` items converted on each call); the Jacobian of a body point
against Pinocchio's ``computeFrameJacobian``. Ratios ours / peer in ``extra_info``; run timed
with ``python -m pytest tests/benchmarks/test_bench_dynamics_api.py --benchmark-enable``.
"""

from __future__ import annotations

import numpy as np
import pytest

from hbe_sym import ExternalForce

from .conftest import pinocchio_chain, pinocchio_freeflyer, report

pin = pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def state(full_body):
    rng = np.random.default_rng(0)
    q, v, a = (rng.uniform(-0.3, 0.3, full_body.nv) for _ in range(3))
    fext = rng.uniform(-50.0, 50.0, (full_body.nbody, 6))
    return q, v, a, fext


@pytest.fixture(scope="module")
def peer_ff(full_body):
    pm = pinocchio_freeflyer(full_body.model)
    pd = pm.createData()
    rng = np.random.default_rng(1)
    q = pin.normalize(pm, pin.randomConfiguration(pm, -0.3 * np.ones(pm.nq), 0.3 * np.ones(pm.nq)))
    v, a = rng.uniform(-0.3, 0.3, pm.nv), rng.uniform(-0.3, 0.3, pm.nv)
    fext = pin.StdVec_Force()
    fext.append(pin.Force.Zero())
    for f in rng.uniform(-50.0, 50.0, (full_body.nbody, 6)):
        fext.append(pin.Force(f[:3], f[3:]))
    return pm, pd, q, v, a, fext


@pytest.fixture(scope="module")
def peer_chain(full_body, tmp_path_factory):
    pm = pinocchio_chain(full_body.model, tmp_path_factory.mktemp("urdf"))
    pd = pm.createData()
    rng = np.random.default_rng(2)
    q, v, a = (rng.uniform(-0.3, 0.3, pm.nv) for _ in range(3))
    fext = pin.StdVec_Force()
    for _ in range(pm.njoints):
        fext.append(pin.Force(rng.uniform(-50.0, 50.0, 3), rng.uniform(-50.0, 50.0, 3)))
    return pm, pd, q, v, a, fext


@pytest.mark.benchmark(group="inverse_dynamics_fext")
def test_inverse_dynamics_with_fext(benchmark, full_body, state, peer_ff, peer_chain):
    """Ratios only: against the call without wrenches and Pinocchio's RNEA with fext."""
    q, v, a, fext = state
    benchmark(full_body.inverse_dynamics, q, v, a, fext)
    fm, fd, fq, fv, fa, ff = peer_ff
    cm, cd, cq, cv, ca, cf = peer_chain
    report(benchmark, lambda: full_body.inverse_dynamics(q, v, a, fext), {
        "ours_without_fext": lambda: full_body.inverse_dynamics(q, v, a),
        "pinocchio_rnea_fext_freeflyer": lambda: pin.rnea(fm, fd, fq, fv, fa, ff),
        "pinocchio_rnea_fext_chain": lambda: pin.rnea(cm, cd, cq, cv, ca, cf),
    }, {"ours_without_fext": None, "pinocchio_rnea_fext_freeflyer": None, "pinocchio_rnea_fext_chain": None})


@pytest.mark.benchmark(group="inverse_dynamics_fext")
def test_inverse_dynamics_with_force_plates(benchmark, full_body, state, peer_chain):
    """Two force plates (world force, free moment, centre of pressure) converted on each call."""
    q, v, a, _ = state
    plates = [ExternalForce(f"foot_{s}", [10.0, 5.0, 400.0], [0.1, 0.1 * k, 0.0], moment=[0.0, 0.0, 2.0])
              for k, s in ((1, "l"), (-1, "r"))]
    benchmark(full_body.inverse_dynamics, q, v, a, plates)
    cm, cd, cq, cv, ca, cf = peer_chain
    report(benchmark, lambda: full_body.inverse_dynamics(q, v, a, plates), {
        "ours_without_fext": lambda: full_body.inverse_dynamics(q, v, a),
        "pinocchio_rnea_fext_chain": lambda: pin.rnea(cm, cd, cq, cv, ca, cf),
    }, {"ours_without_fext": None, "pinocchio_rnea_fext_chain": None})


@pytest.mark.benchmark(group="jacobian")
def test_jacobian(benchmark, full_body, state, peer_chain):
    """A hand point's world Jacobian (6 × 270) against Pinocchio's frame Jacobian, same point."""
    q = state[0]
    point = np.array([0.0, 0.0, -0.08])
    benchmark(full_body.jacobian, q, "hand_r", point)
    cm, cd, cq, _, _, _ = peer_chain
    parent = cm.getFrameId("hand_r", pin.FrameType.BODY)
    place = pin.SE3(cm.frames[parent].placement) * pin.SE3(np.eye(3), point)
    fid = cm.addFrame(pin.Frame("hand_point", cm.frames[parent].parentJoint, parent, place, pin.FrameType.OP_FRAME))
    cd = cm.createData()
    report(benchmark, lambda: full_body.jacobian(q, "hand_r", point), {
        "pinocchio_frame_jacobian_chain": lambda: pin.computeFrameJacobian(cm, cd, cq, fid, pin.LOCAL_WORLD_ALIGNED),
    }, {"pinocchio_frame_jacobian_chain": None})
