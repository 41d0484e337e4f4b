"""Private helpers of :mod:`hbe_sym.lie`: native matrices <-> nested lists of scalars, branches.

Every group operation is written on plain Python lists of scalars (floats, sympy expressions
or CasADi ``SX`` scalars) with ``+ - * /`` and the functions of a
:class:`hbe_sym.backend.Backend`. These helpers convert native inputs (``numpy.ndarray``,
``sympy.Matrix``, ``casadi.SX``, or nested lists) to lists and back, and implement the two
kinds of branch the Lie-group formulas need:

* :func:`branch` -- a singular branch (small angle, near pi, gimbal lock). With numpy the
  branch is chosen by value and only the chosen side is evaluated (no NaN, no warning); with
  sympy and CasADi both sides are kept through ``Backend.if_else``, element by element.
* :func:`guard` -- CasADi only: replace a denominator or a square-root argument by a safe
  value where its branch is dead, so that neither evaluation nor reverse-mode AD of the dead
  branch produces NaN/inf (``0 * inf`` in an adjoint is NaN). sympy keeps the plain
  expression: substitution drops the dead pieces of a ``Piecewise``, and symbolic
  differentiation is piecewise.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any, Callable, Sequence

import numpy as np

from ..backend import Backend, backend_of, get_backend

Rows = list  # list[list[scalar]]


def resolve(backend: str | Backend | None, *xs: Any) -> Backend:
    """The explicit ``backend`` if given, else the backend detected from the values ``xs``."""
    if backend is not None:
        return get_backend(backend)
    return backend_of(*xs)


def _is_nested(x: Any) -> bool:
    return isinstance(x, (list, tuple))


def as_vec(x: Any, bk: Backend, n: int, what: str = "vector") -> list:
    """Flat list of the ``n`` scalars of a native vector (any shape with ``n`` entries)."""
    if bk.name == "numpy":
        out = np.asarray(x, dtype=float).ravel().tolist()
    elif _is_nested(x):
        out = list(x)
    elif bk.name == "sympy":
        out = list(x)
    else:
        import casadi as ca

        if isinstance(x, (ca.SX, ca.DM, ca.MX)):
            out = [x[i] for i in range(x.numel())]
        else:
            out = [x]
    if len(out) != n:
        raise ValueError(f"{what}: expected {n} entries, got {len(out)}")
    return out


def as_mat(X: Any, bk: Backend, n: int, m: int | None = None, what: str = "matrix") -> Rows:
    """Nested list (rows) of the scalars of a native ``n x m`` matrix."""
    m = n if m is None else m
    if bk.name == "numpy":
        A = np.asarray(X, dtype=float)
        if A.shape != (n, m):
            raise ValueError(f"{what}: expected shape ({n}, {m}), got {A.shape}")
        return A.tolist()
    if _is_nested(X):
        rows = [list(r) for r in X]
        if len(rows) != n or any(len(r) != m for r in rows):
            raise ValueError(f"{what}: expected {n}x{m} nested rows")
        return rows
    shape = tuple(X.shape)
    if shape != (n, m):
        raise ValueError(f"{what}: expected shape ({n}, {m}), got {shape}")
    return [[X[i, j] for j in range(m)] for i in range(n)]


def _cas(x: Any) -> Any:
    import casadi as ca

    return ca.SX(x) if isinstance(x, (int, float)) else x


def out_vec(items: Sequence[Any], bk: Backend) -> Any:
    """Native column vector (numpy: 1-D array) from a flat list."""
    if bk.name == "casadi":
        import casadi as ca

        return ca.vertcat(*[_cas(x) for x in items])
    return bk.vector(list(items))


def out_mat(rows: Rows, bk: Backend) -> Any:
    """Native matrix from rows."""
    return bk.matrix(rows)


def const(bk: Backend, num: int, den: int = 1) -> Any:
    """The rational ``num/den``: exact for sympy (readable equations), a float otherwise."""
    if bk.name == "sympy":
        import sympy as sp

        return sp.Rational(num, den)
    return float(Fraction(num, den))


def zero(bk: Backend) -> Any:
    return 0 if bk.name == "sympy" else 0.0


def one(bk: Backend) -> Any:
    return 1 if bk.name == "sympy" else 1.0


# -- small linear algebra on lists -------------------------------------------------------
def dot(a: Sequence[Any], b: Sequence[Any]) -> Any:
    s = a[0] * b[0]
    for x, y in zip(a[1:], b[1:]):
        s = s + x * y
    return s


def cross(a: Sequence[Any], b: Sequence[Any]) -> list:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def matmul(A: Rows, B: Rows) -> Rows:
    Bt = list(zip(*B))
    return [[dot(r, c) for c in Bt] for r in A]


def matvec(A: Rows, x: Sequence[Any]) -> list:
    return [dot(r, x) for r in A]


def transpose(A: Rows) -> Rows:
    return [list(c) for c in zip(*A)]


def eye(bk: Backend, n: int) -> Rows:
    return [[one(bk) if i == j else zero(bk) for j in range(n)] for i in range(n)]


def lincomb(terms: Sequence[tuple[Any, Rows]]) -> Rows:
    """sum_k c_k * M_k for scalar coefficients ``c_k`` (``None`` means 1) and matrices ``M_k``."""
    n, m = len(terms[0][1]), len(terms[0][1][0])
    out = []
    for i in range(n):
        row = []
        for j in range(m):
            s = None
            for c, M in terms:
                t = M[i][j] if c is None else c * M[i][j]
                s = t if s is None else s + t
            row.append(s)
        out.append(row)
    return out


# -- branches ----------------------------------------------------------------------------
def _select(bk: Backend, cond: Any, a: Any, b: Any) -> Any:
    if isinstance(a, (list, tuple)):
        return [_select(bk, cond, x, y) for x, y in zip(a, b)]
    return bk.if_else(cond, a, b)


def branch(bk: Backend, cond: Any, if_true: Callable[[], Any], if_false: Callable[[], Any]) -> Any:
    """``if_true()`` where ``cond`` holds, else ``if_false()``.

    numpy: ``cond`` is evaluated to a bool and only the chosen thunk is called. sympy/CasADi:
    both thunks are called and their (scalar, list or nested-list) results are merged
    element-wise with ``Backend.if_else``, so both sides are kept in the expression graph.
    """
    if bk.name == "numpy":
        return if_true() if bool(cond) else if_false()
    return _select(bk, cond, if_true(), if_false())


def guard(bk: Backend, live: Any, value: Any, safe: Any) -> Any:
    """CasADi: ``value`` where ``live`` holds, else the harmless ``safe``; others: ``value``.

    (sympy needs no guard as long as branch *conditions* only involve values that are finite
    everywhere: it refuses to compare NaN while substituting.)
    """
    if bk.name == "casadi":
        return bk.if_else(live, value, safe)
    return value
