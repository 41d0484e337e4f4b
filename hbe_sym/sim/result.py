"""The arrays a simulation run returns, their tables and their file format.

File format ``hbe-sym-result``, version 1
-----------------------------------------
:meth:`Result.save` writes a NumPy ``.npz`` archive (a zip of ``.npy`` files, optionally
deflate-compressed) readable with ``numpy.load(path, allow_pickle=False)``; no member is a
pickle. Members, T samples (shapes as stored; dtype as recorded, float64 from the simulator):

============== ====================== ========= ===========================================
member         shape                  unit      content
============== ====================== ========= ===========================================
t              (T,)                   s         sample times
q              (T, nq)                m, rad    coordinates, ``coordinate_names`` order
v              (T, nv)                m/s, rad/s coordinate rates, same order
activation     (T, nmuscle)           1         muscle active states, ``muscle_names`` order
joint_wrench   (T, njoint, 6)         N, N m    fx fy fz mx my mz per joint, ``joint_names``
contact_force  (T, npoint, 3)         N         world x y z per point, ``point_names``
energy         (T,)                   J         mechanical energy T + V
work           (T,)                   J         non-gravitational work since t[0]
motor_current  (T, nmotor)            A         DC-motor currents (nmotor may be 0)
body_com ...   (T, nbody, 3)          m, m/s,   optional: each body's centre of mass position,
                                      m/s², rad velocity and acceleration, angular velocity and
                                                acceleration (world); ``body_names`` order
joint_jolt     (T, njoint, 6)         N/s, N m/s optional: the joint wrenches' time rate
charts         (T, nswitching)        –         optional: the chart (0 first, 1 second) of each
                                                switching joint's coordinates in q and v
                                                (``info["charts"]`` names the joints)
saturated      (T, ntrack)            –         optional: 1 where a muscle-driven tracked output
                                                is saturated, else 0
meta           () unicode string      –         JSON document, below
============== ====================== ========= ===========================================

``meta`` is a JSON object: ``{"format": "hbe-sym-result", "version": 1, "coordinate_names":
[...], "joint_names": [...], "muscle_names": [...], "point_names": [...], "info": {...}}``.
``info`` must be JSON-serialisable (numpy scalars and arrays are converted to numbers and
lists; tuples come back as lists). A reader refuses a file whose ``format`` is not
``hbe-sym-result`` or whose ``version`` it does not know (:class:`ResultFormatError`).
"""

from __future__ import annotations

import difflib
import json
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.lib.npyio import NpzFile

__all__ = ["Result", "ResultFormatError", "FORMAT_NAME", "FORMAT_VERSION"]

#: the ``format`` entry of a saved result's ``meta``
FORMAT_NAME = "hbe-sym-result"
#: the ``version`` entry this module writes and reads
FORMAT_VERSION = 1

#: the array fields, in file order
ARRAY_FIELDS = ("t", "q", "v", "activation", "joint_wrench", "contact_force", "energy", "work",
                "motor_current")
#: controller records: saved when non-empty, optional on load (empty (T, 0) when absent)
OPTIONAL_FIELDS = ("stimulation", "control_torque", "fuzzy_torque", "adaptive_estimate", "charts", "saturated")
#: per-body records (T, nbody, k): saved when non-empty, optional on load
OPTIONAL_BODY_FIELDS = {"body_com": 3, "body_com_velocity": 3, "body_com_acceleration": 3,
                        "body_angular_velocity": 3, "body_angular_acceleration": 3, "joint_jolt": 6}
NAME_FIELDS = ("coordinate_names", "joint_names", "muscle_names", "point_names")
OPTIONAL_NAME_FIELDS = ("tracked_names", "fuzzy_names", "body_names")
WRENCH_COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")
FORCE_AXES = ("x", "y", "z")
#: quantities of :meth:`Result.to_dataframe`
DATAFRAME_QUANTITIES = ARRAY_FIELDS[1:] + ("all",)


class ResultFormatError(ValueError):
    """A file that is not a readable ``hbe-sym-result`` archive, or inconsistent arrays."""


def read_json_document(path: Path, fmt: str, version: int, error=ValueError, what: str = "document") -> dict:
    """The JSON object in ``path`` whose ``"format"`` and ``"version"`` are ``fmt`` and
    ``version``; else ``error`` (a ValueError subclass) naming the file."""
    try:
        doc = json.loads(Path(path).read_text())
    except ValueError as e:
        raise error(f"{path}: not a JSON document ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != fmt or doc.get("version") != version:
        raise error(f"{path}: not an {fmt} version {version} {what}")
    return doc


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (set, frozenset)):
        return sorted(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"Result.info value {o!r} of type {type(o).__name__} is not JSON-serialisable")


def _pandas():
    try:
        import pandas as pd
    except ImportError:
        raise ImportError("Result.to_dataframe needs pandas (an optional dependency of hbe_sym): "
                          "pip install 'pandas>=2.0'") from None
    return pd


@dataclass
class Result:
    """Recorded samples of one run (all SI; T samples).

    Attributes
    ----------
    t : (T,) s.
    q, v : (T, nq), (T, nv) coordinates and rates, in ``coordinate_names`` order.
    activation : (T, nmuscle) muscle active states μ/A ∈ [0, 1]; muscles are ordered
        ``muscle_names`` (two per rotational coordinate: ``<coord>.pos``, ``<coord>.neg``).
    joint_wrench : (T, njoint, 6) the wrench each joint transmits from parent to child,
        force then torque, at the child origin in joint-frame axes.
    contact_force : (T, npoint, 3) world-frame force on each contact point (ground, seat, ...).
    energy : (T,) mechanical energy T + V (J).
    work : (T,) work done on the body by all non-gravitational forces since t[0] (J); the
        energy balance is ``energy - energy[0] == work``.
    motor_current : (T, nmotor) DC-motor currents (A), empty when no motor is attached.
    body_com, body_com_velocity, body_com_acceleration : (T, nbody, 3) each body's centre of
        mass in the world: position (m), velocity (m/s), acceleration (m/s²), exact (from the
        recorded state and the dynamics' acceleration, not differenced); ``body_names`` order.
    body_angular_velocity, body_angular_acceleration : (T, nbody, 3) rad/s, rad/s², world axes.
    joint_jolt : (T, njoint, 6) the SE(3)-jolt: the time rate of ``joint_wrench`` (force rate
        N/s, then torque rate N m/s, joint-frame axes), when the run recorded it
        (``Simulator.run(record_jolt=True)``); empty otherwise.
    coordinate_names, joint_names, muscle_names, point_names : labels of the columns.
    info : run metadata (integrator, steps taken, rejected steps, seed, wall time, status).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    activation: np.ndarray
    joint_wrench: np.ndarray
    contact_force: np.ndarray
    energy: np.ndarray
    work: np.ndarray
    motor_current: np.ndarray
    coordinate_names: tuple = ()
    joint_names: tuple = ()
    muscle_names: tuple = ()
    point_names: tuple = ()
    info: dict = field(default_factory=dict)
    #: (T, nmuscle) the stimulation the muscles received (command plus spinal reflexes)
    stimulation: np.ndarray | None = None
    #: (T, ntrack) the cerebellar tracking controller's generalized forces on its coordinates
    control_torque: np.ndarray | None = None
    #: (T, nfuzzy) the cortical fuzzy controller's torques
    fuzzy_torque: np.ndarray | None = None
    #: (T, ntrack) the adaptive tracking controller's estimates of the output disturbances
    adaptive_estimate: np.ndarray | None = None
    #: (T, nswitching) the chart each switching joint's coordinates are in at each record (0: its
    #: first chart, 1: its second; ``info["charts"]`` names the joints, their first rotational
    #: coordinate and their two sequences); :meth:`q_in_chart` converts q to one chart
    charts: np.ndarray | None = None
    #: (T, ntrack) 1 where a muscle-driven tracked output is saturated at the record: its demand
    #: lies beyond what its muscles can give (``Tracking(allocation="bounded")``: the bounded
    #: allocation holds it at a bound), else 0 (force-driven outputs: always 0)
    saturated: np.ndarray | None = None
    tracked_names: tuple = ()
    fuzzy_names: tuple = ()
    body_com: np.ndarray | None = None
    body_com_velocity: np.ndarray | None = None
    body_com_acceleration: np.ndarray | None = None
    body_angular_velocity: np.ndarray | None = None
    body_angular_acceleration: np.ndarray | None = None
    joint_jolt: np.ndarray | None = None
    body_names: tuple = ()

    def __post_init__(self):
        T = len(self.t)
        for k in OPTIONAL_FIELDS:
            if getattr(self, k) is None:
                setattr(self, k, np.zeros((T, 0)))
        for k, w in OPTIONAL_BODY_FIELDS.items():
            if getattr(self, k) is None:
                setattr(self, k, np.zeros((T, 0, w)))

    def body_motion(self, body: str) -> dict:
        """One body's recorded motion in the world: ``{"com", "com_velocity", "com_acceleration",
        "angular_velocity", "angular_acceleration"}``, each (T, 3) (m, m/s, m/s², rad/s, rad/s²)."""
        names = list(self.body_names)
        if body not in names:
            close = difflib.get_close_matches(body, names, n=3, cutoff=0.6)
            raise KeyError(f"no recorded body {body!r}" + (f"; did you mean {', '.join(close)}?" if close else ""))
        i = names.index(body)
        return {"com": self.body_com[:, i], "com_velocity": self.body_com_velocity[:, i],
                "com_acceleration": self.body_com_acceleration[:, i],
                "angular_velocity": self.body_angular_velocity[:, i],
                "angular_acceleration": self.body_angular_acceleration[:, i]}

    def __len__(self) -> int:
        return len(self.t)

    def saturated_share(self) -> float:
        """The share of (record, tracked output) pairs saturated (:attr:`saturated`), over the
        muscle-driven outputs (``info["tracked_levels"]`` 3); nan for a run without them."""
        s = np.asarray(self.saturated)
        levels = self.info.get("tracked_levels")
        if levels is not None and s.ndim == 2 and len(levels) == s.shape[1]:
            s = s[:, np.asarray(levels) == 3]
        return float(s.mean()) if s.size else float("nan")

    # -- switching charts -------------------------------------------------------------------------
    def in_chart(self, chart: int = 0) -> tuple:
        """(q, v), (T, nq) and (T, nv) copies, with every switching joint's angles and rates in
        its first (``chart=0``) or second (``chart=1``) chart at every record, so that an angle
        plots continuously across the run's switches (docs/charts.md). The conversion keeps the
        joint's rotation and child-frame angular velocity (:func:`hbe_sym.body.charts.convert_chart`);
        the first and last angles continue across whole turns from record to record. A chart
        singular at a record (its middle angle at ±90°) gives non-finite rates there."""
        from ..body.charts import convert_chart

        if chart not in (0, 1):
            raise ValueError(f"chart must be 0 (first) or 1 (second), got {chart!r}")
        q, v = np.array(self.q, float), np.array(self.v, float)
        info = self.info.get("charts") or {}
        cur = np.asarray(self.charts)
        for k, (o, seq, alt) in enumerate(zip(info.get("coordinate", ()), info.get("sequence", ()),
                                              info.get("sequence_alt", ()))):
            target = (seq, alt)[chart]
            near = None
            for i in range(len(q)):
                have = int(cur[i, k]) if cur.shape[1] > k else 0
                sl = slice(o, o + 3)
                if have != chart:
                    with np.errstate(all="ignore"):
                        q[i, sl], v[i, sl] = convert_chart(q[i, sl], v[i, sl], (seq, alt)[have], target, near=near)
                near = q[i, sl].copy()
        return q, v

    def q_in_chart(self, chart: int = 0) -> np.ndarray:
        """(T, nq) the coordinates with every switching joint in its first (``chart=0``) or second
        chart at every record (:meth:`in_chart`)."""
        return self.in_chart(chart)[0]

    # -- consistency -------------------------------------------------------------------------------
    def check(self) -> None:
        """Raise :class:`ResultFormatError` unless the arrays and names have consistent shapes."""
        T = np.shape(self.t)
        if len(T) != 1:
            raise ResultFormatError(f"t must be 1-D (T,), got shape {T}")
        T = T[0]
        ndim = {"q": 2, "v": 2, "activation": 2, "joint_wrench": 3, "contact_force": 3, "energy": 1,
                "work": 1, "motor_current": 2}
        ndim.update({k: 2 for k in OPTIONAL_FIELDS if np.size(getattr(self, k))})
        ndim.update({k: 3 for k in OPTIONAL_BODY_FIELDS if np.size(getattr(self, k))})
        for name, nd in ndim.items():
            shp = np.shape(getattr(self, name))
            if len(shp) != nd or shp[0] != T:
                raise ResultFormatError(f"{name} has shape {shp}; expected {nd}-D with T = {T} rows")
        if self.joint_wrench.shape[2] != 6:
            raise ResultFormatError(f"joint_wrench has shape {self.joint_wrench.shape}; expected (T, njoint, 6)")
        if self.contact_force.shape[2] != 3:
            raise ResultFormatError(f"contact_force has shape {self.contact_force.shape}; expected (T, npoint, 3)")
        for names, arr, axis in (("coordinate_names", "q", 1), ("muscle_names", "activation", 1),
                                 ("joint_names", "joint_wrench", 1), ("point_names", "contact_force", 1)):
            lab = getattr(self, names)
            n = getattr(self, arr).shape[axis]
            if len(lab) and len(lab) != n:
                raise ResultFormatError(f"{names} has {len(lab)} labels for {n} columns of {arr}")

    # -- access -----------------------------------------------------------------------------------
    def coordinate(self, name: str):
        """(t, q, v) of one coordinate: three (T,) views into the arrays."""
        names = list(self.coordinate_names)
        try:
            i = names.index(name)
        except ValueError:
            close = difflib.get_close_matches(name, names, n=3, cutoff=0.6)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise KeyError(f"no coordinate named {name!r}{hint}") from None
        return self.t, self.q[:, i], self.v[:, i]

    def slice(self, t0: float | None = None, t1: float | None = None) -> "Result":
        """The samples with t0 ≤ t ≤ t1 (``None``: open end), as a new Result of copies.

        ``work`` is re-based to the first kept sample, so ``energy - energy[0] == work`` still
        holds; ``info`` is copied and gains ``"slice": [t0, t1]``.
        """
        t = np.asarray(self.t)
        keep = np.ones(t.shape, bool)
        if t0 is not None:
            keep &= t >= t0
        if t1 is not None:
            keep &= t <= t1
        idx = np.flatnonzero(keep)
        if idx.size == 0:
            raise ValueError(f"no samples in [{t0}, {t1}] s (the run covers "
                             + (f"[{t[0]:g}, {t[-1]:g}] s)" if t.size else "nothing)"))
        arrays = {k: np.array(getattr(self, k)[idx]) for k in ARRAY_FIELDS}
        arrays.update({k: np.array(getattr(self, k)[idx]) for k in OPTIONAL_FIELDS + tuple(OPTIONAL_BODY_FIELDS)
                       if np.size(getattr(self, k))})
        arrays["work"] = arrays["work"] - arrays["work"][0]
        info = dict(self.info)
        info["slice"] = [None if t0 is None else float(t0), None if t1 is None else float(t1)]
        return replace(self, **arrays, info=info)

    def summary(self) -> str:
        """A few lines: samples, time span, sizes, energy balance, peak forces, run status."""
        T = len(self)
        lines = [f"Result: {T} samples"
                 + (f", t = {self.t[0]:.6g} .. {self.t[-1]:.6g} s" if T else "")
                 + (f" (mean dt {np.mean(np.diff(self.t)):.3g} s)" if T > 1 else "")]
        lines.append(f"  nq = {self.q.shape[1]}, nv = {self.v.shape[1]}, muscles = {self.activation.shape[1]}, "
                     f"joints = {self.joint_wrench.shape[1]}, contact points = {self.contact_force.shape[1]}, "
                     f"motors = {self.motor_current.shape[1]}")
        if T:
            dE = self.energy[-1] - self.energy[0]
            resid = np.max(np.abs(self.energy - self.energy[0] - self.work))
            lines.append(f"  energy {self.energy[0]:.6g} -> {self.energy[-1]:.6g} J (change {dE:.3g} J, "
                         f"work {self.work[-1]:.3g} J, max |balance residual| {resid:.3g} J)")
            if self.joint_wrench.shape[1]:
                f = np.linalg.norm(self.joint_wrench[:, :, :3], axis=2)
                j, k = np.unravel_index(np.argmax(f), f.shape)
                lab = self.joint_names[k] if len(self.joint_names) else str(k)
                lines.append(f"  peak joint force {f[j, k]:.4g} N at {lab!r}, t = {self.t[j]:.4g} s")
            if self.contact_force.shape[1]:
                f = np.linalg.norm(self.contact_force, axis=2).sum(axis=1)
                j = int(np.argmax(f))
                lines.append(f"  peak total contact force {f[j]:.4g} N at t = {self.t[j]:.4g} s")
        if self.info:
            keys = ("integrator", "status", "steps", "rejected", "seed", "wall_time")
            shown = ", ".join(f"{k} = {self.info[k]:.4g}" if isinstance(self.info[k], float)
                              else f"{k} = {self.info[k]}" for k in keys if k in self.info)
            if shown:
                lines.append("  " + shown)
        return "\n".join(lines)

    # -- plots ------------------------------------------------------------------------------------
    def plot(self, what: str = "angles", joints=None, levels=None, points=None, pulse=None,
             body_weight: float | None = None, ax=None):
        """A matplotlib figure of the run for a quick look (no pyplot, no display: a notebook
        shows the returned Figure; save it with ``fig.savefig(path)``).

        Parameters
        ----------
        what : ``"angles"`` / ``"rates"`` (joint angles in deg, rates in deg/s, of ``joints``:
            joint names, giving their rotations, or coordinate names; translations in mm),
            ``"reactions"`` (the reaction force from each surface: feet, seat pan, backrest,
            headrest, the rest, or of the named ``points``), ``"spine"`` (compression, shear and
            bending moment per level of ``levels``), ``"jolts"`` (the SE(3)-jolt's magnitudes
            per joint of ``joints``; runs with ``record_jolt=True``), ``"energy"`` (the energy
            balance), or an injury criterion: ``"HIC15"``, ``"HIC36"``, ``"Nij"``, ``"neck"``,
            ``"lumbar"``, ``"DRI"`` (its curve with the threshold, and the published risk curve
            with the run's value; ``"DRI"`` needs ``pulse=(t, a)``, the seat's acceleration
            along the spine, m/s²).
        body_weight : N; reaction forces in body weights instead of kN.
        ax : a matplotlib Axes to draw into (or a sequence of as many as the figure has panels).

        Returns
        -------
        matplotlib.figure.Figure

        The figures are those of the scenario reports (:mod:`hbe_sym.report.figures`).
        """
        from ..report import figures as F

        plots = {
            "angles": lambda: F.joint_coordinates(self, joints, rates=False, ax=ax),
            "rates": lambda: F.joint_coordinates(self, joints, rates=True, ax=ax),
            "reactions": lambda: F.reaction_forces(self, points, body_weight, ax=ax),
            "spine": lambda: F.spine_loads(self, levels, ax=ax),
            "jolts": lambda: F.joint_jolts(self, joints, ax=ax),
            "energy": lambda: F.energy_balance(self, ax=ax),
        }
        plots.update({c: (lambda c=c: F.criterion(self, c, pulse=pulse, ax=ax)) for c in F.CRITERIA})
        if what not in plots:
            raise ValueError(f"Result.plot: what = {what!r}; expected one of {', '.join(plots)}")
        if not len(self):
            raise ValueError("Result.plot: the run has no samples")
        fig = plots[what]()
        if fig is None:
            need = {"reactions": "contact forces (a run with contact points)",
                    "jolts": "the SE(3)-jolt (Simulator.run(record_jolt=True))",
                    "HIC15": "the head's acceleration (a body named 'head')",
                    "HIC36": "the head's acceleration (a body named 'head')",
                    "spine": "spinal joints", "lumbar": "lumbar joints",
                    "Nij": "the upper neck (joint C0_C1)", "neck": "the upper neck (joint C0_C1)"}
            raise ValueError(f"Result.plot({what!r}): the run has no {need.get(what, 'such channel')}")
        return fig

    # -- tables -----------------------------------------------------------------------------------
    def _labels(self, names, n, stem):
        return list(names) if len(names) == n else [f"{stem}{i}" for i in range(n)]

    def to_dataframe(self, what: str = "q"):
        """The samples as a pandas DataFrame indexed by time (index name ``"t"``, s).

        Parameters
        ----------
        what : ``"q"``, ``"v"`` (columns: coordinate names), ``"activation"`` (muscle names),
            ``"joint_wrench"`` (MultiIndex (joint, component) with components
            fx fy fz mx my mz), ``"contact_force"`` (MultiIndex (point, axis), axes x y z),
            ``"energy"``, ``"work"`` (one column), ``"motor_current"`` (``motor0`` ...), or
            ``"all"``: every quantity side by side under a three-level column MultiIndex
            (quantity, name, component), with ``""`` for the levels a quantity lacks, e.g.
            ``("q", "knee_l_rx", "")``, ``("joint_wrench", "knee_l", "fz")``, ``("energy", "", "")``.
            Missing labels become ``<stem><index>``.

        Requires pandas (optional dependency); raises ImportError saying so otherwise.
        """
        pd = _pandas()
        if what not in DATAFRAME_QUANTITIES:
            raise ValueError(f"what = {what!r}: expected one of {', '.join(DATAFRAME_QUANTITIES)}")
        index = pd.Index(np.asarray(self.t), name="t")
        if what == "all":
            blocks, cols = [], []
            for k in ARRAY_FIELDS[1:]:
                a, labels = self._columns(k)
                if a.shape[1] == 0:
                    continue
                blocks.append(a)
                if k in ("energy", "work"):
                    cols.append((k, "", ""))
                else:
                    cols += [(k, lab, "") if isinstance(lab, str) else (k, *lab) for lab in labels]
            data = np.hstack(blocks) if blocks else np.zeros((len(self), 0))
            columns = pd.MultiIndex.from_tuples(cols, names=["quantity", "name", "component"])
            return pd.DataFrame(data, index=index, columns=columns)
        a, labels = self._columns(what)
        if what == "joint_wrench":
            columns = pd.MultiIndex.from_tuples(labels, names=["joint", "component"])
        elif what == "contact_force":
            columns = pd.MultiIndex.from_tuples(labels, names=["point", "axis"])
        else:
            name = {"q": "coordinate", "v": "coordinate", "activation": "muscle",
                    "motor_current": "motor"}.get(what, "quantity")
            columns = pd.Index(labels, name=name, dtype=object)
        return pd.DataFrame(a, index=index, columns=columns)

    def _columns(self, what):
        """(T, ncol) array and column labels (str or tuples) of one quantity."""
        a = np.asarray(getattr(self, what))
        T = len(self)
        if what in ("q", "v"):
            return a, self._labels(self.coordinate_names, a.shape[1], f"{what}")
        if what == "activation":
            return a, self._labels(self.muscle_names, a.shape[1], "muscle")
        if what == "motor_current":
            return a, [f"motor{i}" for i in range(a.shape[1])]
        if what in ("energy", "work"):
            return a.reshape(T, 1), [what]
        if what == "joint_wrench":
            names = self._labels(self.joint_names, a.shape[1], "joint")
            return a.reshape(T, -1), [(j, c) for j in names for c in WRENCH_COMPONENTS]
        if what == "contact_force":
            names = self._labels(self.point_names, a.shape[1], "point")
            return a.reshape(T, -1), [(p, c) for p in names for c in FORCE_AXES]
        raise ValueError(what)  # pragma: no cover

    # -- the viewer -------------------------------------------------------------------------------
    def view(self, path="view.html", model=None, **kw):
        """Write the run's viewer page (one self-contained HTML file animating the body; docs/viewer.md)
        to ``path`` and return its path: :func:`hbe_sym.viewer.write_view` with ``model`` the
        CompiledModel, Model or Subject the run used (None: the default subject) and its options
        (``environment``, ``force_scale``, ``title``, ``every``, ``play``)."""
        from ..viewer import write_view

        return write_view(self, model, path, **kw)

    # -- files others read -------------------------------------------------------------------------
    def _export(self, writer, path, what, model, **kw):
        # the generalized forces come from the recorded wrenches and the model's joints
        tau = None
        if what == "generalized_forces":
            if model is None:
                raise ValueError("what = 'generalized_forces' needs the model the run used: pass model=<the "
                                 "CompiledModel or Model>")
            from .joint_forces import generalized_forces

            tau = generalized_forces(model, self)
        return writer(path, self, what, generalized_forces=tau, **kw)

    def to_csv(self, path, what: str = "coordinates", model=None, degrees: bool = False,
               overwrite: bool = False):
        """Write one quantity as CSV (``time,<columns>``, SI; rotations in degrees with
        ``degrees=True``); returns the path.

        ``what``: ``"coordinates"``, ``"speeds"``, ``"states"`` (both), ``"generalized_forces"``
        (needs ``model=``, the model the run used), ``"joint_wrenches"``, ``"contact_forces"``;
        the columns are named as in the OpenSim files (:mod:`hbe_sym.io.storage`).
        """
        from ..io.storage import write_csv

        return self._export(write_csv, path, what, model, degrees=degrees, overwrite=overwrite)

    def to_sto(self, path, what: str = "coordinates", model=None, overwrite: bool = False):
        """Write one quantity in OpenSim's storage format, rotations in radians
        (``inDegrees=no``, as OpenSim 4's states files); ``what`` as for :meth:`to_csv`, the
        columns named after the model's coordinates, joints and points (:mod:`hbe_sym.io.storage`).
        Returns the path."""
        from ..io.storage import write_storage

        return self._export(write_storage, path, what, model, degrees=False, overwrite=overwrite)

    def to_mot(self, path, what: str = "coordinates", model=None, overwrite: bool = False):
        """Write one quantity as an OpenSim motion file: the storage format with rotations (and
        their rates) in degrees (``inDegrees=yes``, as OpenSim's Inverse Kinematics tool writes
        motions and its GUI loads them), translations in m; ``what`` as for :meth:`to_csv`.
        Returns the path."""
        from ..io.storage import write_storage

        return self._export(write_storage, path, what, model, degrees=True, overwrite=overwrite)

    # -- files ------------------------------------------------------------------------------------
    def save(self, path, overwrite: bool = False, compress: bool = False) -> None:
        """Write the ``hbe-sym-result`` v1 archive (module docstring) to ``path``, used as given.

        Raises ``FileExistsError`` if ``path`` exists and ``overwrite`` is false, TypeError for
        an ``info`` that JSON cannot hold. The file is written to a temporary beside ``path``
        and moved into place, so a failed save leaves no partial file.
        """
        path = Path(path)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
        self.check()
        meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION}
        for k in NAME_FIELDS:
            meta[k] = [str(x) for x in getattr(self, k)]
        for k in OPTIONAL_NAME_FIELDS:
            if getattr(self, k):
                meta[k] = [str(x) for x in getattr(self, k)]
        meta["info"] = self.info
        text = json.dumps(meta, default=_json_default)
        arrays = {k: np.asarray(getattr(self, k)) for k in ARRAY_FIELDS}
        arrays.update({k: np.asarray(getattr(self, k)) for k in OPTIONAL_FIELDS if np.size(getattr(self, k))})
        arrays.update({k: np.asarray(getattr(self, k)) for k in OPTIONAL_BODY_FIELDS if np.size(getattr(self, k))})
        for k, a in arrays.items():
            if a.dtype == object:
                raise TypeError(f"Result.{k} has dtype object; only numeric arrays can be saved")
        from ..io.storage import write_atomically

        write_atomically(path, lambda f: (np.savez_compressed if compress else np.savez)(f, meta=np.array(text),
                                                                                        **arrays), binary=True)

    @classmethod
    def finish_folder(cls, folder, n: int, names: dict, info: dict) -> "Result":
        """Write ``meta.json`` of a folder of streamed records (``Simulator.run(out=...)``) and
        load it: the folder format is the archive's members as ``<member>.npy`` files beside a
        ``meta.json`` holding the archive's ``meta`` and ``"records"``, the rows that count."""
        folder = Path(folder)
        meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "records": int(n)}
        meta.update({k: [str(x) for x in v] for k, v in names.items()})
        meta["info"] = info
        tmp = folder / "meta.json.tmp"
        tmp.write_text(json.dumps(meta, default=_json_default))
        os.replace(tmp, folder / "meta.json")
        return cls.load(folder)

    @classmethod
    def _load_folder(cls, path: Path) -> "Result":
        meta_path = path / "meta.json"
        if not meta_path.is_file():
            raise ResultFormatError(f"{path}: a folder without meta.json (an interrupted stream, or not a result)")
        meta = read_json_document(meta_path, FORMAT_NAME, FORMAT_VERSION, ResultFormatError, "folder")
        n = int(meta.get("records", -1))
        arrays = {}
        for k in ARRAY_FIELDS + OPTIONAL_FIELDS + tuple(OPTIONAL_BODY_FIELDS):
            f = path / f"{k}.npy"
            if f.is_file():
                arrays[k] = np.load(f, mmap_mode="r", allow_pickle=False)[:n]
            elif k in ARRAY_FIELDS:
                raise ResultFormatError(f"{path}: missing {k}.npy")
        names = {k: tuple(meta.get(k, [])) for k in NAME_FIELDS + OPTIONAL_NAME_FIELDS if k in meta}
        res = cls(**arrays, **names, info=meta.get("info", {}))
        res.check()
        return res

    @classmethod
    def load(cls, path) -> "Result":
        """Read a file written by :meth:`save` (``allow_pickle=False``).

        Raises ``FileNotFoundError``, or :class:`ResultFormatError` for a file that is not an
        npz archive, lacks ``meta``, names another format or an unknown version, or whose arrays
        are missing or inconsistent.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such result file")
        if path.is_dir():
            return cls._load_folder(path)
        try:
            z = np.load(path, allow_pickle=False)
        except Exception as e:  # not a zip / npy at all
            raise ResultFormatError(f"{path}: not an {FORMAT_NAME} archive (numpy cannot read it: {e})") from None
        if not isinstance(z, NpzFile):
            raise ResultFormatError(f"{path}: a single .npy array, not an {FORMAT_NAME} .npz archive")
        with z:
            if "meta" not in z.files:
                raise ResultFormatError(f"{path}: no 'meta' member; not an {FORMAT_NAME} archive")
            try:
                meta = z["meta"]
                if meta.dtype.kind != "U" or meta.ndim != 0:
                    raise ValueError(f"dtype {meta.dtype}, shape {meta.shape}; expected a unicode string")
                meta = json.loads(str(meta[()]))
            except (ValueError, TypeError) as e:
                raise ResultFormatError(f"{path}: 'meta' is not a JSON document ({e})") from None
            if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
                fmt = meta.get("format") if isinstance(meta, dict) else None
                raise ResultFormatError(f"{path}: format {fmt!r}, expected {FORMAT_NAME!r}")
            if meta.get("version") != FORMAT_VERSION:
                raise ResultFormatError(f"{path}: {FORMAT_NAME} version {meta.get('version')!r}; this "
                                        f"hbe_sym reads version {FORMAT_VERSION} only")
            missing = [k for k in ARRAY_FIELDS if k not in z.files]
            if missing:
                raise ResultFormatError(f"{path}: missing array(s) {', '.join(missing)}")
            try:
                arrays = {k: z[k] for k in ARRAY_FIELDS}
                arrays.update({k: z[k] for k in OPTIONAL_FIELDS if k in z.files})
                arrays.update({k: z[k] for k in OPTIONAL_BODY_FIELDS if k in z.files})
            except ValueError as e:  # object arrays need a pickle: refused
                raise ResultFormatError(f"{path}: unreadable array ({e}); the format holds numeric "
                                        "arrays only") from None
        names = {}
        for k in NAME_FIELDS:
            v = meta.get(k, [])
            if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
                raise ResultFormatError(f"{path}: meta.{k} must be a list of strings")
            names[k] = tuple(v)
        for k in OPTIONAL_NAME_FIELDS:
            if k in meta:
                names[k] = tuple(str(x) for x in meta[k])
        info = meta.get("info", {})
        if not isinstance(info, dict):
            raise ResultFormatError(f"{path}: meta.info must be an object")
        res = cls(**arrays, **names, info=info)
        try:
            res.check()
        except ResultFormatError as e:
            raise ResultFormatError(f"{path}: {e}") from None
        return res

