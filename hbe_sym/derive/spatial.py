"""Spatial algebra on plain scalar sequences, generic over the scalar type.

Every function takes and returns Python lists of scalars (floats, sympy expressions or CasADi
``SX``), so one implementation serves the numerical reference, the readable equations and the
expression graphs that become C. No function branches on a value.

Conventions (Pinocchio's; Featherstone, "Rigid Body Dynamics Algorithms", 2008, ch. 2):

* a 3-vector is a list of 3 scalars, a 3×3 matrix a list of 3 rows;
* a motion vector is ``[v_x, v_y, v_z, ω_x, ω_y, ω_z]`` (linear first, at the frame origin);
* a force vector is ``[f_x, f_y, f_z, n_x, n_y, n_z]`` (force first, moment about the origin);
* a placement ``(R, p)`` is ``parentMchild``: a child point x maps to ``R x + p`` in the parent;
* a rigid-body inertia is ``(m, h, I)``: mass, first moment ``h = m c`` and rotational inertia
  about the frame origin (not the centre of mass), so composites are plain sums.
"""

from __future__ import annotations

from typing import Any, Sequence

Vec = list
Mat = list

__all__ = [
    "add", "sub", "scale", "dot", "cross", "mv", "mtv", "mm", "mtm", "transpose", "skew",
    "motion_to_child", "motion_to_parent", "force_to_parent", "force_to_child",
    "motion_cross", "force_cross", "inertia_from_com", "inertia_apply", "inertia_to_parent",
    "inertia_add", "compose", "zeros", "eye3",
]


def zeros(n: int) -> Vec:
    return [0.0] * n


def eye3() -> Mat:
    return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]


# -- 3-vectors and 3x3 matrices ----------------------------------------------------------------
def add(a: Sequence, b: Sequence) -> Vec:
    return [x + y for x, y in zip(a, b)]


def sub(a: Sequence, b: Sequence) -> Vec:
    return [x - y for x, y in zip(a, b)]


def scale(s: Any, a: Sequence) -> Vec:
    return [s * x for x in a]


def dot(a: Sequence, b: Sequence) -> Any:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Sequence, b: Sequence) -> Vec:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def mv(m: Mat, x: Sequence) -> Vec:
    """m @ x."""
    return [m[0][0] * x[0] + m[0][1] * x[1] + m[0][2] * x[2],
            m[1][0] * x[0] + m[1][1] * x[1] + m[1][2] * x[2],
            m[2][0] * x[0] + m[2][1] * x[1] + m[2][2] * x[2]]


def mtv(m: Mat, x: Sequence) -> Vec:
    """m.T @ x."""
    return [m[0][0] * x[0] + m[1][0] * x[1] + m[2][0] * x[2],
            m[0][1] * x[0] + m[1][1] * x[1] + m[2][1] * x[2],
            m[0][2] * x[0] + m[1][2] * x[1] + m[2][2] * x[2]]


def transpose(m: Mat) -> Mat:
    return [[m[j][i] for j in range(3)] for i in range(3)]


def mm(a: Mat, b: Mat) -> Mat:
    """a @ b."""
    return [[a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] for j in range(3)] for i in range(3)]


def mtm(a: Mat, b: Mat) -> Mat:
    """a.T @ b."""
    return [[a[0][i] * b[0][j] + a[1][i] * b[1][j] + a[2][i] * b[2][j] for j in range(3)] for i in range(3)]


def skew(w: Sequence) -> Mat:
    """ŵ with ŵ x = w × x."""
    return [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]


def compose(r1: Mat, p1: Sequence, r2: Mat, p2: Sequence) -> tuple:
    """(R1, p1)·(R2, p2) = (R1 R2, R1 p2 + p1)."""
    return mm(r1, r2), add(mv(r1, p2), p1)


# -- transforms of motion and force vectors ------------------------------------------------------
def motion_to_child(r: Mat, p: Sequence, m: Sequence) -> Vec:
    """Motion at the parent origin (parent axes) expressed at the child origin (child axes).

    ω_c = Rᵀ ω_p,  v_c = Rᵀ (v_p + ω_p × p)   (Featherstone 2008, eq. 2.24 in this ordering).
    """
    v, w = m[:3], m[3:]
    return mtv(r, add(v, cross(w, p))) + mtv(r, w)


def motion_to_parent(r: Mat, p: Sequence, m: Sequence) -> Vec:
    """Inverse of :func:`motion_to_child`: ω_p = R ω_c, v_p = R v_c + p × ω_p."""
    wp = mv(r, m[3:])
    return add(mv(r, m[:3]), cross(p, wp)) + wp


def force_to_parent(r: Mat, p: Sequence, f: Sequence) -> Vec:
    """Force at the child origin (child axes) expressed at the parent origin: the dual map.

    f_p = R f_c,  n_p = R n_c + p × f_p.
    """
    fp = mv(r, f[:3])
    return fp + add(mv(r, f[3:]), cross(p, fp))


def force_to_child(r: Mat, p: Sequence, f: Sequence) -> Vec:
    """Inverse of :func:`force_to_parent`: f_c = Rᵀ f_p, n_c = Rᵀ (n_p − p × f_p)."""
    fp = f[:3]
    return mtv(r, fp) + mtv(r, sub(f[3:], cross(p, fp)))


def motion_cross(m1: Sequence, m2: Sequence) -> Vec:
    """m1 × m2 = (ω1 × v2 + v1 × ω2, ω1 × ω2)."""
    v1, w1, v2, w2 = m1[:3], m1[3:], m2[:3], m2[3:]
    return add(cross(w1, v2), cross(v1, w2)) + cross(w1, w2)


def force_cross(m: Sequence, f: Sequence) -> Vec:
    """m ×* f = (ω × f, ω × n + v × f)."""
    v, w, ff, n = m[:3], m[3:], f[:3], f[3:]
    return cross(w, ff) + add(cross(w, n), cross(v, ff))


# -- rigid-body inertia (m, h, I_origin) -----------------------------------------------------------
def inertia_from_com(mass: Any, com: Sequence, inertia_com: Mat) -> tuple:
    """(m, h = m c, I_O = I_c − m ĉ ĉ) (parallel-axis theorem)."""
    c = list(com)
    h = scale(mass, c)
    cc = dot(c, c)
    i_o = [[inertia_com[i][j] + mass * ((cc if i == j else 0.0) - c[i] * c[j]) for j in range(3)]
           for i in range(3)]
    return mass, h, i_o


def inertia_apply(inertia: tuple, m: Sequence) -> Vec:
    """Momentum I·m: L = m v + ω × h,  N = I_O ω + h × v."""
    mass, h, i_o = inertia
    v, w = m[:3], m[3:]
    return add(scale(mass, v), cross(w, h)) + add(mv(i_o, w), cross(h, v))


def inertia_add(a: tuple, b: tuple) -> tuple:
    return a[0] + b[0], add(a[1], b[1]), [add(ra, rb) for ra, rb in zip(a[2], b[2])]


def inertia_to_parent(r: Mat, p: Sequence, inertia: tuple) -> tuple:
    """A rigid-body inertia in the child frame expressed in the parent frame.

    With h' = R h:  h_p = h' + m p,
    I_p = R I Rᵀ − (ĥ' p̂ + p̂ ĥ') − m p̂ p̂   (from I_O = −Σ m r̂ r̂ with r' = R r + p).
    """
    mass, h, i_o = inertia
    hr = mv(r, h)
    rir = mm(mm(r, i_o), transpose(r))
    hs, ps = skew(hr), skew(p)
    a = mm(hs, ps)
    b = mm(ps, hs)
    pp = mm(ps, ps)
    i_p = [[rir[i][j] - a[i][j] - b[i][j] - mass * pp[i][j] for j in range(3)] for i in range(3)]
    return mass, add(hr, scale(mass, p)), i_p
