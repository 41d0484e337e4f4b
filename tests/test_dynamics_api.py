"""The dynamics API a lab needs (issue 13 §1): inverse dynamics with external wrenches, joint
reactions, Jacobians, body poses, point kinematics, force-plate forces, and the tree format's
named points, fixed massless frames and planar scalar inertia.

Checked against Pinocchio (the compiled C, through the model's URDF export, coordinates matched by
name: ``test_oracles_compiled.Peers``), against finite differences, and against identities
(J v = the point's velocity; the root's reaction = the whole body's momentum balance; a force at a
point does the virtual work of J_Pᵀ [F; M]).
"""

from __future__ import annotations

import numpy as np
import pytest

import hbe_sym
from hbe_sym import ExternalForce
from hbe_sym.body.model import BodySpec, Model, ModelError, rot_xyz
from hbe_sym.body.tomlio import TreeFileError, load_tree, save_tree
from hbe_sym import derive

pin = pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from test_oracles_compiled import Peers, _rel, _states, _to_joint_axes  # noqa: E402

RTOL = 1e-9
KEYS = ["double_pendulum", "two_link_arm", "planar_leg", "tree_all", "tree_mixed"]

LEG = """
[model]
name = "leg_frames"

[[body]]
name = "pelvis_frame"          # a lab-fixed frame: massless, no free coordinates
parent = "world"
free = []
mass = 0
joint_pos = [0.0, 0.0, 1.0]
joint_rot = [0.0, 0.0, 0.3]

[[body]]
name = "thigh"
parent = "pelvis_frame"
joint = "hip"
free = ["ry"]
mass = 7.0
com = [0.01, 0.0, -0.18]
inertia = 0.1                  # planar shorthand: the moment about the plane's normal (y)
points = {knee_lat = [0.0, 0.05, -0.42], thigh_wand = [0.05, 0.0, -0.2]}

[[body]]
name = "knee_frame"
parent = "thigh"
free = []
mass = 0
joint_pos = [0.0, 0.0, -0.42]
joint_rot = [0.1, 0.0, 0.0]
points = {knee_med = [0.0, -0.05, 0.0]}

[[body]]
name = "shank"
parent = "knee_frame"
joint = "knee"
free = ["tx", "ry"]
mass = 3.3
com = [0.0, 0.0, -0.19]
inertia = [0.05, 0.05, 0.004, 0.0, 0.0, 0.0]
points = {ankle_lat = [0.0, 0.04, -0.43]}
"""


@pytest.fixture(scope="module")
def peers(compiled_small, tmp_path_factory):
    out = {}

    def get(key):
        if key not in out:
            cm = compiled_small[key]
            o = Peers(cm.model, tmp_path_factory.mktemp(key))
            # own copies: Peers keeps references into Pinocchio's frame list, which the frames
            # added by the Jacobian test reallocate
            o.body_place = [pin.SE3(p) for p in o.body_place]
            out[key] = (cm, o)
        return out[key]

    return get


@pytest.fixture(scope="module")
def leg(small_cache, tmp_path_factory):
    path = tmp_path_factory.mktemp("leg") / "leg.toml"
    path.write_text(LEG)
    return hbe_sym.build(path, cache=small_cache)


def _pin_point_frame(o, body, point):
    """A Pinocchio frame at ``point`` (body coordinates) of ``body``; returns its id."""
    i = o.model.body_names.index(body)
    parent = o.pm.getFrameId(body, pin.FrameType.BODY)
    # a copy (Peers.body_place refers into the frame list, which addFrame may reallocate)
    place = pin.SE3(o.pm.frames[parent].placement) * pin.SE3(np.eye(3), np.asarray(point, float))
    fid = o.pm.addFrame(pin.Frame(f"P{o.pm.nframes}", o.body_joint[i], parent, place, pin.FrameType.OP_FRAME))
    o.pd = o.pm.createData()
    return fid


# -- inverse dynamics with external wrenches ------------------------------------------------------
@pytest.mark.parametrize("key", KEYS)
def test_inverse_dynamics_with_fext_is_pinocchios(key, peers):
    cm, o = peers(key)
    for q, v, a, fext in _states(cm.model, seed=11):
        tau = cm.inverse_dynamics(q, v, a, fext)
        # the wrenches matter at this tolerance
        assert _rel(tau, cm.inverse_dynamics(q, v, a)) > 1e-3
        assert _rel(tau, o.rnea(q, v, a, fext)) < RTOL
        # zero wrenches are the plain RNEA
        assert _rel(cm.inverse_dynamics(q, v, a, np.zeros_like(fext)), cm.inverse_dynamics(q, v, a)) < 1e-13


def test_inverse_dynamics_with_fext_batched(peers):
    cm, o = peers("tree_mixed")
    states = list(_states(cm.model, n=4, seed=12))
    Q, V, A, F = (np.array([s[k] for s in states]) for k in range(4))
    tau = cm.inverse_dynamics(Q, V, A, F)
    assert tau.shape == (4, cm.nv)
    for k in range(4):
        assert np.array_equal(tau[k], cm.inverse_dynamics(Q[k], V[k], A[k], F[k]))
    assert np.array_equal(cm.inverse_dynamics(Q, V, A, F, threads=2), tau)
    R = cm.joint_reactions(Q, V, A, F)
    assert R.shape == (4, cm.nbody, 6) and np.array_equal(R[2], cm.joint_reactions(Q[2], V[2], A[2], F[2]))


# -- joint reactions --------------------------------------------------------------------------------
@pytest.mark.parametrize("key", KEYS)
def test_joint_reactions_are_pinocchios_joint_forces(key, peers):
    cm, o = peers(key)
    for q, v, a, fext in _states(cm.model, seed=13):
        ours = cm.joint_reactions(q, v, a, fext)
        assert np.abs(ours).max() > 1.0
        assert _rel(ours, _to_joint_axes(cm.model, q, o.joint_forces(q, v, a, fext))) < RTOL


@pytest.mark.parametrize("key", ["two_link_arm", "tree_all", "tree_mixed"])
def test_root_reaction_is_the_momentum_balance(key, compiled_small):
    """The root joint carries everything: its reaction (in the world, about the world origin)
    equals Σ_b (ṗ_b, ḣ_b) − gravity − external wrenches, from the centre-of-mass kinematics
    (another compiled function) and the inertias."""
    cm = compiled_small[key]
    m = cm.model
    assert m.body_parent[0] == -1 and (m.body_parent[1:] >= 0).all()
    g = m.gravity
    for q, v, a, fext in _states(m, seed=14):
        w = cm.joint_reactions(q, v, a, fext)[0]
        T = cm.forward_kinematics(q)
        # joint-frame axes -> world: R_child = joint_rot A, so R_world = joint_rot (the root's parent is the world)
        Rj, o0 = m.joint_rot[0], T[0, :3, 3]
        F0, N0 = Rj @ w[:3], Rj @ w[3:] + np.cross(o0, Rj @ w[:3])
        F, N = np.zeros(3), np.zeros(3)
        for b in range(m.nbody):
            pk = cm.point_kinematics(q, v, m.body_names[b], m.body_com[b], a=a)
            R = T[b, :3, :3]
            st = cm._body_kin(q, v, a, cm.params).reshape(m.nbody, 15)[b]
            wb, alpha = st[9:12], st[12:15]
            Iw = R @ m.body_inertia[b] @ R.T
            mb = m.body_mass[b]
            lin = mb * (pk.acceleration - g)
            F += lin
            N += np.cross(pk.position, lin) + Iw @ alpha + np.cross(wb, Iw @ wb)
            # the external wrench: body axes at the body origin -> world at the world origin
            fw = R @ fext[b, :3]
            F -= fw
            N -= R @ fext[b, 3:] + np.cross(T[b, :3, 3], fw)
        scale = max(np.abs(F).max(), np.abs(N).max())
        assert scale > 1.0
        assert np.abs(F0 - F).max() < 1e-9 * scale and np.abs(N0 - N).max() < 1e-9 * scale


# -- Jacobians and points ---------------------------------------------------------------------------
@pytest.mark.parametrize("key", KEYS)
def test_jacobian_is_pinocchios_frame_jacobian(key, peers):
    cm, o = peers(key)
    m = cm.model
    rng = np.random.default_rng(15)
    for b in range(m.nbody):
        point = rng.uniform(-0.3, 0.3, 3)
        fid = _pin_point_frame(o, m.body_names[b], point)
        for q, _, _, _ in _states(m, n=2, seed=16 + b):
            qp = o.pv(q)
            for ours, ref in (("world", pin.LOCAL_WORLD_ALIGNED), ("local", pin.LOCAL)):
                J = cm.jacobian(q, m.body_names[b], point, frame=ours)
                Jp = pin.computeFrameJacobian(o.pm, o.pd, qp, fid, ref)[:, o.pidx]
                assert np.abs(J).max() > 0.1
                assert np.abs(J - Jp).max() < 1e-12 * max(1.0, np.abs(Jp).max())
            pin.framesForwardKinematics(o.pm, o.pd, qp)
            Tp = o.pd.oMf[fid].homogeneous
            assert np.abs(cm.body_pose(q, m.body_names[b])[:3, :3] - Tp[:3, :3]).max() < 1e-12
            pk = cm.point_kinematics(q, np.zeros(m.nv), m.body_names[b], point)
            assert np.abs(pk.position - Tp[:3, 3]).max() < 1e-12


@pytest.mark.parametrize("key", ["two_link_arm", "planar_leg", "tree_mixed"])
def test_point_kinematics_against_finite_differences(key, compiled_small):
    cm = compiled_small[key]
    m = cm.model
    body = m.body_names[-1]
    point = np.array([0.05, -0.03, -0.1])
    for q, v, a, _ in _states(m, n=2, seed=17):
        pk = cm.point_kinematics(q, v, body, point, a=a)
        h = 1e-6
        # the velocity: d/dt x(q + t v)
        x = lambda t: cm.point_kinematics(q + t * v, v, body, point).position  # noqa: E731
        fd_v = (x(h) - x(-h)) / (2 * h)
        assert np.abs(fd_v).max() > 0.1
        assert np.abs(pk.velocity - fd_v).max() < 1e-6 * np.abs(fd_v).max()
        # the acceleration: d/dt ẋ(q + t v + t²/2 a, v + t a)
        xd = lambda t: cm.point_kinematics(q + t * v + t * t / 2 * a, v + t * a, body, point).velocity  # noqa: E731
        fd_a = (xd(h) - xd(-h)) / (2 * h)
        assert np.abs(fd_a).max() > 0.1
        assert np.abs(pk.acceleration - fd_a).max() < 1e-5 * np.abs(fd_a).max()
        # and J v is the point's velocity
        assert np.abs(cm.jacobian(q, body, point)[:3] @ v - pk.velocity).max() < 1e-12 * np.abs(fd_v).max() * 10


def test_batched_kinematics(compiled_small):
    cm = compiled_small["tree_mixed"]
    states = list(_states(cm.model, n=3, seed=18))
    Q, V, A = (np.array([s[k] for s in states]) for k in range(3))
    J = cm.jacobian(Q, "b5", (0.1, 0.0, 0.0))
    pk = cm.point_kinematics(Q, V, "b5", (0.1, 0.0, 0.0), a=A)
    T = cm.body_pose(Q, "b5")
    assert J.shape == (3, 6, cm.nv) and pk.acceleration.shape == (3, 3) and T.shape == (3, 4, 4)
    for k in range(3):
        assert np.array_equal(J[k], cm.jacobian(Q[k], "b5", (0.1, 0.0, 0.0)))
        assert np.array_equal(pk.acceleration[k], cm.point_kinematics(Q[k], V[k], "b5", (0.1, 0.0, 0.0),
                                                                      a=A[k]).acceleration)


def test_point_jacobians_of_markers(leg):
    """The stacked marker Jacobians (what inverse kinematics uses) are the per-point Jacobians'
    linear rows and the derivative of the markers' positions (central differences)."""
    q = np.array([0.4, 0.03, -0.7])
    names = leg.point_names()
    Jm = leg.point_jacobians(q)
    X = leg.point_positions(q)
    assert Jm.shape == (len(names), 3, leg.nv) and X.shape == (len(names), 3)
    h = 1e-6
    fd = np.stack([(leg.point_positions(q + h * e) - leg.point_positions(q - h * e)) / (2 * h)
                   for e in np.eye(leg.nv)], axis=-1)
    assert np.abs(fd).max() > 0.1 and np.abs(Jm - fd).max() < 1e-8
    for k, n in enumerate(names):
        body = leg.model.body_names[leg.model.site_body[k]]
        assert np.array_equal(Jm[k], leg.jacobian(q, body, n)[:3])
    Q = np.array([q, q + 0.1])
    assert np.array_equal(leg.point_jacobians(Q, ["ankle_lat"])[1, 0], leg.point_jacobians(Q[1], "ankle_lat")[0])
    with pytest.raises(ValueError, match="no point named 'ankle'"):
        leg.point_jacobians(q, ["ankle"])


# -- external forces as a force plate gives them ------------------------------------------------------
def test_external_force_hand_computed(compiled_small):
    """The pendulum rotated by q = π/2 about x: R = R_x(π/2) maps body y to world z and body z
    to world −y. A world force F = (0, 0, 10) N at the world point c = (0, −0.5, 0.2) m with a
    free moment M = (0, 0, 1) N m, on the rod whose origin is at the world origin:
    f = Rᵀ F = (0, 10, 0); (c − o) × F = (−5, 0, 0); n = Rᵀ (−5, 0, 1) = (−5, 1, 0)."""
    cm = compiled_small["pendulum"]
    q = np.array([np.pi / 2])
    ef = ExternalForce("rod", force=[0.0, 0.0, 10.0], point=[0.0, -0.5, 0.2], moment=[0.0, 0.0, 1.0])
    w = cm.external_wrenches(q, ef)
    assert w.shape == (1, 6)
    assert np.abs(w[0] - [0.0, 10.0, 0.0, -5.0, 1.0, 0.0]).max() < 1e-12
    # the same force given in body axes at the body point
    eb = ExternalForce("rod", force=[0.0, 10.0, 0.0], point=[0.0, 0.2, 0.5], moment=[0.0, 1.0, 0.0], frame="body")
    assert np.abs(cm.external_wrenches(q, eb) - w).max() < 1e-12
    # the generalized force about the pivot (x): the moment's x component, −5 N m
    tau0 = cm.inverse_dynamics(q, [0.0], [0.0])
    assert abs(tau0[0] - cm.inverse_dynamics(q, [0.0], [0.0], ef)[0] - (-5.0)) < 1e-12


@pytest.mark.parametrize("key", ["two_link_arm", "planar_leg", "tree_all"])
def test_external_force_does_the_virtual_work_of_the_jacobian(key, compiled_small):
    """τ(q, v, a) − τ(q, v, a, F at c) = J_cᵀ [F; M]: the conversion against the Jacobian."""
    cm = compiled_small[key]
    m = cm.model
    rng = np.random.default_rng(19)
    for q, v, a, _ in _states(m, n=2, seed=20):
        forces, gen = [], np.zeros(m.nv)
        for b in rng.choice(m.nbody, size=min(3, m.nbody), replace=False):
            name = m.body_names[b]
            T = cm.body_pose(q, name)
            local = rng.uniform(-0.3, 0.3, 3)
            c = T[:3, 3] + T[:3, :3] @ local
            F, M = rng.uniform(-50, 50, 3), rng.uniform(-5, 5, 3)
            forces.append(ExternalForce(name, F, c, M))
            gen += cm.jacobian(q, name, local).T @ np.concatenate([F, M])
        assert np.abs(gen).max() > 1.0
        diff = cm.inverse_dynamics(q, v, a) - cm.inverse_dynamics(q, v, a, forces)
        assert np.abs(diff - gen).max() < 1e-10 * np.abs(gen).max()


def test_external_force_time_series(compiled_small):
    """A force plate's samples: (N, 3) force and centre of pressure with (N, nq) poses."""
    cm = compiled_small["planar_leg"]
    states = list(_states(cm.model, n=5, seed=21))
    Q, V, A = (np.array([s[k] for s in states]) for k in range(3))
    rng = np.random.default_rng(22)
    F, cop = rng.uniform(-100, 600, (5, 3)), rng.uniform(-0.2, 0.2, (5, 3))
    ef = ExternalForce("foot", F, cop, moment=np.column_stack([np.zeros((5, 2)), rng.uniform(-2, 2, 5)]))
    tau = cm.inverse_dynamics(Q, V, A, ef)
    for k in range(5):
        one = ExternalForce("foot", F[k], cop[k], ef.moment[k])
        assert np.array_equal(tau[k], cm.inverse_dynamics(Q[k], V[k], A[k], [one]))
    assert np.abs(cm.hybrid_dynamics(Q, V, A, tau, np.zeros(cm.nv), ef)[1] - tau).max() < 1e-9


# -- tree format: points, frames, planar inertia --------------------------------------------------------
def test_tree_points_frames_and_planar_inertia(leg, tmp_path):
    m = leg.model
    assert m.body_names == ("thigh", "shank") and m.frame_names == ("pelvis_frame", "knee_frame")
    assert set(m.site_names) == {"knee_lat", "thigh_wand", "knee_med", "ankle_lat"}
    # the thigh's scalar inertia is isotropic; the frames' placements compose into the joints
    assert np.array_equal(m.body_inertia[0], 0.1 * np.eye(3))
    assert np.allclose(m.joint_pos[0], [0, 0, 1.0]) and np.allclose(m.joint_rot[0], rot_xyz(0, 0, 0.3))
    assert np.allclose(m.joint_rot[1], rot_xyz(0.1, 0, 0)) and np.allclose(m.joint_pos[1], [0, 0, -0.42])
    # a point on a merged frame moved to its body, and the frame's pose is its body's composed
    q = np.array([0.4, 0.01, -0.7])
    T_thigh, T_knee = leg.body_pose(q, "thigh"), leg.body_pose(q, "knee_frame")
    assert np.allclose(T_knee[:3, :3], T_thigh[:3, :3] @ rot_xyz(0.1, 0, 0), atol=1e-14)
    knee_med_world = T_knee[:3, :3] @ [0, -0.05, 0] + T_knee[:3, 3]
    assert np.allclose(leg.point_positions(q, ["knee_med"])[0], knee_med_world, atol=1e-14)
    # a Jacobian and a pose of the frame by name, at a point in the frame's coordinates
    J = leg.jacobian(q, "knee_frame", (0.0, -0.05, 0.0))
    assert np.allclose(J, leg.jacobian(q, "thigh", "knee_med"), atol=1e-14)
    # the same tree with an explicit inertia that has y as a principal axis of moment 0.1: the
    # same generalized forces and joint reactions in planar motion
    thigh = BodySpec("thigh", "world", "hip", free=("ry",), joint_pos=(0, 0, 1.0), joint_rot=rot_xyz(0, 0, 0.3),
                     mass=7.0, com=(0.01, 0, -0.18), inertia=np.diag([0.07, 0.1, 0.05]))
    shank = BodySpec("shank", "thigh", "knee", free=("tx", "ry"), joint_pos=(0, 0, -0.42), joint_rot=rot_xyz(0.1, 0, 0),
                     mass=3.3, com=(0, 0, -0.19), inertia=np.diag([0.05, 0.05, 0.004]))
    ref = Model.from_bodies([thigh, shank])
    v, a = np.array([1.0, 0.2, -2.0]), np.array([3.0, -1.0, 4.0])
    t_ref, w_ref = derive.rnea(ref, q, v, a, bk="numpy", return_wrench=True)
    assert np.allclose(leg.inverse_dynamics(q, v, a), t_ref, rtol=1e-12, atol=1e-12)
    # thigh: in-plane components agree (the out-of-plane body's x-y products differ in principle)
    assert np.allclose(leg.joint_reactions(q, v, a)[0], np.array(w_ref[0], float), rtol=1e-10, atol=1e-10)
    # and it round-trips through the file format
    save_tree(m, tmp_path / "leg2.toml")
    back = load_tree(tmp_path / "leg2.toml")
    assert back.frame_names == m.frame_names and back.site_names == m.site_names
    assert np.array_equal(back.site_pos, m.site_pos) and back.topology() == m.topology()


def test_tree_with_frames_against_pinocchio(leg, tmp_path):
    o = Peers(leg.model, tmp_path)
    for q, v, a, fext in _states(leg.model, seed=23):
        assert _rel(leg.inverse_dynamics(q, v, a, fext), o.rnea(q, v, a, fext)) < RTOL


def test_massless_body_with_free_coordinates_is_refused(tmp_path):
    bad = LEG.replace('name = "knee_frame"\nparent = "thigh"\nfree = []', 'name = "knee_frame"\nparent = "thigh"\nfree = ["ry"]')
    assert bad != LEG
    path = tmp_path / "bad.toml"
    path.write_text(bad)
    with pytest.raises(TreeFileError, match="knee_frame.*massless with free coordinates"):
        load_tree(path)
    with pytest.raises(ModelError, match="'rod'.*massless"):
        Model.from_bodies([BodySpec("rod", "world", "j", free=("rx",), mass=0.0)])
    with pytest.raises(ModelError, match="'rod'.*mass -1"):
        Model.from_bodies([BodySpec("rod", "world", "j", free=("rx",), mass=-1.0)])
    path.write_text(LEG.replace("inertia = 0.1 ", "inertia = -0.1 "))
    with pytest.raises(TreeFileError, match="inertia.*-0.1"):
        load_tree(path)
    path.write_text(LEG.replace("knee_med = ", "knee_lat = "))
    with pytest.raises(TreeFileError, match="'knee_lat' appears twice"):
        load_tree(path)


# -- bad input ---------------------------------------------------------------------------------------------
def test_bad_input_names_it(compiled_small):
    cm = compiled_small["planar_leg"]
    q, v, a = np.zeros(cm.nq), np.zeros(cm.nv), np.zeros(cm.nv)
    with pytest.raises(ValueError, match="no body or frame named 'shin'.*'shank'"):
        cm.jacobian(q, "shin")
    with pytest.raises(ValueError, match="no point named 'toe'"):
        cm.point_kinematics(q, v, "foot", "toe")
    with pytest.raises(ValueError, match="jacobian: point must be 3 finite numbers"):
        cm.jacobian(q, "foot", (0.0, 0.1))
    with pytest.raises(ValueError, match="jacobian: point must be 3 finite numbers"):
        cm.jacobian(q, "foot", (0.0, np.nan, 0.0))
    with pytest.raises(ValueError, match="frame must be"):
        cm.jacobian(q, "foot", frame="body")
    with pytest.raises(ValueError, match="no body or frame named 'heel'"):
        cm.inverse_dynamics(q, v, a, ExternalForce("heel", [0, 0, 1.0], [0, 0, 0]))
    with pytest.raises(ValueError, match=r"ExternalForce\(body='foot'\): force has a non-finite entry nan"):
        ExternalForce("foot", [0, np.nan, 1.0], [0, 0, 0])
    with pytest.raises(ValueError, match=r"ExternalForce\(body='foot'\): point must have shape \(3,\) or \(N, 3\)"):
        ExternalForce("foot", [0, 0, 1.0], [0, 0])
    with pytest.raises(ValueError, match="point has 3 samples, the others 4"):
        ExternalForce("foot", np.ones((4, 3)), np.ones((3, 3)))
    with pytest.raises(ValueError, match="has 4 samples, q has 2"):
        cm.inverse_dynamics(np.zeros((2, cm.nq)), np.zeros((2, cm.nv)), np.zeros((2, cm.nv)),
                            ExternalForce("foot", np.ones((4, 3)), np.zeros(3)))
    with pytest.raises(ValueError, match=r"inverse_dynamics: fext must have shape \(3, 6\)"):
        cm.inverse_dynamics(q, v, a, np.zeros((3, 5)))
    with pytest.raises(ValueError, match="fext has a non-finite entry inf .*body 'shank'"):
        f = np.zeros((3, 6))
        f[1, 2] = np.inf
        cm.joint_reactions(q, v, a, f)
    # the compiled caller's own finiteness check (a FloatingPointError, as for every method)
    with pytest.raises(FloatingPointError, match="inverse_dynamics: input 'q' is not finite at entry 0"):
        cm.inverse_dynamics(np.full(cm.nq, np.nan), v, a, np.zeros((3, 6)))


# -- the subject's landmarks ---------------------------------------------------------------------------
def test_subject_landmarks():
    """The Plug-in Gait landmarks exist on the right bodies, mirror left to right, and agree with
    the skeleton's own joint centres: Harrington et al. 2007's regression applied to the ASIS and
    PSIS points gives back the model's hip centres, the epicondyles and malleoli straddle the
    knee and ankle centres at their heights."""
    from hbe_sym.body.subject import PLUG_IN_GAIT, Subject, _world_sites

    s = Subject(height=1.62, mass=58.0, sex="female")
    m = s.model()
    W = dict(zip(m.site_names, _world_sites(m, np.zeros(m.nq))))
    body = {n: m.body_names[k] for n, k in zip(m.site_names, m.site_body)}
    assert all(v in W for v in PLUG_IN_GAIT.values()) and len(PLUG_IN_GAIT) == 25
    assert body["landmark.l.knee_lateral"] == "thigh_l" and body["landmark.r.ankle_medial"] == "shank_r"
    assert body["landmark.l.wrist_radial"] == "forearm_l" and body["landmark.c7"] == "C7"
    for n in [k for k in W if k.startswith("landmark.l.")]:
        r = W[n.replace(".l.", ".r.")]
        assert np.allclose(W[n] * [1, -1, 1], r, atol=1e-12)
        assert W[n][1] > 0
    T = {b: t for b, t in zip(m.body_names, standing_frames(m))}
    # Harrington et al. 2007: HJC = ASIS midpoint + (-0.24 PD - 9.9 mm, ±(0.33 PW + 7.3 mm), -0.30 PW - 10.9 mm)
    asis_l, asis_r, psis_l, psis_r = (W[f"landmark.{s}.{p}"] for p in ("asis", "psis") for s in ("l", "r"))
    pw = np.linalg.norm(asis_l - asis_r)
    mid_a, mid_p = (asis_l + asis_r) / 2, (psis_l + psis_r) / 2
    pd = np.linalg.norm(mid_a - mid_p)
    hjc_l = mid_a + [-0.24 * pd - 0.0099, 0.33 * pw + 0.0073, -0.30 * pw - 0.0109]
    assert np.allclose(hjc_l, T["thigh_l"][:3, 3], atol=1e-12)
    for side in ("l", "r"):
        for joint_body, lm in (("shank", "knee"), ("foot", "ankle"), ("forearm", "elbow"), ("hand", "wrist")):
            centre = T[f"{joint_body}_{side}"][:3, 3]
            a, b = (W[f"landmark.{side}.{lm}_{t}"] for t in
                    (("radial", "ulnar") if lm == "wrist" else ("lateral", "medial")))
            assert np.allclose((a + b) / 2, centre, atol=1e-12)
            assert 0.04 < np.linalg.norm(a - b) < 0.11
    # the malleoli at the ankle height (Winter 2009: 0.039 H), the heel and toe at one height
    assert abs(W["landmark.l.ankle_lateral"][2] - 0.039 * 1.62) < 1e-12
    assert abs(W["landmark.l.heel"][2] - W["landmark.l.toe"][2]) < 1e-12
    assert W["landmark.l.toe"][0] - W["landmark.l.heel"][0] > 0.12


def standing_frames(model):
    """World 4×4 of every body at q = 0 from the model's placements (numpy)."""
    out = []
    for R, p in model.zero_pose():
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        out.append(T)
    return out


def test_tree_file_keeps_the_subjects_points(tmp_path):
    """A subject saved as a tree keeps its named points, contact spheres' radii included."""
    from hbe_sym.body.subject import Subject

    m = Subject().model()
    back = load_tree(save_tree(m, tmp_path / "subject.toml"))
    table = lambda x: {n: (int(k), tuple(p), r) for n, k, p, r in  # noqa: E731
                       zip(x.site_names, x.site_body, x.site_pos, x.site_radius)}
    assert table(back) == table(m) and (m.site_radius > 0).sum() > 50
