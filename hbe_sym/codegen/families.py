"""Expression graphs of the compiled function families (CasADi SX).

Each family becomes one translation unit. The graphs are built by running the generic
algorithms of :mod:`hbe_sym.derive` on SX symbols, so they carry the tree's structure: the
body-by-body forward dynamics of full SE(3) joints, no locked coordinates, and the
parameters (masses, inertias, placements, gravity) as a runtime input ``p``.

Derivatives are directional or per-structure, never a flat whole-body Jacobian: Hamilton's
ṗ needs ∂T/∂q at fixed rates, taken by reverse mode on the O(n) kinetic-energy graph; the mass
matrix is assembled in C (``templates/crba.c.j2``) from per-body world-frame joint axes and
composite inertias that the ``crba_data`` kernel emits.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import derive
from ..backend import get_backend
from ..derive import spatial as sp
from ..derive import joint as jt

__all__ = ["Family", "iter_families", "CRBA_STRIDE", "FAMILY_NAMES"]

#: doubles per body in the crba_data kernel's output: joint origin (3), six axes (18), composite inertia (10)
CRBA_STRIDE = 31

FAMILY_NAMES = ("fd", "id", "energy", "hamilton", "kin", "crba", "sim", "hd", "record")

#: doubles per body in body_state: R (9, row-major), origin (3), origin velocity (3), ω (3); world frame
BODY_STATE_STRIDE = 18
#: doubles per body in body_kin: centre of mass position, velocity, acceleration, angular
#: velocity, angular acceleration (3 each); world frame
BODY_KIN_STRIDE = 15


@dataclass
class Family:
    """One translation unit: a name and its CasADi functions (``(name, Function, in_names, out_names)``)."""

    name: str
    functions: list


def _symbols(ca, model):
    q = ca.SX.sym("q", model.nq)
    v = ca.SX.sym("v", model.nv)
    u = ca.SX.sym("u", model.nv)
    p = ca.SX.sym("p", model.nparam)
    lst = lambda x: [x[i] for i in range(x.numel())]  # noqa: E731
    return q, v, u, p, lst


def _crba_data(model, ql, pl, bk):
    """Per body: world joint origin, the six world axes, the world composite inertia."""
    P = derive.Params(model, pl)
    nb = model.nbody
    out, poses, comp = [], [], []
    zero3 = [0.0, 0.0, 0.0]
    for i in range(nb):
        par = int(model.body_parent[i])
        q6 = model.joint_q(i, ql)
        mask = model.joint_dofmask[i]
        jd = jt.calc(bk, q6, [0.0] * 6, mask, P.jpos(i), P.jrot(i), model.joint_sequence[i],
                     model.joint_sequence_alt[i], P.chart(i))
        # pre-joint frame orientation and child placement in the world
        parent_pose = poses[par] if par >= 0 else (sp.eye3(), zero3)
        rj = sp.mm(parent_pose[0], P.jrot(i))
        oR, op = sp.compose(*parent_pose, jd.R, jd.p)
        poses.append((oR, op))
        # translation axes: columns of the pre-joint rotation
        axes = [[rj[r][k] for r in range(3)] for k in range(3)]
        # rotation axes in the joint's product order: the first fixed in the pre-joint frame,
        # the second moved by the first rotation, the third by the first two
        axes = axes + [sp.mv(rj, ax) for ax in jt.joint_axes(jd)]
        axes = [a if mask[k] else zero3 for k, a in enumerate(axes)]
        out.append([op, axes])
        comp.append(sp.inertia_to_parent(oR, op, P.inertia(i)))
    for i in range(nb - 1, 0, -1):
        par = int(model.body_parent[i])
        if par >= 0:
            comp[par] = sp.inertia_add(comp[par], comp[i])
    flat = []
    for i in range(nb):
        op, axes = out[i]
        m, h, I = comp[i]
        flat += list(op) + [x for a in axes for x in a] + [m] + list(h) + [I[0][0], I[1][1], I[2][2],
                                                                        I[0][1], I[0][2], I[1][2]]
    return flat


def iter_families(model, prefix: str):
    """The CasADi functions of every family for ``model``, one :class:`Family` at a time as each
    is derived (the build generates and compiles one while the next is derived); C symbols are
    ``<prefix>_<name>``."""
    import casadi as ca

    bk = get_backend("casadi")
    q, v, u, p, lst = _symbols(ca, model)
    ql, vl, ul, pl = lst(q), lst(v), lst(u), lst(p)
    dense = lambda xs: ca.densify(ca.vertcat(*xs))  # noqa: E731
    # forward dynamics
    qdd = derive.aba(model, ql, vl, ul, pl, bk=bk)
    yield (Family("fd", [("fd", ca.Function(f"{prefix}_fd", [q, v, u, p], [dense(qdd)]),
                              ["q", "v", "tau", "p"], ["a"])]))
    # inverse dynamics and its parts
    tau = derive.rnea(model, ql, vl, ul, pl, bk=bk)
    cv = derive.rnea(model, ql, vl, [0.0] * model.nv, pl, bk=bk, gravity=False)
    gq = derive.rnea(model, ql, [0.0] * model.nv, [0.0] * model.nv, pl, bk=bk)
    yield (Family("id", [
        ("id", ca.Function(f"{prefix}_id", [q, v, u, p], [dense(tau)]), ["q", "v", "a", "p"], ["tau"]),
        ("coriolis", ca.Function(f"{prefix}_coriolis", [q, v, p], [dense(cv)]), ["q", "v", "p"], ["Cv"]),
        ("gravity", ca.Function(f"{prefix}_gravity", [q, p], [dense(gq)]), ["q", "p"], ["g"]),
    ]))
    # energies
    T = derive.kinetic_energy(model, ql, vl, pl, bk=bk)
    V = derive.potential_energy(model, ql, pl, bk=bk)
    H = derive.hamiltonian(model, ql, ul, pl, bk=bk)
    yield (Family("energy", [
        ("energy", ca.Function(f"{prefix}_energy", [q, v, p], [dense([T, V])]), ["q", "v", "p"], ["TV"]),
        ("hamiltonian", ca.Function(f"{prefix}_hamiltonian", [q, u, p], [dense([H])]), ["q", "pm", "p"], ["H"]),
    ]))
    # Hamilton's equations: q̇ = ∂H/∂p = M⁻¹ p ; ṗ = τ − ∂H/∂q = τ + ∂T/∂q|_q̇ − ∂V/∂q
    tau2 = ca.SX.sym("tau", model.nv)
    qdot = derive.aba(model, ql, None, ul, pl, bk=bk, gravity=False)
    dTdq = ca.Function("dTdq", [q, v, p], [ca.gradient(T, q)])
    pdot = tau2 + dTdq(q, ca.vertcat(*qdot), p) - dense(gq)
    yield (Family("hamilton", [
        ("hamilton", ca.Function(f"{prefix}_hamilton", [q, u, tau2, p], [dense(qdot), ca.densify(pdot)]),
         ["q", "pm", "tau", "p"], ["qdot", "pdot"]),
    ]))
    # kinematics
    poses = derive.forward_kinematics(model, ql, pl, bk=bk)
    flat = []
    for r, t in poses:
        flat += [x for row in r for x in row] + list(t)
    com = derive.com_position(model, ql, pl, bk=bk)
    yield (Family("kin", [
        ("fk", ca.Function(f"{prefix}_fk", [q, p], [dense(flat)]), ["q", "p"], ["oMi"]),
        ("com", ca.Function(f"{prefix}_com", [q, p], [dense(com)]), ["q", "p"], ["com"]),
    ]))
    # mass-matrix kernel (the assembly loop is in templates/crba.c.j2)
    data = _crba_data(model, ql, pl, bk)
    yield (Family("crba", [
        ("crba_data", ca.Function(f"{prefix}_crba_data", [q, p], [dense(data)]), ["q", "p"], ["data"]),
    ]))
    # what the compiled simulator needs: dynamics with external wrenches (6 per body, body
    # frame at the body origin), the implicit step's solve, body states, joint wrenches
    fext = ca.SX.sym("fext", 6 * model.nbody)
    fl = lst(fext)
    fe = [fl[6 * i: 6 * i + 6] for i in range(model.nbody)]
    a_ext = derive.aba(model, ql, vl, ul, pl, bk=bk, f_ext=fe)
    # (M(q) + diag(arm)) x = b, the linear solve of the implicit step, by the ABA with armature
    # (M(q) + diag(arm) + Σ J_bᵀ Y_b J_b) x = b + Σ J_bᵀ f_b: the linear solve of the implicit
    # step, by the ABA with armature and added body inertias (contact dampers); Y_b packed as
    # the upper triangle (21) of a symmetric 6×6, body frame at the body origin
    arm = ca.SX.sym("arm", model.nv)
    ysym = ca.SX.sym("Y", 21 * model.nbody)
    yl = lst(ysym)
    added = []
    for i in range(model.nbody):
        blk = yl[21 * i: 21 * i + 21]
        Y6 = [[0.0] * 6 for _ in range(6)]
        k = 0
        for r in range(6):
            for c in range(r, 6):
                Y6[r][c] = Y6[c][r] = blk[k]
                k += 1
        added.append(Y6)
    fext2 = ca.SX.sym("fext", 6 * model.nbody)
    f2 = lst(fext2)
    x_arm = derive.aba(model, ql, None, ul, pl, bk=bk, gravity=False, armature=lst(arm), added_inertia=added,
                       f_ext=[f2[6 * i: 6 * i + 6] for i in range(model.nbody)])
    states = derive.body_states(model, ql, vl, pl, bk=bk)
    flat_states = []
    for r, o, vo, w in states:
        flat_states += [x for row in r for x in row] + list(o) + list(vo) + list(w)
    tau_ext, wrenches = derive.rnea(model, ql, vl, ul, pl, bk=bk, f_ext=fe, return_wrench=True)
    wsym = ca.SX.sym("w", model.nv)
    yield (Family("sim", [
        ("fd_ext", ca.Function(f"{prefix}_fd_ext", [q, v, u, fext, p], [dense(a_ext)]),
         ["q", "v", "tau", "fext", "p"], ["a"]),
        ("solve_arm", ca.Function(f"{prefix}_solve_arm", [q, u, arm, ysym, fext2, p], [dense(x_arm)]),
         ["q", "b", "arm", "Y", "fext", "p"], ["x"]),
        ("body_state", ca.Function(f"{prefix}_body_state", [q, v, p], [dense(flat_states)]),
         ["q", "v", "p"], ["state"]),
        ("id_ext", ca.Function(f"{prefix}_id_ext", [q, v, u, fext, p], [dense(tau_ext)]),
         ["q", "v", "a", "fext", "p"], ["tau"]),
        ("joint_wrench", ca.Function(f"{prefix}_joint_wrench", [q, v, u, fext, p],
                                     [dense([x for w in wrenches for x in w])]),
         ["q", "v", "a", "fext", "p"], ["wrench"]),
        # the inertial-parameter regressor's transpose applied to w, Y(q, v, a)ᵀ w =
        # ∂(wᵀ τ)/∂p by reverse mode (the RNEA is linear in each body's m, h, I_O): the update
        # law of adaptive computed torque
        ("id_vjp_p", ca.Function(f"{prefix}_id_vjp_p", [q, v, u, fext, p, wsym],
                                 [ca.densify(ca.jtimes(dense(tau_ext), p, wsym, True))]),
         ["q", "v", "a", "fext", "p", "w"], ["Ytw"]),
    ]))
    # hybrid dynamics: prescribed accelerations on some coordinates, given forces on the rest
    # (a runtime 0/1 mask "free"), and its rate along a tangent: what the cerebellar controller
    # needs to prescribe outputs' accelerations (relative degree 2) or their jerks through the
    # muscles (relative degree 3), O(n) either way
    aa = ca.SX.sym("a", model.nv)
    tt = ca.SX.sym("tau", model.nv)
    free = ca.SX.sym("free", model.nv)
    fext3 = ca.SX.sym("fext", 6 * model.nbody)
    f3 = lst(fext3)
    fe3 = [f3[6 * i: 6 * i + 6] for i in range(model.nbody)]
    a_hd, t_hd = derive.hybrid_dynamics(model, ql, vl, lst(aa), lst(tt), lst(free), pl, bk=bk, f_ext=fe3)
    out_hd = ca.vertcat(dense(a_hd), dense(t_hd))
    dq, dv = ca.SX.sym("dq", model.nq), ca.SX.sym("dv", model.nv)
    da, dt = ca.SX.sym("da", model.nv), ca.SX.sym("dtau", model.nv)
    dfe = ca.SX.sym("dfext", 6 * model.nbody)
    # the rate of the hybrid dynamics at a state whose accelerations a (all coordinates) it
    # gave: the motion satisfies M(q) a + h(q, v) - J^T fext = tau, so along (dq, dv, da, dtau,
    # dfext) M a' = tau' - b with b = dID/d(q, v, fext) (dq, dv, dfext) at the fixed a (one
    # forward-mode sweep of the RNEA), and a' on the prescribed coordinates, tau' on the free
    # ones: the hybrid dynamics again, without velocities or gravity (Featherstone 2008, sec.
    # 9.2), then tau' = M a' + b. The forward mode of the whole hybrid dynamics gives the same
    # numbers from a graph about twice as large (and 9x the time: its values crossing the cuts
    # of a 315k-statement unit)
    tau_id = dense(derive.rnea(model, ql, vl, lst(aa), pl, bk=bk, f_ext=fe3))
    b_id = ca.jtimes(tau_id, ca.vertcat(q, v, fext3), ca.vertcat(dq, dv, dfe))
    bl = lst(b_id)
    dtl = lst(dt)
    a_lin, t_lin = derive.hybrid_dynamics(model, ql, None, lst(da), [dtl[k] - bl[k] for k in range(model.nv)],
                                          lst(free), pl, bk=bk, gravity=False)
    n = model.nv
    yield (Family("hd", [
        ("hd", ca.Function(f"{prefix}_hd", [q, v, aa, tt, free, fext3, p], [out_hd[:n], out_hd[n:]]),
         ["q", "v", "a", "tau", "free", "fext", "p"], ["a", "tau"]),
        ("hd_rate", ca.Function(f"{prefix}_hd_rate", [q, v, aa, free, fext3, p, dq, dv, da, dt, dfe],
                                [dense(a_lin), dense(t_lin) + b_id]),
         ["q", "v", "a", "free", "fext", "p", "dq", "dv", "da", "dtau", "dfext"], ["da", "dtau"]),
    ]))
    # what a record needs beyond the state: the bodies' centre-of-mass kinematics with their
    # accelerations (HIC, chest 3 ms and BrIC read them), and the joint wrenches' time rate (the
    # SE(3)-jolt), both exact forward-mode derivatives along the flow (q', v') = (v, a)
    ak = ca.SX.sym("a", model.nv)
    kin = []
    com_x, com_v, ang_w = [], [], []
    P = derive.Params(model, pl)
    for i, (r, o, vo, w) in enumerate(derive.body_states(model, ql, vl, pl, bk=bk)):
        rc = sp.mv(r, P.com(i))
        com_x.append(sp.add(o, rc))
        com_v.append(sp.add(vo, sp.cross(w, rc)))
        ang_w.append(w)
    xv = dense([x for c in com_v for x in c] + [x for w in ang_w for x in w])
    acc = ca.jtimes(xv, ca.vertcat(q, v), ca.vertcat(v, ak))
    nb3 = 3 * model.nbody
    for i in range(model.nbody):
        kin += list(com_x[i]) + list(com_v[i]) + [acc[3 * i + k] for k in range(3)] + list(ang_w[i]) + \
            [acc[nb3 + 3 * i + k] for k in range(3)]
    wflat = dense([x for w in wrenches for x in w])
    dqs, dvs, das = ca.SX.sym("dq", model.nq), ca.SX.sym("dv", model.nv), ca.SX.sym("da", model.nv)
    dfs = ca.SX.sym("dfext", 6 * model.nbody)
    d_w = ca.jtimes(wflat, ca.vertcat(q, v, u, fext), ca.vertcat(dqs, dvs, das, dfs))
    yield (Family("record", [
        ("body_kin", ca.Function(f"{prefix}_body_kin", [q, v, ak, p], [dense(kin)]),
         ["q", "v", "a", "p"], ["kin"]),
        ("joint_wrench_dot", ca.Function(f"{prefix}_joint_wrench_dot", [q, v, u, fext, p, dqs, dvs, das, dfs],
                                         [ca.densify(d_w)]),
         ["q", "v", "a", "fext", "p", "dq", "dv", "da", "dfext"], ["dwrench"]),
    ]))
