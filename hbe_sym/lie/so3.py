"""The rotation group SO(3): hat/vee, exponential (Rodrigues), logarithm, Jacobians, Euler angles.

All functions take and return *native* values of one backend (see :mod:`hbe_sym.backend`):

* numpy -- ``numpy.ndarray``; vectors are 1-D, shape ``(3,)``, matrices ``(3, 3)``;
* sympy -- ``sympy.Matrix``; vectors are columns ``3 x 1``;
* CasADi -- ``casadi.SX``; vectors are columns ``3 x 1``.

Plain Python sequences are accepted as inputs too. The backend is detected from the arguments
(:func:`hbe_sym.backend.backend_of`) unless ``backend=`` is given.

Frames: a rotation ``R_a_b`` maps coordinates of a vector in frame ``b`` to frame ``a``,
``x_a = R_a_b @ x_b``. Rotation vectors ``w`` (axis * angle, radians) are in the frame in
which ``exp(w)`` is applied on the left (``x_a = exp(w_a) @ x_a0``).

Singular branches are explicit (see :func:`hbe_sym.lie._util.branch`): small angles use
Taylor series below :data:`SMALL_ANGLE`; the logarithm switches to the symmetric-part axis
recovery for angles above ``pi - NEAR_PI``; :func:`euler_xyz_from_matrix` has a gimbal-lock
branch. With numpy the branch is chosen by value; with sympy/CasADi both sides are kept.

References
----------
.. [P] V. G. Ivancevic, "Human-Robot Biodynamics" (the HBE paper, ``seeds/000_*.txt``):
   Section "SO(3)" (joint rotations ``R_phi, R_psi, R_theta``, product ``A``, the first
   Rodrigues relation) and the Appendix "The SE(3)-Group of General Rigid Motions"
   (Rodrigues' formula, the matrix ``A`` of the SE(3) exponential).
.. [MLS] R. M. Murray, Z. Li, S. S. Sastry, *A Mathematical Introduction to Robotic
   Manipulation*, CRC Press 1994, Ch. 2, Sec. 2 (rotational motion: exponential coordinates,
   Rodrigues' formula, the logarithm of a rotation).
.. [B] T. D. Barfoot, *State Estimation for Robotics*, Cambridge University Press 2017,
   Ch. 7, Sec. 7.1 (matrix Lie groups: exponential and logarithm of SO(3) including the
   angle-pi case, left Jacobian ``J`` and its inverse).

Examples
--------
>>> import numpy as np
>>> from hbe_sym.lie import so3
>>> R = so3.exp(np.array([0.0, 0.0, np.pi / 2]))      # a quarter turn about z
>>> np.allclose(R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
True
>>> np.allclose(so3.log(R), [0.0, 0.0, np.pi / 2])
True
"""

from __future__ import annotations

import math
from typing import Any

from ..backend import Backend
from ._util import (
    as_mat,
    as_vec,
    branch,
    const,
    dot,
    eye,
    guard,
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

__all__ = [
    "SMALL_ANGLE",
    "NEAR_PI",
    "GIMBAL_EPS",
    "hat",
    "vee",
    "exp",
    "log",
    "inverse",
    "compose",
    "act",
    "left_jacobian",
    "left_jacobian_inv",
    "right_jacobian",
    "right_jacobian_inv",
    "rot_x",
    "rot_y",
    "rot_z",
    "euler_xyz",
    "euler_xyz_from_matrix",
]

#: Below this rotation angle [rad] the coefficients of exp, log and the Jacobians use Taylor
#: series (truncation error < 1e-19 at the threshold, so the branch switch is seamless).
SMALL_ANGLE = 1e-3
#: The logarithm recovers the axis from the symmetric part of R when the angle exceeds
#: ``pi - NEAR_PI`` [rad]; there ``sin(theta)`` is too small for the standard formula.
NEAR_PI = 0.1
#: :func:`euler_xyz_from_matrix` treats ``cos(psi) < GIMBAL_EPS`` as gimbal lock.
GIMBAL_EPS = 1e-10

# -- lists-of-scalars core (shared with se3) ----------------------------------------------
def _hat(w: list) -> list:
    """Skew matrix rows of a 3-list: ``hat(w) @ x == w x x`` ([P] Appendix, matrix omega)."""
    z = w[0] * 0  # a zero of the right scalar type
    return [[z, -w[2], w[1]], [w[2], z, -w[0]], [-w[1], w[0], z]]


def _hat2(bk: Backend, w: list) -> list:
    """``hat(w) @ hat(w) = w w^T - |w|^2 I`` as rows."""
    n2 = dot(w, w)
    return [[w[i] * w[j] - (n2 if i == j else zero(bk)) for j in range(3)] for i in range(3)]


def _coeffs(bk: Backend, th2: Any) -> tuple[Any, Any, Any]:
    """``(A, B, C) = (sin t / t, (1 - cos t) / t^2, (t - sin t) / t^3)`` for ``t^2 = th2``.

    ``A, B`` are the Rodrigues coefficients ([P] Appendix, Rodriguez' formula); ``B, C`` are
    those of the matrix ``A`` of the SE(3) exponential ([P] Appendix), which is the SO(3) left
    Jacobian ([B] Sec. 7.1). ``B`` is evaluated as ``(1/2) (sin(t/2) / (t/2))^2``, the paper's
    first form of Rodrigues' relation ([P] Section SO(3)), which has no cancellation.
    Below :data:`SMALL_ANGLE` the Taylor series in ``t^2`` are used (no square root, so AD at
    ``t = 0`` is finite).
    """
    small = th2 < SMALL_ANGLE**2

    def taylor():
        t4 = th2 * th2
        A = one(bk) - th2 * const(bk, 1, 6) + t4 * const(bk, 1, 120)
        B = const(bk, 1, 2) - th2 * const(bk, 1, 24) + t4 * const(bk, 1, 720)
        C = const(bk, 1, 6) - th2 * const(bk, 1, 120) + t4 * const(bk, 1, 5040)
        return [A, B, C]

    def closed():
        t2 = guard(bk, th2 >= SMALL_ANGLE**2, th2, 1.0)
        t = bk.sqrt(t2)
        s = bk.sin(t)
        sh = bk.sin(t / 2)
        return [s / t, 2 * sh * sh / t2, (t - s) / (t * t2)]

    A, B, C = branch(bk, small, taylor, closed)
    return A, B, C


def _jinv_taylor(bk: Backend, th2: Any) -> Any:
    return const(bk, 1, 12) + th2 * const(bk, 1, 720) + th2 * th2 * const(bk, 1, 30240)


def _jinv_closed(bk: Backend, th2: Any) -> Any:
    t2 = guard(bk, th2 >= SMALL_ANGLE**2, th2, 1.0)
    h = bk.sqrt(t2) / 2
    return (one(bk) - h * bk.cos(h) / bk.sin(h)) / t2


def _jinv_coeff(bk: Backend, th2: Any) -> Any:
    """``D = (1 - (t/2) cot(t/2)) / t^2``, so that ``J_l^{-1} = I - hat/2 + D hat^2`` ([B] 7.1).

    Series ``1/12 + t^2/720 + t^4/30240`` below :data:`SMALL_ANGLE`. Singular at ``t = 2 pi``
    only (the logarithm returns ``t <= pi``).
    """
    return branch(bk, th2 < SMALL_ANGLE**2, lambda: _jinv_taylor(bk, th2),
                  lambda: _jinv_closed(bk, th2))


def _exp(bk: Backend, w: list) -> list:
    A, B, _ = _coeffs(bk, dot(w, w))
    return lincomb([(None, eye(bk, 3)), (A, _hat(w)), (B, _hat2(bk, w))])


def _left_jacobian(bk: Backend, w: list) -> list:
    _, B, C = _coeffs(bk, dot(w, w))
    return lincomb([(None, eye(bk, 3)), (B, _hat(w)), (C, _hat2(bk, w))])


def _left_jacobian_inv(bk: Backend, w: list) -> list:
    D = _jinv_coeff(bk, dot(w, w))
    return lincomb([(None, eye(bk, 3)), (const(bk, -1, 2), _hat(w)), (D, _hat2(bk, w))])


def _log(bk: Backend, R: list) -> list:
    return _log_parts(bk, R)[0]


def _log_parts(bk: Backend, R: list) -> tuple[list, Any, Any]:
    """``(w, small, near_pi)``: rotation vector, and the two branch conditions.

    The conditions depend only on entries of ``R`` (never on branch results), so callers can
    reuse them; sympy folds a condition on a ``Piecewise`` into its pieces, which would put
    dead-branch NaNs into comparisons.

    Rotation vector of rows ``R``; three explicit branches ([MLS] Ch. 2 Sec. 2, [B] 7.1).

    With ``c = (tr R - 1) / 2 = cos t`` and ``a = vee(R - R^T) = 2 sin t * u``:

    * regular: ``t = atan2(|a|/2, c)`` and ``w = t / (2 sin t) * a``;
    * small angle (``|a|/2 < SMALL_ANGLE``, ``c > 0``): ``t / sin t`` as a series in
      ``s^2 = sin^2 t``: ``w = (1/2 + s^2/12 + 3 s^4/80) a`` (series of ``asin(s)/s``);
    * near pi (``t > pi - NEAR_PI``): ``sin t -> 0`` makes the regular formula
      ill-conditioned. The symmetric part ``(R + R^T)/2 = c I + (1 - c) u u^T`` gives
      ``u u^T = M / (1 - c)`` with ``M = (R + R^T)/2 - c I``, which at ``t = pi`` is
      ``(R + I)/2``; the axis is the column ``k`` of the largest diagonal entry,
      ``u = M[:, k] / sqrt((1 - c) M[k, k])`` (well conditioned: ``u_k^2 >= 1/3``), with the
      sign fixed by ``u . a >= 0``; ``w = t u``. At exactly ``t = pi`` both signs are valid
      logarithms.
    """
    a = [R[2][1] - R[1][2], R[0][2] - R[2][0], R[1][0] - R[0][1]]
    c = (R[0][0] + R[1][1] + R[2][2] - 1) / 2
    s2 = dot(a, a) / 4
    near_pi = c < -math.cos(NEAR_PI)

    def small():
        k = const(bk, 1, 2) + s2 * const(bk, 1, 12) + s2 * s2 * const(bk, 3, 80)
        return [k * x for x in a]

    def regular():
        s = bk.sqrt(guard(bk, s2 >= SMALL_ANGLE**2, s2, 1.0))
        t = bk.atan2(s, c)
        k = t / (2 * s)
        return [k * x for x in a]

    def nearpi():
        # N = (R + R^T)/2 - c I = (1 - c) u u^T  (1 - c ~ 2 here; at t = pi, N/2 = (R + I)/2)
        N = [[(R[i][j] + R[j][i]) / 2 - (c if i == j else 0) for j in range(3)] for i in range(3)]

        def axis(k):
            # u = N[:, k] / sqrt((1 - c) N[k, k]), sign fixed by u . a >= 0. Used only when
            # N[k, k] is the largest diagonal entry, so (1 - c) N[k, k] >= (1 - c)^2 / 3 > 1.3;
            # CasADi's dead columns get a safe divisor. Conditions use N and a only (finite
            # everywhere), so sympy never compares a dead-branch NaN.
            nk = [N[i][k] for i in range(3)]
            d2 = (1 - c) * N[k][k]
            d = bk.sqrt(guard(bk, d2 > 0.5, d2, 1.0))
            return branch(bk, dot(nk, a) < 0,
                          lambda: [-x / d for x in nk], lambda: [x / d for x in nk])

        # column of the largest diagonal entry (nested comparisons, no logical 'and' needed)
        u = branch(bk, N[0][0] >= N[1][1],
                   lambda: branch(bk, N[0][0] >= N[2][2], lambda: axis(0), lambda: axis(2)),
                   lambda: branch(bk, N[1][1] >= N[2][2], lambda: axis(1), lambda: axis(2)))
        t = bk.atan2(bk.sqrt(guard(bk, near_pi, s2, 1.0)), c)
        return [t * x for x in u]

    small_cond = s2 < SMALL_ANGLE**2  # the small branch is taken iff also not near_pi
    w = branch(bk, near_pi, nearpi, lambda: branch(bk, small_cond, small, regular))
    return w, small_cond, near_pi


# -- public API --------------------------------------------------------------------------
def hat(w: Any, backend: str | Backend | None = None) -> Any:
    """Skew-symmetric matrix of a 3-vector: ``hat(w) @ x = w x x``.

    Parameters
    ----------
    w : (3,) vector
        Angular velocity or rotation vector, any frame.
    backend : str or Backend, optional
        Force a backend; detected from ``w`` by default.

    Returns
    -------
    (3, 3) matrix
        ``[[0, -w_z, w_y], [w_z, 0, -w_x], [-w_y, w_x, 0]]`` ([P] Appendix, the attitude
        matrix omega; [MLS] Ch. 2 Sec. 2).

    Examples
    --------
    >>> import sympy as sp
    >>> from hbe_sym.lie import so3
    >>> so3.hat(sp.Matrix(sp.symbols("x y z", real=True)))
    Matrix([
    [ 0, -z,  y],
    [ z,  0, -x],
    [-y,  x,  0]])
    """
    bk = resolve(backend, w)
    return out_mat(_hat(as_vec(w, bk, 3, "hat")), bk)


def vee(W: Any, backend: str | Backend | None = None) -> Any:
    """Inverse of :func:`hat`: the 3-vector ``(W[2,1], W[0,2], W[1,0])`` of a skew matrix.

    Parameters
    ----------
    W : (3, 3) matrix
        Skew-symmetric (the symmetric part is ignored, not checked).

    Returns
    -------
    (3,) vector
    """
    bk = resolve(backend, W)
    M = as_mat(W, bk, 3, what="vee")
    return out_vec([M[2][1], M[0][2], M[1][0]], bk)


def exp(w: Any, backend: str | Backend | None = None) -> Any:
    """Exponential map so(3) -> SO(3), Rodrigues' formula.

    ``exp(w) = I + sin|w|/|w| hat(w) + (1 - cos|w|)/|w|^2 hat(w)^2`` ([P] Appendix, Rodriguez'
    formula; [MLS] Ch. 2 Sec. 2). The second coefficient is evaluated in the equivalent,
    cancellation-free form ``(1/2) (sin(|w|/2) / (|w|/2))^2`` of [P] Section SO(3). Taylor
    series below :data:`SMALL_ANGLE`.

    Parameters
    ----------
    w : (3,) vector
        Rotation vector (unit axis times angle [rad]).

    Returns
    -------
    (3, 3) matrix
        Rotation matrix, orthonormal with determinant 1.
    """
    bk = resolve(backend, w)
    return out_mat(_exp(bk, as_vec(w, bk, 3, "exp")), bk)


def log(R: Any, backend: str | Backend | None = None) -> Any:
    """Logarithm SO(3) -> so(3): the rotation vector of angle in ``[0, pi]``.

    Three explicit branches (small angle, regular, near pi); see :func:`_log_parts` for the
    formulas ([MLS] Ch. 2 Sec. 2 for the regular case, [B] Sec. 7.1 for the angle-pi case).
    The angle is computed as ``atan2(sin, cos)`` rather than ``acos``, which keeps it accurate
    at both ends of the range.

    Parameters
    ----------
    R : (3, 3) matrix
        Rotation matrix.

    Returns
    -------
    (3,) vector
        ``w`` with ``exp(w) = R`` and ``|w| <= pi``. At exactly ``|w| = pi`` either of the two
        valid logarithms ``+-w`` may be returned.
    """
    bk = resolve(backend, R)
    return out_vec(_log(bk, as_mat(R, bk, 3, what="log")), bk)


def inverse(R: Any, backend: str | Backend | None = None) -> Any:
    """Inverse rotation ``R^T`` (``R_b_a = inverse(R_a_b)``)."""
    bk = resolve(backend, R)
    return out_mat(transpose(as_mat(R, bk, 3, what="inverse")), bk)


def compose(R1: Any, R2: Any, backend: str | Backend | None = None) -> Any:
    """Group product ``R1 @ R2`` (``R_a_c = compose(R_a_b, R_b_c)``)."""
    bk = resolve(backend, R1, R2)
    return out_mat(matmul(as_mat(R1, bk, 3), as_mat(R2, bk, 3)), bk)


def act(R: Any, x: Any, backend: str | Backend | None = None) -> Any:
    """Action on a point or vector: ``R @ x``; ``x_a = act(R_a_b, x_b)``."""
    bk = resolve(backend, R, x)
    return out_vec(matvec(as_mat(R, bk, 3), as_vec(x, bk, 3)), bk)


def left_jacobian(w: Any, backend: str | Backend | None = None) -> Any:
    """Left Jacobian of SO(3): ``J_l(w) = I + (1-cos t)/t^2 hat(w) + (t - sin t)/t^3 hat(w)^2``.

    ``t = |w|``. This is the matrix ``A`` of the SE(3) exponential in [P] Appendix
    (``exp`` of a twist has translation ``A v``) and the left Jacobian ``J`` of [B] Sec. 7.1:
    ``exp(w + dw) ~= exp(J_l(w) dw) exp(w)`` to first order, i.e.
    ``d/de exp(w + e dw) exp(w)^T |_{e=0} = hat(J_l(w) dw)``.

    Parameters
    ----------
    w : (3,) vector

    Returns
    -------
    (3, 3) matrix
    """
    bk = resolve(backend, w)
    return out_mat(_left_jacobian(bk, as_vec(w, bk, 3)), bk)


def left_jacobian_inv(w: Any, backend: str | Backend | None = None) -> Any:
    """Inverse left Jacobian: ``I - hat(w)/2 + (1 - (t/2) cot(t/2))/t^2 hat(w)^2`` ([B] 7.1).

    Valid for ``t = |w| < 2 pi`` (in particular at ``t = pi``).
    """
    bk = resolve(backend, w)
    return out_mat(_left_jacobian_inv(bk, as_vec(w, bk, 3)), bk)


def right_jacobian(w: Any, backend: str | Backend | None = None) -> Any:
    """Right Jacobian ``J_r(w) = J_l(-w) = J_l(w)^T`` ([B] Sec. 7.1)."""
    bk = resolve(backend, w)
    return out_mat(transpose(_left_jacobian(bk, as_vec(w, bk, 3))), bk)


def right_jacobian_inv(w: Any, backend: str | Backend | None = None) -> Any:
    """Inverse right Jacobian ``J_r(w)^-1 = J_l(w)^-T`` ([B] Sec. 7.1)."""
    bk = resolve(backend, w)
    return out_mat(transpose(_left_jacobian_inv(bk, as_vec(w, bk, 3))), bk)


# -- Euler angles (the paper's x-y-z order) ----------------------------------------------
def _rot(bk: Backend, axis: int, angle: Any) -> list:
    c, s = bk.cos(angle), bk.sin(angle)
    o, z = one(bk), zero(bk)
    if axis == 0:
        return [[o, z, z], [z, c, -s], [z, s, c]]
    if axis == 1:
        return [[c, z, s], [z, o, z], [-s, z, c]]
    return [[c, -s, z], [s, c, z], [z, z, o]]


def rot_x(phi: Any, backend: str | Backend | None = None) -> Any:
    """Rotation about x by ``phi`` [rad]: the paper's ``R_phi`` ([P] Section SO(3)).

    Examples
    --------
    >>> import sympy as sp
    >>> from hbe_sym.lie import so3
    >>> so3.rot_x(sp.Symbol("phi", real=True))
    Matrix([
    [1,        0,         0],
    [0, cos(phi), -sin(phi)],
    [0, sin(phi),  cos(phi)]])
    """
    bk = resolve(backend, phi)
    return out_mat(_rot(bk, 0, phi), bk)


def rot_y(psi: Any, backend: str | Backend | None = None) -> Any:
    """Rotation about y by ``psi`` [rad]: the paper's ``R_psi`` ([P] Section SO(3))."""
    bk = resolve(backend, psi)
    return out_mat(_rot(bk, 1, psi), bk)


def rot_z(theta: Any, backend: str | Backend | None = None) -> Any:
    """Rotation about z by ``theta`` [rad]: the paper's ``R_theta`` ([P] Section SO(3))."""
    bk = resolve(backend, theta)
    return out_mat(_rot(bk, 2, theta), bk)


def _euler_xyz(bk: Backend, phi: Any, psi: Any, theta: Any) -> list:
    # A = R_x(phi) R_y(psi) R_z(theta) ([P] Section SO(3), "A = R_phi . R_psi . R_theta").
    # NOTE: the expanded product matrix printed in the paper has typos (e.g. its (0,1) entry
    # "cos psi cos phi + ..." and its last row do not follow from the printed factors; it
    # resembles a z-x-z Euler matrix). We therefore derive A from the factors, not the print:
    #   A = [[ cpsi cth,                 -cpsi sth,                  spsi     ],
    #        [ sphi spsi cth + cphi sth, -sphi spsi sth + cphi cth, -sphi cpsi],
    #        [-cphi spsi cth + sphi sth,  cphi spsi sth + sphi cth,  cphi cpsi]]
    cf, sf = bk.cos(phi), bk.sin(phi)
    cp, sp_ = bk.cos(psi), bk.sin(psi)
    ct, st = bk.cos(theta), bk.sin(theta)
    return [
        [cp * ct, -cp * st, sp_],
        [sf * sp_ * ct + cf * st, -sf * sp_ * st + cf * ct, -sf * cp],
        [-cf * sp_ * ct + sf * st, cf * sp_ * st + sf * ct, cf * cp],
    ]


def euler_xyz(phi: Any, psi: Any, theta: Any, backend: str | Backend | None = None) -> Any:
    """Joint rotation ``A = R_x(phi) @ R_y(psi) @ R_z(theta)`` (the paper's order, [P] Sec. SO(3)).

    Intrinsic x-y'-z'' rotations: a vector of the child frame maps to the parent's joint frame
    as ``x_parent = A @ x_child``. The closed form is derived from the three factors (the
    expanded matrix printed in the paper has typos).

    Parameters
    ----------
    phi, psi, theta : scalar
        Angles about x, y, z [rad].

    Returns
    -------
    (3, 3) matrix
    """
    bk = resolve(backend, phi, psi, theta)
    return out_mat(_euler_xyz(bk, phi, psi, theta), bk)


def euler_xyz_from_matrix(R: Any, backend: str | Backend | None = None) -> Any:
    """Inverse of :func:`euler_xyz`: angles ``(phi, psi, theta)`` with ``euler_xyz(...) = R``.

    From the closed form in :func:`_euler_xyz`: ``R[0,2] = sin psi``,
    ``psi = atan2(R[0,2], sqrt(R[0,0]^2 + R[0,1]^2))`` in ``[-pi/2, pi/2]``;
    ``phi = atan2(-R[1,2], R[2,2])`` and ``theta = atan2(-R[0,1], R[0,0])`` in ``(-pi, pi]``.

    Gimbal lock (``cos psi < GIMBAL_EPS``, ``psi = +-pi/2``): only ``phi +- theta`` is
    determined. This branch returns ``theta = 0`` and ``phi = atan2(sin(psi) R[1,0], R[1,1])``
    (at ``psi = +pi/2``: ``R[1,0] = sin(phi + theta)``, ``R[1,1] = cos(phi + theta)``; at
    ``-pi/2`` the same entries hold ``sin/cos(theta - phi)``).

    Parameters
    ----------
    R : (3, 3) matrix
        Rotation matrix.

    Returns
    -------
    (3,) vector
        ``(phi, psi, theta)`` [rad].
    """
    bk = resolve(backend, R)
    M = as_mat(R, bk, 3, what="euler_xyz_from_matrix")
    cpsi = bk.sqrt(M[0][0] * M[0][0] + M[0][1] * M[0][1])
    psi = bk.atan2(M[0][2], cpsi)
    locked = cpsi < GIMBAL_EPS

    def regular():
        live = cpsi >= GIMBAL_EPS
        # CasADi: atan2(0, 0) has a NaN derivative; feed the dead branch (0, 1) instead.
        phi = bk.atan2(guard(bk, live, -M[1][2], 0.0), guard(bk, live, M[2][2], 1.0))
        th = bk.atan2(guard(bk, live, -M[0][1], 0.0), guard(bk, live, M[0][0], 1.0))
        return [phi, th]

    def gimbal():
        # CasADi: in the dead branch R[1,0] = R[1,1] = 0 is possible; feed (0, 1) instead.
        y = guard(bk, locked, M[0][2] * M[1][0], 0.0)
        return [bk.atan2(y, guard(bk, locked, M[1][1], 1.0)), zero(bk)]

    phi, th = branch(bk, locked, gimbal, regular)
    return out_vec([phi, psi, th], bk)
