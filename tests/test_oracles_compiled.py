"""Tier 5 for the compiled functions themselves: the C that ``hbe_sym.build`` compiles (not the
numpy reference built from the same ``derive`` code) against Pinocchio and MuJoCo, loading
the model's own URDF and MJCF exports. Coordinates are matched by name (see test_oracles.py).

Conventions worked out here (and checked by the tests):

* ``fext`` of :meth:`CompiledModel.hybrid_dynamics` is, per body, the wrench applied ON the
  body, force first, in body axes about the body origin. Pinocchio's ``fext`` is per joint,
  in the joint's local frame: on the URDF chain a body's link is the child of the last joint
  of its chain (its frame is the body frame), and a body whose joint has no free coordinate is
  merged into its parent's joint; both cases are the BODY frame's placement in its parent
  joint, ``jMf.act(f)``. MuJoCo's ``xfrc_applied`` is world-aligned and acts at the body's
  centre of mass: f_w = R f, n_com = R n + (o - c) x f_w.
* ``Result.joint_wrench[k, i]`` is the wrench the joint i passes from parent to child: the
  RNEA's f_i (Featherstone 2008, Table 5.1: I a + v x* I v - f_ext plus what the children
  take), at the child origin, in joint-frame axes, i.e. the child's body axes rotated by the
  joint's A = R_x R_y R_z: (A f_lin, A f_ang). Pinocchio's ``data.f[j]`` after ``rnea`` is
  the same f in the local frame of joint j (the body frame), so ours = blockdiag(A, A) data.f.
"""

from __future__ import annotations

import numpy as np
import pytest

from hbe_sym.body.model import rot_xyz
from hbe_sym.io import to_mjcf, to_urdf
from hbe_sym.sim.environment import ContactPlane, Environment
from hbe_sym.sim.simulator import Simulator

pin = pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

pytestmark = pytest.mark.oracle

RTOL = 1e-9

#: the session's compiled small models (tests/conftest.py), and one of them with another gravity
KEYS = ["pendulum", "double_pendulum", "two_link_arm", "planar_leg", "tree_all", "tree_mixed", "tree_all_tilted"]


class Peers:
    """Pinocchio and MuJoCo models of one exported tree, with name-based maps and the frames
    that carry each body."""

    def __init__(self, model, tmp_path):
        self.model = model
        urdf, mjcf = tmp_path / f"{model.name}.urdf", tmp_path / f"{model.name}.xml"
        to_urdf(model, urdf)
        to_mjcf(model, mjcf)
        self.pm = pin.buildModelFromUrdf(str(urdf))
        self.pm.gravity = pin.Motion(np.concatenate([model.gravity, np.zeros(3)]))
        self.pd = self.pm.createData()
        names = model.coordinate_names
        self.pidx = np.array([self.pm.idx_vs[self.pm.getJointId(n)] for n in names], dtype=int)
        assert sorted(self.pidx.tolist()) == list(range(model.nq)) and self.pm.nv == model.nq
        # the Pinocchio joint that carries each body, and the body frame's placement in it
        self.body_joint, self.body_place = [], []
        for b in model.body_names:
            fr = self.pm.frames[self.pm.getFrameId(b, pin.FrameType.BODY)]
            self.body_joint.append(int(fr.parentJoint))
            self.body_place.append(fr.placement)
        self.mm = mujoco.MjModel.from_xml_path(str(mjcf))
        self.md = mujoco.MjData(self.mm)
        jid = [mujoco.mj_name2id(self.mm, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        self.mq = np.array([self.mm.jnt_qposadr[j] for j in jid], dtype=int)
        self.mv = np.array([self.mm.jnt_dofadr[j] for j in jid], dtype=int)
        self.mbody = np.array([mujoco.mj_name2id(self.mm, mujoco.mjtObj.mjOBJ_BODY, b) for b in model.body_names])
        assert self.mm.nv == model.nq and self.mbody.min() > 0

    # -- Pinocchio ------------------------------------------------------------------------------
    def pv(self, x):
        out = np.zeros(self.pm.nv)
        out[self.pidx] = x
        return out

    def pin_fext(self, fext):
        """Per-body wrenches (body frame, body origin, force first) as Pinocchio's per-joint list."""
        out = pin.StdVec_Force()
        for _ in range(self.pm.njoints):
            out.append(pin.Force.Zero())
        for i, f in enumerate(np.asarray(fext, float)):
            j = self.body_joint[i]
            out[j] = out[j] + self.body_place[i].act(pin.Force(f[:3], f[3:]))
        return out

    def mass(self, q):
        M = pin.crba(self.pm, self.pd, self.pv(q))
        M = np.triu(M) + np.triu(M, 1).T
        return M[np.ix_(self.pidx, self.pidx)]

    def rnea(self, q, v, a, fext=None):
        args = (self.pm, self.pd, self.pv(q), self.pv(v), self.pv(a))
        tau = pin.rnea(*args) if fext is None else pin.rnea(*args, self.pin_fext(fext))
        return tau[self.pidx]

    def aba(self, q, v, tau, fext=None):
        args = (self.pm, self.pd, self.pv(q), self.pv(v), self.pv(tau))
        a = pin.aba(*args) if fext is None else pin.aba(*args, self.pin_fext(fext))
        return a[self.pidx]

    def hybrid(self, q, v, a, tau, free, fext):
        """Free coordinates take tau, the others a: from M and the bias b = RNEA(q, v, 0, fext)."""
        M, b = self.mass(q), self.rnea(q, v, np.zeros_like(q), fext)
        F, P = free == 1, free == 0
        a_out, tau_out = np.array(a, float), np.array(tau, float)
        a_out[F] = np.linalg.solve(M[np.ix_(F, F)], tau[F] - b[F] - M[np.ix_(F, P)] @ a[P])
        tau_out[P] = M[P] @ a_out + b[P]
        return a_out, tau_out

    def joint_forces(self, q, v, a, fext=None):
        """Pinocchio's data.f of the joint carrying each body (local frame) after RNEA."""
        self.rnea(q, v, a, fext)
        return np.array([np.concatenate([self.pd.f[j].linear, self.pd.f[j].angular]) for j in self.body_joint])

    # -- MuJoCo -----------------------------------------------------------------------------------
    def mj_forward(self, q, v, tau, fext):
        """qacc with qfrc_applied = tau and xfrc_applied from the body wrenches."""
        d = self.md
        d.qpos[:], d.qvel[:], d.qfrc_applied[:], d.xfrc_applied[:] = 0.0, 0.0, 0.0, 0.0
        d.qpos[self.mq], d.qvel[self.mv], d.qfrc_applied[self.mv] = q, v, tau
        mujoco.mj_kinematics(self.mm, d)
        for i, f in enumerate(np.asarray(fext, float)):
            b = self.mbody[i]
            R, o, c = d.xmat[b].reshape(3, 3), d.xpos[b], d.xipos[b]
            fw = R @ f[:3]
            d.xfrc_applied[b] = np.concatenate([fw, R @ f[3:] + np.cross(o - c, fw)])
        mujoco.mj_forward(self.mm, d)
        return d.qacc[self.mv].copy()

    def mj_inverse(self, q, v, a):
        d = self.md
        d.qpos[:], d.qvel[:], d.qacc[:], d.xfrc_applied[:], d.qfrc_applied[:] = 0.0, 0.0, 0.0, 0.0, 0.0
        d.qpos[self.mq], d.qvel[self.mv], d.qacc[self.mv] = q, v, a
        mujoco.mj_inverse(self.mm, d)
        return d.qfrc_inverse[self.mv].copy()

    def mj_mass(self, q):
        d = self.md
        d.qpos[:], d.qvel[:] = 0.0, 0.0
        d.qpos[self.mq] = q
        mujoco.mj_forward(self.mm, d)
        M = np.zeros((self.mm.nv, self.mm.nv))
        mujoco.mj_fullM(self.mm, d, M)
        return M[np.ix_(self.mv, self.mv)]


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.abs(b).max(initial=0.0)
    assert scale > 0.0
    return float(np.abs(a - b).max(initial=0.0) / scale)


def _states(model, n=3, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        # angles within ±1.2 rad: away from the Euler chart's singularity at ψ = ±π/2
        q = rng.uniform(-1.2, 1.2, model.nq)
        v, a = rng.uniform(-2, 2, (2, model.nq))
        fext = rng.uniform(-5, 5, (model.nbody, 6))
        yield q, v, a, fext


@pytest.fixture(scope="module")
def compiled(compiled_small, tmp_path_factory):
    """name -> (CompiledModel, Peers), each exported once."""
    out = {}

    def get(key):
        if key not in out:
            if key == "tree_all_tilted":
                # gravity in an unusual direction (a runtime parameter: the same compiled code)
                base = compiled_small["tree_all"]
                cm = base.with_subject(base.model.replace(gravity=[1.5, -2.0, -9.0]))
            else:
                cm = compiled_small[key]
            out[key] = (cm, Peers(cm.model, tmp_path_factory.mktemp(key)))
        return out[key]

    return get


@pytest.mark.parametrize("key", KEYS)
def test_compiled_mass_matrix(key, compiled):
    cm, o = compiled(key)
    for q, _, _, _ in _states(cm.model):
        M = cm.mass_matrix(q)
        assert _rel(M, o.mass(q)) < RTOL and _rel(M, o.mj_mass(q)) < RTOL


@pytest.mark.parametrize("key", KEYS)
def test_compiled_inverse_dynamics(key, compiled):
    cm, o = compiled(key)
    for q, v, a, _ in _states(cm.model, seed=1):
        tau = cm.inverse_dynamics(q, v, a)
        assert _rel(tau, o.rnea(q, v, a)) < RTOL and _rel(tau, o.mj_inverse(q, v, a)) < RTOL


@pytest.mark.parametrize("key", KEYS)
def test_compiled_forward_dynamics(key, compiled):
    cm, o = compiled(key)
    for q, v, tau, _ in _states(cm.model, seed=2):
        qdd = cm.forward_dynamics(q, v, tau)
        assert _rel(qdd, o.aba(q, v, tau)) < RTOL
        assert _rel(qdd, o.mj_forward(q, v, tau, np.zeros((cm.nbody, 6)))) < RTOL


@pytest.mark.parametrize("key", KEYS)
def test_compiled_batched_calls_meet_the_oracle(key, compiled):
    cm, o = compiled(key)
    states = list(_states(cm.model, n=4, seed=3))
    Q, V, T = (np.array([s[k] for s in states]) for k in range(3))
    A = cm.forward_dynamics(Q, V, T)
    for k in range(len(states)):
        assert _rel(A[k], o.aba(Q[k], V[k], T[k])) < RTOL


@pytest.mark.parametrize("key", KEYS)
def test_hybrid_dynamics_with_external_wrenches(key, compiled):
    """All free: Pinocchio's ABA and MuJoCo's forward dynamics with the same wrenches; none
    free: Pinocchio's RNEA with them; mixed: the partitioned M a + b = tau."""
    cm, o = compiled(key)
    nv = cm.nv
    rng = np.random.default_rng(4)
    for q, v, tau, fext in _states(cm.model, seed=4):
        a_in = rng.uniform(-3, 3, nv)
        # the wrenches matter: they change the answer by more than the tolerance
        assert _rel(o.aba(q, v, tau, fext), o.aba(q, v, tau)) > 1e-3
        a, t = cm.hybrid_dynamics(q, v, a_in, tau, np.ones(nv), fext)
        assert _rel(a, o.aba(q, v, tau, fext)) < RTOL
        assert _rel(a, o.mj_forward(q, v, tau, fext)) < RTOL
        assert _rel(t, tau) < 1e-11
        a, t = cm.hybrid_dynamics(q, v, a_in, tau, np.zeros(nv), fext)
        assert _rel(t, o.rnea(q, v, a_in, fext)) < RTOL
        assert _rel(a, a_in) < 1e-11
        free = rng.integers(0, 2, nv).astype(float)
        a, t = cm.hybrid_dynamics(q, v, a_in, tau, free, fext)
        a_ref, t_ref = o.hybrid(q, v, a_in, tau, free, fext)
        assert _rel(a, a_ref) < RTOL and _rel(t, t_ref) < RTOL


def _joint_rotations(model, q):
    """A = R_x(φ) R_y(ψ) R_z(θ) of every joint at q."""
    return [rot_xyz(*model.joint_q(j, q)[3:]) for j in range(model.nbody)]


def _to_joint_axes(model, q, f_local):
    A = _joint_rotations(model, q)
    return np.array([np.concatenate([A[i] @ f[:3], A[i] @ f[3:]]) for i, f in enumerate(f_local)])


WRENCH_MODELS = ["double_pendulum", "two_link_arm", "planar_leg", "tree_all", "tree_mixed", "tree_all_tilted"]


@pytest.mark.parametrize("key", WRENCH_MODELS)
def test_recorded_joint_wrench_is_pinocchios_joint_force(key, compiled):
    """A run with prescribed forces and no contact: at each record, Pinocchio's RNEA at the
    recorded state and its forward dynamics' acceleration gives data.f, which rotated into the
    joint frames is the recorded joint wrench."""
    cm, o = compiled(key)
    m = cm.model
    assert all(m.joint_nq > 0)   # every body is the child of its own Pinocchio joint
    rng = np.random.default_rng(5)
    q0, v0, tau = rng.uniform(-0.8, 0.8, m.nq), rng.uniform(-1, 1, m.nq), rng.uniform(-3, 3, m.nq)
    r = Simulator(cm, integrator="rk4", dt=1e-4).run(0.05, q0=q0, v0=v0, tau=tau, record_every=0.01,
                                                   environment=Environment.none())
    assert len(r.t) == 6
    for k in range(len(r.t)):
        q, v = r.q[k], r.v[k]
        a = o.aba(q, v, tau)
        ours = r.joint_wrench[k]
        assert _rel(ours, _to_joint_axes(m, q, o.joint_forces(q, v, a))) < RTOL
    # not a trivially small comparison: the joints carry newtons, and the motion changes them
    assert np.abs(r.joint_wrench).max() > 1.0
    assert _rel(r.joint_wrench[-1], r.joint_wrench[0]) > 1e-3


def test_recorded_joint_wrench_with_a_contact(compiled):
    """The planar leg's foot on a ground (friction, sliding): the recorded contact forces,
    applied in Pinocchio as wrenches on the foot, give the same accelerations and joint forces."""
    cm, o = compiled("planar_leg")
    m = cm.model
    foot = m.body_id("foot")
    r_foot = np.array([0.1, 0.0, -0.05])
    z0 = cm.forward_kinematics(np.zeros(m.nq))[foot]
    p0 = z0[:3, :3] @ r_foot + z0[:3, 3]
    ground = ContactPlane(name="ground", origin=(0.0, 0.0, p0[2] + 1e-3), normal=(0.0, 0.0, 1.0), damping=5.0,
                          friction=0.7, v_eps=1e-2)
    env = Environment(points={"toe": ("foot", r_foot)}, planes=[ground])
    v0 = np.zeros(m.nq)
    v0[m.coordinate_id("hip_ry")] = 0.5
    r = Simulator(cm, integrator="rk4", dt=1e-5).run(0.02, q0=np.zeros(m.nq), v0=v0, environment=env,
                                                   record_every=0.005)
    F = r.contact_force[:, 0]
    assert np.all(F[:, 2] > 0.1) and np.abs(F[:, 0]).max() > 1.0   # loaded and sliding
    zero = np.zeros(m.nq)
    for k in range(len(r.t)):
        q, v = r.q[k], r.v[k]
        T = cm.forward_kinematics(q)[foot]
        fb = T[:3, :3].T @ F[k]
        # friction acts at the contact point under the centre (x - s n), so it adds (-s n) x F_t
        s = (T[:3, :3] @ r_foot + T[:3, 3])[2] - ground.origin[2]
        n = np.array([0.0, 0.0, 1.0])
        Ft = F[k] - (F[k] @ n) * n
        fext = np.zeros((m.nbody, 6))
        fext[foot] = np.concatenate([fb, np.cross(r_foot, fb) + T[:3, :3].T @ np.cross(-s * n, Ft)])
        a = o.aba(q, v, zero, fext)
        ours = r.joint_wrench[k]
        assert _rel(ours, _to_joint_axes(m, q, o.joint_forces(q, v, a, fext))) < RTOL
        # and the contact is what holds the leg: without it the joint forces differ
        if F[k, 2] > 1.0:
            assert _rel(ours, _to_joint_axes(m, q, o.joint_forces(q, v, o.aba(q, v, zero)))) > 1e-3  # (vs RTOL = 1e-9 above)
