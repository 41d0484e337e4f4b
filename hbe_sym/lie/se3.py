"""The rigid-motion group SE(3): homogeneous matrices, exp/log, adjoints and the se(3) bracket.

Elements are 4 x 4 homogeneous matrices ``g = [[R, p], [0, 1]]`` acting on points as
``g . x = R x + p`` -- the paper's ``(A, a) . x = A x + a`` ([P] Appendix). ``X_a_b`` maps
coordinates in frame ``b`` to frame ``a``.

Twist (motion vector) ordering follows Pinocchio and [MLS]: ``xi = (v, w)``, **linear
first**, ``xi[0:3] = v``, ``xi[3:6] = w``; wrenches (force vectors) are ``(f, n)``, force
first. The paper writes se(3) in the opposite (angular, linear) order; its bracket is
provided as :func:`bracket_paper` and equals :func:`bracket` after reordering.

Native types and backends as in :mod:`hbe_sym.lie.so3` (numpy: vectors of shape ``(6,)``,
matrices ``(4, 4)`` / ``(6, 6)``; sympy/CasADi: columns and matrices).

References
----------
.. [P] V. G. Ivancevic, "Human-Robot Biodynamics", Appendix "The SE(3)-Group of General
   Rigid Motions": the action, the bracket eq. (lbse3), homogeneous coordinates and the
   exponential ``exp([[w, v], [0, 0]]) = [[exp(w), A v], [0, 1]]``.
.. [MLS] R. M. Murray, Z. Li, S. S. Sastry, *A Mathematical Introduction to Robotic
   Manipulation*, CRC Press 1994, Ch. 2, Sec. 3 (exponential coordinates of rigid motion and
   their computation from ``g``, i.e. the logarithm) and Sec. 4 (the adjoint transformation
   ``Ad_g`` of twists, wrenches and their transformation).
.. [B] T. D. Barfoot, *State Estimation for Robotics*, Cambridge University Press 2017,
   Ch. 7, Sec. 7.1 (SE(3) exponential via the SO(3) left Jacobian, the adjoint ``ad``
   ("curly hat") of se(3) in the same (rho, phi) = (linear, angular) ordering).

Examples
--------
>>> import numpy as np
>>> from hbe_sym.lie import se3
>>> g = se3.exp(np.array([1.0, 0.0, 0.0, 0.0, 0.0, np.pi]))   # half screw turn about z
>>> np.allclose(se3.act(g, np.zeros(3)), [0.0, 2.0 / np.pi, 0.0])
True
>>> np.allclose(se3.exp(se3.log(g)), g)
True
"""

from __future__ import annotations

from typing import Any

from ..backend import Backend
from ._util import (
    as_mat,
    as_vec,
    branch,
    const,
    cross,
    eye,
    lincomb,
    matmul,
    matvec,
    one,
    out_mat,
    out_vec,
    resolve,
    transpose,
    zero,
)
from .so3 import _coeffs, _hat, _hat2, _jinv_closed, _jinv_taylor, _log_parts

__all__ = [
    "hat",
    "vee",
    "exp",
    "log",
    "inverse",
    "compose",
    "act",
    "from_rotation_translation",
    "rotation",
    "translation",
    "Ad",
    "Ad_star",
    "ad",
    "ad_star",
    "bracket",
    "bracket_paper",
]


# -- lists core --------------------------------------------------------------------------
def _split(g: list) -> tuple[list, list]:
    return [r[:3] for r in g[:3]], [g[0][3], g[1][3], g[2][3]]


def _homog(bk: Backend, R: list, p: list) -> list:
    z, o = zero(bk), one(bk)
    return [R[0] + [p[0]], R[1] + [p[1]], R[2] + [p[2]], [z, z, z, o]]


def _block(bk: Backend, A: list, B: list, C: list | None, D: list) -> list:
    """Rows of the 6 x 6 block matrix ``[[A, B], [C, D]]`` (``C = None``: zero)."""
    C = C if C is not None else [[zero(bk)] * 3 for _ in range(3)]
    return [A[i] + B[i] for i in range(3)] + [C[i] + D[i] for i in range(3)]


def _g(bk: Backend, g: Any) -> tuple[list, list]:
    return _split(as_mat(g, bk, 4, what="SE(3) element"))


def _xi(bk: Backend, xi: Any) -> tuple[list, list]:
    x = as_vec(xi, bk, 6, "twist")
    return x[:3], x[3:]


# -- public API --------------------------------------------------------------------------
def hat(xi: Any, backend: str | Backend | None = None) -> Any:
    """4 x 4 matrix of a twist: ``hat((v, w)) = [[hat(w), v], [0, 0]]`` ([P] Appendix).

    Parameters
    ----------
    xi : (6,) vector
        Twist ``(v, w)``, linear first.

    Returns
    -------
    (4, 4) matrix
    """
    bk = resolve(backend, xi)
    v, w = _xi(bk, xi)
    W = _hat(w)
    z = zero(bk)
    return out_mat([W[0] + [v[0]], W[1] + [v[1]], W[2] + [v[2]], [z, z, z, z]], bk)


def vee(X: Any, backend: str | Backend | None = None) -> Any:
    """Inverse of :func:`hat`: ``(v, w)`` from ``[[hat(w), v], [0, 0]]``; returns (6,)."""
    bk = resolve(backend, X)
    M = as_mat(X, bk, 4, what="se(3) matrix")
    return out_vec([M[0][3], M[1][3], M[2][3], M[2][1], M[0][2], M[1][0]], bk)


def exp(xi: Any, backend: str | Backend | None = None) -> Any:
    """Exponential map se(3) -> SE(3).

    ``exp(hat(v, w)) = [[exp(w), A v], [0, 1]]`` with Rodrigues' ``exp(w)`` and
    ``A = I + (1 - cos t)/t^2 hat(w) + (t - sin t)/t^3 hat(w)^2``, ``t = |w|`` ([P] Appendix;
    [MLS] Ch. 2 Sec. 3; ``A`` is the SO(3) left Jacobian, [B] Sec. 7.1). Both share the
    coefficients and the small-angle branch of :func:`hbe_sym.lie.so3.exp`.

    Parameters
    ----------
    xi : (6,) vector
        Twist ``(v, w)``, linear first.

    Returns
    -------
    (4, 4) matrix
        Homogeneous transform.
    """
    bk = resolve(backend, xi)
    v, w = _xi(bk, xi)
    A, B, C = _coeffs(bk, w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    W, W2, I3 = _hat(w), _hat2(bk, w), eye(bk, 3)
    R = lincomb([(None, I3), (A, W), (B, W2)])
    V = lincomb([(None, I3), (B, W), (C, W2)])
    return out_mat(_homog(bk, R, matvec(V, v)), bk)


def log(g: Any, backend: str | Backend | None = None) -> Any:
    """Logarithm SE(3) -> se(3): the twist ``(v, w)`` with ``exp(v, w) = g``, ``|w| <= pi``.

    ``w = so3.log(R)`` (with its small-angle and near-pi branches) and
    ``v = A(w)^-1 p`` using the closed-form inverse left Jacobian ([MLS] Ch. 2 Sec. 3;
    [B] Sec. 7.1).

    Parameters
    ----------
    g : (4, 4) matrix

    Returns
    -------
    (6,) vector
    """
    bk = resolve(backend, g)
    R, p = _g(bk, g)
    w, small, near_pi = _log_parts(bk, R)
    # J_l(w)^-1 = I - hat(w)/2 + D hat(w)^2; D's small-angle branch follows the log's own
    # branch conditions (functions of R only), not |w|, so no condition depends on a branch.
    th2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    D = branch(bk, near_pi, lambda: _jinv_closed(bk, th2),
               lambda: branch(bk, small, lambda: _jinv_taylor(bk, th2),
                              lambda: _jinv_closed(bk, th2)))
    Jinv = lincomb([(None, eye(bk, 3)), (const(bk, -1, 2), _hat(w)), (D, _hat2(bk, w))])
    v = matvec(Jinv, p)
    return out_vec(v + w, bk)


def inverse(g: Any, backend: str | Backend | None = None) -> Any:
    """``g^-1 = [[R^T, -R^T p], [0, 1]]``; ``X_b_a = inverse(X_a_b)``."""
    bk = resolve(backend, g)
    R, p = _g(bk, g)
    Rt = transpose(R)
    return out_mat(_homog(bk, Rt, [-x for x in matvec(Rt, p)]), bk)


def compose(g1: Any, g2: Any, backend: str | Backend | None = None) -> Any:
    """Group product ``g1 @ g2 = (R1 R2, R1 p2 + p1)``; ``X_a_c = compose(X_a_b, X_b_c)``."""
    bk = resolve(backend, g1, g2)
    R1, p1 = _g(bk, g1)
    R2, p2 = _g(bk, g2)
    p = [x + y for x, y in zip(matvec(R1, p2), p1)]
    return out_mat(_homog(bk, matmul(R1, R2), p), bk)


def act(g: Any, x: Any, backend: str | Backend | None = None) -> Any:
    """Action on a point: ``g . x = R x + p`` ([P] Appendix); ``x_a = act(X_a_b, x_b)``."""
    bk = resolve(backend, g, x)
    R, p = _g(bk, g)
    return out_vec([a + b for a, b in zip(matvec(R, as_vec(x, bk, 3, "point")), p)], bk)


def from_rotation_translation(R: Any, p: Any, backend: str | Backend | None = None) -> Any:
    """Homogeneous matrix ``[[R, p], [0, 1]]`` of the pair ``(R, p)`` (the paper's ``(A, a)``)."""
    bk = resolve(backend, R, p)
    return out_mat(_homog(bk, as_mat(R, bk, 3, what="rotation"), as_vec(p, bk, 3, "p")), bk)


def rotation(g: Any, backend: str | Backend | None = None) -> Any:
    """The rotation block ``R`` (3 x 3) of ``g``."""
    bk = resolve(backend, g)
    return out_mat(_g(bk, g)[0], bk)


def translation(g: Any, backend: str | Backend | None = None) -> Any:
    """The translation ``p`` (3,) of ``g``."""
    bk = resolve(backend, g)
    return out_vec(_g(bk, g)[1], bk)


def Ad(g: Any, backend: str | Backend | None = None) -> Any:
    """Adjoint of ``g`` on twists: ``Ad(g) = [[R, hat(p) R], [0, R]]`` ([MLS] Ch. 2 Sec. 4).

    ``hat(Ad(g) xi) = g hat(xi) g^-1``; a twist ``xi_b`` in frame ``b`` becomes
    ``xi_a = Ad(X_a_b) @ xi_b`` (Pinocchio's ``SE3.action`` on motions).

    Parameters
    ----------
    g : (4, 4) matrix

    Returns
    -------
    (6, 6) matrix
    """
    bk = resolve(backend, g)
    R, p = _g(bk, g)
    return out_mat(_block(bk, R, matmul(_hat(p), R), None, R), bk)


def Ad_star(g: Any, backend: str | Backend | None = None) -> Any:
    """Action of ``g`` on wrenches ``(f, n)``: ``Ad(g)^-T = [[R, 0], [hat(p) R, R]]``.

    ``F_a = Ad_star(X_a_b) @ F_b`` with ``f_a = R f_b``, ``n_a = R n_b + p x (R f_b)``
    ([MLS] Ch. 2 Sec. 4, transformation of wrenches; Pinocchio's ``SE3.act`` on forces).
    Power is invariant: ``(Ad_star(g) F) . (Ad(g) xi) = F . xi``.
    """
    bk = resolve(backend, g)
    R, p = _g(bk, g)
    Z = [[zero(bk)] * 3 for _ in range(3)]
    return out_mat(_block(bk, R, Z, matmul(_hat(p), R), R), bk)


def ad(xi: Any, backend: str | Backend | None = None) -> Any:
    """Adjoint of the Lie algebra: ``ad((v, w)) = [[hat(w), hat(v)], [0, hat(w)]]``.

    ``ad(xi1) @ xi2 = [xi1, xi2]`` (:func:`bracket`), the derivative of ``Ad`` at the
    identity: ``Ad(exp(xi)) = expm(ad(xi))`` ([B] Sec. 7.1, "curly hat"; [MLS] Ch. 2).
    Pinocchio's motion cross product ``xi1.cross(xi2)``.

    Parameters
    ----------
    xi : (6,) vector

    Returns
    -------
    (6, 6) matrix
    """
    bk = resolve(backend, xi)
    v, w = _xi(bk, xi)
    W = _hat(w)
    return out_mat(_block(bk, W, _hat(v), None, W), bk)


def ad_star(xi: Any, backend: str | Backend | None = None) -> Any:
    """Co-adjoint ``ad*(xi) = -ad(xi)^T = [[hat(w), 0], [hat(v), hat(w)]]`` on wrenches ``(f, n)``.

    Pinocchio's force cross product ``xi.cross(F) = ad*(xi) F``.
    """
    bk = resolve(backend, xi)
    v, w = _xi(bk, xi)
    W = _hat(w)
    Z = [[zero(bk)] * 3 for _ in range(3)]
    return out_mat(_block(bk, W, Z, _hat(v), W), bk)


def bracket(xi1: Any, xi2: Any, backend: str | Backend | None = None) -> Any:
    """se(3) bracket in our (linear, angular) order: ``[xi1, xi2] = ad(xi1) @ xi2``.

    ``[(v1, w1), (v2, w2)] = (w1 x v2 - w2 x v1, w1 x w2)``, equal to the matrix commutator
    ``hat(xi1) hat(xi2) - hat(xi2) hat(xi1)``.
    """
    bk = resolve(backend, xi1, xi2)
    v1, w1 = _xi(bk, xi1)
    v2, w2 = _xi(bk, xi2)
    lin = [a - b for a, b in zip(cross(w1, v2), cross(w2, v1))]
    return out_vec(lin + cross(w1, w2), bk)


def bracket_paper(a: Any, b: Any, backend: str | Backend | None = None) -> Any:
    """The paper's bracket, eq. (lbse3), in its (angular, linear) order ([P] Appendix).

    ``[(xi, u), (eta, v)] = (xi x eta, xi x v - eta x u)`` for 6-vectors ``a = (xi, u)``,
    ``b = (eta, v)`` with the angular part first. With ``swap(v, w) = (w, v)``:
    ``bracket_paper(swap(x), swap(y)) = swap(bracket(x, y))``.
    """
    bk = resolve(backend, a, b)
    A = as_vec(a, bk, 6, "paper twist")
    Bv = as_vec(b, bk, 6, "paper twist")
    xi, u, eta, v = A[:3], A[3:], Bv[:3], Bv[3:]
    lin = [x - y for x, y in zip(cross(xi, v), cross(eta, u))]
    return out_vec(cross(xi, eta) + lin, bk)
