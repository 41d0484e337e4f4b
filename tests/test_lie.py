"""Tier 1 (docs/design.md, "Tests, in tiers"): group axioms and identities of ``hbe_sym.lie``.

Samples: random angles, near identity (1e-9 ... 1e-4, and 0), near pi (pi - 1e-6 ... pi - 1e-3,
and exactly pi), and both sides of every branch threshold. Every core function is evaluated
on the three backends; sympy (substitution + evalf) and CasADi (``ca.Function`` over SX)
must match numpy to 1e-12. Derivatives are checked by central finite differences, guarded by
"non-zero".
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import scipy.linalg as sl

from hbe_sym.lie import SE3, SO3, se3, so3

ca = pytest.importorskip("casadi")
sp = pytest.importorskip("sympy")

PI = math.pi
SMALL = [0.0, 1e-9, 1e-7, 1e-6, 1e-5, 1e-4]
NEAR_PI = [PI - 1e-3, PI - 1e-4, PI - 1e-5, PI - 1e-6, PI]
BOUNDARIES = [
    so3.SMALL_ANGLE * (1 - 1e-9), so3.SMALL_ANGLE * (1 + 1e-9),
    PI - so3.NEAR_PI - 1e-9, PI - so3.NEAR_PI + 1e-9,
]
RANDOM = list(np.random.default_rng(1).uniform(0.0, PI, 6))
ANGLES = SMALL + RANDOM + BOUNDARIES + NEAR_PI
TOL = 1e-12


@pytest.fixture(autouse=True)
def _no_fp_errors():
    """No branch may divide by zero or produce NaN in numpy (at exactly zero angle too)."""
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        yield


def _unit(rng):
    u = rng.normal(size=3)
    return u / np.linalg.norm(u)


def rotvec(theta, seed=0):
    """A rotation vector of angle ``theta`` about a random axis."""
    return theta * _unit(np.random.default_rng(seed))


def twist(theta, seed=0):
    rng = np.random.default_rng(seed + 1000)
    return np.concatenate([rng.normal(size=3), rotvec(theta, seed)])


def rand_se3(seed):
    rng = np.random.default_rng(seed)
    return se3.from_rotation_translation(so3.exp(rng.uniform(0, PI) * _unit(rng)),
                                         rng.normal(size=3))


def same_log(w, w_ref):
    """Equal, or (at angle exactly pi) the other valid logarithm ``-w_ref``."""
    if abs(np.linalg.norm(w_ref) - PI) < 1e-15:
        return min(np.abs(w - w_ref).max(), np.abs(w + w_ref).max())
    return np.abs(w - w_ref).max()


# ---------------------------------------------------------------------------------------
# SO(3)
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("theta", ANGLES)
def test_so3_exp_is_rotation_and_matches_expm(theta):
    w = rotvec(theta)
    R = so3.exp(w)
    assert R.shape == (3, 3)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15 * 10)
    assert abs(np.linalg.det(R) - 1) < 1e-14
    np.testing.assert_allclose(R, sl.expm(so3.hat(w)), atol=2e-15)


@pytest.mark.parametrize("theta", ANGLES)
def test_so3_log_exp_roundtrip(theta):
    w = rotvec(theta)
    assert same_log(so3.log(so3.exp(w)), w) < 2e-15
    # exp o log on a rotation built independently (scipy's expm)
    R = sl.expm(so3.hat(w))
    np.testing.assert_allclose(so3.exp(so3.log(R)), R, atol=2e-15)


def test_so3_log_near_pi_axis_from_symmetric_part():
    # at exactly pi the antisymmetric part vanishes; R = 2 u u^T - I
    for seed in range(5):
        u = _unit(np.random.default_rng(seed))
        R = 2 * np.outer(u, u) - np.eye(3)
        w = so3.log(R)
        assert abs(np.linalg.norm(w) - PI) < 1e-15
        np.testing.assert_allclose(so3.exp(w), R, atol=1e-15 * 4)
    # pi - 1e-6: the sign of the axis must be recovered, not only the line
    w = rotvec(PI - 1e-6, seed=3)
    np.testing.assert_allclose(so3.log(so3.exp(w)), w, atol=1e-15 * 4)
    # the axes: pi about x, y, z exactly (diagonal R; ties in the axis choice)
    for k in range(3):
        e = np.zeros(3)
        e[k] = PI
        assert same_log(so3.log(so3.exp(e)), e) < 1e-15


def test_so3_log_branches_are_continuous():
    u = _unit(np.random.default_rng(7))
    for t0 in (so3.SMALL_ANGLE, PI - so3.NEAR_PI):
        # the angle where the log switches is defined through sin/cos; straddle it
        lo = so3.log(so3.exp((t0 - 1e-9) * u))
        hi = so3.log(so3.exp((t0 + 1e-9) * u))
        np.testing.assert_allclose(hi - lo, 2e-9 * u, atol=1e-15 * 4)


def test_so3_hat_vee():
    w = np.array([0.3, -1.2, 2.0])
    x = np.array([-0.7, 0.1, 0.4])
    W = so3.hat(w)
    np.testing.assert_array_equal(W, -W.T)
    np.testing.assert_allclose(W @ x, np.cross(w, x), atol=1e-16)
    np.testing.assert_array_equal(so3.vee(W), w)
    # the paper's identities: hat(u x v) = [hat u, hat v], u . v = -tr(hat u hat v)/2
    Wx = so3.hat(x)
    np.testing.assert_allclose(so3.hat(np.cross(w, x)), W @ Wx - Wx @ W, atol=1e-15)
    assert abs(w @ x + 0.5 * np.trace(W @ Wx)) < 1e-15


def test_so3_group_ops():
    R1, R2 = so3.exp(rotvec(1.0, 1)), so3.exp(rotvec(2.5, 2))
    np.testing.assert_allclose(so3.compose(R1, R2), R1 @ R2, atol=1e-16)
    np.testing.assert_allclose(so3.compose(R1, so3.inverse(R1)), np.eye(3), atol=1e-15)
    x = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(so3.act(R1, x), R1 @ x, atol=1e-15)
    # exp(-w) = exp(w)^-1, exp((s + t) w) = exp(s w) exp(t w)
    w = rotvec(0.8, 4)
    np.testing.assert_allclose(so3.exp(-w), so3.exp(w).T, atol=1e-15)
    np.testing.assert_allclose(so3.exp(0.7 * w), so3.exp(0.3 * w) @ so3.exp(0.4 * w), atol=1e-15)


@pytest.mark.parametrize("theta", SMALL + RANDOM + NEAR_PI)
def test_left_jacobian_against_finite_differences(theta):
    w, dw = rotvec(theta, 5), _unit(np.random.default_rng(9))
    h = 1e-6
    # exp(w + e dw) exp(w)^T = I + e hat(J_l(w) dw) + O(e^2)   (Barfoot 2017, Sec. 7.1)
    D = (so3.exp(w + h * dw) - so3.exp(w - h * dw)) / (2 * h) @ so3.exp(w).T
    Jdw = so3.left_jacobian(w) @ dw
    assert np.linalg.norm(Jdw) > 0.1  # non-zero, so the comparison means something
    np.testing.assert_allclose(so3.vee(D), Jdw, atol=1e-9)
    np.testing.assert_allclose(D, -D.T, atol=1e-9)
    # right Jacobian: exp(w)^T d exp = hat(J_r dw)
    Dr = so3.exp(w).T @ (so3.exp(w + h * dw) - so3.exp(w - h * dw)) / (2 * h)
    np.testing.assert_allclose(so3.vee(Dr), so3.right_jacobian(w) @ dw, atol=1e-9)
    # inverses
    np.testing.assert_allclose(so3.left_jacobian_inv(w) @ so3.left_jacobian(w), np.eye(3),
                               atol=1e-14)
    np.testing.assert_allclose(so3.right_jacobian_inv(w) @ so3.right_jacobian(w), np.eye(3),
                               atol=1e-14)


@pytest.mark.parametrize("theta", [0.0, 1e-7, 0.9, PI - 1e-4])
def test_left_jacobian_closed_form_and_series(theta):
    # J_l = sum_k hat^k / (k+1)!  (series definition, Barfoot 2017, Sec. 7.1)
    w = rotvec(theta, 6)
    W = so3.hat(w)
    J = np.zeros((3, 3))
    term = np.eye(3)
    for k in range(40):
        J += term / math.factorial(k + 1)
        term = term @ W
    np.testing.assert_allclose(so3.left_jacobian(w), J, atol=1e-14)


# -- Euler angles --------------------------------------------------------------------------
def test_euler_xyz_is_product_of_factors():
    rng = np.random.default_rng(11)
    for _ in range(10):
        phi, psi, th = rng.uniform(-PI, PI, 3)
        A = so3.euler_xyz(phi, psi, th)
        np.testing.assert_allclose(A, so3.rot_x(phi) @ so3.rot_y(psi) @ so3.rot_z(th), atol=1e-15)
        # the factors are exponentials of the paper's generators v_phi, v_psi, v_theta
        np.testing.assert_allclose(so3.rot_y(psi), so3.exp([0.0, psi, 0.0]), atol=1e-15)
    # symbolic identity
    f, p, t = sp.symbols("phi psi theta", real=True)
    diff = so3.euler_xyz(f, p, t) - so3.rot_x(f) * so3.rot_y(p) * so3.rot_z(t)
    assert sp.simplify(diff) == sp.zeros(3, 3)


def test_paper_printed_product_has_typos():
    """The expanded A printed in the paper is not R_x R_y R_z (documented in so3.py)."""
    phi, psi, th = 0.3, -0.5, 1.1
    c, s = math.cos, math.sin
    printed_01 = c(psi) * c(phi) + c(th) * c(phi) * s(psi)
    assert abs(so3.euler_xyz(phi, psi, th)[0, 1] - printed_01) > 0.1


def test_euler_xyz_from_matrix_roundtrip_and_gimbal_lock():
    rng = np.random.default_rng(12)
    for _ in range(20):
        ang = np.array([rng.uniform(-PI, PI), rng.uniform(-PI / 2, PI / 2), rng.uniform(-PI, PI)])
        out = so3.euler_xyz_from_matrix(so3.euler_xyz(*ang))
        np.testing.assert_allclose(out, ang, atol=1e-13)
    for psi in (PI / 2, -PI / 2):
        R = so3.euler_xyz(0.4, psi, -0.9)
        phi, psi2, th = so3.euler_xyz_from_matrix(R)
        assert th == 0.0 and abs(psi2 - psi) < 1e-7
        np.testing.assert_allclose(so3.euler_xyz(phi, psi2, th), R, atol=1e-14)
        expect = 0.4 - 0.9 if psi > 0 else 0.4 + 0.9  # only phi +- theta is determined
        assert abs(phi - expect) < 1e-14


# ---------------------------------------------------------------------------------------
# SE(3)
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("theta", ANGLES)
def test_se3_exp_against_expm_and_log_roundtrip(theta):
    xi = twist(theta)
    g = se3.exp(xi)
    X = se3.hat(xi)
    np.testing.assert_allclose(g, sl.expm(X), atol=1e-14)
    np.testing.assert_array_equal(g[3], [0, 0, 0, 1])
    np.testing.assert_allclose(se3.vee(X), xi, atol=0)
    # log o exp = id (principal branch; at exactly pi: any valid log, check exp o log)
    xl = se3.log(g)
    if abs(theta - PI) < 1e-15:
        np.testing.assert_allclose(se3.exp(xl), g, atol=1e-14)
    else:
        np.testing.assert_allclose(xl, xi, atol=1e-13)
    np.testing.assert_allclose(se3.exp(se3.log(sl.expm(X))), sl.expm(X), atol=1e-14)


def test_se3_group_ops_and_action():
    g1, g2, g3 = rand_se3(1), rand_se3(2), rand_se3(3)
    np.testing.assert_allclose(se3.compose(g1, g2), g1 @ g2, atol=1e-15)
    np.testing.assert_allclose(se3.compose(se3.compose(g1, g2), g3),
                               se3.compose(g1, se3.compose(g2, g3)), atol=1e-14)
    np.testing.assert_allclose(se3.compose(g1, se3.inverse(g1)), np.eye(4), atol=1e-15)
    np.testing.assert_allclose(se3.inverse(g1), np.linalg.inv(g1), atol=1e-14)
    x = np.array([0.5, -1.0, 2.0])
    R, p = se3.rotation(g1), se3.translation(g1)
    np.testing.assert_allclose(se3.act(g1, x), R @ x + p, atol=1e-15)  # (A, a) . x = A x + a
    np.testing.assert_allclose(se3.act(g1, x), (g1 @ np.append(x, 1.0))[:3], atol=1e-15)
    np.testing.assert_allclose(se3.from_rotation_translation(R, p), g1, atol=0)


def _twists(n, seed=20):
    rng = np.random.default_rng(seed)
    return [rng.normal(size=6) for _ in range(n)]


@pytest.mark.parametrize("seed", range(3))
def test_adjoint_identities(seed):
    g1, g2 = rand_se3(seed), rand_se3(seed + 10)
    xi, eta, zeta = _twists(3, seed)
    Ad1 = se3.Ad(g1)
    # homomorphism
    np.testing.assert_allclose(se3.Ad(g1 @ g2), Ad1 @ se3.Ad(g2), atol=1e-14)
    np.testing.assert_allclose(se3.Ad(se3.inverse(g1)), np.linalg.inv(Ad1), atol=1e-13)
    # hat(Ad(g) xi) = g hat(xi) g^-1  (Murray, Li & Sastry 1994, Ch. 2 Sec. 4)
    np.testing.assert_allclose(se3.hat(Ad1 @ xi), g1 @ se3.hat(xi) @ np.linalg.inv(g1),
                               atol=1e-14)
    # Ad(g) ad(xi) Ad(g^-1) = ad(Ad(g) xi)
    np.testing.assert_allclose(Ad1 @ se3.ad(xi) @ se3.Ad(se3.inverse(g1)), se3.ad(Ad1 @ xi),
                               atol=1e-13)
    # Ad of a bracket
    np.testing.assert_allclose(Ad1 @ se3.bracket(xi, eta), se3.bracket(Ad1 @ xi, Ad1 @ eta),
                               atol=1e-13)
    # bracket = ad xi eta = matrix commutator; antisymmetry; Jacobi
    b = se3.bracket(xi, eta)
    np.testing.assert_allclose(b, se3.ad(xi) @ eta, atol=1e-15)
    X, Y = se3.hat(xi), se3.hat(eta)
    np.testing.assert_allclose(se3.hat(b), X @ Y - Y @ X, atol=1e-14)
    np.testing.assert_allclose(se3.bracket(eta, xi), -b, atol=0)
    jac = (se3.bracket(xi, se3.bracket(eta, zeta)) + se3.bracket(eta, se3.bracket(zeta, xi))
           + se3.bracket(zeta, se3.bracket(xi, eta)))
    np.testing.assert_allclose(jac, 0, atol=1e-14)
    # ad* = -ad^T; wrench transform preserves power
    np.testing.assert_array_equal(se3.ad_star(xi), -se3.ad(xi).T)
    F = _twists(1, seed + 99)[0]
    np.testing.assert_allclose(se3.Ad_star(g1), np.linalg.inv(Ad1).T, atol=1e-13)
    assert abs((se3.Ad_star(g1) @ F) @ (Ad1 @ xi) - F @ xi) < 1e-13
    # <ad*(xi) F, eta> = -<F, ad(xi) eta>
    assert abs((se3.ad_star(xi) @ F) @ eta + F @ (se3.ad(xi) @ eta)) < 1e-13


@pytest.mark.parametrize("theta", [0.0, 1e-8, 1e-4, 0.7, 2.2, PI - 1e-6, PI])
def test_Ad_exp_equals_expm_ad(theta):
    xi = twist(theta, 3)
    np.testing.assert_allclose(se3.Ad(se3.exp(xi)), sl.expm(se3.ad(xi)), atol=1e-13)


def test_paper_bracket_equals_ours_after_reordering():
    def swap(x):
        return np.concatenate([x[3:], x[:3]])

    for xi, eta in zip(_twists(5, 1), _twists(5, 2)):
        ours = se3.bracket(xi, eta)
        paper = se3.bracket_paper(swap(xi), swap(eta))  # (angular, linear) in and out
        np.testing.assert_allclose(paper, swap(ours), atol=1e-15)


@pytest.mark.parametrize("theta", [1e-6, 0.7, PI - 1e-4])
def test_exp_derivative_at_zero(theta):
    """d/dt exp(t xi) at t = 0 is hat(xi) (central differences, non-zero guard)."""
    h = 1e-6
    w = rotvec(theta, 8) / max(theta, 1e-300) * 1.3  # derivative direction of norm 1.3
    D = (so3.exp(h * w) - so3.exp(-h * w)) / (2 * h)
    assert np.abs(D).max() > 0.1
    np.testing.assert_allclose(D, so3.hat(w), atol=1e-9)
    xi = twist(theta, 8)
    D = (se3.exp(h * xi) - se3.exp(-h * xi)) / (2 * h)
    assert np.abs(D).max() > 0.1
    np.testing.assert_allclose(D, se3.hat(xi), atol=1e-9)
    # and along the curve: d/dt exp(t xi) = hat(xi) exp(t xi)
    D = (se3.exp((1 + h) * xi) - se3.exp((1 - h) * xi)) / (2 * h)
    np.testing.assert_allclose(D, se3.hat(xi) @ se3.exp(xi), atol=1e-8)


# ---------------------------------------------------------------------------------------
# Typed wrappers
# ---------------------------------------------------------------------------------------
def test_typed_classes():
    assert (SO3.matrix_dim, SO3.parameters_dim, SO3.tangent_dim, SO3.space_dim) == (3, 9, 3, 3)
    assert (SE3.matrix_dim, SE3.parameters_dim, SE3.tangent_dim, SE3.space_dim) == (4, 12, 6, 3)
    w = rotvec(1.1)
    R = SO3.exp(w)
    np.testing.assert_allclose(R.log(), w, atol=1e-15)
    np.testing.assert_allclose((R @ R.inverse()).as_matrix(), np.eye(3), atol=1e-15)
    x = np.array([1.0, 0.0, 2.0])
    np.testing.assert_allclose(R.apply(x), so3.exp(w) @ x, atol=1e-15)
    np.testing.assert_allclose(R @ x, R.apply(x), atol=0)
    assert len(R.parameters()) == SO3.parameters_dim
    np.testing.assert_allclose(SO3.from_euler_xyz(0.1, 0.2, 0.3).as_euler_xyz(), [0.1, 0.2, 0.3],
                               atol=1e-15)
    g = SE3.from_rotation_translation(R, np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(g.apply(x), R.apply(x) + [1, 2, 3], atol=1e-15)
    np.testing.assert_allclose(g.adjoint(), se3.Ad(g.as_matrix()), atol=0)
    np.testing.assert_allclose(SE3.exp(g.log()).as_matrix(), g.as_matrix(), atol=1e-14)
    np.testing.assert_allclose((g @ g.inverse()).as_matrix(), np.eye(4), atol=1e-15)
    np.testing.assert_allclose(g.rotation().as_matrix(), R.as_matrix(), atol=0)
    assert len(g.parameters()) == SE3.parameters_dim
    np.testing.assert_array_equal(SE3.identity().as_matrix(), np.eye(4))
    with pytest.raises(ValueError):
        SE3(np.eye(3))
    # symbolic wrappers keep their backend
    Rs = SO3.exp(sp.Matrix(sp.symbols("a b c", real=True)))
    assert isinstance(Rs.as_matrix(), sp.MatrixBase) and Rs.backend.name == "sympy"
    Rc = SO3.exp(ca.SX.sym("w", 3))
    assert isinstance((Rc @ Rc).as_matrix(), ca.SX)


# ---------------------------------------------------------------------------------------
# Backends: sympy and CasADi must match numpy to 1e-12
# ---------------------------------------------------------------------------------------
_R = lambda th, s=0: so3.exp(rotvec(th, s))  # noqa: E731
_G = lambda th, s=0: se3.exp(twist(th, s))  # noqa: E731

# name -> (function, input shapes, list of numpy input tuples)
_SAMPLE_T = [1e-7, 5e-4, 1.3, 2.6, PI - 1e-5]
CASES = {
    "so3.hat": (so3.hat, [(3,)], [(rotvec(1.0),)]),
    "so3.vee": (so3.vee, [(3, 3)], [(so3.hat(rotvec(1.0)),)]),
    "so3.exp": (so3.exp, [(3,)], [(rotvec(t, 1),) for t in [0.0] + _SAMPLE_T + [PI]]),
    "so3.log": (so3.log, [(3, 3)], [(_R(t, 2),) for t in [0.0] + _SAMPLE_T]),
    "so3.left_jacobian": (so3.left_jacobian, [(3,)], [(rotvec(t, 3),) for t in [0.0] + _SAMPLE_T]),
    "so3.left_jacobian_inv": (so3.left_jacobian_inv, [(3,)],
                              [(rotvec(t, 4),) for t in [0.0] + _SAMPLE_T + [PI]]),
    "so3.right_jacobian": (so3.right_jacobian, [(3,)], [(rotvec(0.9, 4),)]),
    "so3.compose": (so3.compose, [(3, 3), (3, 3)], [(_R(1.0, 1), _R(2.0, 2))]),
    "so3.inverse": (so3.inverse, [(3, 3)], [(_R(1.0, 1),)]),
    "so3.act": (so3.act, [(3, 3), (3,)], [(_R(1.0, 1), np.array([1.0, -2.0, 0.5]))]),
    "so3.rot_x": (so3.rot_x, [()], [(0.7,)]),
    "so3.rot_y": (so3.rot_y, [()], [(-0.7,)]),
    "so3.rot_z": (so3.rot_z, [()], [(2.7,)]),
    "so3.euler_xyz": (so3.euler_xyz, [(), (), ()], [(0.3, -1.2, 2.9)]),
    "so3.euler_xyz_from_matrix": (so3.euler_xyz_from_matrix, [(3, 3)],
                                  [(so3.euler_xyz(0.3, -1.2, 2.9),),
                                   (so3.euler_xyz(0.3, PI / 2, 2.9),)]),
    "se3.hat": (se3.hat, [(6,)], [(twist(1.0),)]),
    "se3.vee": (se3.vee, [(4, 4)], [(se3.hat(twist(1.0)),)]),
    "se3.exp": (se3.exp, [(6,)], [(twist(t, 5),) for t in [0.0] + _SAMPLE_T + [PI]]),
    "se3.log": (se3.log, [(4, 4)], [(_G(t, 6),) for t in [0.0, 1e-7, 1.3, PI - 1e-5]]),
    "se3.inverse": (se3.inverse, [(4, 4)], [(_G(1.0),)]),
    "se3.compose": (se3.compose, [(4, 4), (4, 4)], [(_G(1.0, 1), _G(2.0, 2))]),
    "se3.act": (se3.act, [(4, 4), (3,)], [(_G(1.0), np.array([1.0, -2.0, 0.5]))]),
    "se3.Ad": (se3.Ad, [(4, 4)], [(_G(1.0),)]),
    "se3.Ad_star": (se3.Ad_star, [(4, 4)], [(_G(1.0),)]),
    "se3.ad": (se3.ad, [(6,)], [(twist(1.0),)]),
    "se3.ad_star": (se3.ad_star, [(6,)], [(twist(1.0),)]),
    "se3.bracket": (se3.bracket, [(6,), (6,)], [(twist(1.0, 1), twist(2.0, 2))]),
    "se3.bracket_paper": (se3.bracket_paper, [(6,), (6,)], [(twist(1.0, 1), twist(2.0, 2))]),
}


def _free_rows(shape):
    """Number of free symbols of an input; the last row of a 4x4 input is fixed (0 0 0 1)."""
    if shape == (4, 4):
        return 12
    return int(np.prod(shape)) if shape else 1


def _sym_input(bk_name, shape, name):
    n = _free_rows(shape)
    if bk_name == "sympy":
        s = list(sp.symbols(f"{name}_0:{n}", real=True))
        if shape == ():
            return s[0], s
        if len(shape) == 1:
            return sp.Matrix(s), s
        if shape == (4, 4):
            return sp.Matrix(4, 4, s + [0, 0, 0, 1]), s
        return sp.Matrix(*shape, s), s
    if shape == ():
        x = ca.SX.sym(name)
        return x, [x]
    if len(shape) == 1:
        x = ca.SX.sym(name, shape[0])
        return x, [x]
    if shape == (4, 4):
        top = ca.SX.sym(name, 3, 4)
        return ca.vertcat(top, ca.horzcat(0, 0, 0, 1)), [top]
    x = ca.SX.sym(name, *shape)
    return x, [x]


def _num_input(bk_name, shape, value):
    v = np.asarray(value, dtype=float)
    if shape == (4, 4):
        v = v[:3]
    if bk_name == "sympy":
        return [sp.Float(float(x)) for x in v.ravel()]
    return [v.reshape(shape if shape != (4, 4) else (3, 4))]


@functools.lru_cache(maxsize=None)
def _symbolic(bk_name, name):
    fn, shapes, _ = CASES[name]
    ins, syms = [], []
    for k, shp in enumerate(shapes):
        x, s = _sym_input(bk_name, shp, f"x{k}")
        ins.append(x)
        syms.append(s)
    out = fn(*ins)
    if bk_name == "casadi":
        return ca.Function("f", [s for ss in syms for s in ss], [out]), syms
    return out, syms


def _evaluate(bk_name, name, args):
    fn, shapes, _ = CASES[name]
    f, syms = _symbolic(bk_name, name)
    if bk_name == "casadi":
        vals = [x for shp, a in zip(shapes, args) for x in _num_input("casadi", shp, a)]
        return np.array(f(*vals), dtype=float)
    d = {}
    for shp, s, a in zip(shapes, syms, args):
        d.update(zip(s, _num_input("sympy", shp, a)))
    return np.array(sp.sympify(f).xreplace(d).evalf(), dtype=float)


@pytest.mark.parametrize("bk_name", ["sympy", "casadi"])
@pytest.mark.parametrize("name", list(CASES))
def test_backends_match_numpy(bk_name, name):
    fn, _, samples = CASES[name]
    for args in samples:
        ref = np.asarray(fn(*args), dtype=float)
        got = _evaluate(bk_name, name, args).reshape(ref.shape)
        np.testing.assert_allclose(got, ref, rtol=0, atol=TOL, err_msg=f"{name}{args!r}")


def test_backend_types_are_native():
    w = sp.Matrix(sp.symbols("a b c", real=True))
    assert isinstance(so3.exp(w), sp.MatrixBase) and so3.exp(w).shape == (3, 3)
    assert isinstance(so3.log(so3.exp(w)), sp.MatrixBase)
    x = ca.SX.sym("x", 6)
    assert isinstance(se3.exp(x), ca.SX) and se3.exp(x).shape == (4, 4)
    assert isinstance(se3.log(se3.exp(x)), ca.SX) and se3.log(se3.exp(x)).shape == (6, 1)
    assert so3.exp(np.zeros(3)).shape == (3, 3) and se3.log(np.eye(4)).shape == (6,)
    # lists are accepted; the backend can be forced
    assert isinstance(so3.hat([0.0, 0.0, 1.0], backend="sympy"), sp.MatrixBase)


def test_symbolic_branches_keep_both_sides():
    w = ca.SX.sym("w", 3)
    assert "?" in str(so3.exp(w)[0, 1])  # CasADi if_else kept in the graph
    a = sp.symbols("a b c", real=True)
    assert so3.exp(sp.Matrix(a))[0, 1].has(sp.Piecewise)
    # a single-axis sympy rotation stays branch-free and readable
    assert not so3.rot_x(a[0]).has(sp.Piecewise)


def test_casadi_derivatives_finite_at_singular_points():
    """Guards keep dead branches finite, so AD (forward and reverse) has no NaN at 0."""
    w = ca.SX.sym("w", 3)
    R = so3.exp(w)
    J = ca.Function("J", [w], [ca.jacobian(ca.vec(R), w)])
    # d exp / dw_k at 0 = hat(e_k)
    Jn = np.array(J(np.zeros(3)))
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        np.testing.assert_allclose(Jn[:, k].reshape(3, 3, order="F"), so3.hat(e), atol=1e-15)
    Rm = ca.SX.sym("R", 3, 3)
    out = ca.sum1(so3.log(Rm))
    grad = ca.Function("g", [Rm], [ca.gradient(out, Rm)])
    for Rv in (np.eye(3), _R(0.5), _R(PI - 1e-3)):
        assert np.isfinite(np.array(grad(Rv))).all()
    x = ca.SX.sym("x", 6)
    Jg = ca.Function("Jg", [x], [ca.jacobian(ca.vec(se3.exp(x)), x)])
    np.testing.assert_allclose(np.array(Jg(np.zeros(6)))[:, 0].reshape(4, 4, order="F"),
                               se3.hat([1.0, 0, 0, 0, 0, 0]), atol=1e-15)
    G = ca.SX.sym("G", 3, 4)
    log_sum = ca.sum1(se3.log(ca.vertcat(G, ca.horzcat(0, 0, 0, 1))))
    lg = ca.Function("lg", [G], [ca.gradient(log_sum, G)])
    for g in (np.eye(4), _G(0.5), _G(PI - 1e-3)):
        assert np.isfinite(np.array(lg(g[:3]))).all()
    E = ca.SX.sym("E", 3, 3)
    ge = ca.Function("ge", [E], [ca.gradient(ca.sum1(so3.euler_xyz_from_matrix(E)), E)])
    assert np.isfinite(np.array(ge(np.eye(3)))).all()
