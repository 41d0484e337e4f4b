"""Riemannian and control geometry of a tree: Christoffel symbols, the affine Hamiltonian
system and Lie derivatives of outputs.

The mass matrix M(q) is the metric of the configuration manifold; its Levi-Civita
connection has the Christoffel symbols

* first kind  Γ_{k,ij} = ½ (∂M_ki/∂q_j + ∂M_kj/∂q_i − ∂M_ij/∂q_k),
* second kind Γ^k_ij  = (M⁻¹)^{kl} Γ_{l,ij},

so that Lagrange's equations read M q̈ + Γ(q̇, q̇) + ∂V/∂q = τ with Γ(q̇, q̇)_k =
Γ_{k,ij} q̇^i q̇^j = (C(q, q̇) q̇)_k (Ivancevic, "Human–Robot Biodynamics", eq. (Bianchi):
D/dt F_μ = m_μν (ȧ^ν + Γ^ν_μλ a^μ a^λ)).

All n³ symbols are only practical for small models (:func:`christoffel` refuses above
``MAX_CHRISTOFFEL_NV`` coordinates). For any size, the contraction with a velocity comes from
the recursive algorithms instead: :func:`coriolis` (C(q, q̇) q̇ = RNEA(q, q̇, 0) without
gravity) and :func:`christoffel_contract` (Γ(q̇, q̇) in the second kind, = M⁻¹ C q̇).

The control part follows the paper's sections "Hamiltonian Biodynamics and Reflex
Servo-Control" and "Cerebellum-Like Velocity and Jerk Control": the affine Hamiltonian
H_a = H₀ − Hʲ uⱼ on T*Q gives ẋ = f(x) + g(x) u with x = (q, p),
f = (∂H₀/∂p, −∂H₀/∂q) and g_j = (−∂Hʲ/∂p, ∂Hʲ/∂q); for the coupling Hʲ = q_j (a
generalized force on coordinate j) g_j = (0, e_j). Outputs h = q_j have relative degree 2:
L_g h = 0, L_f h = (M⁻¹ p)_j and L_g L_f h = (M⁻¹)_{j,inputs}. The tracking law (CtrLaw)
u = D⁻¹ (o_R^{(r)} − L_f^r h + Σ_s c_{s−1} (o_R^{(s−1)} − L_f^{s−1} h)) makes the error
e = h − o_R obey e^{(r)} + c_{r−1} e^{(r−1)} + … + c₀ e = 0.

Examples
--------
>>> from hbe_sym.body.examples import pendulum
>>> from hbe_sym.derive.geometry import christoffel
>>> christoffel(pendulum())          # one coordinate, constant inertia: no Christoffels
[[[0]]]
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..backend import backend_of, get_backend
from .dynamics import aba, crba, hamiltonian, rnea, spd_solve

__all__ = ["christoffel", "christoffel_function", "christoffel_from_mass", "coriolis", "christoffel_contract",
           "affine_system", "AffineSystem", "lie_derivative", "lie_derivatives", "LieDerivatives",
           "MAX_CHRISTOFFEL_NV"]

#: largest model for which :func:`christoffel` builds all n³ symbols
MAX_CHRISTOFFEL_NV = 30


# ---------------------------------------------------------------------------------------------
# Christoffel symbols
# ---------------------------------------------------------------------------------------------
def _check_size(model):
    if model.nv > MAX_CHRISTOFFEL_NV:
        raise ValueError(
            f"christoffel: model {model.name!r} has nv = {model.nv} > {MAX_CHRISTOFFEL_NV}; all "
            f"nv³ = {model.nv ** 3} Christoffel symbols are only built for small models. Use "
            "coriolis(model, q, v) (C(q, v) v by RNEA) or christoffel_contract(model, q, v) "
            "(Γ(v, v) = M⁻¹ C v by ABA) for large models.")


def christoffel_from_mass(M, q, kind: int = 1, simplify: bool = False, Minv=None, solve: str = "auto"):
    """Christoffel symbols (sympy Array (n, n, n), index [k, i, j]) of a symbolic metric M(q).

    ``M`` : sympy Matrix (n × n) in the symbols ``q``; ``Minv`` optionally its inverse
    (``kind=2``). ``solve`` (kind 2 without ``Minv``): ``"adjugate"`` (adj M / det M),
    ``"ldl"`` (one LDLᵀ solve per pair i ≤ j; no symbolic inverse, whose invertibility check
    simplifies the determinant) or ``"auto"`` (adjugate up to 3 coordinates). The second kind
    grows fast: seconds to evaluate beyond 3 coordinates (use ``bk="numpy"``/``"casadi"``).
    Used by :func:`christoffel` and by :mod:`hbe_sym.inspect`.
    """
    import sympy as sp

    q = list(q)
    n = len(q)
    M = sp.Matrix(M)
    dM = [M.diff(qk) for qk in q]  # dM[k][i, j] = ∂M_ij/∂q_k
    g1 = [[[sp.Rational(1, 2) * (dM[j][k, i] + dM[i][k, j] - dM[k][i, j]) for j in range(n)]
           for i in range(n)] for k in range(n)]
    simp = sp.trigsimp if simplify else (lambda e: e)
    if kind == 1:
        out = [[[simp(g1[k][i][j]) for j in range(n)] for i in range(n)] for k in range(n)]
        return sp.Array(out)
    if kind != 2:
        raise ValueError(f"kind must be 1 or 2, got {kind!r}")
    if solve not in ("auto", "adjugate", "ldl"):
        raise ValueError(f"solve must be 'auto', 'adjugate' or 'ldl', got {solve!r}")
    if Minv is None and (solve == "adjugate" or (solve == "auto" and n <= 3)):
        det = M.det(method="berkowitz")
        if simplify:
            det = sp.trigsimp(det)
        Minv = M.adjugate() / det
    if Minv is not None:
        out = [[[simp(sum((Minv[k, l] * g1[l][i][j] for l in range(n)), sp.Integer(0)))
                 for j in range(n)] for i in range(n)] for k in range(n)]
    else:
        # no symbolic inverse (sympy's verifies invertibility by simplifying the determinant):
        # solve M x = Γ_{·,ij} by LDLᵀ, one right-hand side per pair i ≤ j
        rows = [[M[r, c] for c in range(n)] for r in range(n)]
        out = [[[None] * n for _ in range(n)] for _ in range(n)]
        for i in range(n):
            for j in range(i, n):
                x = spd_solve(rows, [g1[k][i][j] for k in range(n)])
                for k in range(n):
                    out[k][i][j] = out[k][j][i] = simp(x[k])
    return sp.Array(out)


def _sym_christoffel(model, q, params, kind, simplify):
    import sympy as sp

    if q is None:
        q = get_backend("sympy").symbols("q", model.nv)
    q = list(q)
    M = sp.Matrix(crba(model, q, params, bk="sympy"))
    return christoffel_from_mass(M, q, kind, simplify)


def _ca_christoffel(model, q, params, kind):
    """Γ as an SX matrix (n, n²): row k, column i n + j; q an SX column."""
    import casadi as ca

    n = model.nv
    bk = get_backend("casadi")
    M = bk.matrix(crba(model, [q[i] for i in range(n)], params, bk="casadi"))
    J = ca.jacobian(ca.vec(M), q)  # J[i + j n, k] = ∂M_ij/∂q_k  (small models only)

    def d(i, j, k):
        return J[i + j * n, k]

    G = ca.SX(n, n * n)
    for k in range(n):
        for i in range(n):
            for j in range(n):
                G[k, i * n + j] = 0.5 * (d(k, i, j) + d(k, j, i) - d(i, j, k))
    if kind == 2:
        G = ca.solve(M, G)
    elif kind != 1:
        raise ValueError(f"kind must be 1 or 2, got {kind!r}")
    return G


_FUNCTIONS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def christoffel_function(model, kind: int = 2):
    """A ``casadi.Function`` ``(q, params) -> Gamma`` with Gamma of shape (nv, nv²).

    Entry ``[k, i nv + j]`` is Γ_{k,ij} (``kind=1``) or Γ^k_ij (``kind=2``); ``params`` is the
    :meth:`Model.param_vector` layout. Small models only (nv ≤ ``MAX_CHRISTOFFEL_NV``).
    """
    import casadi as ca

    _check_size(model)
    cache = _FUNCTIONS.setdefault(model, {})
    if kind not in cache:
        q = ca.SX.sym("q", model.nv)
        P = ca.SX.sym("params", model.nparam)
        G = _ca_christoffel(model, q, [P[i] for i in range(model.nparam)], kind)
        cache[kind] = ca.Function(f"christoffel{kind}", [q, P], [G], ["q", "params"], ["Gamma"])
    return cache[kind]


def christoffel(model, q=None, params=None, bk: str = "sympy", kind: int = 2, simplify: bool = False):
    """All Christoffel symbols of the mass matrix M(q) (small models only).

    Parameters
    ----------
    model : Model with nv ≤ ``MAX_CHRISTOFFEL_NV`` (30).
    q : (nv,) coordinates: symbols (sympy), an SX column or list (casadi), numbers (numpy).
        ``None`` makes symbols ``q_0 … q_{nv-1}`` (sympy, casadi).
    params : parameter vector (:meth:`Model.param_vector` layout) or None (the model's numbers).
    bk : ``"sympy"``, ``"casadi"`` or ``"numpy"`` (numeric, through a cached CasADi function).
    kind : 1 for Γ_{k,ij} = ½ (∂M_ki/∂q_j + ∂M_kj/∂q_i − ∂M_ij/∂q_k), 2 for Γ^k_ij = M⁻¹ Γ_{·,ij}.
    simplify : sympy only, apply ``trigsimp`` to every entry (slow beyond 2-3 coordinates).

    Returns
    -------
    Indexed ``[k][i][j]`` (k the lowered / raised index, symmetric in i, j):

    * sympy: a ``sympy.Array`` of shape (nv, nv, nv);
    * casadi: a list of nv SX matrices (nv × nv), ``G[k][i, j]``;
    * numpy: an ndarray (nv, nv, nv).

    Raises
    ------
    ValueError above nv = 30: use :func:`coriolis` or :func:`christoffel_contract`.
    """
    _check_size(model)
    name = bk if isinstance(bk, str) else bk.name
    n = model.nv
    if name == "sympy":
        return _sym_christoffel(model, q, params, kind, simplify)
    if name == "casadi":
        import casadi as ca

        if q is None:
            q = ca.SX.sym("q", n)
        elif not isinstance(q, ca.SX):
            q = ca.vertcat(*q)
        if not q.is_valid_input():
            raise ValueError("casadi christoffel needs q to be purely symbolic (an SX.sym column)")
        G = _ca_christoffel(model, q, params, kind)
        return [G[k, :].reshape((n, n)).T for k in range(n)]  # row-major block -> G[k][i, j]
    if name == "numpy":
        if q is None:
            raise ValueError("numeric christoffel needs q")
        f = christoffel_function(model, kind)
        P = model.param_vector() if params is None else np.asarray(params, dtype=float)
        G = np.asarray(f(np.asarray(q, dtype=float), P)).reshape(n, n, n)
        return G
    raise ValueError(f"unknown backend {bk!r}; choose 'sympy', 'casadi' or 'numpy'")


def coriolis(model, q, v, params=None, bk=None) -> list:
    """C(q, v) v = Γ_{k,ij} vⁱ vʲ for any model size: RNEA(q, v, 0) without gravity.

    Returns a list (nv,) of scalars of the backend of ``q``, ``v`` (or ``bk``).
    """
    return rnea(model, q, v, [0.0] * model.nv, params, bk, gravity=False)


def christoffel_contract(model, q, v, params=None, bk=None) -> list:
    """Γ(v, v)^k = Γ^k_ij vⁱ vʲ = (M⁻¹ C(q, v) v)_k for any model size.

    Computed by the articulated-body algorithm as −ABA(q, v, τ = 0) without gravity (the
    geodesic acceleration q̈ = −Γ(q̇, q̇) of the unforced tree).
    """
    a = aba(model, q, v, [0.0] * model.nv, params, bk, gravity=False)
    return [-x for x in a]


# ---------------------------------------------------------------------------------------------
# The affine Hamiltonian control system
# ---------------------------------------------------------------------------------------------
def _input_indices(model, inputs) -> list:
    if inputs is None:
        return list(range(model.nv))
    out = []
    for u in inputs:
        if isinstance(u, (int, np.integer)):
            if not 0 <= int(u) < model.nv:
                raise ValueError(f"input index {u} out of range 0..{model.nv - 1}")
            out.append(int(u))
        else:
            out.append(model.coordinate_id(u))
    if len(set(out)) != len(out):
        raise ValueError(f"inputs name a coordinate twice: {list(inputs)}")
    return out


@dataclass
class AffineSystem:
    """ẋ = f(x) + g(x) u of the affine Hamiltonian H_a = H₀ − Hʲ uⱼ, x = (q, p).

    Attributes
    ----------
    model : the Model. bk : ``"casadi"`` or ``"sympy"``.
    q, p : coordinates and canonical momenta (SX columns, or lists of sympy symbols).
    x : the state (q, p) (SX column or sympy column Matrix), length 2 nv.
    params : the parameter vector used (SX column when symbolic, else a list of numbers).
    H0 : the physical Hamiltonian ½ pᵀ M⁻¹ p + V.
    f : (2 nv,) drift (∂H₀/∂p, −∂H₀/∂q).  g : (2 nv, m) input matrix, column j = (0, e_j).
    inputs : names of the coordinates driven by u (coupling Hamiltonians Hʲ = q_j).
    couplings : the coupling Hamiltonians Hʲ (= the affine outputs oʲ).
    """

    model: Any
    bk: str
    q: Any
    p: Any
    x: Any
    params: Any
    H0: Any
    f: Any
    g: Any
    inputs: tuple
    couplings: Any
    input_index: tuple = ()
    _param_sym: Any = None

    def rhs(self, u):
        """f(x) + g(x) u for inputs ``u`` (length m)."""
        if self.bk == "casadi":
            import casadi as ca

            return self.f + ca.mtimes(self.g, ca.vertcat(*u) if isinstance(u, (list, tuple)) else u)
        import sympy as sp

        return self.f + self.g * sp.Matrix(list(u))

    @property
    def param_input(self):
        """The SX column given to Functions as ``params`` (symbolic, or an unused placeholder)."""
        return self._param_sym

    def function(self, name: str = "affine"):
        """``casadi.Function`` ``(q, p, params) -> (f, g)`` (casadi systems only)."""
        import casadi as ca

        if self.bk != "casadi":
            raise TypeError("function() needs a casadi system (affine_system(..., bk='casadi'))")
        return ca.Function(name, [self.q, self.p, self._param_sym], [self.f, self.g],
                           ["q", "p", "params"], ["f", "g"])


def _params_for(model, params, bk):
    """(params as a list for the algorithms, the SX input column or None)."""
    if bk == "casadi":
        import casadi as ca

        if params is None or (isinstance(params, str) and params == "symbolic"):
            P = ca.SX.sym("params", model.nparam)
            return [P[i] for i in range(model.nparam)], P
        if isinstance(params, ca.SX):
            if not params.is_valid_input():
                raise ValueError("params given as SX must be a purely symbolic column")
            return [params[i] for i in range(params.numel())], params
        return list(params), ca.SX.sym("params_unused", model.nparam)
    if isinstance(params, str) and params == "symbolic":
        return get_backend("sympy").symbols("P", model.nparam), None
    return (None if params is None else list(params)), None


def affine_system(model, bk: str = "casadi", params=None, inputs=None, q=None, p=None) -> AffineSystem:
    """The affine Hamiltonian control system of the model (paper, eq. (af1) and (MIMO)).

    Parameters
    ----------
    model : Model.
    bk : ``"casadi"`` (any size; ∂H₀ by one reverse sweep, ``ca.gradient``) or ``"sympy"``
        (small models; ``sympy.diff``).
    params : casadi: ``None`` or ``"symbolic"`` (default: a symbolic SX column ``params``, an
        input of every Function), an SX column, or numbers. sympy: ``None`` (the model's
        numbers), ``"symbolic"`` (symbols ``P_0 …``) or any sequence.
    inputs : coordinate names (or indices) driven by a generalized force, one column of g
        each; ``None`` drives every coordinate.
    q, p : optional symbols to use (sympy: lists of symbols; casadi: SX.sym columns).

    Returns
    -------
    AffineSystem
    """
    name = bk if isinstance(bk, str) else bk.name
    n = model.nv
    idx = _input_indices(model, inputs)
    names = tuple(model.coordinate_names[i] for i in idx)
    plist, psym = _params_for(model, params, name)
    if name == "casadi":
        import casadi as ca

        qs = ca.SX.sym("q", n) if q is None else q
        ps = ca.SX.sym("p", n) if p is None else p
        x = ca.vertcat(qs, ps)
        H = hamiltonian(model, [qs[i] for i in range(n)], [ps[i] for i in range(n)], plist, bk="casadi")
        grad = ca.gradient(H, x)  # one reverse sweep over the graph of H
        f = ca.vertcat(grad[n:], -grad[:n])
        g = ca.SX(2 * n, len(idx))
        for c, i in enumerate(idx):
            g[n + i, c] = 1.0
        couplings = ca.vertcat(*[qs[i] for i in idx]) if idx else ca.SX(0, 1)
        symbolic = params is None or isinstance(params, (str, ca.SX))
        return AffineSystem(model, "casadi", qs, ps, x, psym if symbolic else plist, H, f, g,
                            names, couplings, tuple(idx), psym)
    if name == "sympy":
        import sympy as sp

        bks = get_backend("sympy")
        qs = bks.symbols("q", n) if q is None else list(q)
        ps = bks.symbols("p", n) if p is None else list(p)
        H = sp.sympify(hamiltonian(model, qs, ps, plist, bk="sympy"))
        f = sp.Matrix([sp.diff(H, pi) for pi in ps] + [-sp.diff(H, qi) for qi in qs])
        couplings = sp.Matrix([qs[i] for i in idx])
        xs = qs + ps
        # g_j = (−∂Hʲ/∂p, ∂Hʲ/∂q) from the coupling Hamiltonians (here (0, e_j))
        g = sp.zeros(2 * n, len(idx))
        for c in range(len(idx)):
            for r in range(n):
                g[r, c] = -sp.diff(couplings[c], ps[r])
                g[n + r, c] = sp.diff(couplings[c], qs[r])
        return AffineSystem(model, "sympy", qs, ps, sp.Matrix(xs), plist if plist is not None
                            else list(model.param_vector()), H, f, g, names, couplings, tuple(idx), None)
    raise ValueError(f"unknown backend {bk!r}; choose 'casadi' or 'sympy'")


# ---------------------------------------------------------------------------------------------
# Lie derivatives
# ---------------------------------------------------------------------------------------------
def lie_derivative(h, field, x):
    """L_field h = (∂h/∂x) · field, for a scalar or vector h.

    Parameters
    ----------
    h : scalar or column (sympy expression / Matrix / list, or CasADi SX).
    field : the vector field, a column of len(x), or a matrix of columns (e.g. g): the
        result then has one column per field.
    x : the state the expressions depend on (sympy symbols, or a purely symbolic SX column).

    Returns
    -------
    CasADi: SX (len(h) × columns of field), computed with ``ca.jtimes`` (forward directional
    derivatives; no Jacobian is formed). sympy: an expression for scalar h and a single field,
    else a Matrix.
    """
    if backend_of(h, field, x).name == "casadi" or _is_casadi(h) or _is_casadi(x):
        import casadi as ca

        if isinstance(h, (list, tuple)):
            h = ca.vertcat(*h)
        if isinstance(field, (list, tuple)):
            field = ca.vertcat(*field)
        if isinstance(x, (list, tuple)):
            x = ca.vertcat(*x)
        return ca.jtimes(h, x, field)
    import sympy as sp

    scalar = not isinstance(h, (sp.MatrixBase, list, tuple))
    xs = list(x)
    H = sp.Matrix([h]) if scalar else sp.Matrix(list(h))
    F = field if isinstance(field, sp.MatrixBase) else sp.Matrix(list(field))
    if F.shape[0] != len(xs):
        raise ValueError(f"field has {F.shape[0]} rows, state has {len(xs)}")
    out = H.jacobian(xs) * F
    if scalar and out.shape == (1, 1):
        return out[0, 0]
    return out


def _is_casadi(x) -> bool:
    return type(x).__module__.startswith("casadi")


@dataclass
class LieDerivatives:
    """Lie derivatives of coordinate outputs h = q_outputs along the affine system.

    Attributes
    ----------
    system : the AffineSystem. outputs : output coordinate names. r : the order asked for.
    Lf : list of r + 1 columns, ``Lf[k] = L_f^k h`` (``Lf[0] = h``).
    LgLf : list of r matrices (n_outputs × n_inputs), ``LgLf[k] = L_g L_f^k h``; for a
        relative degree r the first r − 1 vanish.
    decoupling : ``LgLf[r − 1] = L_g L_f^{r−1} h``, the decoupling matrix.
    """

    system: AffineSystem
    outputs: tuple
    r: int
    Lf: list
    LgLf: list
    output_index: tuple = ()

    @property
    def decoupling(self):
        return self.LgLf[self.r - 1]

    def _require_casadi(self):
        if self.system.bk != "casadi":
            raise TypeError("casadi Functions need lie_derivatives(..., bk='casadi')")

    def functions(self) -> dict:
        """``casadi.Function``s of ``(q, p, params)``: ``"Lf0" … "Lf{r}"``, ``"LgLf0" …``, ``"decoupling"``."""
        import casadi as ca

        self._require_casadi()
        s = self.system
        ins, names = [s.q, s.p, s.param_input], ["q", "p", "params"]
        out = {f"Lf{k}": ca.Function(f"Lf{k}", ins, [e], names, [f"Lf{k}"]) for k, e in enumerate(self.Lf)}
        out.update({f"LgLf{k}": ca.Function(f"LgLf{k}", ins, [e], names, [f"LgLf{k}"])
                    for k, e in enumerate(self.LgLf)})
        out["decoupling"] = ca.Function("decoupling", ins, [self.decoupling], names, ["decoupling"])
        return out

    def function(self, name: str = "lie"):
        """One ``casadi.Function`` ``(q, p, params) -> (Lf0, …, Lf{r}, decoupling)``."""
        import casadi as ca

        self._require_casadi()
        s = self.system
        outs = list(self.Lf) + [self.decoupling]
        onames = [f"Lf{k}" for k in range(self.r + 1)] + ["decoupling"]
        return ca.Function(name, [s.q, s.p, s.param_input], outs, ["q", "p", "params"], onames)

    def relative_degree(self, q, p, params=None, tol: float = 1e-12) -> int | None:
        """The smallest k ≥ 1 with L_g L_f^{k−1} h ≠ 0 at the numeric state (q, p); None if > r."""
        self._require_casadi()
        P = self.system.model.param_vector() if params is None else params
        fs = self.functions()
        for k in range(self.r):
            val = np.asarray(fs[f"LgLf{k}"](q, p, P))
            if np.abs(val).max(initial=0.0) > tol:
                return k + 1
        return None

    def control_law(self, c: Sequence[float], name: str = "lie_control"):
        """The tracking law (CtrLaw) as a ``casadi.Function`` ``(q, p, params, ref) -> u``.

        ``ref`` is (n_outputs × (r + 1)): column s holds o_R^{(s)}, s = 0 … r. ``c`` holds
        c₀ … c_{r−1} of the error dynamics e^{(r)} + c_{r−1} e^{(r−1)} + … + c₀ e = 0. The
        decoupling matrix must be square (as many inputs as outputs) and invertible:
        u = D⁻¹ (o_R^{(r)} − L_f^r h + Σ_{s=1}^{r} c_{s−1} (o_R^{(s−1)} − L_f^{s−1} h)).
        """
        import casadi as ca

        self._require_casadi()
        if len(c) != self.r:
            raise ValueError(f"need r = {self.r} coefficients c_0 … c_{self.r - 1}, got {len(c)}")
        D = self.decoupling
        if D.shape[0] != D.shape[1]:
            raise ValueError(f"decoupling matrix is {D.shape}: choose as many inputs as outputs")
        s = self.system
        ref = ca.SX.sym("ref", len(self.outputs), self.r + 1)
        v = ref[:, self.r] - self.Lf[self.r]
        for k in range(1, self.r + 1):
            v = v + c[k - 1] * (ref[:, k - 1] - self.Lf[k - 1])
        u = ca.solve(D, v)
        return ca.Function(name, [s.q, s.p, s.param_input, ref], [u], ["q", "p", "params", "ref"], ["u"])


def lie_derivatives(model, outputs, r: int = 2, bk: str = "casadi", params=None, inputs=None,
                    system: AffineSystem | None = None) -> LieDerivatives:
    """L_f^k h (k = 0 … r) and L_g L_f^k h (k = 0 … r−1) for coordinate outputs h = q_outputs.

    Parameters
    ----------
    model : Model.
    outputs : coordinate names (or indices) whose values are the outputs.
    r : the (relative) degree to expand to; 2 for coordinates driven by torques.
    bk, params, inputs : as in :func:`affine_system` (ignored when ``system`` is given).
    system : an existing :class:`AffineSystem` to differentiate along.

    Returns
    -------
    LieDerivatives (SX or sympy), with :meth:`LieDerivatives.functions` for casadi.

    Examples
    --------
    >>> from hbe_sym.body.examples import double_pendulum
    >>> ld = lie_derivatives(double_pendulum(), ["j2_rx"], r=2)
    >>> ld.decoupling.shape           # one output, one input per coordinate
    (1, 2)
    """
    if r < 1:
        raise ValueError("r must be at least 1")
    s = system if system is not None else affine_system(model, bk=bk, params=params, inputs=inputs)
    oidx = _input_indices(s.model, outputs)
    onames = tuple(s.model.coordinate_names[i] for i in oidx)
    if s.bk == "casadi":
        import casadi as ca

        h = ca.vertcat(*[s.q[i] for i in oidx])
    else:
        import sympy as sp

        h = sp.Matrix([s.q[i] for i in oidx])
    Lf = [h]
    for _ in range(r):
        Lf.append(lie_derivative(Lf[-1], s.f, s.x))
    LgLf = [lie_derivative(Lf[k], s.g, s.x) for k in range(r)]
    return LieDerivatives(s, onames, r, Lf, LgLf, tuple(oidx))
