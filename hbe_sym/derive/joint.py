"""The SE(3) joint: g = (A, a), A = R_x(φ)·R_y(ψ)·R_z(θ), coordinates [x, y, z, φ, ψ, θ].

One joint type serves every joint of every tree; a mask says which of its six coordinates
are free (locked ones are zero). The contract follows Pinocchio's joint models:
``calc(q, v) -> (R, p), S, v_J, c_J``, all in the child frame at the child origin.

Kinematics (Ivancevic, Appendix, (A, a)·x = A x + a; Featherstone 2008, sec. 4.4):

* the child's velocity relative to the joint frame, in child axes:
  linear ``Aᵀ ȧ``, angular ``ω = E(ψ, θ) [φ̇, ψ̇, θ̇]`` with the columns of E being
  ``R_zᵀ R_yᵀ e_x = (cθ cψ, −sθ cψ, sψ)``, ``R_zᵀ e_y = (sθ, cθ, 0)``, ``e_z``;
* ``det E = cos ψ``: the Euler chart is singular at ψ = ±π/2 (gimbal lock); the inverse
  maps below divide by cos ψ and are only valid away from it;
* the velocity-product term ``c_J = Ṡ q̇`` (time derivative of the coordinate matrix S):
  linear ``−ω × (Aᵀ ȧ)``, angular ``Ė [φ̇, ψ̇, θ̇]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

from . import spatial as sp

__all__ = ["JointData", "calc", "rot_xyz", "euler_rate_matrix"]


def rot_xyz(bk, phi, psi, theta, sc=None) -> list:
    """A = R_x(φ) R_y(ψ) R_z(θ) as nested rows (the paper's order, multiplied out)."""
    (c1, s1), (c2, s2), (c3, s3) = sc or ((bk.cos(phi), bk.sin(phi)), (bk.cos(psi), bk.sin(psi)),
                                          (bk.cos(theta), bk.sin(theta)))
    return [
        [c2 * c3, -c2 * s3, s2],
        [c1 * s3 + s1 * s2 * c3, c1 * c3 - s1 * s2 * s3, -s1 * c2],
        [s1 * s3 - c1 * s2 * c3, s1 * c3 + c1 * s2 * s3, c1 * c2],
    ]


def euler_rate_matrix(c2, s2, c3, s3) -> list:
    """E(ψ, θ): body angular velocity = E [φ̇, ψ̇, θ̇] (rows of the 3×3)."""
    return [[c3 * c2, s3, 0.0], [-s3 * c2, c3, 0.0], [s2, 0.0, 1.0]]


@dataclass
class JointData:
    """Result of :func:`calc` for one joint (child frame, child origin).

    Attributes
    ----------
    R, p : parentMchild placement (joint placement composed with the joint motion).
    A : joint rotation. mask : the six free flags.
    S : list of the free columns of the motion subspace (6-vectors).
    vJ, cJ : joint velocity S q̇ and velocity-product acceleration Ṡ q̇.
    """

    R: list
    p: list
    A: list
    mask: tuple
    S: list
    vJ: list
    cJ: list
    trig: tuple

    # S^T f: the generalized force of a wrench (child frame) on the free coordinates
    def St_force(self, f: Sequence) -> list:
        lin = sp.mv(self.A, f[:3])
        (c2, s2), (c3, s3) = self.trig[1], self.trig[2]
        n = f[3:]
        rot = [c3 * c2 * n[0] - s3 * c2 * n[1] + s2 * n[2], s3 * n[0] + c3 * n[1], n[2]]
        six = lin + rot
        return [six[k] for k in range(6) if self.mask[k]]

    # S^{-T} tau for a full joint: the wrench whose generalized force is tau
    def Sinv_T(self, tau6: Sequence) -> list:
        (c2, s2), (c3, s3) = self.trig[1], self.trig[2]
        f = sp.mtv(self.A, tau6[:3])
        t1, t2, t3 = tau6[3:]
        u = (t1 - s2 * t3) / c2
        return f + [c3 * u + s3 * t2, -s3 * u + c3 * t2, t3]

    # S^{-1} m for a full joint: the coordinate rates of a joint motion (child frame)
    def Sinv(self, m: Sequence) -> list:
        (c2, s2), (c3, s3) = self.trig[1], self.trig[2]
        lin = sp.mv(self.A, m[:3])
        w1, w2, w3 = m[3:]
        x1 = (c3 * w1 - s3 * w2) / c2
        return lin + [x1, s3 * w1 + c3 * w2, w3 - s2 * x1]

    @property
    def full(self) -> bool:
        return all(self.mask)


def calc(bk, q6: Sequence[Any], v6: Sequence[Any], mask: Sequence[bool],
         jpos: Sequence[Any], jrot: Sequence[Sequence[Any]]) -> JointData:
    """Evaluate the joint at coordinates ``q6`` and rates ``v6`` (six each, locked = 0).

    Parameters
    ----------
    bk : Backend.  q6, v6 : six coordinates / rates [x, y, z, φ, ψ, θ].
    mask : six free flags.  jpos (3,), jrot (3×3) : joint frame in the parent frame.
    """
    mask = tuple(bool(m) for m in mask)
    phi, psi, theta = q6[3:]
    # trig of locked angles is constant: keep the expression graph free of sin(0)
    trig = tuple(((bk.cos(a), bk.sin(a)) if mask[3 + k] else (1.0, 0.0))
                 for k, a in enumerate((phi, psi, theta)))
    A = rot_xyz(bk, phi, psi, theta, trig)
    a = [q6[0] if mask[0] else 0.0, q6[1] if mask[1] else 0.0, q6[2] if mask[2] else 0.0]
    R, p = sp.compose(jrot, jpos, A, a)
    (c2, s2), (c3, s3) = trig[1], trig[2]
    E = euler_rate_matrix(c2, s2, c3, s3)
    # motion subspace columns in the child frame
    cols = []
    for k in range(3):
        if mask[k]:
            cols.append([A[k][0], A[k][1], A[k][2], 0.0, 0.0, 0.0])  # A^T e_k
    for k in range(3):
        if mask[3 + k]:
            cols.append([0.0, 0.0, 0.0, E[0][k], E[1][k], E[2][k]])
    # joint velocity
    ad = [v6[k] if mask[k] else 0.0 for k in range(3)]
    rates = [v6[3 + k] if mask[3 + k] else 0.0 for k in range(3)]
    v_lin = sp.mtv(A, ad)
    w = sp.mv(E, rates)
    # velocity-product term: d/dt of the coordinate matrix S, times q̇
    d1, d2, d3 = rates
    dE_rates = [
        d1 * (-s2 * c3 * d2 - c2 * s3 * d3) + d2 * c3 * d3,
        d1 * (s2 * s3 * d2 - c2 * c3 * d3) - d2 * s3 * d3,
        d1 * c2 * d2,
    ]
    cJ = sp.scale(-1.0, sp.cross(w, v_lin)) + dE_rates
    return JointData(R=R, p=p, A=A, mask=mask, S=cols, vJ=v_lin + w, cJ=cJ, trig=trig)
