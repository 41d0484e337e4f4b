"""Scalar backends: the one interface every algorithm of HBE-Sym is written against.

The mechanics (``hbe_sym.derive``) and the Lie groups (``hbe_sym.lie``) are written once, on
plain Python sequences of *scalars*, and run unchanged on three scalar types:

* ``numpy`` -- Python/numpy floats, the numerical reference;
* ``sympy`` -- sympy expressions, for readable equations of small models;
* ``casadi`` -- CasADi ``SX`` scalars, for the large expression graphs that become C.

A backend supplies only what cannot be written with ``+ - * /``: elementary functions, a
branch (``if_else``) and constructors. Singular branches (small angles) are written with
``if_else`` so that the symbolic backends keep both sides.

Examples
--------
>>> from hbe_sym.backend import get_backend
>>> bk = get_backend("sympy")
>>> x = bk.symbols("x")
>>> bk.sin(x) ** 2 + bk.cos(x) ** 2
sin(x)**2 + cos(x)**2
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

__all__ = ["Backend", "get_backend", "backend_of", "NUMPY", "SYMPY", "CASADI"]


class Backend:
    """Elementary functions and constructors for one scalar type.

    Parameters
    ----------
    name : str
        ``"numpy"``, ``"sympy"`` or ``"casadi"``.
    """

    name: str
    symbolic: bool

    def __init__(self, name: str):
        self.name = name
        self.symbolic = name != "numpy"
        if name == "numpy":
            self.sin, self.cos, self.tan = np.sin, np.cos, np.tan
            self.sqrt, self.atan2, self.acos = np.sqrt, np.arctan2, np.arccos
            self.exp, self.log, self.fabs = np.exp, np.log, np.fabs
            self.tanh = np.tanh
        elif name == "sympy":
            import sympy as sp

            self._sp = sp
            self.sin, self.cos, self.tan = sp.sin, sp.cos, sp.tan
            self.sqrt, self.atan2, self.acos = sp.sqrt, sp.atan2, sp.acos
            self.exp, self.log, self.fabs = sp.exp, sp.log, sp.Abs
            self.tanh = sp.tanh
        elif name == "casadi":
            import casadi as ca

            self._ca = ca
            self.sin, self.cos, self.tan = ca.sin, ca.cos, ca.tan
            self.sqrt, self.atan2, self.acos = ca.sqrt, ca.atan2, ca.acos
            self.exp, self.log, self.fabs = ca.exp, ca.log, ca.fabs
            self.tanh = ca.tanh
        else:  # pragma: no cover - guarded by get_backend
            raise ValueError(f"unknown backend {name!r}")

    def __repr__(self) -> str:
        return f"Backend({self.name!r})"

    # -- branches ---------------------------------------------------------------------
    def if_else(self, cond: Any, if_true: Any, if_false: Any) -> Any:
        """``if_true`` where ``cond`` holds, else ``if_false``; both sides kept symbolically.

        For sympy and CasADi ``cond`` is a symbolic relation; for numpy a bool or array.
        """
        if self.name == "numpy":
            return np.where(cond, if_true, if_false)
        if self.name == "sympy":
            sp = self._sp
            return sp.Piecewise((if_true, cond), (if_false, True))
        return self._ca.if_else(cond, if_true, if_false)

    # -- constructors -----------------------------------------------------------------
    def symbols(self, name: str, n: int | None = None) -> Any:
        """A symbol ``name`` (``n=None``) or a list of ``n`` symbols ``name_0 … name_{n-1}``."""
        if self.name == "numpy":
            raise TypeError("the numpy backend has no symbols")
        if self.name == "sympy":
            sp = self._sp
            if n is None:
                return sp.Symbol(name, real=True)
            return list(sp.symbols(f"{name}_0:{n}", real=True))
        ca = self._ca
        if n is None:
            return ca.SX.sym(name)
        v = ca.SX.sym(name, n)
        return [v[i] for i in range(n)]

    def matrix(self, rows: Sequence[Sequence[Any]]) -> Any:
        """A native matrix (ndarray, ``sympy.Matrix`` or ``casadi.SX``) from nested rows."""
        if self.name == "numpy":
            return np.array(rows, dtype=float)
        if self.name == "sympy":
            return self._sp.Matrix(rows)
        ca = self._ca
        return ca.vertcat(*[ca.horzcat(*[ca.SX(x) if isinstance(x, (int, float)) else x for x in r])
                            for r in rows])

    def vector(self, items: Sequence[Any]) -> Any:
        """A native column vector from a flat sequence."""
        if self.name == "numpy":
            return np.array(items, dtype=float)
        if self.name == "sympy":
            return self._sp.Matrix(list(items))
        return self._ca.vertcat(*items)

    def entries(self, x: Any) -> list:
        """Flat list of scalars of a native vector (numpy 1-D, sympy or CasADi column)."""
        if self.name == "numpy":
            return list(np.asarray(x, dtype=float).ravel())
        if self.name == "sympy":
            return list(x)
        return [x[i] for i in range(x.numel())]


NUMPY = Backend("numpy")
_CACHE: dict[str, Backend] = {"numpy": NUMPY}


def get_backend(name: str | Backend) -> Backend:
    """The backend called ``name`` (``"numpy"``, ``"sympy"``, ``"casadi"``)."""
    if isinstance(name, Backend):
        return name
    if name not in ("numpy", "sympy", "casadi"):
        raise ValueError(f"unknown backend {name!r}; choose 'numpy', 'sympy' or 'casadi'")
    if name not in _CACHE:
        _CACHE[name] = Backend(name)
    return _CACHE[name]


def backend_of(*xs: Any) -> Backend:
    """The backend a scalar (or native array) belongs to: CasADi, sympy, else numpy."""
    for x in xs:
        mod = type(x).__module__
        if mod.startswith("casadi"):
            return get_backend("casadi")
        if mod.startswith("sympy"):
            return get_backend("sympy")
        if isinstance(x, (list, tuple)) and x:
            b = backend_of(*x)
            if b.symbolic:
                return b
    return NUMPY


def __getattr__(name: str) -> Backend:  # lazy SYMPY / CASADI so importing stays cheap
    if name == "SYMPY":
        return get_backend("sympy")
    if name == "CASADI":
        return get_backend("casadi")
    raise AttributeError(name)

