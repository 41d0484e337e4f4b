"""Read the equations: Lagrangian, Hamiltonian, mass matrix, Christoffel symbols and equations
of motion of a small model, and the transform and motion subspace of one SE(3) joint.

Everything here is sympy, derived by the same algorithms that build the compiled code
(:mod:`hbe_sym.derive`), so what you read is what runs. Coordinates are named after the
paper's joint coordinates (Ivancevic, "Human–Robot Biodynamics", Appendix): translations
x, y, z and angles φ, ψ, θ about x, y and z (A = R_x(φ) R_y(ψ) R_z(θ) in the paper's chart; a
joint's sequence may order the product otherwise), subscripted by the joint when the model has
more than one joint.

* :func:`equations` — a small model (a pendulum … a few-DOF chain);
* :func:`chain` — a chosen chain of a large model (e.g. the full body's right leg) as a
  fixed-base sub-model of only those bodies;
* :func:`joint` — the symbolic 4×4 transform and 6×k motion subspace S of one joint;
The ``hbe inspect`` command (:mod:`hbe_sym.cli`) prints them.

Examples
--------
>>> from hbe_sym import equations as inspect
>>> from hbe_sym.body.examples import pendulum
>>> eq = inspect.equations(pendulum(), symbolic_params=True)
>>> eq.L                     # COM at distance c_z below the pivot, moment I_xx about the COM
c_z*g*m*cos(phi) + phidot**2*(I_xx/2 + c_z**2*m/2)
>>> eq.eom[0]
Eq(c_z*g*m*sin(phi) + phiddot*(I_xx + c_z**2*m), tau_phi)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .body.model import COORD_SUFFIXES, Model, ModelError

__all__ = ["Equations", "JointEquations", "equations", "joint", "chain", "chain_model", "main",
           "symbolic_parameters", "WHAT", "example_models", "load"]

#: the paper's letters for a joint's six coordinates
_LETTER = {"tx": "x", "ty": "y", "tz": "z", "rx": "phi", "ry": "psi", "rz": "theta"}
_LETTER_TEX = {"x": "x", "y": "y", "z": "z", "phi": r"\varphi", "psi": r"\psi", "theta": r"\theta"}
#: what :meth:`Equations.latex` and the CLI can show
WHAT = ("lagrangian", "hamiltonian", "mass", "christoffel", "eom", "covariant_jolt", "joint")

#: refuse to expand models above this many coordinates (sympy grows fast)
MAX_NV = 8


def _sp():
    import sympy

    return sympy


def _tex_name(s: str) -> str:
    return r"\mathrm{" + s.replace("_", r"\_") + "}"


# ---------------------------------------------------------------------------------------------
# symbols
# ---------------------------------------------------------------------------------------------
def _coordinate_symbols(model: Model):
    """Symbols q, q̇, q̈, p, τ for every coordinate and their LaTeX names."""
    sp = _sp()
    single = len({model.joint_names[j] for j in range(model.nbody) if model.joint_nq[j]}) <= 1
    q, qd, qdd, p, tau, tex = [], [], [], [], [], {}
    for j, jn in enumerate(model.joint_names):
        for s, free in zip(COORD_SUFFIXES, model.joint_dofmask[j]):
            if not free:
                continue
            letter = _LETTER[s]
            sub = "" if single else f"_{jn}"
            base_tex = _LETTER_TEX[letter] + ("" if single else "_{" + _tex_name(jn) + "}")
            syms = {
                "q": sp.Symbol(f"{letter}{sub}", real=True),
                "qd": sp.Symbol(f"{letter}dot{sub}", real=True),
                "qdd": sp.Symbol(f"{letter}ddot{sub}", real=True),
                "p": sp.Symbol(f"p_{letter}{sub}", real=True),
                "tau": sp.Symbol(f"tau_{letter}{sub}", real=True),
            }
            lt = _LETTER_TEX[letter]
            jt_ = "" if single else "_{" + _tex_name(jn) + "}"
            tex[syms["q"]] = base_tex
            tex[syms["qd"]] = r"\dot{" + lt + "}" + jt_
            tex[syms["qdd"]] = r"\ddot{" + lt + "}" + jt_
            tex[syms["p"]] = "p_{" + base_tex + "}"
            tex[syms["tau"]] = r"\tau_{" + base_tex + "}"
            q.append(syms["q"])
            qd.append(syms["qd"])
            qdd.append(syms["qdd"])
            p.append(syms["p"])
            tau.append(syms["tau"])
    return q, qd, qdd, p, tau, tex


def _exact(x: float):
    """A sympy number: exact for integers and simple fractions (k/12), else a Float."""
    sp = _sp()
    x = float(x)
    k = round(x * 12)
    if abs(x * 12 - k) < 1e-12:
        return sp.Rational(k, 12)
    return sp.Float(x)


def symbolic_parameters(model: Model):
    """A parameter vector with a positive symbol for every non-zero mass, COM, inertia,
    joint-offset and gravity entry (joint rotations stay numeric).

    Returns
    -------
    params : list (nparam,) of sympy expressions (± symbol, or an exact number).
    values : dict symbol -> its (positive) value in the model.
    tex : dict symbol -> LaTeX name.

    Names: ``m_<body>``, ``c_<body>_<axis>`` (COM), ``I_<body>_<xx…>`` (inertia about the COM),
    ``d_<joint>_<axis>`` (joint offset in the parent), ``g`` (or ``g_<axis>``); the body or
    joint is left out of the names of a one-body model.
    """
    sp = _sp()
    pv = model.param_vector()
    nb = model.nbody
    single = nb == 1
    out: list = [None] * model.nparam
    values, tex = {}, {}

    def put(k, name, texname):
        x = float(pv[k])
        if x == 0.0:
            out[k] = sp.Integer(0)
            return
        s = sp.Symbol(name, positive=True)
        values[s] = abs(x)
        tex[s] = texname
        out[k] = s if x > 0 else -s

    BP, JP = model.BODY_NP, model.JOINT_NP
    for i, bn in enumerate(model.body_names):
        b = "" if single else f"_{bn}"
        bt = "" if single else _tex_name(bn)
        o = BP * i
        put(o, f"m{b}", "m" + (f"_{{{bt}}}" if bt else ""))
        for a, ax in enumerate("xyz"):
            put(o + 1 + a, f"c{b}_{ax}", "c" + (f"^{{{bt}}}" if bt else "") + f"_{{{ax}}}")
        for a, ax in enumerate(("xx", "yy", "zz", "xy", "xz", "yz")):
            put(o + 4 + a, f"I{b}_{ax}", "I" + (f"^{{{bt}}}" if bt else "") + f"_{{{ax}}}")
        if BP >= 19:
            # the layout's derived blocks (Model.param_vector): h = m c, and the inertia about
            # the body origin I_O = I_c + m (|c|² 1 − c cᵀ), as expressions of the symbols
            m, c = out[o], out[o + 1: o + 4]
            xx, yy, zz, xy, xz, yz = out[o + 4: o + 10]
            ic = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
            cc = sum((x * x for x in c), sp.Integer(0))
            io = [[ic[r][k] + m * ((cc if r == k else 0) - c[r] * c[k]) for k in range(3)] for r in range(3)]
            out[o + 10: o + 13] = [m * x for x in c]
            out[o + 13: o + 19] = [io[0][0], io[1][1], io[2][2], io[0][1], io[0][2], io[1][2]]
    for i, jn in enumerate(model.joint_names):
        j = "" if single else f"_{jn}"
        jtx = "" if single else _tex_name(jn)
        o = BP * nb + JP * i
        for a, ax in enumerate("xyz"):
            put(o + a, f"d{j}_{ax}", "d" + (f"^{{{jtx}}}" if jtx else "") + f"_{{{ax}}}")
        for r in range(9):
            out[o + 3 + r] = _exact(pv[o + 3 + r])
    og = (BP + JP) * nb
    g = pv[og:]
    nz = [a for a in range(3) if g[a] != 0.0]
    for a in range(3):
        if len(nz) == 1:
            put(og + a, "g", "g")  # the one non-zero component (zeros stay 0)
        else:
            put(og + a, f"g_{'xyz'[a]}", f"g_{{{'xyz'[a]}}}")
    # guard against a change of the layout: the symbols at their values give the numbers
    back = np.array([float(sp.sympify(x).xreplace(values)) if x is not None else np.nan for x in out])
    if not np.allclose(back, pv, rtol=1e-12, atol=1e-12):
        bad = int(np.flatnonzero(~np.isclose(back, pv, rtol=1e-12, atol=1e-12))[0])
        raise RuntimeError(f"inspect.symbolic_parameters does not match Model.param_vector's layout "
                           f"(first mismatch at entry {bad}); update it with the layout")
    return out, values, tex


def _numeric_parameters(model: Model) -> list:
    """The model's parameters as sympy numbers (exact 0 and 1, so no ``1.0*x`` clutter)."""
    sp = _sp()
    out = []
    for x in model.param_vector():
        x = float(x)
        out.append(sp.Integer(int(x)) if x == int(x) and abs(x) < 1e6 else sp.Float(x))
    return out


def _rationalize(e, integers_only: bool = False):
    """Replace the algorithms' structural floats (0.5, 1.0, 2.0) by exact numbers
    (only integer-valued ones with ``integers_only``, for models with numeric parameters)."""
    sp = _sp()
    e = sp.sympify(e)
    floats = e.atoms(sp.Float)
    if not floats:
        return e
    if integers_only:
        return e.xreplace({f: sp.Integer(int(f)) for f in floats if float(f) == int(f)})
    return e.xreplace({f: _exact(f) for f in floats})


def _collect(e, monomials):
    """``e`` expanded and collected on the rate / acceleration monomials (textbook layout)."""
    sp = _sp()
    return sp.collect(sp.expand(e), monomials)


def _simplify(e, level, clean=None):
    """expand, exact structural numbers (``clean``), trigsimp (and factor_terms for "full").

    Without simplification the expression is left as the algorithms built it (rewriting the
    unexpanded trees of a 3+ DOF model costs more than deriving them)."""
    sp = _sp()
    if not level:
        return sp.sympify(e)
    e = sp.expand(e)
    if clean is not None:
        e = clean(e)
    e = sp.trigsimp(e)
    return sp.factor_terms(e) if level == "full" else e


# ---------------------------------------------------------------------------------------------
# equations of a model
# ---------------------------------------------------------------------------------------------
@dataclass
class Equations:
    """The symbolic equations of a small model (sympy).

    Attributes
    ----------
    model : the Model.
    q, qd, qdd, p, tau : coordinate, rate, acceleration, momentum and force symbols (lists).
    L : Lagrangian T − V. T, V : kinetic and potential energy. H : Hamiltonian ½ pᵀ M⁻¹ p + V.
    M : mass matrix (sympy Matrix). christoffel : Γ_{k,ij} (first kind), a sympy Array [k, i, j].
    gravity : ∂V/∂q. coriolis : C(q, q̇) q̇ = Γ_{k,ij} q̇ⁱ q̇ʲ.
    eom : list of ``sympy.Eq``: (M q̈ + C q̇ + g)_k = τ_k.
    params : the parameter vector used. param_values : symbol -> value (symbolic_params).
    symbol_names : symbol -> LaTeX name (used by :meth:`latex`).
    """

    model: Model
    q: list
    qd: list
    qdd: list
    p: list
    tau: list
    L: Any
    T: Any
    V: Any
    H: Any
    M: Any
    christoffel: Any
    gravity: Any
    coriolis: Any
    eom: list
    params: list
    param_values: dict = field(default_factory=dict)
    symbol_names: dict = field(default_factory=dict)

    # -- derived forms ------------------------------------------------------------------------
    def lagrange(self) -> list:
        """Lagrange's form d/dt ∂L/∂q̇_k − ∂L/∂q_k (a list of expressions in q, q̇, q̈; = τ_k)."""
        sp = _sp()
        out = []
        for k in range(len(self.q)):
            dLdqd = sp.diff(self.L, self.qd[k])
            ddt = sum((sp.diff(dLdqd, self.q[i]) * self.qd[i] + sp.diff(dLdqd, self.qd[i]) * self.qdd[i]
                       for i in range(len(self.q))), sp.Integer(0))
            out.append(ddt - sp.diff(self.L, self.q[k]))
        return out

    def hamilton(self) -> tuple:
        """Hamilton's equations (q̇, ṗ) = (∂H/∂p, −∂H/∂q), two lists of expressions."""
        sp = _sp()
        return ([sp.diff(self.H, pk) for pk in self.p], [-sp.diff(self.H, qk) for qk in self.q])

    def christoffel2(self):
        """Christoffel symbols of the second kind Γ^k_ij = M⁻¹ Γ_{·,ij} (sympy Array)."""
        from .derive.geometry import christoffel_from_mass

        return christoffel_from_mass(self.M, self.q, kind=2)

    def covariant_jolt(self) -> tuple:
        """The paper's covariant jolt of the generalized forces F along the motion (docs/injury.md):
        ``(F, Fdot, w, D)`` with symbols F_k, Ḟ_k, w_k and the expressions
        D_k = Ḟ_k − Γ^ν_λk q̇^λ F_ν = Ḟ_k − Γ_κ,λk q̇^λ w_κ, where M(q) w = F (Γ of the first kind
        of this model's mass matrix; no symbolic inverse)."""
        sp = _sp()
        n = len(self.q)
        F = [sp.Symbol(f"F_{k + 1}") for k in range(n)]
        Fd = [sp.Symbol(f"Fdot_{k + 1}") for k in range(n)]
        w = [sp.Symbol(f"w_{k + 1}") for k in range(n)]
        self.symbol_names.update({f: rf"F_{{{k + 1}}}" for k, f in enumerate(F)})
        self.symbol_names.update({f: rf"\dot{{F}}_{{{k + 1}}}" for k, f in enumerate(Fd)})
        self.symbol_names.update({f: rf"w_{{{k + 1}}}" for k, f in enumerate(w)})
        # D_k = Ḟ_k − Σ_κ c_kκ w_κ with c_kκ = Γ_κ,λk q̇^λ
        D = []
        for mu in range(n):
            d = Fd[mu]
            for kap in range(n):
                c = sp.expand(sum((self.christoffel[kap, lam, mu] * self.qd[lam] for lam in range(n)), sp.Integer(0)))
                if c != 0:
                    d = d - c * w[kap]
            D.append(d)
        return F, Fd, w, D

    def subs_values(self, expr):
        """``expr`` with the symbolic parameters replaced by the model's numbers."""
        return _sp().sympify(expr).xreplace(self.param_values) if self.param_values else expr

    def lambdify(self, which: str = "eom"):
        """A numpy function of (q, qd, qdd) giving the left-hand sides of the equations (``eom``),
        or of (q,) for ``mass``; parameters at the model's values."""
        sp = _sp()
        if which == "eom":
            lhs = [self.subs_values(e.lhs) for e in self.eom]
            f = sp.lambdify([self.q, self.qd, self.qdd], lhs, "numpy")
            return lambda q, qd, qdd: np.array(f(list(q), list(qd), list(qdd)), dtype=float)
        if which == "mass":
            f = sp.lambdify([self.q], self.subs_values(self.M), "numpy")
            return lambda q: np.array(f(list(q)), dtype=float)
        raise ValueError("which must be 'eom' or 'mass'")

    # -- display ----------------------------------------------------------------------------------
    def _christoffel_items(self):
        n = len(self.q)
        for k in range(n):
            for i in range(n):
                for j in range(i, n):
                    e = self.christoffel[k, i, j]
                    if e != 0:
                        yield k, i, j, e

    def latex(self, which: str = "all") -> str:
        """LaTeX of ``which``: lagrangian, hamiltonian, mass, christoffel, eom, or all."""
        sp = _sp()
        tx = lambda e: sp.latex(e, symbol_names=self.symbol_names)  # noqa: E731
        parts = {
            "lagrangian": lambda: "L = " + tx(self.L),
            "hamiltonian": lambda: "H = " + tx(self.H),
            "mass": lambda: "M(q) = " + tx(self.M),
            "christoffel": lambda: (r" \\ ".join(
                rf"\Gamma_{{{k + 1},{i + 1}{j + 1}}} = " + (rf"\Gamma_{{{k + 1},{j + 1}{i + 1}}} = " if i != j else "")
                + tx(e) for k, i, j, e in self._christoffel_items()) or r"\Gamma_{k,ij} = 0"),
            "eom": lambda: r" \\ ".join(f"{tx(e.lhs)} = {tx(e.rhs)}" for e in self.eom),
            "covariant_jolt": lambda: r" \\ ".join(rf"\frac{{D F_{{{k + 1}}}}}{{dt}} = " + tx(d)
                                                     for k, d in enumerate(self.covariant_jolt()[3]))
            + r" \quad\text{with } M(q)\, w = F",
        }
        if which == "all":
            # the covariant jolt is asked for by name (its Γ of the second kind is slow beyond 2 coordinates)
            return "\n\n".join(f"% {k}\n" + parts[k]() for k in parts if k != "covariant_jolt")
        if which not in parts:
            raise ValueError(f"which must be one of {sorted(parts)} or 'all', got {which!r}")
        return parts[which]()

    def text(self, which: str = "all") -> str:
        """Pretty (unicode) text of ``which`` (as :meth:`latex`)."""
        sp = _sp()
        pr = lambda e: sp.pretty(e, use_unicode=True, wrap_line=False)  # noqa: E731
        coords = ", ".join(f"{s} = {c}" for s, c in zip(self.q, self.model.coordinate_names))

        def chris():
            lines = [f"Γ_{k + 1},{i + 1}{j + 1} = " + (f"Γ_{k + 1},{j + 1}{i + 1} = " if i != j else "")
                     + sp.sstr(e) for k, i, j, e in self._christoffel_items()]
            return "\n".join(lines) or "all Γ_k,ij = 0"

        parts = {
            "lagrangian": lambda: "L =\n" + pr(self.L),
            "hamiltonian": lambda: "H =\n" + pr(self.H),
            "mass": lambda: "M(q) =\n" + pr(self.M),
            "christoffel": lambda: "Christoffel symbols of the first kind (Γ_k,ij = Γ_k,ji):\n" + chris(),
            "eom": lambda: "Equations of motion M q̈ + C q̇ + g = τ:\n" + "\n".join(
                f"{sp.sstr(e.lhs)} = {e.rhs}" for e in self.eom),
            "covariant_jolt": lambda: ("Covariant jolt of the generalized forces F "
                                       "(D F_k/dt = Ḟ_k − Γ^ν_λk q̇^λ F_ν = Ḟ_k − Γ_κ,λk q̇^λ w_κ, M(q) w = F):\n"
                                       + "\n".join(f"DF_{k + 1}/dt = {sp.sstr(d)}"
                                                    for k, d in enumerate(self.covariant_jolt()[3]))),
        }
        if which == "all":
            return f"{self.model.name}: {coords}\n\n" + "\n\n".join(parts[k]() for k in parts if k != "covariant_jolt")
        if which not in parts:
            raise ValueError(f"which must be one of {sorted(parts)} or 'all', got {which!r}")
        return parts[which]()

    def __str__(self) -> str:
        return self.text("all")


def equations(model: Model, simplify: bool | str = True, symbolic_params: bool = False) -> Equations:
    """The symbolic equations of a small model.

    Parameters
    ----------
    model : Model with at most ``MAX_NV`` (8) coordinates (use :func:`chain` to cut a piece
        out of a large one).
    simplify : ``True`` (expand + trigsimp every entry; seconds for 1-2 coordinates, slower
        beyond), ``"full"`` (also factor common terms) or ``False``.
    symbolic_params : masses, COMs, inertias, joint offsets and gravity as symbols
        (:func:`symbolic_parameters`), so the equations read like a textbook.

    Returns
    -------
    Equations

    Examples
    --------
    >>> from hbe_sym.body.examples import pendulum
    >>> eq = equations(pendulum(), symbolic_params=True)
    >>> eq.H
    -c_z*g*m*cos(phi) + p_phi**2/(2*I_xx + 2*c_z**2*m)
    """
    sp = _sp()
    from .derive.dynamics import lagrangian, potential_energy, crba
    from .derive.geometry import christoffel_from_mass

    if model.nv > MAX_NV:
        raise ModelError(f"inspect.equations: model {model.name!r} has nv = {model.nv} > {MAX_NV}; "
                         "cut a chain out of it with inspect.chain(model, joints=[...], free=(...))")
    if model.nv == 0:
        raise ModelError(f"model {model.name!r} has no free coordinates")
    q, qd, qdd, p, tau, tex = _coordinate_symbols(model)
    if symbolic_params:
        params, values, ptex = symbolic_parameters(model)
        tex.update(ptex)
        clean = _rationalize
    else:
        params, values = _numeric_parameters(model), {}
        clean = lambda e: _rationalize(e, integers_only=True)  # noqa: E731
    simp = lambda e: _simplify(e, simplify, clean)  # noqa: E731
    n = model.nv
    M = sp.Matrix(crba(model, q, params, bk="sympy")).applyfunc(simp)
    V = simp(potential_energy(model, q, params, bk="sympy"))
    L = simp(lagrangian(model, q, qd, params, bk="sympy"))
    T = simp(L + V)
    quad = [qd[i] * qd[j] for i in range(n) for j in range(i, n)]
    if simplify:
        L, T = _collect(L, quad), _collect(T, quad)
    pv = sp.Matrix(p)
    if n <= 3:
        # ½ pᵀ M⁻¹ p = pᵀ adj(M) p / (2 det M), numerator and denominator simplified apart
        det = M.det(method="berkowitz")
        num = (pv.T * M.adjugate() * pv)[0, 0]
        if simplify:
            det, num = _simplify(det, simplify), sp.expand(num)
        H = num / (2 * det) + V
    else:
        # larger: ½ pᵀ M⁻¹ p by an LDLᵀ solve on the (compact) entries of M, no symbolic inverse
        from .derive.dynamics import spd_solve

        qdot = spd_solve([[M[r, c] for c in range(n)] for r in range(n)], list(p))
        H = sum((pk * vk for pk, vk in zip(p, qdot)), sp.Integer(0)) / 2 + V
    G = christoffel_from_mass(M, q, kind=1)
    if simplify:
        G = G.applyfunc(lambda e: _simplify(e, simplify))
    grav = [simp(sp.diff(V, qk)) for qk in q]
    cor = [simp(sum((G[k, i, j] * qd[i] * qd[j] for i in range(n) for j in range(n)), sp.Integer(0)))
           for k in range(n)]
    eom = []
    for k in range(n):
        lhs = sum((M[k, j] * qdd[j] for j in range(n)), sp.Integer(0)) + cor[k] + grav[k]
        eom.append(sp.Eq(_collect(lhs, list(qdd) + quad) if simplify else lhs, tau[k]))
    return Equations(model=model, q=q, qd=qd, qdd=qdd, p=p, tau=tau, L=L, T=T, V=V, H=H, M=M,
                     christoffel=G, gravity=grav, coriolis=cor, eom=eom, params=params,
                     param_values=values, symbol_names=tex)


# ---------------------------------------------------------------------------------------------
# one joint
# ---------------------------------------------------------------------------------------------
@dataclass
class JointEquations:
    """The symbolic SE(3) joint g = (A, a) on its free coordinates.

    Attributes
    ----------
    free : the free coordinate suffixes (in ``COORD_SUFFIXES`` order).
    q, qd : coordinate and rate symbols (x, y, z, φ, ψ, θ as free).
    A : 3×3 rotation in the joint's sequence (``xyz``: R_x(φ) R_y(ψ) R_z(θ)). a : 3×1 translation.
    transform : 4×4 homogeneous [[A, a], [0, 1]] (child point ↦ parent joint frame).
    S : 6×k motion subspace (child frame, (linear, angular) rows), columns in ``free`` order.
    vJ : 6×1 joint velocity S q̇.
    """

    free: tuple
    q: list
    qd: list
    A: Any
    a: Any
    transform: Any
    S: Any
    vJ: Any
    symbol_names: dict = field(default_factory=dict)
    sequence: str = "xyz"

    def latex(self, which: str = "all") -> str:
        """LaTeX of ``transform``, ``S``, ``velocity`` or ``all``."""
        sp = _sp()
        tx = lambda e: sp.latex(e, symbol_names=self.symbol_names)  # noqa: E731
        parts = {"transform": lambda: "g = " + tx(self.transform),
                 "S": lambda: "S = " + tx(self.S),
                 "velocity": lambda: r"v_J = S\dot{q} = " + tx(self.vJ)}
        if which == "all":
            return "\n\n".join(parts[k]() for k in parts)
        return parts[which]()

    def __str__(self) -> str:
        sp = _sp()
        pr = lambda e: sp.pretty(e, use_unicode=True, wrap_line=False)  # noqa: E731
        return (f"SE(3) joint, free coordinates {', '.join(str(s) for s in self.q)} "
                f"({', '.join(self.free)}), sequence {self.sequence}\n\ntransform g = (A, a) =\n{pr(self.transform)}\n\n"
                f"motion subspace S (child frame, rows: v_x v_y v_z ω_x ω_y ω_z) =\n{pr(self.S)}")


def joint(free: Sequence[str] | str = ("rx", "ry", "rz"), simplify: bool = True,
          sequence: str = "xyz") -> JointEquations:
    """The symbolic transform (4×4) and motion subspace S (6×k) of an SE(3) joint.

    Parameters
    ----------
    free : free coordinates among ``tx ty tz rx ry rz`` (or ``"all"``); the others are locked
        at zero. Coordinates are x, y, z, φ, ψ, θ (φ about x, ψ about y, θ about z).
    sequence : the rotation chart, a permutation of ``"xyz"``: ``"xyz"`` is
        A = R_x(φ) R_y(ψ) R_z(θ), ``"yxz"`` is A = R_y(ψ) R_x(φ) R_z(θ), and so on.

    Examples
    --------
    >>> j = joint(free=("rz",))
    >>> j.transform
    Matrix([
    [cos(theta), -sin(theta), 0, 0],
    [sin(theta),  cos(theta), 0, 0],
    [         0,           0, 1, 0],
    [         0,           0, 0, 1]])
    >>> j.S.T
    Matrix([[0, 0, 0, 0, 0, 1]])
    """
    sp = _sp()
    from .backend import get_backend
    from .derive import joint as jt

    if isinstance(free, str):
        free = COORD_SUFFIXES if free == "all" else tuple(f.strip() for f in free.split(",") if f.strip())
    bad = [f for f in free if f not in COORD_SUFFIXES]
    if bad:
        raise ValueError(f"unknown coordinates {bad}; choose among {COORD_SUFFIXES}")
    jt.check_sequence(sequence, "joint(sequence=...)")
    mask = [s in free for s in COORD_SUFFIXES]
    order = tuple(s for s in COORD_SUFFIXES if s in free)
    q, qd, tex = [], [], {}
    q6, v6 = [sp.Integer(0)] * 6, [sp.Integer(0)] * 6
    for c, s in enumerate(COORD_SUFFIXES):
        if mask[c]:
            letter = _LETTER[s]
            qs, vs = sp.Symbol(letter, real=True), sp.Symbol(f"{letter}dot", real=True)
            tex[qs] = _LETTER_TEX[letter]
            tex[vs] = r"\dot{" + _LETTER_TEX[letter] + "}"
            q6[c], v6[c] = qs, vs
            q.append(qs)
            qd.append(vs)
    one, zero = sp.Integer(1), sp.Integer(0)
    eye = [[one, zero, zero], [zero, one, zero], [zero, zero, one]]
    jd = jt.calc(get_backend("sympy"), q6, v6, mask, [zero] * 3, eye, sequence)
    simp = (lambda e: sp.trigsimp(_rationalize(e))) if simplify else _rationalize
    A = sp.Matrix(jd.A).applyfunc(simp)
    a = sp.Matrix(jd.p).applyfunc(simp)
    T = sp.eye(4)
    T[:3, :3] = sp.Matrix(jd.R).applyfunc(simp)
    T[:3, 3] = a
    S = (sp.Matrix([list(c) for c in jd.S]).T if jd.S else sp.zeros(6, 0)).applyfunc(simp)
    vJ = sp.Matrix(jd.vJ).applyfunc(simp)
    return JointEquations(free=order, q=q, qd=qd, A=A, a=a, transform=T, S=S, vJ=vJ, symbol_names=tex,
                          sequence=sequence)


# ---------------------------------------------------------------------------------------------
# a chain of a large model
# ---------------------------------------------------------------------------------------------
def load(subject_or_model) -> Model:
    """A Model from a Model, a Subject, a TOML path, or None (the default subject)."""
    if isinstance(subject_or_model, Model):
        return subject_or_model
    if subject_or_model is None:
        try:
            from .body.subject import Subject
        except ImportError as e:  # pragma: no cover - depends on the subject generator
            raise ImportError("the default subject (hbe_sym.body.subject) is not available; pass "
                              "a Model to inspect.chain") from e
        return Subject().model()
    if hasattr(subject_or_model, "model") and callable(subject_or_model.model):
        return subject_or_model.model()
    from .api import load_model

    return load_model(subject_or_model)


def chain_model(subject_or_model, joints: Sequence[str], free=("rx", "ry", "rz"), name: str | None = None) -> Model:
    """:meth:`Model.chained` of a Model, a Subject (anything with ``.model()``), a TOML path or
    None (the default subject)."""
    return load(subject_or_model).chained(joints, free, name)


def chain(subject_or_model=None, joints: Sequence[str] = ("hip_r", "knee_r", "ankle_r"),
          free=("rx", "ry", "rz"), simplify: bool | str = True, symbolic_params: bool = False) -> Equations:
    """The equations of a chain of a (large) model: :func:`chain_model`, then :func:`equations`.

    Examples
    --------
    >>> from hbe_sym.body.examples import double_pendulum
    >>> chain(double_pendulum(), ["j2"]).model.coordinate_names
    ('j2_rx',)
    """
    sub = chain_model(subject_or_model, joints, free)
    return equations(sub, simplify=simplify, symbolic_params=symbolic_params)


def example_models() -> dict:
    """The small example models by name (what ``hbe inspect --model`` accepts)."""
    from .body.examples import EXAMPLES

    return dict(EXAMPLES)
