"""The one description of every packed table the compiled simulator reads and writes.

It lives with the generator because it is the contract of the generated C: the simulator's
template is rendered from it, and the run wing (:mod:`hbe_sym.sim`, :mod:`hbe_sym.control`)
packs its tables with it.

The simulator is one C function with the fixed signature of every generated function; its
inputs are flat float64 arrays: a configuration header and tables of rows. Each table's
columns are named here once. The C template (``templates/sim.c.j2``) is rendered with
:func:`c_definitions`, which turns every table into an ``enum`` of column offsets and a
``*_STRIDE``, so C reads ``m[MUS_F0]`` where Python packs ``MUS.pack(F0=...)``, and the two can
not disagree (``tests/test_layout.py`` checks every packed table against this file).

Tables (rows of ``stride`` floats):

======== ==========================================================================
``CFG``    the run's configuration header (one row)
``COORD``  per coordinate: passive spring, dissipation and range-of-motion barrier
``MUS``    per equivalent muscle: coordinate, direction and Hill–Wilkie constants
``PT``     per body point: body, position in the body frame, contact radius
``PLANE``  per contact plane or patch: frame, origin, normal, extent, Hunt–Crossley constants
``PAIR``   per (point, plane) contact pair
``BELT``   per belt: its path's first node and length, webbing constants
``BNODE``  per belt node: a body point, or an anchor on a frame
``MOT``    per DC motor
``RFX``    per muscle: spinal reflex gains, threshold, delay, reference posture
``FZ``     per fuzzy-controlled coordinate: universes, FAM and rule weights
``TRACK``  per tracked output: coordinate and relative degree
``STATUS`` the run's status record (an output)
``BS``     per body: the body-state row the generated ``body_state`` function writes
``CHART``  per switching joint: its selector, coordinates and two charts (docs/charts.md)
======== ==========================================================================

:func:`coordinate_tables` packs ``COORD`` and ``MUS`` from a Model's physiology.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ..body.model import Model
from ..body.strength import fl_tail
from .families import BODY_KIN_STRIDE, BODY_STATE_STRIDE

__all__ = ["Table", "CFG", "COORD", "MUS", "PT", "PLANE", "PAIR", "BELT", "MOT", "RFX", "FZ", "TRACK", "STATUS",
           "BS", "CHART", "BK", "BNODE", "BELT_MAX_NODES", "BODY_P", "HOOK", "TABLES", "ARGS", "RESULTS", "INTEGRATORS",
           "STATUS_CODES", "c_definitions", "coordinate_tables",
           "table", "PASSIVE_KEYS"]


@dataclass(frozen=True)
class Table:
    """A packed table: named columns (a name, or (name, width) for a block), in order."""

    name: str
    columns: tuple
    doc: str = ""

    @property
    def fields(self) -> tuple:
        """((name, offset, width), ...)."""
        out, off = [], 0
        for c in self.columns:
            name, width = (c, 1) if isinstance(c, str) else c
            out.append((name, off, int(width)))
            off += int(width)
        return tuple(out)

    @property
    def stride(self) -> int:
        return sum(w for _, _, w in self.fields)

    @property
    def names(self) -> tuple:
        return tuple(n for n, _, _ in self.fields)

    def col(self, name: str) -> int:
        """Offset of column ``name``."""
        for n, off, _ in self.fields:
            if n == name:
                return off
        raise KeyError(f"table {self.name} has no column {name!r}; columns are {self.names}")

    def cols(self, name: str) -> slice:
        """The slice of column block ``name``."""
        for n, off, w in self.fields:
            if n == name:
                return slice(off, off + w)
        raise KeyError(f"table {self.name} has no column {name!r}; columns are {self.names}")

    def pack(self, n: int, **columns) -> np.ndarray:
        """An (n, stride) table from every column by name (scalars and (n,) arrays broadcast;
        blocks take (n, width))."""
        missing = [c for c in self.names if c not in columns]
        extra = [c for c in columns if c not in self.names]
        if missing or extra:
            raise KeyError(f"table {self.name}: missing columns {missing}, unknown columns {extra}")
        out = np.zeros((n, self.stride))
        for name, off, w in self.fields:
            val = np.asarray(columns[name], float)
            out[:, off:off + w] = val.reshape(n, w) if (w > 1 and val.size == n * w) else \
                np.broadcast_to(val.reshape(-1, 1) if val.ndim == 1 and w == 1 else val, (n, w))
        return out

    def c_enum(self) -> str:
        """``enum { NAME_COL = offset, ..., NAME_STRIDE = stride };`` (blocks: ``NAME_COL`` is the
        first entry, ``NAME_COL_LEN`` its width)."""
        items = []
        for n, off, w in self.fields:
            items.append(f"{self.name}_{n.upper()} = {off}")
            if w > 1:
                items.append(f"{self.name}_{n.upper()}_LEN = {w}")
        items.append(f"{self.name}_STRIDE = {self.stride}")
        doc = f"/* {self.name}: {self.doc} */\n" if self.doc else ""
        lines, line = [], ""
        for it in items:
            if line and len(line) + len(it) + 2 > 100:
                lines.append(line.rstrip())
                line = ""
            line += it + ", "
        lines.append(line.rstrip(", "))
        return doc + "enum {\n  " + "\n  ".join(lines) + "\n};"


# the configuration header: cfg[CFG_*]
CFG = Table("CFG", (
    "integrator", "h", "duration", "record_every", "rtol", "atol", "hmin", "hmax", "seed_hi", "seed_lo",
    "nstim_t", "ntau_t", "npt", "nplane", "npair", "nbelt", "nframe", "nframe_t", "nmot", "nu_t", "max_steps",
    "noise", "nmus", "nrec", "ecc_n", "fp_tol", "fp_maxit", "ntrack", "nref_t", "c0", "c1",
    "k0", "reflex", "nhist", "nfuzzy", "fuzzy_ngrid", "adapt", "k1", "k2", "settle", "nadapt_p", "adapt_min",
    "jolt", "hook_every", "stream", "nchart", "chart_limit", "bal_omega0", "bal_px", "bal_py",
), "configuration of a run (the seed as two 32-bit halves, exact in doubles)")

COORD = Table("COORD", ("k", "limit", "alpha", "beta", "rmin", "rmax", "rotational", "has_rom", "kmin", "wmin",
                        "kmax", "wmax", "tau"),
              "per coordinate: stiffness k (N/m, N m/rad), translation limit L (m; 0: linear), dissipation "
              "alpha, beta, range of motion [rmin, rmax] (rad), kind (0 translation, 1 rotation), has_rom, "
              "end-of-range barrier K (N m) and width w (rad) at each end, its damping time tau (s)")
MUS = Table("MUS", ("coord", "sign", "F0", "a_rel", "vmax", "gamma", "fl_kind", "q_opt", "fl_width", "fl_min", "fl_u1",
                    "fl_s1"),
            "per muscle: coordinate, sign (+1 pulls positive), F0 (N m), Hill a/F0, v_max (rad/s), Wilkie gamma "
            "(1/s), torque-angle term (hbe_sym.body.strength.force_length): shape (0 flat, 1 cosine, 2 Gaussian), "
            "optimal angle (rad), width, floor, where the floor's tail starts (|q - q_opt|, rad) and its slope there")
PT = Table("PT", ("body", "rx", "ry", "rz", "radius"),
           "per point: body index, position in the body frame (m), radius (m; the contact surface lies "
           "that far from the point, 0 for a point)")
PLANE = Table("PLANE", ("frame", "ox", "oy", "oz", "nx", "ny", "nz", "ux", "uy", "uz", "half_u", "half_v", "depth",
                        "k", "exponent", "damping", "mu"),
              "per plane: frame (-1 world), origin and unit normal (world axes, relative to the frame), unit "
              "in-plane axis u (v = n x u), half extents along u and v (m; 0: unbounded), depth (m; points "
              "deeper than this are not in contact; 0: unbounded), Hunt-Crossley k, exponent, damping c, Coulomb mu")
PAIR = Table("PAIR", ("point", "plane", "v_eps"), "per contact pair: point, plane, friction regularisation (m/s)")
BELT = Table("BELT", ("node0", "nnode", "rest", "slack", "k", "damping"),
             "per belt: first row of its path in the node table (the rows after the BELT rows of the belts "
             "array), number of nodes, rest length (m), slack (m), k (N/m), damping (N s/m)")
BNODE = Table("BNODE", ("point", "frame", "x", "y", "z"),
              "per belt node: body point index (-1: an anchor), anchor frame (-1 world), anchor position "
              "(m, world axes, relative to the frame)")
MOT = Table("MOT", ("coord", "l", "R", "C", "B", "J"),
            "per DC motor: coordinate, inductance, resistance, back-EMF constant, damping, rotor inertia")
RFX = Table("RFX", ("k_length", "k_velocity", "k_golgi", "threshold", "delay", "q_ref"),
            "per muscle: stretch and Golgi reflex gains, length threshold (gamma bias), delay (s), q_ref")
#: membership functions per universe (the paper: NL ... PL)
NMF = 9
FZ = Table("FZ", ("coord", "q_min", "q_max", "v_min", "v_max", "u_min", "u_max", "momentum", ("fam", NMF * NMF),
                  ("weights", NMF * NMF)),
           "per fuzzy joint: coordinate, universes of angle, rate (or momentum) and command, momentum flag, "
           "FAM output indices (9x9), rule weights (9x9)")
TRACK = Table("TRACK", ("coord", "level", "bal_axis", "bal_gain"),
              "per tracked output: coordinate, relative degree (2 forces, 3 muscles), the balance layer's "
              "feed: the horizontal axis of the capture point's error it answers (-1 none, 0 x, 1 y) and the "
              "reference shift per metre of that error (rad/m)")
STATUS = Table("STATUS", ("code", "time", "index", "steps", "rejected", "records", "h_last", "flushed", "switches",
                         "switch_dx", "switch_dv"),
               "the run's status: code (STATUS_CODES), stop time, first bad state entry, steps, rejected steps, "
               "records in the buffer, last step, records handed to the hook before (streaming), chart switches, "
               "the largest change of a body origin's world position (m) and velocity (m/s, angular: rad/s) "
               "at a switch (the switch's own check: zero to rounding)")
BS = Table("BS", (("R", 9), ("o", 3), ("vo", 3), ("w", 3)),
           "per body: rotation rows (body to world), origin (world), origin velocity (world), angular velocity (world)")
assert BS.stride == BODY_STATE_STRIDE
BK = Table("BK", (("com", 3), ("com_v", 3), ("com_a", 3), ("w", 3), ("alpha", 3)),
           "per body and record: centre of mass position, velocity, acceleration, angular velocity, angular "
           "acceleration (world frame)")
assert BK.stride == BODY_KIN_STRIDE
CHART = Table("CHART", ("sel", "coord", ("seq", 3), "eps", ("alt", 3), "eps_alt", "enabled"),
              "per switching joint (docs/charts.md): its selector's index in the parameters, its first rotational "
              "coordinate, the first chart's axes (0 x, 1 y, 2 z, in the order multiplied) and orientation sign, "
              "the second chart's, and whether the run may switch it (0: it stays in its starting chart)")
BODY_P = Table("BODY_P", Model.BODY_FIELDS, "one body's block of the parameter vector (Model.param_vector)")
assert BODY_P.stride == Model.BODY_NP

#: the most nodes (anchors and via points) on one belt's path
BELT_MAX_NODES = 16

TABLES = (CFG, COORD, MUS, PT, PLANE, PAIR, BELT, BNODE, MOT, RFX, FZ, TRACK, STATUS, BS, BK, BODY_P, CHART)

#: the simulator's inputs, in order (arg[ARG_*])
ARGS = ("cfg", "p", "y0", "coord", "mus", "stim", "tau", "pts", "planes", "pairs", "belts", "frames", "noise",
        "mot", "u", "track", "ref", "rfx", "fz", "p_ctrl", "adapt_idx", "hook", "charts")
#: the simulator's outputs, in order (res[RES_*])
RESULTS = ("t", "q", "v", "act", "wrench", "fc", "energy", "work", "cur", "status", "ut", "uf", "st", "th", "bkin",
           "jolt", "chart")

INTEGRATORS = {"rk4": 0, "dopri5": 1, "symplectic": 2, "euler-maruyama": 3, "heun": 4, "euler": 5, "implicit": 6}
#: status codes of a run and what they mean
STATUS_CODES = {0: ("OK", "finished"),
                1: ("NONFINITE", "the state became non-finite (or diverged past 1e100)"),
                2: ("HMIN", "the step size fell below h_min"),
                3: ("MAXSTEPS", "max_steps was reached"),
                4: ("NOCONVERGE", "the symplectic step's fixed-point iteration did not converge"),
                5: ("INTERRUPTED", "it was interrupted (Ctrl-C, or the progress callback asked it to stop)")}
#: what the hook receives: info[HOOK_*]
HOOK = Table("HOOK", ("t", "steps", "records", "flushed", "flush"),
             "the hook's info: time, steps, records in the buffer, records flushed before, 1 if the buffer is full")


def c_definitions() -> str:
    """The C text of every layout: table enums, argument and result indices, integrator and
    status codes, the body-state stride and the parameter-block lengths."""
    parts = [t.c_enum() for t in TABLES + (HOOK,)]
    parts.append("enum { " + ", ".join(f"ARG_{a.upper()} = {k}" for k, a in enumerate(ARGS)) + " };")
    parts.append("enum { " + ", ".join(f"RES_{r.upper()} = {k}" for k, r in enumerate(RESULTS)) + " };")
    parts.append("enum { " + ", ".join(f"INT_{n.upper().replace('-', '_').replace('DOPRI5', 'DOPRI5')} = {c}"
                                       for n, c in INTEGRATORS.items()) + " };")
    parts.append("enum { " + ", ".join(f"ST_{n} = {c}" for c, (n, _) in STATUS_CODES.items()) + " };")
    parts.append("#define BODY_NP BODY_P_STRIDE")
    parts.append(f"#define NMF {NMF}            /* fuzzy membership functions per universe */")
    parts.append(f"#define BELT_MAX_NODES {BELT_MAX_NODES} /* nodes of one belt's path, at most */")
    return "\n".join(parts)


def table(name: str, value, width: int, t_grid: np.ndarray, labels: Sequence[str] | None = None,
          clip: tuple | None = None) -> tuple:
    """A time table (flat ``[t..., values...]``, interpolated linearly in C) and its length, from
    a constant, an array, a callable f(t) (sampled on ``t_grid``), a ``(t, values)`` pair or a
    ``{label: value | callable}`` mapping. ``None`` gives the empty table."""
    if value is None:
        return np.zeros(1), 0
    if isinstance(value, Mapping):
        if labels is None:
            raise ValueError(f"{name}: a mapping needs labels")
        idx = {n: k for k, n in enumerate(labels)}
        bad = [k for k in value if k not in idx]
        if bad:
            raise ValueError(f"{name}: unknown names {bad[:5]}")
        items = dict(value)

        def fn(t):
            out = np.zeros(width)
            for k, v in items.items():
                out[idx[k]] = v(t) if callable(v) else v
            return out

        value = fn
    if callable(value):
        vals = np.array([np.broadcast_to(np.asarray(value(t), float), (width,)) for t in t_grid])
        ts = t_grid
    elif isinstance(value, tuple) and len(value) == 2:
        ts = np.asarray(value[0], float)
        vals = np.asarray(value[1], float).reshape(len(ts), width)
        if np.any(np.diff(ts) <= 0):
            raise ValueError(f"{name}: table times must increase")
    else:
        vals = np.broadcast_to(np.asarray(value, float), (width,))[None, :].copy()
        ts = np.zeros(1)
    if not np.all(np.isfinite(vals)):
        raise ValueError(f"{name}: non-finite values")
    if clip is not None and (vals.min() < clip[0] or vals.max() > clip[1]):
        raise ValueError(f"{name}: values must lie in [{clip[0]}, {clip[1]}], got [{vals.min()}, {vals.max()}]")
    return np.concatenate([ts, vals.ravel()]), len(ts)


#: what ``Simulator(passive=...)`` may override, per coordinate
PASSIVE_KEYS = ("stiffness", "damping", "beta", "limit", "range_min", "range_max", "rom_k_min", "rom_w_min",
                "rom_k_max", "rom_w_max", "rom_tau", "F0_pos", "F0_neg", "b_pos", "b_neg", "v_max_pos", "v_max_neg",
                "gamma_pos", "gamma_neg", "fl_kind_pos", "fl_kind_neg", "q_opt_pos", "q_opt_neg", "fl_width_pos",
                "fl_width_neg", "fl_min_pos", "fl_min_neg")
#: the muscle keys of PASSIVE_KEYS (Model.MUSCLE_FIELDS): the torque-angle ones after Hill's and Wilkie's
_MUSCLE_KEYS = ("F0", "b", "v_max", "gamma", "fl_kind", "q_opt", "fl_width", "fl_min")


def coordinate_tables(m: Model, passive: Mapping | None = None) -> tuple:
    """(``COORD`` table (nv, stride), ``MUS`` table (nmuscle, stride), muscle names) from the
    Model's physiology, with ``passive`` overriding any of :data:`PASSIVE_KEYS` per coordinate
    (a scalar or an (nv,) array; the muscle keys apply to rotations)."""
    passive = dict(passive or {})
    unknown = sorted(set(passive) - set(PASSIVE_KEYS))
    if unknown:
        import difflib

        hints = {k: difflib.get_close_matches(k, PASSIVE_KEYS, n=1) for k in unknown}
        raise ValueError("passive: unknown keys " + ", ".join(
            f"{k!r}" + (f" (did you mean {hints[k][0]!r}?)" if hints[k] else "") for k in unknown)
            + f"; known keys are {list(PASSIVE_KEYS)}")
    n = m.nv
    rotational = m.coord_rotational
    per = m.joint_muscle[m.joint_dofmask]  # (nv, 2 directions, Model.MUSCLE_FIELDS)
    model_value = {"stiffness": m.coord_stiffness, "damping": m.coord_damping, "beta": m.coord_beta,
                   "limit": m.coord_limit, "range_min": m.coord_range[:, 0], "range_max": m.coord_range[:, 1]}
    # the end-of-range barriers [K, w, tau] per end (min, max); one damping time per coordinate
    # (the larger of the two ends': a Model fills them alike)
    er = m.coord_end_range
    model_value.update(rom_k_min=er[:, 0, 0], rom_w_min=er[:, 0, 1], rom_k_max=er[:, 1, 0], rom_w_max=er[:, 1, 1],
                       rom_tau=np.maximum(er[:, 0, 2], er[:, 1, 2]))
    for d, dn in enumerate(("pos", "neg")):
        for f, fn in enumerate(_MUSCLE_KEYS):
            model_value[f"{fn}_{dn}"] = per[:, d, f]

    def get(key):
        if key in passive:
            val = np.asarray(passive[key], float)
            if val.ndim > 1 or (val.ndim == 1 and val.shape != (n,)):
                raise ValueError(f"passive {key}: give a scalar or ({n},) values, got shape {val.shape}")
            return np.broadcast_to(val, (n,)).copy()
        return np.array(model_value[key], float)

    k, c, beta = get("stiffness"), get("damping"), get("beta")
    limit, rmin, rmax = get("limit"), get("range_min"), get("range_max")
    for nm, arr in (("stiffness", k), ("damping", c), ("beta", beta)):
        bad = np.flatnonzero(~np.isfinite(arr) | (arr < 0))
        if bad.size:
            raise ValueError(f"passive {nm} must be non-negative and finite; {m.coordinate_names[bad[0]]} has "
                             f"{arr[bad[0]]}")
    limit = np.where(rotational | ~np.isfinite(limit), np.inf, limit)
    rmin = np.where(np.isfinite(rmin), rmin, -np.inf)
    rmax = np.where(np.isfinite(rmax), rmax, np.inf)
    has_rom = rotational & np.isfinite(rmin) & np.isfinite(rmax) & (rmax - rmin < 2 * np.pi - 1e-9)
    bad = np.flatnonzero(has_rom & (rmin >= rmax))
    if bad.size:
        raise ValueError(f"range_min must be below range_max; {m.coordinate_names[bad[0]]} has "
                         f"[{rmin[bad[0]]}, {rmax[bad[0]]}]")
    rom = {key: get(key) for key in ("rom_k_min", "rom_w_min", "rom_k_max", "rom_w_max", "rom_tau")}
    for key, arr in rom.items():
        ok = np.isfinite(arr) & ((arr > 0) if key.startswith("rom_w") else (arr >= 0))
        bad = np.flatnonzero(has_rom & ~ok)
        if bad.size:
            raise ValueError(f"passive {key} must be {'positive' if key.startswith('rom_w') else 'non-negative'} and "
                             f"finite; {m.coordinate_names[bad[0]]} has {arr[bad[0]]}")
    coord = COORD.pack(n, k=k, limit=np.where(np.isfinite(limit), limit, 0.0), alpha=c, beta=beta,
                       rmin=np.where(has_rom, rmin, 0.0), rmax=np.where(has_rom, rmax, 0.0),
                       rotational=rotational.astype(float), has_rom=has_rom.astype(float),
                       kmin=np.where(has_rom, rom["rom_k_min"], 0.0), wmin=np.where(has_rom, rom["rom_w_min"], 1.0),
                       kmax=np.where(has_rom, rom["rom_k_max"], 0.0), wmax=np.where(has_rom, rom["rom_w_max"], 1.0),
                       tau=np.where(has_rom, rom["rom_tau"], 0.0))
    # two equivalent muscles per rotation, positive first
    cols = {f: [] for f in MUS.names}
    names = []
    for i in np.flatnonzero(rotational):
        cn = m.coordinate_names[i]
        for d, sgn in (("pos", 1.0), ("neg", -1.0)):
            F0, b, vmax, gamma = (get(f"{f}_{d}")[i] for f in ("F0", "b", "v_max", "gamma"))
            F0 = 0.0 if not np.isfinite(F0) else F0
            if not (F0 >= 0 and vmax > 0 and b > 0 and gamma > 0):
                raise ValueError(f"muscle {cn}.{d}: F0 >= 0, v_max, b, gamma > 0 required "
                                 f"(got F0 {F0}, b {b}, v_max {vmax}, gamma {gamma})")
            kind, q_opt, width, fmin = (get(f"{f}_{d}")[i] for f in ("fl_kind", "q_opt", "fl_width", "fl_min"))
            if kind not in (0.0, 1.0, 2.0) or (kind > 0 and not (width > 0 and 0 < fmin < 0.5 and
                                                                  np.isfinite(q_opt))):
                raise ValueError(f"muscle {cn}.{d}: torque-angle term fl_kind {kind} (0, 1 or 2), q_opt {q_opt}, "
                                 f"fl_width {width} (> 0), fl_min {fmin} (in (0, 0.5)) is not valid")
            u1, s1 = fl_tail(int(kind), width, fmin)
            for f, val in zip(MUS.names, (i, sgn, F0, b / vmax, vmax, gamma, kind, q_opt, width, fmin,
                                          u1 if np.isfinite(u1) else 0.0, s1)):
                cols[f].append(val)
            names.append(f"{cn}.{d}")
    mus = MUS.pack(len(names), **cols) if names else np.zeros((0, MUS.stride))
    return coord, mus, tuple(names)
