"""Thin typed wrappers ``SO3`` and ``SE3`` (in the style of jaxlie) over :mod:`.so3`/:mod:`.se3`.

The functions in :mod:`hbe_sym.lie.so3` and :mod:`hbe_sym.lie.se3` are the core; these
classes only hold a native matrix (numpy, sympy or CasADi) and dispatch to them. Dimensions
are declared once as class attributes.

Examples
--------
>>> import numpy as np
>>> from hbe_sym.lie import SE3, SO3
>>> X_a_b = SE3.from_rotation_translation(SO3.exp(np.array([0.0, 0.0, np.pi / 2])),
...                                       np.array([1.0, 0.0, 0.0]))
>>> np.allclose(X_a_b.apply(np.array([1.0, 0.0, 0.0])), [1.0, 1.0, 0.0])
True
>>> np.allclose((X_a_b @ X_a_b.inverse()).as_matrix(), np.eye(4))
True
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..backend import Backend
from . import se3 as _se3
from . import so3 as _so3
from ._util import as_mat, resolve

__all__ = ["SO3", "SE3"]


class _MatrixLieGroup:
    """Common part: a native ``matrix_dim x matrix_dim`` matrix and its backend."""

    matrix_dim: ClassVar[int]
    parameters_dim: ClassVar[int]
    tangent_dim: ClassVar[int]
    space_dim: ClassVar[int]

    __slots__ = ("_m", "backend")

    def __init__(self, matrix: Any, backend: str | Backend | None = None):
        bk = resolve(backend, matrix)
        as_mat(matrix, bk, self.matrix_dim, what=type(self).__name__)  # shape check
        if bk.name == "numpy":
            matrix = np.asarray(matrix, dtype=float)
        self._m = matrix
        self.backend = bk

    def as_matrix(self) -> Any:
        """The native ``matrix_dim x matrix_dim`` matrix."""
        return self._m

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._m!r})"


class SO3(_MatrixLieGroup):
    """A rotation ``R_a_b`` (3 x 3 matrix); parameters are its 9 entries, row-major.

    Parameters
    ----------
    matrix : (3, 3) matrix
        Rotation matrix (not re-orthonormalized).
    backend : str or Backend, optional
    """

    matrix_dim = 3
    parameters_dim = 9
    tangent_dim = 3
    space_dim = 3
    __slots__ = ()

    @classmethod
    def identity(cls, backend: str | Backend = "numpy") -> "SO3":
        """The identity rotation."""
        return cls.exp([0, 0, 0], backend=backend)

    @classmethod
    def exp(cls, w: Any, backend: str | Backend | None = None) -> "SO3":
        """``exp`` of a rotation vector (3,), :func:`hbe_sym.lie.so3.exp`."""
        bk = resolve(backend, w)
        return cls(_so3.exp(w, backend=bk), bk)

    @classmethod
    def from_matrix(cls, R: Any, backend: str | Backend | None = None) -> "SO3":
        return cls(R, backend)

    @classmethod
    def from_euler_xyz(cls, phi: Any, psi: Any, theta: Any,
                       backend: str | Backend | None = None) -> "SO3":
        """``R_x(phi) R_y(psi) R_z(theta)``, :func:`hbe_sym.lie.so3.euler_xyz`."""
        bk = resolve(backend, phi, psi, theta)
        return cls(_so3.euler_xyz(phi, psi, theta, backend=bk), bk)

    def log(self) -> Any:
        """Rotation vector (3,), :func:`hbe_sym.lie.so3.log`."""
        return _so3.log(self._m, backend=self.backend)

    def as_euler_xyz(self) -> Any:
        """``(phi, psi, theta)``, :func:`hbe_sym.lie.so3.euler_xyz_from_matrix`."""
        return _so3.euler_xyz_from_matrix(self._m, backend=self.backend)

    def inverse(self) -> "SO3":
        return SO3(_so3.inverse(self._m, backend=self.backend), self.backend)

    def apply(self, x: Any) -> Any:
        """``R @ x`` for a 3-vector ``x``."""
        return _so3.act(self._m, x, backend=self.backend)

    def adjoint(self) -> Any:
        """Adjoint on so(3): ``Ad(R) = R`` (3 x 3)."""
        return self._m

    def parameters(self) -> list:
        """The 9 matrix entries, row-major (scalars of the backend)."""
        return [x for r in as_mat(self._m, self.backend, 3) for x in r]

    def __matmul__(self, other: Any) -> Any:
        """``R1 @ R2`` composes; ``R @ x`` applies to a 3-vector."""
        if isinstance(other, SO3):
            return SO3(_so3.compose(self._m, other._m, backend=self.backend), self.backend)
        return self.apply(other)


class SE3(_MatrixLieGroup):
    """A rigid motion ``X_a_b`` (4 x 4 homogeneous matrix); parameters ``(R row-major, p)``.

    Tangent vectors are twists ``(v, w)``, linear first (see :mod:`hbe_sym.lie.se3`).

    Parameters
    ----------
    matrix : (4, 4) matrix
    backend : str or Backend, optional
    """

    matrix_dim = 4
    parameters_dim = 12
    tangent_dim = 6
    space_dim = 3
    __slots__ = ()

    @classmethod
    def identity(cls, backend: str | Backend = "numpy") -> "SE3":
        return cls.exp([0, 0, 0, 0, 0, 0], backend=backend)

    @classmethod
    def exp(cls, xi: Any, backend: str | Backend | None = None) -> "SE3":
        """``exp`` of a twist ``(v, w)`` (6,), :func:`hbe_sym.lie.se3.exp`."""
        bk = resolve(backend, xi)
        return cls(_se3.exp(xi, backend=bk), bk)

    @classmethod
    def from_matrix(cls, g: Any, backend: str | Backend | None = None) -> "SE3":
        return cls(g, backend)

    @classmethod
    def from_rotation_translation(cls, R: Any, p: Any,
                                  backend: str | Backend | None = None) -> "SE3":
        """The pair ``(R, p)``, the paper's ``(A, a)``; ``R`` may be an :class:`SO3`."""
        if isinstance(R, SO3):
            backend = backend if backend is not None else R.backend
            R = R.as_matrix()
        bk = resolve(backend, R, p)
        return cls(_se3.from_rotation_translation(R, p, backend=bk), bk)

    def rotation(self) -> SO3:
        return SO3(_se3.rotation(self._m, backend=self.backend), self.backend)

    def translation(self) -> Any:
        return _se3.translation(self._m, backend=self.backend)

    def log(self) -> Any:
        """Twist ``(v, w)`` (6,), :func:`hbe_sym.lie.se3.log`."""
        return _se3.log(self._m, backend=self.backend)

    def inverse(self) -> "SE3":
        return SE3(_se3.inverse(self._m, backend=self.backend), self.backend)

    def apply(self, x: Any) -> Any:
        """``R x + p`` for a point ``x`` (3,)."""
        return _se3.act(self._m, x, backend=self.backend)

    def adjoint(self) -> Any:
        """``Ad(g)`` (6 x 6) on twists, :func:`hbe_sym.lie.se3.Ad`."""
        return _se3.Ad(self._m, backend=self.backend)

    def parameters(self) -> list:
        """The 12 parameters: entries of ``R`` row-major, then ``p``."""
        M = as_mat(self._m, self.backend, 4)
        return [M[i][j] for i in range(3) for j in range(3)] + [M[i][3] for i in range(3)]

    def __matmul__(self, other: Any) -> Any:
        """``g1 @ g2`` composes; ``g @ x`` applies to a point."""
        if isinstance(other, SE3):
            return SE3(_se3.compose(self._m, other._m, backend=self.backend), self.backend)
        return self.apply(other)
