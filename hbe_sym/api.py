"""The public entry point: ``hbe_sym.build`` and the compiled model it returns.

>>> import hbe_sym                                   # doctest: +SKIP
>>> model = hbe_sym.build()                          # default subject, compiled or cached
>>> a = model.forward_dynamics(q, v, tau)            # (nv,) or batched (N, nv)
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .body.model import Model, ModelError
from .codegen import build_library
from .codegen.build import DEFAULT_FLAGS, Library

__all__ = ["build", "CompiledModel", "load_model", "ExternalForce", "PointKinematics"]


def load_model(source: Any = None) -> Model:
    """A :class:`Model` from a Subject, a Model, a tree or subject TOML file, or None (default subject)."""
    if isinstance(source, Model):
        return source
    if source is None:
        from .body.subject import Subject

        return Subject().model()
    if hasattr(source, "model") and callable(source.model):  # a Subject
        return source.model()
    if isinstance(source, (str, os.PathLike)):
        from .body.tomlio import TreeFileError, load_tree, read_toml

        path = Path(source)
        if not path.is_file():
            what = "is a folder, not a file" if path.is_dir() else "does not exist"
            raise TreeFileError(f"{path}: {what}; a model source is a Subject, a Model, a path to a .toml tree "
                                "or subject file, or None (the default subject)")
        data = read_toml(path)
        if "body" in data:
            return load_tree(path)
        from .body.subject import Subject

        return Subject.from_toml(path).model()
    raise TypeError(f"cannot build a model from {type(source).__name__}; pass a Subject, a Model, "
                    "a path to a .toml tree or subject file, or None")


#: the compiled function behind each public method (its name in error messages)
_LABELS = {"fd": "forward_dynamics", "id": "inverse_dynamics", "M": "mass_matrix", "coriolis": "coriolis",
           "gravity": "gravity_forces", "energy": "kinetic_energy/potential_energy", "hamiltonian": "hamiltonian",
           "hamilton": "hamilton", "fk": "forward_kinematics", "com": "com", "hd": "hybrid_dynamics",
           "hd_rate": "hybrid_dynamics_derivative", "joint_X": "joint_transform", "joint_S": "joint_motion_subspace",
           "id_ext": "inverse_dynamics", "joint_wrench": "joint_reactions", "jac": "jacobian",
           "body_state": "point_kinematics", "body_kin": "point_kinematics"}


class CompiledModel:
    """A model with its compiled functions and current parameters.

    Thread safety: every method may be called from any number of threads at once, on one
    model or several sharing a build; each compiled call has its own work memory and releases
    the GIL while C runs, so threads run in parallel and get bitwise the results of serial
    calls. Batched methods also take ``threads=k`` to split one batch over k threads
    themselves (same result, bitwise). The parameters are read-only; :meth:`with_subject`
    gives a new model rather than changing this one.

    Attributes
    ----------
    model : the immutable :class:`Model` (topology and parameters).
    library : the loaded build (:class:`~hbe_sym.codegen.build.Library`).
    params : (nparam,) the runtime parameter vector passed to every compiled function.
    """

    def __init__(self, model: Model, library: Library):
        if not isinstance(model, Model):
            raise TypeError(f"CompiledModel needs a Model, got {type(model).__name__}; use hbe_sym.build()")
        built = library.manifest.get("inputs", {}).get("topology")
        if built is not None and built != model.topology():
            raise ModelError(f"model {model.name!r} does not have the topology of the build in {library.path}; "
                             "use hbe_sym.build() for it")
        self.model = model
        self.library = library
        self.params = model.param_vector()
        self.params.setflags(write=False)
        f = library.functions
        self._fd, self._id, self._M = f["fd"], f["id"], f["M"]
        self._cv, self._g, self._energy = f["coriolis"], f["gravity"], f["energy"]
        self._H, self._ham, self._fk, self._com = f["hamiltonian"], f["hamilton"], f["fk"], f["com"]
        self._hd, self._hd_rate = f["hd"], f["hd_rate"]
        # the simulator's own RNEA with external wrenches and its joint wrenches (the "sim"
        # family): the same compiled definitions as a run's Result.joint_wrench
        self._id_ext, self._wrench = f["id_ext"], f["joint_wrench"]
        # a body point's Jacobian (templates/jac.c.j2, around the mass matrix's kernel), the body
        # states and the centre-of-mass kinematics with accelerations (the record's)
        self._jac, self._body_state, self._body_kin = f["jac"], f["body_state"], f["body_kin"]
        for short, label in _LABELS.items():
            if short in f:
                f[short].label = label

    # -- sizes and names ---------------------------------------------------------------------
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def nbody(self) -> int:
        return self.model.nbody

    @property
    def body_names(self) -> tuple:
        return self.model.body_names

    @property
    def joint_names(self) -> tuple:
        return self.model.joint_names

    @property
    def coordinate_names(self) -> tuple:
        return self.model.coordinate_names

    @property
    def subject(self):
        return self.model.subject

    @property
    def build_info(self) -> dict:
        """Cache folder, whether it was a cache hit, and the build's timings."""
        m = self.library.manifest
        return {"path": str(self.library.path), "cached": self.library.cached, "timings": m["timings"],
                "load_s": self.library.t_load, "functions": sorted(m["functions"])}

    def __repr__(self) -> str:
        return f"CompiledModel({self.model!r}, build={self.library.path.name})"

    # inputs go straight to the compiled caller, which checks types, shapes, finiteness and
    # masks and raises errors naming the method, the argument and the value
    # (see hbe_sym._native.CFunction); ``threads`` is passed on only when given (a keyword
    # argument costs a tenth of a microsecond)

    # -- dynamics ----------------------------------------------------------------------------
    def forward_dynamics(self, q, v, tau, *, threads=None) -> np.ndarray:
        """Accelerations a = M⁻¹(τ − C(q, v) v − g(q)); (nv,) or (N, nv).

        ``threads``: split a batch over this many threads (here and in every batched method;
        default 1, the calling thread)."""
        if threads is None:
            return self._fd(q, v, tau, self.params)
        return self._fd(q, v, tau, self.params, threads=threads)

    def inverse_dynamics(self, q, v, a, fext=None, *, threads=None) -> np.ndarray:
        """Generalized forces τ = M(q) a + C(q, v) v + g(q) − Σ_b J_bᵀ f_b; (nv,) or (N, nv).

        ``fext``: the external wrenches f_b applied ON the bodies, in the convention of
        :meth:`hybrid_dynamics` and the simulator: (nbody, 6) or (N, nbody, 6), force first,
        body axes, about the body origin; or an :class:`ExternalForce` (a force plate's world
        force and free moment at a world point) or a list of them, converted once and exactly
        by :meth:`external_wrenches`. None: no external force (the plain RNEA, slightly faster).
        """
        if fext is None:
            if threads is None:
                return self._id(q, v, a, self.params)
            return self._id(q, v, a, self.params, threads=threads)
        args = (q, v, a, self._fext(fext, q, "inverse_dynamics", "fext"), self.params)
        return self._call_fext(self._id_ext, args, threads, "inverse_dynamics", fext)

    def joint_reactions(self, q, v, a, fext=None, *, threads=None) -> np.ndarray:
        """The wrench each joint transmits from its parent to its child body, (nbody, 6) or
        (N, nbody, 6) in ``joint_names`` order: force (N) then torque (N m), about the child
        origin (the joint centre), in joint-frame axes (the child's body axes rotated by the
        joint's rotation A). The same compiled function and convention as a run's
        ``Result.joint_wrench``: the RNEA's f_i = I_i a_i + v_i ×* I_i v_i − f_ext,i plus what
        the children take (Featherstone 2008, Table 5.1), gravity included as the base's
        upward acceleration. ``fext`` as in :meth:`inverse_dynamics`.
        """
        args = (q, v, a, self._fext(fext, q, "joint_reactions", "fext"), self.params)
        out = self._call_fext(self._wrench, args, threads, "joint_reactions", fext)
        return out.reshape(out.shape[:-1] + (self.model.nbody, 6))

    def mass_matrix(self, q, *, threads=None) -> np.ndarray:
        """Joint-space inertia M(q); (nv, nv) or (N, nv, nv)."""
        n = self.model.nv
        out = self._M(q, self.params) if threads is None else self._M(q, self.params, threads=threads)
        return out.reshape(out.shape[:-1] + (n, n))

    def coriolis(self, q, v, *, threads=None) -> np.ndarray:
        """Velocity-product forces C(q, v) v (no gravity)."""
        if threads is None:
            return self._cv(q, v, self.params)
        return self._cv(q, v, self.params, threads=threads)

    def gravity_forces(self, q, *, threads=None) -> np.ndarray:
        """Generalized gravity g(q) = ∂V/∂q."""
        if threads is None:
            return self._g(q, self.params)
        return self._g(q, self.params, threads=threads)

    def hybrid_dynamics(self, q, v, a, tau, free, fext=None, *, threads=None) -> tuple:
        """Hybrid dynamics: coordinates with ``free = 1`` take ``tau`` and get accelerations,
        the others (``free = 0``) take ``a`` and get the forces that realise it.

        ``free`` is a mask of exactly 0 or 1 per coordinate (any other value is a ValueError
        naming it: a fractional mask would blend forward and inverse dynamics).
        ``fext``: (nbody, 6) external wrenches (force first; body frame at the body origin).
        Returns ``(a, tau)`` for all coordinates; (nv,) each, or (N, nv) batched.
        """
        args = (q, v, a, tau, free, self._fext(fext, q, "hybrid_dynamics", "fext"), self.params)
        return self._hd(*args) if threads is None else self._hd(*args, threads=threads)

    def hybrid_dynamics_derivative(self, q, v, a, tau, free, dq, dv, da, dtau, fext=None, dfext=None, *,
                                   threads=None) -> tuple:
        """The directional derivative of :meth:`hybrid_dynamics` along (dq, dv, da, dtau, dfext)
        (exact): ``(da_out, dtau_out)``. Along the flow (dq = v, dv = a) it is the time derivative
        the relative-degree-3 tracking law needs.

        Computed as the compiled simulator does: the hybrid dynamics' accelerations a at the
        point, then ``hd_rate``, the RNEA's forward mode at a (b) and the hybrid dynamics
        without velocities or gravity, M a' = tau' - b with a' given on the prescribed
        coordinates and tau' on the free ones."""
        label = "hybrid_dynamics_derivative"
        fe = self._fext(fext, q, label, "fext")
        try:
            if threads is None:
                a_out, _ = self._hd(q, v, a, tau, free, fe, self.params)
            else:
                a_out, _ = self._hd(q, v, a, tau, free, fe, self.params, threads=threads)
        except (ValueError, TypeError, FloatingPointError) as e:
            # bad input names this method, not the hybrid dynamics it calls first
            raise type(e)(str(e).replace(f"{self._hd.label}:", f"{label}:", 1)) from None
        args = (q, v, a_out, free, fe, self.params, dq, dv, da, dtau, self._fext(dfext, q, label, "dfext"))
        return self._hd_rate(*args) if threads is None else self._hd_rate(*args, threads=threads)

    def _fext(self, fext, q, label="fext", name="fext"):
        """External wrenches (nbody, 6) or (N, nbody, 6), or :class:`ExternalForce` items, as the
        flat rows the C functions take (their finiteness is the compiled caller's check; see
        :meth:`_call_fext`)."""
        nb = self.model.nbody
        if fext is None:
            shape = np.shape(q)[:-1] + (6 * nb,)
            return np.zeros(shape)
        if type(fext) is np.ndarray and fext.dtype == np.float64 and fext.shape[-2:] == (nb, 6) and fext.ndim in (2, 3):
            return fext.reshape(fext.shape[:-2] + (6 * nb,))
        if isinstance(fext, ExternalForce) or (isinstance(fext, (list, tuple)) and fext
                                                and all(isinstance(e, ExternalForce) for e in fext)):
            f = self.external_wrenches(q, fext, label=label)
        else:
            f = _float_array(fext, label, name, f"({nb}, 6) or (N, {nb}, 6), or ExternalForce items")
        if f.ndim not in (2, 3) or f.shape[-2:] != (nb, 6):
            raise ValueError(f"{label}: {name} must have shape ({nb}, 6) or (N, {nb}, 6) (a wrench per body, "
                             f"force first), or be ExternalForce items; got {f.shape}")
        return f.reshape(f.shape[:-2] + (6 * nb,))

    def _call_fext(self, fn, args, threads, label, fext):
        """Call a compiled function taking fext; a non-finite wrench is a ValueError naming its body."""
        try:
            return fn(*args) if threads is None else fn(*args, threads=threads)
        except FloatingPointError:
            f = np.asarray(args[3], float)
            if not np.all(np.isfinite(f)):
                nb = self.model.nbody
                f = f.reshape(f.shape[:-1] + (nb, 6))
                bad = np.argwhere(~np.isfinite(f))[0]
                raise ValueError(f"{label}: fext has a non-finite entry {f[tuple(bad)]} at index "
                                 f"{tuple(int(k) for k in bad)} (body {self.model.body_names[int(bad[-2])]!r})") from None
            raise

    def external_wrenches(self, q, forces, *, label: str = "external_wrenches") -> np.ndarray:
        """The body wrenches, in the convention ``fext`` takes, of :class:`ExternalForce` items.

        For a force F and a free moment M in the world, at a world point c, on a body with world
        pose (R, o): f = Rᵀ F, n = Rᵀ (M + (c − o) × F) (the same wrench moved from c to the body
        origin and turned into body axes: exact, once). For ``frame="body"`` the force, the
        moment and the point are in the body's (or the named frame's) axes already.

        Returns
        -------
        (nbody, 6), or (N, nbody, 6) when ``q`` or any force is batched; forces on the same body add.
        """
        items = [forces] if isinstance(forces, ExternalForce) else list(forces)
        for e in items:
            if not isinstance(e, ExternalForce):
                raise TypeError(f"{label}: expected ExternalForce items, got {type(e).__name__}")
        nb, nq = self.model.nbody, self.model.nq
        qa = _float_array(q, label, "q", f"({nq},) or (N, {nq})")
        if qa.ndim not in (1, 2) or qa.shape[-1] != nq:
            raise ValueError(f"{label}: q must have shape ({nq},) or (N, {nq}); got {qa.shape}")
        batch = qa.shape[:-1]
        for e in items:
            try:
                batch = np.broadcast_shapes(batch, e.batch_shape)
            except ValueError:
                raise ValueError(f"{label}: {e.describe()} has {e.batch_shape[0]} samples, q has {qa.shape[0]}") from None
        # raw poses: R row-major, then the origin, per body
        pose = self._fk(qa, self.params) if any(e.frame == "world" for e in items) else None
        out = np.zeros(batch + (nb, 6))
        for e in items:
            b, Roff, poff = self._frame(e.body, label)
            F, M = e.force, e.moment
            if e.frame == "world":
                Rt = pose[..., 12 * b: 12 * b + 9].reshape(pose.shape[:-1] + (3, 3)).swapaxes(-1, -2)
                o = pose[..., 12 * b + 9: 12 * b + 12]
                if isinstance(e.point, str):
                    # a named point: the lever arm is the point itself in body axes
                    f = (Rt @ F[..., None])[..., 0]
                    n = (Rt @ M[..., None])[..., 0] + _cross(self._named_point(b, e.point, label), f)
                else:
                    f = (Rt @ F[..., None])[..., 0]
                    n = (Rt @ (M + _cross(e.point - o, F))[..., None])[..., 0]
            else:
                # the frame's axes to the body's
                p = self._named_point(b, e.point, label) if isinstance(e.point, str) else poff + e.point @ Roff.T
                f = F @ Roff.T
                n = M @ Roff.T + _cross(p, f)
            out[..., b, :3] += f
            out[..., b, 3:] += n
        return out

    # -- bodies, frames and points ------------------------------------------------------------
    def _frame(self, name, label: str) -> tuple:
        """(body index, R, p) of a body (identity) or a fixed frame merged into its body."""
        m = self.model
        if isinstance(name, str):
            if name in m.body_names:
                return m.body_names.index(name), np.eye(3), np.zeros(3)
            if name in m.frame_names:
                k = m.frame_names.index(name)
                if int(m.frame_body[k]) < 0:
                    raise ValueError(f"{label}: frame {name!r} is fixed to the world, not to a body")
                return int(m.frame_body[k]), m.frame_rot[k], m.frame_pos[k]
        import difflib

        near = difflib.get_close_matches(str(name), m.body_names + m.frame_names, n=3)
        raise ValueError(f"{label}: no body or frame named {name!r} in model {m.name!r}"
                         + (f"; did you mean {' or '.join(map(repr, near))}?" if near else ""))

    def _named_point(self, b: int, name: str, label: str) -> np.ndarray:
        """A named point's position in body ``b``'s frame (a site of the model)."""
        m = self.model
        if name not in m.site_names:
            import difflib

            near = difflib.get_close_matches(name, m.site_names, n=3)
            raise ValueError(f"{label}: no point named {name!r} in model {m.name!r}"
                             + (f"; did you mean {' or '.join(map(repr, near))}?" if near else ""))
        k = m.site_names.index(name)
        if int(m.site_body[k]) != b:
            raise ValueError(f"{label}: point {name!r} is on body {m.body_names[int(m.site_body[k])]!r}, "
                             f"not on {m.body_names[b]!r}")
        return np.array(m.site_pos[k], float)

    def _local_point(self, body, point, label: str) -> tuple:
        """(body index, frame rotation in the body, point in the body frame) of ``point`` given in
        ``body``'s (a body's or a frame's) coordinates, or a named point."""
        b, Roff, poff = self._frame(body, label)
        if isinstance(point, str):
            return b, Roff, self._named_point(b, point, label)
        p = _float_array(point, label, "point", "(3,)")
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"{label}: point must be 3 finite numbers (m, in the frame of {body!r}) or a point "
                             f"name; got {point!r}")
        return b, Roff, poff + Roff @ p

    def point_names(self, body=None) -> tuple:
        """The model's named points (markers, landmarks, contact sites), all or on one body."""
        m = self.model
        if body is None:
            return m.site_names
        b = self._frame(body, "point_names")[0]
        return tuple(n for n, k in zip(m.site_names, m.site_body) if int(k) == b)

    def body_pose(self, q, body) -> np.ndarray:
        """World placement of a body's (or a fixed frame's) frame as a 4×4 matrix, (4, 4) or (N, 4, 4)."""
        b, Roff, poff = self._frame(body, "body_pose")
        T = self.forward_kinematics(q)[..., b, :, :]
        off = np.eye(4)
        off[:3, :3], off[:3, 3] = Roff, poff
        return T @ off

    def _site_indices(self, names, what: str) -> list:
        # the named points' indices in model.site_names (None: every one), an unknown name refused
        m = self.model
        names = m.site_names if names is None else ([names] if isinstance(names, str) else list(names))
        for n in names:
            if n not in m.site_names:
                self._named_point(0, n, what)  # raises naming it
        return [m.site_names.index(n) for n in names]

    def point_positions(self, q, names=None) -> np.ndarray:
        """World positions of named points, (npoint, 3) or (N, npoint, 3), in ``names`` order
        (default every named point, ``model.site_names``)."""
        m = self.model
        idx = self._site_indices(names, "point_positions")
        T = self.forward_kinematics(q)
        bodies = np.asarray(m.site_body, int)[idx]
        # (slice first, then take the column: two advanced indices apart would move the point axis first)
        R, o = T[..., bodies, :3, :3], T[..., bodies, :3, :][..., 3]
        return o + np.einsum("...kij,kj->...ki", R, np.asarray(m.site_pos, float)[idx].reshape(-1, 3))

    def jacobian(self, q, body, point=(0.0, 0.0, 0.0), frame: str = "world") -> np.ndarray:
        """The Jacobian of a body point: [v_P; ω] = J(q) v, (6, nv) or (N, 6, nv), linear rows first.

        ``point``: 3 numbers in the frame of ``body`` (a body or a fixed frame; default its
        origin), or the name of a point on it. ``frame="world"``: v_P, the point's velocity, and
        ω in world axes (Pinocchio's LOCAL_WORLD_ALIGNED of a frame at the point); ``"local"``:
        both in the body's (frame's) axes (Pinocchio's LOCAL). Compiled (templates/jac.c.j2):
        from the per-joint world axes and centres, a translation's column is its axis e, a
        rotation's (e × (P − o_j), e) with o_j the joint centre (Murray, Li & Sastry 1994,
        sec. 3.4).
        """
        if frame not in ("world", "local"):
            raise ValueError(f"jacobian: frame must be \"world\" or \"local\", got {frame!r}")
        b, Roff, pl = self._local_point(body, point, "jacobian")
        J = self._jac(q, self.params, np.array([float(b), *pl]))
        J = J.reshape(J.shape[:-1] + (6, self.model.nv))
        if frame == "local":
            fk = self._fk(q, self.params)
            R = fk[..., 12 * b: 12 * b + 9].reshape(fk.shape[:-1] + (3, 3))
            Rt = np.swapaxes(R @ Roff, -1, -2)
            J[..., :3, :] = Rt @ J[..., :3, :]
            J[..., 3:, :] = Rt @ J[..., 3:, :]
        return J

    def point_jacobians(self, q, names=None) -> np.ndarray:
        """The world position Jacobians ∂x_P/∂q of named points (markers), (npoint, 3, nv) or
        (N, npoint, 3, nv), in ``names`` order (default every named point): what a marker-based
        inverse kinematics stacks. Each is the linear block of :meth:`jacobian` at that point
        (one compiled call per point)."""
        m = self.model
        idx = self._site_indices(names, "point_jacobians")
        nv = m.nv
        out = None
        for k, s in enumerate(idx):
            J = self._jac(q, self.params, np.array([float(m.site_body[s]), *m.site_pos[s]]))
            J = J.reshape(J.shape[:-1] + (6, nv))[..., :3, :]
            if out is None:
                out = np.empty(J.shape[:-2] + (len(idx), 3, nv))
            out[..., k, :, :] = J
        if out is None:
            out = np.empty(np.shape(q)[:-1] + (0, 3, nv))
        return out

    def point_kinematics(self, q, v, body, point=(0.0, 0.0, 0.0), a=None) -> "PointKinematics":
        """World position, velocity and (given ``a``) acceleration of a body point: (3,) each or
        (N, 3). Exact, from the compiled body states (R, o, v_o, ω) and, with ``a``, the
        centre-of-mass kinematics of the record (a_c, ω̇): for r = P − c,
        a_P = a_c + ω̇ × r + ω × (ω × r).
        ``point`` as in :meth:`jacobian`."""
        b, _, pl = self._local_point(body, point, "point_kinematics")
        nb = self.model.nbody
        st = self._body_state(q, v, self.params)
        st = st.reshape(st.shape[:-1] + (nb, 18))[..., b, :]
        R = st[..., :9].reshape(st.shape[:-1] + (3, 3))
        o, vo, w = st[..., 9:12], st[..., 12:15], st[..., 15:18]
        r = np.einsum("...ij,j->...i", R, pl)
        x, xd = o + r, vo + _cross(w, r)
        if a is None:
            return PointKinematics(x, xd, None)
        kin = self._body_kin(q, v, a, self.params)
        kin = kin.reshape(kin.shape[:-1] + (nb, 15))[..., b, :]
        c, ac, alpha = kin[..., :3], kin[..., 6:9], kin[..., 12:15]
        rc = x - c
        return PointKinematics(x, xd, ac + _cross(alpha, rc) + _cross(w, _cross(w, rc)))

    # -- energies and the Hamiltonian form ------------------------------------------------------
    def kinetic_energy(self, q, v, *, threads=None):
        """T = ½ vᵀ M(q) v (J); a float or (N,)."""
        if threads is None:
            return self._energy(q, v, self.params)[..., 0]
        return self._energy(q, v, self.params, threads=threads)[..., 0]

    def potential_energy(self, q, *, threads=None):
        """Gravitational potential V(q) = −Σ mᵢ g·cᵢ (J); a float or (N,)."""
        zero = np.zeros(self.model.nv)
        if threads is None:
            return self._energy(q, zero, self.params)[..., 1]
        return self._energy(q, zero, self.params, threads=threads)[..., 1]

    def hamiltonian(self, q, p):
        """H(q, p) = ½ pᵀ M(q)⁻¹ p + V(q) with canonical momenta p = M v."""
        return self._H(q, p, self.params)[..., 0]

    def hamilton(self, q, p, tau=None):
        """Hamilton's equations: (q̇, ṗ) = (∂H/∂p, τ − ∂H/∂q)."""
        tau = np.zeros(self.model.nv) if tau is None else tau
        return self._ham(q, p, tau, self.params)

    def momenta(self, q, v) -> np.ndarray:
        """Canonical momenta p = M(q) v; (nv,) or (N, nv)."""
        n = self.model.nv
        v = _float_array(v, "momenta", "v", f"({n},) or (N, {n})")
        if v.ndim not in (1, 2) or v.shape[-1] != n:
            raise ValueError(f"momenta: v must have shape ({n},) or (N, {n}); got {v.shape}")
        M = self.mass_matrix(q)
        if M.ndim == 3 and v.ndim == 2 and M.shape[0] != v.shape[0]:
            raise ValueError(f"momenta: batch sizes of q ({M.shape[0]}) and v ({v.shape[0]}) disagree")
        return np.einsum("...ij,...j->...i", M, v)

    # -- kinematics ------------------------------------------------------------------------------
    def forward_kinematics(self, q, *, threads=None) -> np.ndarray:
        """World placements of all bodies as 4×4 matrices, (nbody, 4, 4) or (N, nbody, 4, 4)."""
        raw = self._fk(q, self.params) if threads is None else self._fk(q, self.params, threads=threads)
        nb = self.model.nbody
        raw = raw.reshape(raw.shape[:-1] + (nb, 12))
        out = np.zeros(raw.shape[:-1] + (4, 4))
        out[..., :3, :3] = raw[..., :9].reshape(raw.shape[:-1] + (3, 3))
        out[..., :3, 3] = raw[..., 9:]
        out[..., 3, 3] = 1.0
        return out

    def com(self, q, *, threads=None) -> np.ndarray:
        """Whole-body centre of mass in the world frame, (3,) or (N, 3)."""
        if threads is None:
            return self._com(q, self.params)
        return self._com(q, self.params, threads=threads)

    def _joint_kernel(self, kind: str, sequence, joint) -> Any:
        from .body.charts import check_sequence

        if joint is not None:
            if joint not in self.model.joint_names:
                raise KeyError(f"no joint named {joint!r}")
            seq = self.model.joint_sequence[self.model.joint_names.index(joint)]
            if sequence is not None and sequence != seq:
                raise ValueError(f"joint {joint!r} uses the sequence {seq!r}, not {sequence!r}")
        else:
            seq = check_sequence("xyz" if sequence is None else sequence)
        return self.library["joint_X" if kind == "X" and seq == "xyz" else
                            "joint_S" if seq == "xyz" else f"joint_{seq}_{kind}"]

    def joint_transform(self, q6, sequence: str | None = None, joint: str | None = None) -> np.ndarray:
        """4×4 transform (A, a) of a full SE(3) joint at [x, y, z, q_rx, q_ry, q_rz] (sympy-printed
        kernel), in the chart ``sequence`` (default ``"xyz"``) or the named ``joint``'s."""
        out = self._joint_kernel("X", sequence, joint)(q6)
        return out.reshape(out.shape[:-1] + (4, 4))

    def joint_motion_subspace(self, q6, sequence: str | None = None, joint: str | None = None) -> np.ndarray:
        """6×6 motion subspace S(q) of a full SE(3) joint, child frame, rows (v, ω), in the chart
        ``sequence`` (default ``"xyz"``) or the named ``joint``'s."""
        out = self._joint_kernel("S", sequence, joint)(q6)
        return out.reshape(out.shape[:-1] + (6, 6))

    def standing_pose(self) -> np.ndarray:
        """The reference configuration: every coordinate zero (the subject's standing pose)."""
        return np.zeros(self.model.nq)

    def seated_pose(self) -> np.ndarray:
        """A seated configuration of the default skeleton: hips and knees at 95°, trunk upright,
        arms resting, soles on z = 0 (:func:`hbe_sym.body.subject.seated_pose`)."""
        from .body.subject import seated_pose

        try:
            return seated_pose(self.model)
        except KeyError as e:
            raise ModelError(str(e.args[0])) from None

    # -- subjects and exports ---------------------------------------------------------------------
    def with_subject(self, other) -> "CompiledModel":
        """The same compiled code with another subject's parameters (no recompile).

        ``other`` is a Subject, a Model or a file; its topology must equal this one's.
        """
        new = load_model(other)
        if new.topology_key() != self.model.topology_key():
            raise ModelError("with_subject needs the same topology (bodies, parents, free coordinates); "
                             "this subject differs: call hbe_sym.build() for it instead")
        return CompiledModel(new, self.library)

    def to_urdf(self, path, **kw):
        """Write the model as URDF (chains of 1-DOF joints named after the coordinates)."""
        from .io.export import to_urdf

        return to_urdf(self.model, path, **kw)

    def to_mjcf(self, path, **kw):
        """Write the model as MuJoCo MJCF (hinge and slide joints in the model's order)."""
        from .io.export import to_mjcf

        return to_mjcf(self.model, path, **kw)


def _cross(a, b) -> np.ndarray:
    """a × b over the last axis (broadcast); several times faster than np.cross on small arrays."""
    a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2]
    b1, b2, b3 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1], axis=-1)


class PointKinematics(NamedTuple):
    """A point's world position (m), velocity (m/s) and acceleration (m/s², None unless asked)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: Any


@dataclass(frozen=True)
class ExternalForce:
    """An external force as a force plate gives it: a force and a free moment at a point.

    Parameters
    ----------
    body : the body (or fixed frame) it acts on.
    force : (3,) or (N, 3) N.
    point : (3,) or (N, 3) m, where it acts (a centre of pressure), or the name of a point on
        the body.
    moment : (3,) or (N, 3) N m, the free moment (a couple; a force plate's T_z about its
        vertical), default 0.
    frame : ``"world"`` (force, moment and point in world axes; the default) or ``"body"``
        (in the body's, or the named frame's, axes and coordinates).

    The conversion to the body wrench the dynamics takes (force first, body axes, about the body
    origin) is :meth:`CompiledModel.external_wrenches`: exact, done once per call.
    """

    body: str
    force: Any
    point: Any
    moment: Any = (0.0, 0.0, 0.0)
    frame: str = "world"

    def __post_init__(self):
        if not isinstance(self.body, str):
            raise ValueError(f"ExternalForce: body must be a body name, got {self.body!r}")
        if self.frame not in ("world", "body"):
            raise ValueError(f"{self.describe()}: frame must be \"world\" or \"body\", got {self.frame!r}")
        batch = ()
        for key in ("force", "point", "moment"):
            val = getattr(self, key)
            if key == "point" and isinstance(val, str):
                continue
            arr = _float_array(val, self.describe(), key, "(3,) or (N, 3)")
            if arr.ndim not in (1, 2) or arr.shape[-1] != 3:
                raise ValueError(f"{self.describe()}: {key} must have shape (3,) or (N, 3); got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                bad = np.argwhere(~np.isfinite(arr))[0]
                raise ValueError(f"{self.describe()}: {key} has a non-finite entry {arr[tuple(bad)]} at index "
                                 f"{tuple(int(k) for k in bad)}")
            try:
                batch = np.broadcast_shapes(batch, arr.shape[:-1])
            except ValueError:
                raise ValueError(f"{self.describe()}: {key} has {arr.shape[0]} samples, the others "
                                 f"{batch[0]}") from None
            arr = arr.copy()
            arr.setflags(write=False)
            object.__setattr__(self, key, arr)
        object.__setattr__(self, "batch_shape", batch)

    def describe(self) -> str:
        return f"ExternalForce(body={self.body!r})"


def _float_array(x, label: str, name: str, expected: str) -> np.ndarray:
    """``x`` as a float64 array, or a TypeError naming the method, the argument and the value."""
    try:
        a = np.asarray(x)
        if a.dtype.kind not in "biuf":
            raise TypeError
        return a.astype(np.float64, copy=False)
    except (TypeError, ValueError):
        r = repr(x)
        raise TypeError(f"{label}: {name} must be an array of real numbers of shape {expected}; got "
                        f"{type(x).__name__} {r if len(r) <= 60 else r[:57] + '...'}") from None


def build(source: Any = None, *, cache=None, force: bool = False, flags=DEFAULT_FLAGS,
          verbose: bool = False) -> CompiledModel:
    """Compile a model (or load it from the cache) and return a :class:`CompiledModel`.

    Parameters
    ----------
    source : None (the default subject), a ``Subject``, a ``Model``, or a path to a ``.toml``
        file holding either a tree (``[[body]]`` tables) or a subject.
    cache : build folder (default ``$HBE_SYM_CACHE``, the checkout's ``generated/``, or
        ``~/.cache/hbe_sym``).  force : rebuild even when cached.  flags : C compiler flags.
    verbose : print build timings.

    Raises
    ------
    hbe_sym.codegen.BuildError : generation or compilation failed (carries the compiler's output).
    hbe_sym.ModelError : the model or subject is invalid.
    """
    t0 = time.perf_counter()
    model = load_model(source)
    lib = build_library(model, cache=cache, force=force, flags=flags, verbose=verbose)
    cm = CompiledModel(model, lib)
    if verbose:
        print(f"[hbe_sym] {model!r}: {'cache hit' if lib.cached else 'built'} in {time.perf_counter() - t0:.2f} s "
              f"({lib.path})")
    return cm
