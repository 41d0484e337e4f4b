"""Motion capture in: marker files, lab filtering and marker-based inverse kinematics (issue 13 §2).

* :func:`read_sto` reads OpenSim ``.mot`` / ``.sto`` tables (angles, ground reactions) as written.
* :func:`read_trc` (OpenSim / Motion Analysis TRC) and :func:`read_c3d` (C3D through ``ezc3d``,
  the optional ``[mocap]`` extra) give a :class:`MarkerData`: times (T,), marker names and
  positions (T, M, 3) in metres in this project's axes (x forward, y left, z up), mapped from
  the file's own units and, by a documented rotation, from its lab axes. Gaps stay NaN, are
  listed by :meth:`MarkerData.gaps` and are interpolated only by :meth:`MarkerData.fill_gaps`.
* :func:`lowpass`: the zero-lag Butterworth filter as labs run it (forward and backward, the
  cut-off corrected for the double pass after Winter); :func:`residual_cutoff`: Winter's
  residual analysis for the cut-off.
* :func:`inverse_kinematics`: per frame the weighted least-squares fit of a compiled model's
  named points to the markers (Levenberg-Marquardt on the model's compiled point Jacobians,
  warm-started from the previous frame), with the per-marker residuals.
* :func:`c3d_ground_reactions` (a C3D's ``FORCE_PLATFORM`` TYPE 2 / 4 plates, also
  ``MarkerData.ground_reactions``) and :func:`read_grf_mot` (OpenSim's GRF tables): per plate a
  :class:`GroundReaction` on the subject (force, centre of pressure, free moment) in SI and this
  project's axes.
* :func:`scale_to_static` (a Subject's lengths fitted to a static trial's landmarks),
  :func:`register_markers` (cluster markers placed on their bodies), :func:`lab_inverse_dynamics`
  (IK, filtering, differentiation, the plates on the feet, inverse dynamics: a
  :class:`LabResult` with angles, moments, powers, reactions, a DataFrame and .sto files) and
  :func:`process_trial` (all of it on one trial; ``hbe mocap``).

This module is in layer 3 (io): the model is taken as an argument (anything with
``point_positions``, ``point_jacobians``, ``point_names``, ``nq``, ``nv`` and
``coordinate_names``, i.e. a ``CompiledModel``), never imported.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

#: a TRC file as OpenSim writes it is Y-up (X forward, Y up, Z to the right): x = X, y = -Z, z = Y
Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
#: a Z-up lab (X forward, Y left, Z up), the common C3D lab frame: the identity
Z_UP = np.eye(3)

#: metres per unit of the units a marker file may declare
_UNIT_M = {"mm": 1e-3, "millimeters": 1e-3, "millimetres": 1e-3, "cm": 1e-2, "m": 1.0, "meters": 1.0,
           "metres": 1.0}


@dataclass(frozen=True)
class Gap:
    """A run of missing samples of one marker: frames ``start`` .. ``stop - 1``, times in s."""
    marker: str
    start: int
    stop: int
    t_start: float
    t_end: float
    interior: bool       # False when the gap touches the first or last frame (cannot be interpolated)

    @property
    def frames(self) -> int:
        return self.stop - self.start


@dataclass
class MarkerData:
    """Markers of a trial, in metres and this project's axes (x forward, y left, z up).

    Attributes
    ----------
    times : (T,) s.  names : the M marker labels.  positions : (T, M, 3) m, NaN where missing.
    rate : marker frame rate, Hz.  units : the file's declared length unit.  rotation : the 3×3
    rotation applied, x_project = rotation @ x_file.
    analogs : (Ta, C) analog channels as the file gives them (its own units, e.g. V or N), or
    an empty (0, 0) array; ``analog_names``, ``analog_rate`` (Hz) label them.
    force_plates : the file's FORCE_PLATFORM parameters as raw arrays (file units and axes,
    not mapped), empty when the file uses none (``FORCE_PLATFORM:USED`` 0).
    platforms : per plate, ezc3d's computed signals (``force``, ``moment``, ``center_of_pressure``,
    ``Tz``: (Ta, 3) at the analog rate; ``unit_force``, ``unit_moment``, ``unit_position``;
    ``corners`` (3, 4), ``origin``), in the file's lab axes and units, not mapped.
    ground_reactions : per plate, its :class:`GroundReaction` on the subject in SI and this
    project's axes (:func:`c3d_ground_reactions`), empty when the file has no plate.
    events : the file's events, (context, label, time s) sorted by time (a C3D's ``EVENT`` group:
    ``Foot Strike`` / ``Foot Off`` in ``Left`` / ``Right``), empty when it has none.
    """
    times: np.ndarray
    names: tuple
    positions: np.ndarray
    rate: float
    units: str = "m"
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    analogs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    analog_names: tuple = ()
    analog_rate: float = 0.0
    force_plates: dict = field(default_factory=dict)
    platforms: list = field(default_factory=list)
    ground_reactions: list = field(default_factory=list)
    events: tuple = ()

    def __post_init__(self):
        self.times = np.asarray(self.times, float)
        self.positions = np.asarray(self.positions, float)
        self.names = tuple(self.names)
        T, M = len(self.times), len(self.names)
        if self.positions.shape != (T, M, 3):
            raise ValueError(f"MarkerData: positions must have shape (T, M, 3) = ({T}, {M}, 3), "
                             f"got {self.positions.shape}")
        if len(set(self.names)) != M:
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise ValueError(f"MarkerData: marker names must be unique, repeated: {dup}")

    def marker(self, name: str) -> np.ndarray:
        """(T, 3) positions of one marker."""
        return self.positions[:, self._index(name, "marker")]

    def _index(self, name, what):
        if name not in self.names:
            raise ValueError(f"MarkerData.{what}: no marker named {name!r}; the markers are {list(self.names)}")
        return self.names.index(name)

    def gaps(self) -> list:
        """Every run of missing samples (NaN in any coordinate) of every marker, as :class:`Gap`."""
        out = []
        T = len(self.times)
        missing = np.isnan(self.positions).any(axis=2)
        for k, n in enumerate(self.names):
            m = missing[:, k]
            if not m.any():
                continue
            d = np.diff(np.concatenate([[0], m.astype(int), [0]]))
            for s, e in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):
                out.append(Gap(n, int(s), int(e), float(self.times[s]), float(self.times[e - 1]),
                               bool(s > 0 and e < T)))
        return out

    def fill_gaps(self, max_gap_s: float) -> "MarkerData":
        """A copy with the interior gaps no longer than ``max_gap_s`` seconds (the time between
        the last sample before and the first after) filled by a cubic spline through the marker's
        valid samples (each coordinate; scipy's CubicSpline, not-a-knot). Longer gaps and gaps at
        the ends of the trial stay NaN and are still listed by :meth:`gaps`."""
        from scipy.interpolate import CubicSpline

        if not (np.isfinite(max_gap_s) and max_gap_s > 0):
            raise ValueError(f"fill_gaps: max_gap_s must be a positive number of seconds, got {max_gap_s!r}")
        P = self.positions.copy()
        t = self.times
        for g in self.gaps():
            if not g.interior or t[g.stop] - t[g.start - 1] > max_gap_s * (1 + 1e-9):
                continue
            k = self.names.index(g.marker)
            ok = ~np.isnan(P[:, k]).any(axis=1) & ~np.isnan(self.positions[:, k]).any(axis=1)
            if ok.sum() < 4:
                continue
            P[g.start:g.stop, k] = CubicSpline(t[ok], self.positions[ok, k], axis=0)(t[g.start:g.stop])
        return replace(self, positions=P)


# -- axes and units ------------------------------------------------------------------------------
def _rotation(rotation, what: str) -> np.ndarray:
    # a proper rotation matrix, or the names "y_up" / "z_up"
    if isinstance(rotation, str):
        table = {"y_up": Y_UP, "z_up": Z_UP}
        if rotation not in table:
            raise ValueError(f"{what}: rotation must be a 3×3 rotation matrix or one of {list(table)}, "
                             f"got {rotation!r}")
        return table[rotation].copy()
    R = np.asarray(rotation, float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)) or np.abs(R @ R.T - np.eye(3)).max() > 1e-9 \
            or np.linalg.det(R) < 0:
        raise ValueError(f"{what}: rotation must be a proper 3×3 rotation matrix (orthonormal, det +1) "
                         f"taking file axes to x forward, y left, z up; got {rotation!r}")
    return R


def _unit_scale(units, path, what: str) -> float:
    u = str(units).strip().lower()
    if u not in _UNIT_M:
        raise ValueError(f"{what}: {path}: unknown length unit {units!r}; expected one of {sorted(_UNIT_M)}")
    return _UNIT_M[u]


# -- TRC -----------------------------------------------------------------------------------------
def read_trc(path, rotation="y_up") -> MarkerData:
    """Read a TRC marker file (the tab-separated format of Motion Analysis and OpenSim).

    Parameters
    ----------
    path : the file.
    rotation : 3×3 rotation taking the file's lab axes to this project's (x forward, y left,
        z up), or ``"y_up"`` (default: the Y-up frame OpenSim writes, X forward, Y up, Z right,
        :data:`Y_UP`) or ``"z_up"`` (identity).

    Lengths are scaled from the header's ``Units`` (mm, cm or m) to metres. Empty fields and NaN
    are missing samples (NaN in ``positions``, listed by :meth:`MarkerData.gaps`).
    """
    path = Path(path)
    R = _rotation(rotation, "read_trc")
    lines = path.read_text().splitlines()
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise ValueError(f"read_trc: {path} is not a TRC file (its first line must start with 'PathFileType')")
    keys = lines[1].split("\t")
    vals = lines[2].split("\t")
    head = {k.strip(): v.strip() for k, v in zip(keys, vals)}
    for k in ("DataRate", "NumFrames", "NumMarkers", "Units"):
        if k not in head:
            raise ValueError(f"read_trc: {path}: header has no {k!r} (keys: {[k.strip() for k in keys]})")
    scale = _unit_scale(head["Units"], path, "read_trc")
    nmark = int(head["NumMarkers"])
    labels = [s.strip() for s in lines[3].split("\t")[2:] if s.strip()]
    if len(labels) != nmark:
        raise ValueError(f"read_trc: {path}: NumMarkers is {nmark} but the marker row names {len(labels)}")
    rows = []
    for i, ln in enumerate(lines[5:], start=6):
        if not ln.strip():
            continue
        f = ln.split("\t")
        if len(f) > 2 + 3 * nmark and any(s.strip() for s in f[2 + 3 * nmark:]):
            raise ValueError(f"read_trc: {path}: line {i} has {len(f)} fields, expected {2 + 3 * nmark}")
        f = f + [""] * (2 + 3 * nmark - len(f))
        try:
            rows.append([float(s) if s.strip() else np.nan for s in f[1:2 + 3 * nmark]])
        except ValueError as e:
            raise ValueError(f"read_trc: {path}: line {i}: {e}") from None
    data = np.array(rows, float).reshape(-1, 1 + 3 * nmark)
    times = data[:, 0]
    if np.isnan(times).any() or (len(times) > 1 and np.any(np.diff(times) <= 0)):
        raise ValueError(f"read_trc: {path}: the Time column must be present and increasing")
    X = data[:, 1:].reshape(-1, nmark, 3) * scale
    return MarkerData(times, labels, X @ R.T, float(head["DataRate"]), units=head["Units"], rotation=R)


# -- C3D -----------------------------------------------------------------------------------------
def read_c3d(path, rotation="z_up", plates: bool = True, threshold: float = 20.0) -> MarkerData:
    """Read a C3D file with ``ezc3d`` (``pip install hbe-sym[mocap]``).

    Parameters
    ----------
    path : the file.
    rotation : 3×3 rotation taking the lab axes to x forward, y left, z up, or ``"z_up"``
        (default, identity: the usual Z-up lab frame) or ``"y_up"``.

    Marker lengths are scaled from ``POINT:UNITS`` to metres; samples that are NaN or carry a
    negative residual (the C3D mark of an invalid point) are missing. Analog channels (e.g. the
    force plates' raw signals) come as ezc3d gives them, (Ta, C) at ``ANALOG:RATE``; the
    ``FORCE_PLATFORM`` parameters and ezc3d's per-plate force, moment and centre of pressure as
    raw arrays (file units and lab axes, not mapped: ``force_plates``, ``platforms``); with
    ``plates`` (default) the plates' ground reactions on the subject in SI and this project's
    axes too (``ground_reactions``, :func:`c3d_ground_reactions` with ``threshold`` N; a plate of
    a TYPE other than 2 or 4 is then a ValueError: pass ``plates=False`` to read the markers).
    """
    try:
        import ezc3d
    except ImportError:  # pragma: no cover - the extra is in the test set
        raise ImportError("read_c3d needs ezc3d: pip install 'hbe-sym[mocap]' (or pip install ezc3d)") from None
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"read_c3d: no file {path}")
    R = _rotation(rotation, "read_c3d")
    c = ezc3d.c3d(str(path))
    par = c["parameters"]
    labels = list(par["POINT"]["LABELS"]["value"])
    pts = np.array(c["data"]["points"], float)             # (4, M, T)
    units = par["POINT"]["UNITS"]["value"][0] if "UNITS" in par["POINT"] and par["POINT"]["UNITS"]["value"] \
        else None
    if units is None:
        raise ValueError(f"read_c3d: {path}: POINT:UNITS is missing; cannot tell mm from m")
    scale = _unit_scale(units, path, "read_c3d")
    rate = float(c["header"]["points"]["frame_rate"])
    X = np.transpose(pts[:3], (2, 1, 0)) * scale           # (T, M, 3)
    res = np.asarray(c["data"]["meta_points"]["residuals"], float)
    if res.size:
        X[np.transpose(res[0], (1, 0)) < 0] = np.nan
    first = int(c["header"]["points"]["first_frame"])
    times = (first + np.arange(X.shape[0])) / rate
    an = np.array(c["data"]["analogs"], float)
    analogs = an[0].T if an.size else np.zeros((0, 0))
    alabels = tuple(par["ANALOG"]["LABELS"]["value"]) if an.size else ()
    arate = float(c["header"]["analogs"]["frame_rate"]) if an.size else 0.0
    plate_par, platforms = {}, []
    fp = par.get("FORCE_PLATFORM", {})
    used = np.asarray(fp.get("USED", {}).get("value", [0])).ravel()
    if used.size and int(used[0]) > 0:
        for k, v in fp.items():
            if k != "__METADATA__" and isinstance(v, dict) and "value" in v:
                plate_par[k] = np.array(v["value"])
        # ezc3d's per-plate force, moment, centre of pressure and free moment, (Ta, 3) each, in
        # the file's lab axes and units (unit_force, unit_moment, unit_position): not mapped
        for p in ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"]:
            platforms.append({k: (np.asarray(v, float).T if np.ndim(v) == 2 and k not in ("corners", "cal_matrix")
                                  else (np.asarray(v) if np.ndim(v) else v)) for k, v in p.items()})
    grf = c3d_ground_reactions(c, rotation=R, threshold=threshold, path=path) if plates and platforms else []
    # events: EVENT:TIMES is (2, n), minutes then seconds (the C3D User Guide, the EVENT group)
    ev = par.get("EVENT", {})
    n_ev = int(np.asarray(ev.get("USED", {}).get("value", [0])).ravel()[0]) if "USED" in ev else 0
    events = ()
    if n_ev > 0:
        tm = np.asarray(ev["TIMES"]["value"], float).reshape(2, -1)
        ctx = list(ev.get("CONTEXTS", {}).get("value", [""] * n_ev)) + [""] * n_ev
        lab = list(ev.get("LABELS", {}).get("value", [""] * n_ev)) + [""] * n_ev
        events = tuple(sorted(((str(ctx[k]).strip(), str(lab[k]).strip(), float(60.0 * tm[0, k] + tm[1, k]))
                               for k in range(n_ev)), key=lambda e: e[2]))
    return MarkerData(times, labels, X @ R.T, rate, units=str(units), rotation=R, analogs=analogs,
                      analog_names=alabels, analog_rate=arate, force_plates=plate_par, platforms=platforms,
                      ground_reactions=grf, events=events)


# -- OpenSim .mot / .sto --------------------------------------------------------------------------
@dataclass
class TableData:
    """An OpenSim storage table (.mot / .sto): ``times`` (T,) s, ``labels`` the C data columns,
    ``values`` (T, C) as written (angles in degrees when ``in_degrees``; ground-reaction columns
    in the file's own axes, not mapped), ``header`` the ``key=value`` lines before ``endheader``."""
    times: np.ndarray
    labels: tuple
    values: np.ndarray
    header: dict
    in_degrees: bool | None

    def column(self, label: str) -> np.ndarray:
        """(T,) one column."""
        if label not in self.labels:
            raise ValueError(f"TableData.column: no column {label!r}; the columns are {list(self.labels)}")
        return self.values[:, self.labels.index(label)]


def read_sto(path) -> TableData:
    """Read an OpenSim ``.mot`` or ``.sto`` table (the header up to ``endheader``, a row of column
    labels whose first is ``time``, then one row per time). ``inDegrees=yes/no`` is reported in
    ``in_degrees`` (None when absent); the values are returned as written."""
    path = Path(path)
    lines = path.read_text().splitlines()
    end = next((i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader"), None)
    if end is None:
        raise ValueError(f"read_sto: {path} has no 'endheader' line: not an OpenSim .mot/.sto file")
    header = {}
    for ln in lines[:end]:
        if "=" in ln:
            k, v = ln.split("=", 1)
            header[k.strip()] = v.strip()
    body = [ln for ln in lines[end + 1:] if ln.strip()]
    if not body:
        raise ValueError(f"read_sto: {path}: no column labels after 'endheader'")
    labels = body[0].split("\t") if "\t" in body[0] else body[0].split()
    labels = [s.strip() for s in labels]
    if labels[0].lower() != "time":
        raise ValueError(f"read_sto: {path}: the first column must be 'time', got {labels[0]!r}")
    rows = []
    for i, ln in enumerate(body[1:], start=2):
        f = ln.split()
        if len(f) != len(labels):
            raise ValueError(f"read_sto: {path}: data row {i - 1} has {len(f)} values, expected {len(labels)}")
        try:
            rows.append([float(x) for x in f])
        except ValueError as e:
            raise ValueError(f"read_sto: {path}: data row {i - 1}: {e}") from None
    data = np.array(rows, float).reshape(-1, len(labels))
    deg = header.get("inDegrees")
    in_degrees = None if deg is None else deg.lower() in ("yes", "true", "1")
    return TableData(data[:, 0], tuple(labels[1:]), data[:, 1:], header, in_degrees)


# -- ground reactions: force plates -------------------------------------------------------------
#: newtons per unit of a force channel's declared unit
_FORCE_N = {"n": 1.0, "kn": 1e3}
#: newton metres per unit of a moment channel's declared unit
_MOMENT_NM = {"nm": 1.0, "n.m": 1.0, "n*m": 1.0, "n m": 1.0, "nmm": 1e-3, "n.mm": 1e-3, "n*mm": 1e-3, "n mm": 1e-3,
              "knm": 1e3, "kn.m": 1e3}


@dataclass
class GroundReaction:
    """One force plate's ground reaction on the subject, in SI and this project's axes.

    Attributes
    ----------
    name : the plate's label (``"plate1"``, or the column prefix of a .mot file).
    times : (Ta,) s, the plate's sampling times.
    force : (Ta, 3) N, the force the plate applies to the subject (world axes).
    cop : (Ta, 3) m, the centre of pressure, on the plate's surface (world).
    moment : (Ta, 3) N m, the free moment (a couple about the vertical) the plate applies to the
        subject.
    loaded : (Ta,) bool, where the normal force exceeds the threshold the reaction was read with;
        elsewhere force and moment are 0 and the centre of pressure is the plate's centre (never
        NaN).
    corners : (4, 3) m, the plate's corners in world axes (NaN-free; zeros for a .mot table).
    """
    name: str
    times: np.ndarray
    force: np.ndarray
    cop: np.ndarray
    moment: np.ndarray
    loaded: np.ndarray
    corners: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))

    def stance(self) -> list:
        """The loaded runs as (first, last) sample index pairs."""
        d = np.diff(np.concatenate([[0], self.loaded.astype(int), [0]]))
        return [(int(s), int(e) - 1) for s, e in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1))]

    def at(self, times, cutoff_hz=None, order: int = 4) -> "GroundReaction":
        """The reaction at other times (e.g. the marker frames): optionally low-passed first
        (:func:`lowpass`, the same zero-lag filter as the kinematics), then linearly interpolated.
        The wrench about the world origin is what is filtered and interpolated (force, and moment
        M = c × F + T); the centre of pressure and free moment are recovered from it where the
        plate is loaded (as a plate computes them), else set as in the unloaded samples."""
        t = np.asarray(times, float)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ValueError(f"GroundReaction.at: times must be a 1-D array of finite times, got shape {t.shape}")
        lo, hi = self.times[0], self.times[-1]
        if len(t) and (t[0] < lo - 1e-9 or t[-1] > hi + 1e-9):
            raise ValueError(f"GroundReaction.at: {self.name}: times {t[0]:g}..{t[-1]:g} s reach outside the "
                             f"plate's record {lo:g}..{hi:g} s")
        # the wrench about the world origin is linear in the samples: filter and interpolate it
        F = self.force
        M = np.cross(self.cop, F) + self.moment
        W = np.hstack([F, M])
        ts = self.times
        if cutoff_hz is not None:
            # a table's times may be rounded (OpenSim writes 4 decimals): filter on the uniform grid
            ts = np.linspace(lo, hi, len(self.times))
            W = np.column_stack([np.interp(ts, self.times, W[:, k]) for k in range(6)])
            W = lowpass(ts, W, cutoff_hz, order)
        Wt = np.column_stack([np.interp(t, ts, W[:, k]) for k in range(6)])
        loaded = np.interp(t, self.times, self.loaded.astype(float)) > 0.5
        Ft, Mt = Wt[:, :3], Wt[:, 3:]
        cop, T = _cop_on_plane(Ft, Mt, self._plane(), loaded)
        Ft[~loaded] = 0.0
        return GroundReaction(self.name, t, Ft, cop, T, loaded, self.corners.copy())

    def _plane(self):
        # the plate's surface: its centre and unit normal (world); a .mot table's: z = the mean COP height
        if np.any(self.corners):
            c = self.corners.mean(axis=0)
            n = np.cross(self.corners[0] - self.corners[2], self.corners[1] - self.corners[3])
            return c, n / np.linalg.norm(n) * np.sign(n[2] if n[2] else 1.0)
        z = float(np.mean(self.cop[self.loaded, 2])) if self.loaded.any() else 0.0
        x0 = self.cop[self.loaded].mean(axis=0) if self.loaded.any() else np.zeros(3)
        return np.array([x0[0], x0[1], z]), np.array([0.0, 0.0, 1.0])


def _cop_on_plane(F, M, plane, loaded):
    """Centre of pressure and free moment of the wrench (F, M about the world origin) on a plane
    (centre c0, unit normal n): the point c = c0 + d of the plane (d ⟂ n) where the moment
    M_0 − d × F left over is along n (M_0 the moment about c0): d = n × M_0 / (F·n), and the free
    moment T = ((M_0 − d × F)·n) n. For a horizontal plate this is the usual
    c_x = −M_y / F_z, c_y = M_x / F_z (Winter 2009, sec. 5.2.6)."""
    c0, n = plane
    M0 = M - np.cross(c0, F)                       # moment about the plane's centre
    Fn = F @ n
    cop = np.tile(c0, (len(F), 1))
    T = np.zeros_like(F)
    ok = loaded & (np.abs(Fn) > 0)
    # on the plane, M0 = d × F + T n with d ⟂ n: n × M0 = (n·F) d − (n·d) F = (F·n) d
    d = np.cross(n, M0[ok]) / Fn[ok, None]
    cop[ok] = c0 + d
    T[ok] = np.outer(((M0[ok] - np.cross(d, F[ok])) @ n), n)
    return cop, T


def _plate_units(par, channels, what):
    # the scale of a plate's force and moment channels from ANALOG:UNITS (N and N mm when absent)
    units = list(par.get("ANALOG", {}).get("UNITS", {}).get("value", []))
    out = []
    for k, ch in enumerate(channels):
        u = str(units[ch]).strip().lower().replace(" ", "") if ch < len(units) and str(units[ch]).strip() else None
        table, default = (_FORCE_N, "n") if k < 3 else (_MOMENT_NM, "nmm")
        u = default if u is None else u
        if u not in table:
            raise ValueError(f"{what}: analog channel {ch + 1} of the plate has unit {units[ch]!r}; expected "
                             f"{'a force unit' if k < 3 else 'a moment unit'} among {sorted(table)}")
        out.append(table[u])
    return np.array(out)


def c3d_ground_reactions(c, rotation="z_up", threshold: float = 20.0, path="<c3d>") -> list:
    """The ground reactions of a C3D file's force plates (``FORCE_PLATFORM`` TYPE 2 or 4), from
    its own parameters: an ``ezc3d.c3d`` object or a path.

    Per plate ``k``: the six channels ``CHANNEL[:, k]`` of the analogs (ezc3d has applied
    ``ANALOG:OFFSET``, ``SCALE`` and ``GEN_SCALE``: value = (raw − offset) · scale · gen_scale),
    for TYPE 4 multiplied by ``CAL_MATRIX[:, :, k]`` (rows: the output channels Fx..Mz), scaled
    from ``ANALOG:UNITS`` (N, kN; N mm, N m) to SI, are the force F and the moment M about the
    plate's sensor origin that the subject applies TO the plate, in plate axes. The plate's axes
    come from ``CORNERS`` (lab, ``POINT:UNITS``; corner 1 in the +x +y quadrant, 2 in −x +y,
    3 in −x −y, 4 in +x −y: x along 1 − 2 + 4 − 3, y along 1 − 4 + 2 − 3, z = x × y) and the
    surface centre is the corners' mean; ``ORIGIN`` is the sensor origin to the surface centre
    in plate axes, its z negative (a positive one is negated, the C3D rule that Visual3D and
    ezc3d apply). Then, on the surface (Winter 2009, sec. 5.2.6; the C3D User Guide, the
    FORCE_PLATFORM group): M_c = M − ORIGIN × F, centre of pressure (−M_c,y / F_z, M_c,x / F_z, 0)
    from the centre, free moment T_z = M_c,z − (c_x F_y − c_y F_x), all rotated to the lab and
    by ``rotation`` to this project's axes. The reaction ON the subject is −F and −T.

    Samples whose normal force is below ``threshold`` N are unloaded (``GroundReaction.loaded``
    False): force and moment 0, the centre of pressure the plate's centre, so that no NaN comes
    out of a division by a vanishing F_z.
    """
    try:
        import ezc3d
    except ImportError:  # pragma: no cover - the extra is in the test set
        raise ImportError("c3d_ground_reactions needs ezc3d: pip install 'hbe-sym[mocap]'") from None
    if not isinstance(c, ezc3d.c3d):
        path = Path(c)
        if not path.is_file():
            raise FileNotFoundError(f"c3d_ground_reactions: no file {path}")
        c = ezc3d.c3d(str(path))
    what = f"c3d_ground_reactions: {path}"
    R = _rotation(rotation, "c3d_ground_reactions")
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"c3d_ground_reactions: threshold must be a positive force in N, got {threshold!r}")
    par = c["parameters"]
    fp = par.get("FORCE_PLATFORM", {})
    used = np.asarray(fp.get("USED", {}).get("value", [0])).ravel()
    if not used.size or int(used[0]) <= 0:
        return []
    nplate = int(used[0])
    units = par["POINT"]["UNITS"]["value"][0] if "UNITS" in par["POINT"] and par["POINT"]["UNITS"]["value"] \
        else None
    if units is None:
        raise ValueError(f"{what}: POINT:UNITS is missing; the plates' CORNERS and ORIGIN have no unit")
    lscale = _unit_scale(units, path, "c3d_ground_reactions")
    types = np.asarray(fp["TYPE"]["value"]).ravel().astype(int)
    corners = np.asarray(fp["CORNERS"]["value"], float).reshape(3, 4, -1, order="F") \
        if np.ndim(fp["CORNERS"]["value"]) != 3 else np.asarray(fp["CORNERS"]["value"], float)
    origins = np.asarray(fp["ORIGIN"]["value"], float).reshape(3, -1)
    channel = np.asarray(fp["CHANNEL"]["value"]).reshape(np.shape(fp["CHANNEL"]["value"])[0], -1).astype(int)
    an = np.asarray(c["data"]["analogs"], float)
    if not an.size:
        raise ValueError(f"{what}: FORCE_PLATFORM:USED is {nplate} but the file has no analog channels")
    A = an[0].T                                            # (Ta, C)
    arate = float(c["header"]["analogs"]["frame_rate"])
    first = int(c["header"]["points"]["first_frame"])
    prate = float(c["header"]["points"]["frame_rate"])
    times = first / prate + np.arange(A.shape[0]) / arate
    out = []
    for k in range(nplate):
        tp = int(types[k]) if k < types.size else None
        if tp not in (2, 4):
            raise ValueError(f"{what}: plate {k + 1} has FORCE_PLATFORM:TYPE {tp}; only types 2 and 4 (six "
                             f"channels Fx, Fy, Fz, Mx, My, Mz) are read")
        ch = channel[:6, k] - 1
        if np.any(ch < 0) or np.any(ch >= A.shape[1]):
            raise ValueError(f"{what}: plate {k + 1}: FORCE_PLATFORM:CHANNEL {list(ch + 1)} names channels "
                             f"outside the file's {A.shape[1]} analogs")
        S = A[:, ch]
        if tp == 4:
            cal = np.asarray(fp["CAL_MATRIX"]["value"], float)
            if cal.ndim != 3 or cal.shape[:2] != (6, 6) or cal.shape[2] <= k:
                raise ValueError(f"{what}: plate {k + 1} is TYPE 4 but FORCE_PLATFORM:CAL_MATRIX has shape "
                                 f"{cal.shape}, not (6, 6, {nplate})")
            S = S @ cal[:, :, k].T
        S = S * _plate_units(par, ch, f"{what}: plate {k + 1}")
        if not np.all(np.isfinite(S)):
            raise ValueError(f"{what}: plate {k + 1}: its analog channels hold NaN or infinite samples")
        Fp, Mp = S[:, :3], S[:, 3:]
        # the plate's axes in the lab from its corners (C3D corner order)
        C = corners[:, :, k].T * lscale                    # (4, 3) lab
        ex = (C[0] - C[1]) + (C[3] - C[2])
        ey = (C[0] - C[3]) + (C[1] - C[2])
        ez = np.cross(ex, ey)
        if np.linalg.norm(ez) < 1e-9 * max(np.linalg.norm(ex) * np.linalg.norm(ey), 1e-300):
            raise ValueError(f"{what}: plate {k + 1}: FORCE_PLATFORM:CORNERS {C.tolist()} do not span a plane")
        ex = ex / np.linalg.norm(ex)
        ez = ez / np.linalg.norm(ez)
        P = np.column_stack([ex, np.cross(ez, ex), ez])  # plate axes -> lab
        o = origins[:, k] * lscale
        if o[2] > 0:
            o = -o
        # moment about the surface centre, centre of pressure and free moment, in plate axes
        Mc = Mp - np.cross(o, Fp)
        loaded = np.abs(Fp[:, 2]) > threshold
        d = np.zeros_like(Fp)
        d[loaded, 0] = -Mc[loaded, 1] / Fp[loaded, 2]
        d[loaded, 1] = Mc[loaded, 0] / Fp[loaded, 2]
        Tz = np.where(loaded, Mc[:, 2] - (d[:, 0] * Fp[:, 1] - d[:, 1] * Fp[:, 0]), 0.0)
        centre = C.mean(axis=0)
        # to the lab, then to this project's axes; the reaction on the subject is minus the load
        F = -(Fp @ P.T) @ R.T
        F[~loaded] = 0.0
        cop = (centre + d @ P.T) @ R.T
        T = -(np.outer(Tz, P[:, 2])) @ R.T
        out.append(GroundReaction(f"plate{k + 1}", times.copy(), F, cop, T, loaded, C @ R.T))
    return out


def read_grf_mot(source, rotation="y_up", threshold: float = 20.0) -> list:
    """The ground reactions of an OpenSim ground-reaction table (.mot / .sto, or its
    :class:`TableData`): per prefix ``p`` the columns ``p ground_force_vx, _vy, _vz`` (N, the
    force applied to the body), ``p ground_force_px, _py, _pz`` (m, the point: the centre of
    pressure) and, when present, ``p ground_torque_x, _y, _z`` (N m, the free moment), as
    OpenSim's ExternalLoads read them (``ground_force_v`` / ``1_ground_force_v``,
    ``l_ground_force_v`` ... or ``ground_force_r_v`` ...). Axes are mapped by ``rotation`` (default
    OpenSim's Y-up ground). Samples with a vertical force below ``threshold`` N are unloaded
    (force and moment 0, the point held at the last loaded one: never NaN)."""
    import re

    tab = source if isinstance(source, TableData) else read_sto(source)
    R = _rotation(rotation, "read_grf_mot")
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"read_grf_mot: threshold must be a positive force in N, got {threshold!r}")
    groups = []
    for lab in tab.labels:
        m = re.fullmatch(r"(.*?)ground_force_(.*?)vx", lab)
        if m:
            groups.append((m.group(1), m.group(2)))
    if not groups:
        raise ValueError(f"read_grf_mot: no '<prefix>ground_force_vx' column; the columns are {list(tab.labels)}")
    out = []
    for pre, mid in groups:
        def cols(stem, axes="xyz"):
            names = [f"{pre}{stem}{a}" for a in axes]
            miss = [n for n in names if n not in tab.labels]
            return names, miss
        fn, miss = cols(f"ground_force_{mid}v")
        pn, pmiss = cols(f"ground_force_{mid}p")
        if miss or pmiss:
            raise ValueError(f"read_grf_mot: the force {pre + 'ground_force_' + mid!r} lacks the columns "
                             f"{miss + pmiss}")
        tn, tmiss = cols(f"ground_torque_{mid}")
        F = np.column_stack([tab.column(n) for n in fn])
        c = np.column_stack([tab.column(n) for n in pn])
        T = np.zeros_like(F) if tmiss else np.column_stack([tab.column(n) for n in tn])
        for arr, nm in ((F, fn), (c, pn), (T, tn)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"read_grf_mot: columns {nm} hold NaN or infinite samples")
        F, c, T = F @ R.T, c @ R.T, T @ R.T
        loaded = np.abs(F[:, 2]) > threshold
        F[~loaded] = 0.0
        T[~loaded] = 0.0
        # an unloaded sample's point is arbitrary in the file: hold the nearest loaded one
        if loaded.any() and not loaded.all():
            idx = np.flatnonzero(loaded)
            near = idx[np.clip(np.searchsorted(idx, np.arange(len(F))), 0, len(idx) - 1)]
            c = np.where(loaded[:, None], c, c[near])
        name = (pre + mid).strip("_") or "plate"
        out.append(GroundReaction(name, tab.times.copy(), F, c, T, loaded))
    return out


# -- filtering -----------------------------------------------------------------------------------
def _rate(t, what: str) -> float:
    t = np.asarray(t, float)
    if t.ndim != 1 or len(t) < 2 or not np.all(np.isfinite(t)):
        raise ValueError(f"{what}: t must be a 1-D array of at least 2 finite times, got shape {np.shape(t)}")
    dt = np.diff(t)
    if np.any(dt <= 0) or np.abs(dt - dt.mean()).max() > 1e-6 * dt.mean():
        raise ValueError(f"{what}: t must be increasing and uniformly sampled (dt from {dt.min()} to {dt.max()} s)")
    return 1.0 / dt.mean()


def double_pass_correction(order: int) -> float:
    """Winter's correction factor C for a Butterworth filter run forward and backward:
    each pass of order n = ``order`` / 2 squares the gain, so the design cut-off must be raised
    for the two-pass filter to be −3 dB at the wanted one: C = (√2 − 1)^(1 / (2 n)), 0.802 for
    the two second-order passes of a fourth-order zero-lag filter (Winter, Biomechanics and
    Motor Control of Human Movement, 4th ed., 2009, ch. 3, the two-pass correction of the
    Butterworth filter; Robertson & Dowling 2003, J. Electromyogr. Kinesiol. 13:569, give
    (2^(1/p) − 1)^(1/4) for p passes of a second-order filter)."""
    n = order // 2
    return (np.sqrt(2.0) - 1.0) ** (1.0 / (2 * n))


def _butter(fs, cutoff_hz, order, what):
    from scipy.signal import butter

    if not (isinstance(order, (int, np.integer)) and order >= 2 and order % 2 == 0):
        raise ValueError(f"{what}: order must be an even integer >= 2 (the zero-lag filter's order, "
                         f"two passes of order/2), got {order!r}")
    if not (np.isfinite(cutoff_hz) and 0 < cutoff_hz):
        raise ValueError(f"{what}: cutoff_hz must be a positive frequency, got {cutoff_hz!r}")
    # the corrected cut-off in the prewarped (bilinear) frequency, so the corrected two-pass
    # filter is exactly -3 dB at cutoff_hz
    wd = np.tan(np.pi * cutoff_hz / fs) / double_pass_correction(order)
    fd = np.arctan(wd) * fs / np.pi
    if not cutoff_hz < fs / 2 or not fd < fs / 2 * 0.999:
        raise ValueError(f"{what}: cutoff_hz = {cutoff_hz} Hz is too close to the Nyquist frequency "
                         f"{fs / 2:g} Hz for a corrected two-pass filter (design cut-off {fd:.4g} Hz)")
    return butter(order // 2, fd, btype="low", fs=fs)


def lowpass(t, x, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Zero-lag low-pass Butterworth filter, as gait labs run it.

    A Butterworth filter of order ``order`` / 2 (scipy.signal.butter) run forward and backward
    (scipy.signal.filtfilt), so there is no phase lag and the overall order is ``order``; its
    design cut-off is raised by Winter's double-pass correction (:func:`double_pass_correction`,
    applied to the prewarped frequency) so that the two-pass response is −3 dB (gain 1/√2)
    at ``cutoff_hz``.

    Parameters
    ----------
    t : (T,) uniformly sampled times, s.  x : (T, ...) samples, filtered along axis 0 (no NaN:
    fill gaps first).  cutoff_hz : the −3 dB frequency of the two-pass filter.  order : even.
    """
    from scipy.signal import filtfilt

    fs = _rate(t, "lowpass")
    x = np.asarray(x, float)
    if x.shape[:1] != (len(t),):
        raise ValueError(f"lowpass: x must have one row per time ({len(t)}), got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"lowpass: x has {int((~np.isfinite(x)).sum())} NaN or infinite samples; "
                         f"fill the gaps first (MarkerData.fill_gaps)")
    b, a = _butter(fs, cutoff_hz, order, "lowpass")
    if len(t) <= 3 * max(len(a), len(b)):
        raise ValueError(f"lowpass: {len(t)} samples are too few for filtfilt's padding "
                         f"(need more than {3 * max(len(a), len(b))})")
    return filtfilt(b, a, x, axis=0)


@dataclass(frozen=True)
class ResidualAnalysis:
    """Winter's residual analysis: ``residuals`` (m or the signal's unit) against the two-pass
    cut-off ``frequencies`` (Hz), the line ``intercept + slope f`` fitted to the noise tail
    (over ``tail`` Hz) and the chosen ``cutoff_hz``, where the residual falls to the intercept."""
    cutoff_hz: float
    frequencies: np.ndarray
    residuals: np.ndarray
    intercept: float
    slope: float
    tail: tuple

    def __float__(self):
        return float(self.cutoff_hz)


def residual_cutoff(t, x, frequencies=None, tail=None, order: int = 4) -> ResidualAnalysis:
    """The cut-off by residual analysis (Winter, Biomechanics and Motor Control of Human Movement,
    4th ed., 2009, sec. 3.4.4.3).

    For each trial cut-off f the residual R(f) = sqrt(mean((x − x̂_f)²)) of the zero-lag filtered
    signal x̂_f (:func:`lowpass`) is computed. Above the signal's bandwidth only noise is
    removed and R(f) is a straight line; extrapolated to 0 Hz its intercept a estimates the
    noise's RMS. The cut-off is the lowest frequency where R(f) falls to a (linear
    interpolation between the trial frequencies): there the signal distortion let through
    equals the noise let through.

    Parameters
    ----------
    t : (T,) uniform times.  x : (T,) or (T, k) samples (one cut-off for all columns, the RMS
    over them).  frequencies : trial cut-offs, Hz (default 0.5 Hz steps up to 0.4 fs).
    tail : (f_lo, f_hi), the noise-dominated band the line is fitted to (default the upper
    half of the trial frequencies, (0.2 fs, 0.4 fs)).  order : the filter's order.
    """
    fs = _rate(t, "residual_cutoff")
    x = np.asarray(x, float)
    if frequencies is None:
        frequencies = np.arange(0.5, 0.4 * fs + 1e-9, 0.5)
    f = np.asarray(frequencies, float)
    if f.ndim != 1 or len(f) < 4 or np.any(np.diff(f) <= 0) or f[0] <= 0:
        raise ValueError(f"residual_cutoff: frequencies must be at least 4 increasing positive values, got {f!r}")
    lo, hi = tail if tail is not None else (0.5 * f[-1], f[-1])
    sel = (f >= lo) & (f <= hi)
    if sel.sum() < 3:
        raise ValueError(f"residual_cutoff: tail = ({lo}, {hi}) Hz holds {int(sel.sum())} trial frequencies; "
                         f"need at least 3 for the line")
    R = np.array([np.sqrt(np.mean((x - lowpass(t, x, fc, order)) ** 2)) for fc in f])
    slope, intercept = np.polyfit(f[sel], R[sel], 1)
    below = np.flatnonzero(R <= intercept)
    if not len(below) or below[0] == 0:
        raise ValueError(f"residual_cutoff: the residual never crosses the noise line's intercept "
                         f"{intercept:.4g} within {f[0]}..{f[-1]} Hz; widen frequencies or change tail")
    i = below[0]
    # linear interpolation between the last trial above the intercept and the first at or below
    fc = f[i - 1] + (R[i - 1] - intercept) / (R[i - 1] - R[i]) * (f[i] - f[i - 1])
    return ResidualAnalysis(float(fc), f, R, float(intercept), float(slope), (float(lo), float(hi)))


# -- inverse kinematics --------------------------------------------------------------------------
@dataclass
class IKResult:
    """Inverse kinematics of a trial: ``q`` (T, nq) in ``coordinate_names`` order,
    ``residuals`` (T, M) m, the distance of each model point from its marker (NaN where the
    marker is missing in that frame), ``markers`` and ``points`` (the M marker labels and the
    model points fitted to them), ``rms`` (T,) m, the weighted RMS residual of each frame,
    ``iterations`` (T,) and ``converged`` (T,)."""
    times: np.ndarray
    q: np.ndarray
    residuals: np.ndarray
    markers: tuple
    points: tuple
    coordinate_names: tuple
    rms: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray


def _is_body_point(spec) -> bool:
    # (body, (x, y, z)): a point fixed on a body, in its frame
    return (isinstance(spec, tuple) and len(spec) == 2 and isinstance(spec[0], str)
            and not isinstance(spec[1], str) and np.shape(spec[1]) == (3,))


def _spec_text(spec) -> str:
    return f"{spec[0]}:{list(np.round(np.asarray(spec[1], float), 4))}" if _is_body_point(spec) else str(spec)


class _PointSet:
    """The model points fitted to markers: each a named point (str), the mean of named points
    (a tuple of str, e.g. the sacrum between the PSIS), or a point fixed on a body
    ((body, (x, y, z)) in the body's frame, e.g. a cluster marker registered on a static trial)."""

    def __init__(self, cm, specs, what="inverse_kinematics"):
        self.cm, self.specs = cm, list(specs)
        model_points = set(cm.point_names())
        bodies = set(cm.body_names) | set(getattr(cm.model, "frame_names", ()) or ())
        self.named = []
        bad = []
        for sp in self.specs:
            if _is_body_point(sp):
                if sp[0] not in bodies:
                    bad.append(f"body {sp[0]!r}")
                continue
            group = (sp,) if isinstance(sp, str) else tuple(sp)
            if not group or not all(isinstance(g, str) for g in group):
                raise ValueError(f"{what}: a model point must be a point name, a tuple of point names or "
                                 f"(body, (x, y, z)); got {sp!r}")
            bad += [repr(g) for g in group if g not in model_points]
            self.named += [g for g in group if g not in self.named]
        if bad:
            raise ValueError(f"{what}: the model has no {', '.join(sorted(set(bad)))}")
        # averaging matrix over the named points
        self.A = np.zeros((len(self.specs), len(self.named)))
        for k, sp in enumerate(self.specs):
            if not _is_body_point(sp):
                group = (sp,) if isinstance(sp, str) else tuple(sp)
                for g in group:
                    self.A[k, self.named.index(g)] += 1.0 / len(group)
        self.local = [(k, sp[0], np.asarray(sp[1], float)) for k, sp in enumerate(self.specs) if _is_body_point(sp)]

    def positions(self, q, rows=None) -> np.ndarray:
        out = self.A @ self.cm.point_positions(q, self.named) if self.named else np.zeros((len(self.specs), 3))
        for k, body, x in self.local:
            T = self.cm.body_pose(q, body)
            out[k] = T[:3, 3] + T[:3, :3] @ x
        return out if rows is None else out[rows]

    def jacobians(self, q, rows=None) -> np.ndarray:
        nv = int(self.cm.nv)
        if self.named:
            out = np.einsum("kp,pij->kij", self.A, self.cm.point_jacobians(q, self.named))
        else:
            out = np.zeros((len(self.specs), 3, nv))
        for k, body, x in self.local:
            out[k] = self.cm.jacobian(q, body, x)[:3]
        return out if rows is None else out[rows]


def _pairs(cm, markers: MarkerData, names):
    # (marker label, model point spec) pairs; unknown markers and points refused by name
    if names is None:
        pairs = [(m, m) for m in markers.names]
    elif isinstance(names, dict):
        pairs = list(names.items())
    else:
        pairs = [(m, m) for m in ([names] if isinstance(names, str) else names)]
    absent = [m for m, _ in pairs if m not in markers.names]
    if absent:
        raise ValueError(f"inverse_kinematics: the trial has no markers {absent}; it has {list(markers.names)}")
    model_points = set(cm.point_names())
    unknown = [f"{m!r}" + (f" (as {p!r})" if p != m else "") for m, p in pairs
               if isinstance(p, str) and p not in model_points]
    if unknown:
        raise ValueError(f"inverse_kinematics: the model names no point for the markers {', '.join(unknown)}; "
                         f"pass names= (a list of markers to fit, or a dict marker -> model point, e.g. "
                         f"hbe_sym.body.subject.PLUG_IN_GAIT) to select or map them")
    if not pairs:
        raise ValueError("inverse_kinematics: no markers to fit")
    return pairs


def inverse_kinematics(cm, markers: MarkerData, weights=None, q0=None, names=None,
                       tol: float = 1e-12, max_iter: int = 100) -> IKResult:
    """Marker-based inverse kinematics: per frame, the weighted least-squares fit

        q_k = argmin_q  Σ_m w_m |p_m(q) − x_m(t_k)|²

    of the model's named points p_m to the measured markers x_m, by Levenberg-Marquardt
    (scipy.optimize.least_squares, method "lm", or "trf" when a frame has fewer marker
    coordinates than coordinates) with the model's compiled point Jacobians
    (``cm.point_jacobians``), each frame warm-started from the previous frame's solution.

    Parameters
    ----------
    cm : a ``CompiledModel`` (or anything with its ``point_positions``, ``point_jacobians``,
        ``point_names``, ``nq``, ``nv``, ``coordinate_names``).
    markers : the trial, in metres and the model's world axes.
    weights : per marker, a dict {marker: w} (missing ones 1) or an (M,) array, w >= 0.
    q0 : (nq,) the first frame's start (default zeros).
    names : which markers to fit and to what: None (every marker, each a model point of the
        same name), a list of markers, or a dict {marker: model point}, where a model point is
        a point name, a tuple of point names (their mean, e.g. a sacral marker between the two
        PSIS) or ``(body, (x, y, z))``, a point fixed on a body in its frame (a cluster marker
        placed by :func:`register_markers`).

    Markers missing in a frame (NaN) are left out of that frame's fit and get NaN residuals;
    a marker of weight 0 is not fitted but its residual is reported.
    Joint limits are not imposed. Frames whose fit does not converge are flagged in
    ``converged``, never hidden.
    """
    from scipy.optimize import least_squares

    pairs = _pairs(cm, markers, names)
    labels = tuple(m for m, _ in pairs)
    points = [p for _, p in pairs]
    pset = _PointSet(cm, points)
    nq, nv = int(cm.nq), int(cm.nv)
    if nq != nv:
        raise ValueError(f"inverse_kinematics: the model's nq ({nq}) and nv ({nv}) differ; this fit needs "
                         f"v = dq/dt")
    M = len(pairs)
    if weights is None:
        w = np.ones(M)
    elif isinstance(weights, dict):
        bad = [k for k in weights if k not in labels]
        if bad:
            raise ValueError(f"inverse_kinematics: weights for markers not fitted: {bad}; fitted: {list(labels)}")
        w = np.array([float(weights.get(m, 1.0)) for m in labels])
    else:
        w = np.asarray(weights, float)
        if w.shape != (M,):
            raise ValueError(f"inverse_kinematics: weights must be a dict or have shape ({M},), got {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise ValueError(f"inverse_kinematics: weights must be finite, >= 0 and not all zero, got {w}")
    q = np.zeros(nq) if q0 is None else np.asarray(q0, float).copy()
    if q.shape != (nq,) or not np.all(np.isfinite(q)):
        raise ValueError(f"inverse_kinematics: q0 must be {nq} finite numbers, got {q0!r}")
    X = markers.positions[:, [markers.names.index(m) for m in labels]]
    T = X.shape[0]
    Q = np.empty((T, nq))
    res = np.full((T, M), np.nan)
    rms = np.empty(T)
    its = np.zeros(T, int)
    conv = np.zeros(T, bool)
    sw = np.sqrt(w)
    for k in range(T):
        seen = ~np.isnan(X[k]).any(axis=1)
        vis = seen & (w > 0)
        if not vis.any():
            raise ValueError(f"inverse_kinematics: frame {k} (t = {markers.times[k]:g} s) has none of the "
                             f"fitted markers; fill the gaps (MarkerData.fill_gaps) or trim the trial")
        rows = np.flatnonzero(vis)
        xk, swk = X[k, vis], sw[vis][:, None]

        def fun(qq):
            return ((pset.positions(qq, rows) - xk) * swk).ravel()

        def jac(qq):
            return (pset.jacobians(qq, rows) * swk[:, :, None]).reshape(-1, nv)

        method = "lm" if 3 * len(rows) >= nq else "trf"
        sol = least_squares(fun, q, jac=jac, method=method, xtol=tol, ftol=tol, gtol=tol,
                            max_nfev=max_iter * (nq + 1))
        q = sol.x
        Q[k] = q
        # every marker seen in the frame gets its residual, a zero-weight one too
        d = pset.positions(q, np.flatnonzero(seen)) - X[k, seen]
        res[k, seen] = np.linalg.norm(d, axis=1)
        rms[k] = np.sqrt(np.sum(w[vis] * res[k, vis] ** 2) / np.sum(w[vis]))
        its[k], conv[k] = sol.nfev, sol.status > 0
    return IKResult(markers.times.copy(), Q, res, labels, tuple(_spec_text(p) for p in points),
                    tuple(cm.coordinate_names), rms, its, conv)


# -- registration and scaling to a static trial -------------------------------------------------
def _static_mean(markers: MarkerData, labels, what: str) -> np.ndarray:
    # each marker's mean position over the frames where it is seen; a marker never seen refused
    X = markers.positions[:, [markers._index(m, what) for m in labels]]
    never = [m for m, k in zip(labels, range(len(labels))) if np.isnan(X[:, k]).any(axis=1).all()]
    if never:
        raise ValueError(f"{what}: the markers {never} are missing in every frame of the static trial")
    with np.errstate(invalid="ignore"):
        return np.nanmean(X, axis=0)


def register_markers(cm, q, static: MarkerData, bodies: dict) -> dict:
    """Marker placement on a static trial: each marker's body-frame position on its body, from
    its mean position over the trial and the body's pose at the fitted static pose ``q``
    (x_body = Rᵀ (x − o)); what OpenSim's Scale tool does when it moves the model's markers to
    the static trial. ``bodies``: {marker: body}. Returns {marker: (body, (3,) position)}, the
    form :func:`inverse_kinematics` takes in ``names``."""
    q = np.asarray(q, float)
    if q.shape != (int(cm.nq),) or not np.all(np.isfinite(q)):
        raise ValueError(f"register_markers: q must be {int(cm.nq)} finite numbers, got shape {q.shape}")
    known = set(cm.body_names) | set(getattr(cm.model, "frame_names", ()) or ())
    bad = {m: b for m, b in bodies.items() if b not in known}
    if bad:
        raise ValueError(f"register_markers: no body {sorted(set(bad.values()))} in the model (markers "
                         f"{sorted(bad)}); its bodies are {list(cm.body_names)}")
    X = _static_mean(static, list(bodies), "register_markers")
    out = {}
    for (m, b), x in zip(bodies.items(), X):
        T = cm.body_pose(q, b)
        out[m] = (b, T[:3, :3].T @ (x - T[:3, 3]))
    return out


@dataclass
class ScaleResult:
    """A subject fitted to a static trial: ``subject`` (the input subject with the fitted
    ``parameters`` as overrides), ``model`` (its Model, the topology of the compiled one),
    ``q`` the static pose, ``residuals`` (M,) m per marker (``markers``), ``rms`` m, and the
    compiled model with the fitted subject's numbers (``cm``, no recompile)."""
    subject: object
    parameters: dict
    q: np.ndarray
    markers: tuple
    residuals: np.ndarray
    rms: float
    model: object
    cm: object


#: the Subject lengths a lower-limb static trial determines (de Leva segment lengths and the
#: pelvis widths; the rest of the subject follows from them and its tables)
LEG_SCALE_PARAMETERS = ("segment.pelvis.inter_asis_width", "segment.pelvis.depth",
                        "segment.thigh_l.length", "segment.thigh_r.length", "segment.shank_l.length",
                        "segment.shank_r.length", "segment.foot_l.length", "segment.foot_r.length")


def scale_to_static(cm, subject, static: MarkerData, names: dict, parameters=LEG_SCALE_PARAMETERS,
                    model_of=None, weights=None, q0=None, step: float = 1e-5) -> ScaleResult:
    """Scale a subject to a static trial: the subject's length ``parameters`` (named Subject
    parameters, metres: segment lengths, pelvis widths; defaults :data:`LEG_SCALE_PARAMETERS`)
    and the static pose q together, by least squares of the model's landmarks ``names``
    ({marker: model point}, as :func:`inverse_kinematics` takes them) to the markers' mean
    positions over the trial:

        min_{p, q}  Σ_m w_m |x_m(q; p) − x̄_m|²

    (scipy.optimize.least_squares, Levenberg-Marquardt). Every other number of the subject
    follows from the fitted ones through its own tables (a Subject override propagates: the hip
    height from the leg lengths, masses and inertias from the lengths, the landmarks from the
    joint centres). The q columns of the Jacobian are the compiled point Jacobians; the p
    columns forward differences of step ``step`` (relative) through a rebuilt subject and
    ``cm.with_subject`` (the same compiled code, new numbers).

    Parameters
    ----------
    cm : the compiled model (its topology: ``model_of(subject)`` must have the same).
    subject : the starting :class:`~hbe_sym.body.subject.Subject` (its height and mass are kept:
        a lab measures them).
    model_of : subject -> Model (default ``subject.model()``, locked to ``cm``'s coordinates when
        it has fewer, e.g. :func:`hbe_sym.body.lower_body.lower_body`).
    weights : {marker: w} (default 1).  q0 : the static pose's start (default zeros).
    """
    from scipy.optimize import least_squares

    labels = list(names)
    X = _static_mean(static, labels, "scale_to_static")
    specs = [names[m] for m in labels]
    params = list(parameters)
    if not params:
        raise ValueError("scale_to_static: no parameters to fit")
    unknown = [n for n in params if n not in subject.parameters]
    if unknown:
        raise ValueError(f"scale_to_static: the subject has no parameters {unknown}")
    w = np.array([float((weights or {}).get(m, 1.0)) for m in labels])
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(f"scale_to_static: weights must be finite and >= 0, got {w}")
    sw = np.sqrt(w)[:, None]
    nq = int(cm.nq)
    q = np.zeros(nq) if q0 is None else np.asarray(q0, float).copy()
    if q.shape != (nq,):
        raise ValueError(f"scale_to_static: q0 must have {nq} entries, got shape {q.shape}")

    def model_for(subj):
        m = model_of(subj) if model_of is not None else subj.model()
        if model_of is None and m.nq != nq:
            m = m.locked(keep=cm.coordinate_names)
        if m.topology_key() != cm.model.topology_key():
            raise ValueError(f"scale_to_static: the subject's model ({m.name!r}, {m.nbody} bodies, {m.nq} "
                             f"coordinates) is not the compiled one's ({cm.model.name!r}, {cm.model.nbody} bodies); "
                             f"pass model_of= (e.g. hbe_sym.body.lower_body.lower_body)")
        return m

    cache = {}

    def compiled(p):
        key = tuple(np.round(p, 15))
        if key not in cache:
            subj = subject.with_overrides(dict(zip(params, map(float, p))))
            cache.clear()
            cache[key] = (subj, cm.with_subject(model_for(subj)))
        return cache[key]

    p0 = np.array([subject.parameters.value(n) for n in params])
    _PointSet(compiled(p0)[1], specs, "scale_to_static")      # names checked once

    def fun(x):
        p, qq = x[:len(params)], x[len(params):]
        return ((_PointSet(compiled(p)[1], specs).positions(qq) - X) * sw).ravel()

    def jac(x):
        p, qq = x[:len(params)], x[len(params):]
        base = _PointSet(compiled(p)[1], specs)
        f0 = base.positions(qq)
        Jq = (base.jacobians(qq) * sw[:, :, None]).reshape(-1, nq)
        Jp = np.empty((Jq.shape[0], len(params)))
        for i in range(len(params)):
            h = step * max(abs(p[i]), 1e-3)
            pp = p.copy()
            pp[i] += h
            Jp[:, i] = ((_PointSet(compiled(pp)[1], specs).positions(qq) - f0) * sw).ravel() / h
        compiled(p)
        return np.hstack([Jp, Jq])

    sol = least_squares(fun, np.concatenate([p0, q]), jac=jac, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                        max_nfev=200)
    p, q = sol.x[:len(params)], sol.x[len(params):]
    if np.any(p <= 0):
        bad = [n for n, v in zip(params, p) if v <= 0]
        raise ValueError(f"scale_to_static: the fit made {bad} non-positive; the markers do not determine "
                         f"them (check the marker map or fit fewer parameters)")
    subj, cmf = compiled(p)
    res = np.linalg.norm(_PointSet(cmf, specs).positions(q) - X, axis=1)
    rms = float(np.sqrt(np.sum(w * res ** 2) / np.sum(w)))
    return ScaleResult(subj, dict(zip(params, map(float, p))), q, tuple(labels), res, rms, cmf.model, cmf)


# -- inverse dynamics from the lab's data -------------------------------------------------------
@dataclass
class Contact:
    """One stance: ``plate`` loaded from ``start`` to ``stop`` (marker frames, inclusive) with
    its centre of pressure ``distance`` m (mean) from the nearest point of ``body``."""
    plate: str
    body: str
    start: int
    stop: int
    t_start: float
    t_end: float
    distance: float


@dataclass
class LabResult:
    """Inverse dynamics of a lab trial (:func:`lab_inverse_dynamics`).

    Attributes
    ----------
    t : (T,) s.  q, v, a : (T, nv) the filtered coordinates (rad, m) and their first and second
    derivatives.  tau : (T, nv) the generalized forces (joint moments N m, forces N; on the
    root's coordinates the residual loads the measured forces leave).  power : (T, nv) W,
    tau · v per coordinate.  joint_wrench : (T, njoint, 6) the joint reactions (what the parent
    applies to the child, at the joint centre, joint-frame axes; force N then moment N m).
    fext : (T, nbody, 6) the plates' wrenches on the bodies.  contacts : the stances.
    cutoff_hz : the filter's cut-off.  ik : the :class:`IKResult`.  mass : kg (the model's).
    """
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    power: np.ndarray
    joint_wrench: np.ndarray
    fext: np.ndarray
    coordinate_names: tuple
    joint_names: tuple
    body_names: tuple
    contacts: list
    cutoff_hz: float
    ik: IKResult
    mass: float
    # what io.storage's writers read of a run: no chart switching, no contact points
    charts: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contact_force: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    point_names: tuple = ()

    def __len__(self) -> int:
        return len(self.t)

    def dataframe(self, degrees: bool = False):
        """A pandas DataFrame indexed by time: per coordinate ``<c>`` (rad or, with ``degrees``,
        deg; m), ``<c>_speed``, ``<c>_moment`` (rotations, N m) or ``<c>_force`` (translations,
        N), ``<c>_power`` (W); per joint ``<joint>_fx`` … ``_mz`` (N, N m)."""
        import pandas as pd

        cols = {}
        for k, c in enumerate(self.coordinate_names):
            rot = c.rsplit("_", 1)[-1] in ("rx", "ry", "rz")
            f = 180.0 / np.pi if (degrees and rot) else 1.0
            cols[c] = self.q[:, k] * f
            cols[f"{c}_speed"] = self.v[:, k] * f
            cols[f"{c}_moment" if rot else f"{c}_force"] = self.tau[:, k]
            cols[f"{c}_power"] = self.power[:, k]
        for j, jn in enumerate(self.joint_names):
            for i, comp in enumerate(("fx", "fy", "fz", "mx", "my", "mz")):
                cols[f"{jn}_{comp}"] = self.joint_wrench[:, j, i]
        return pd.DataFrame(cols, index=pd.Index(self.t, name="time"))

    def to_sto(self, path, what: str = "generalized_forces", overwrite: bool = False):
        """One quantity as an OpenSim storage file (:func:`hbe_sym.io.storage.write_storage`):
        ``"generalized_forces"`` (``<c>_moment`` / ``<c>_force``, as OpenSim's Inverse Dynamics
        tool names them), ``"coordinates"`` (a ``.mot`` in degrees, a ``.sto`` in radians),
        ``"speeds"``, ``"joint_wrenches"`` (OpenSim's JointReaction names) or ``"powers"``
        (``<c>_power``, W)."""
        from .storage import _rows, _write_text, write_storage

        if what == "powers":
            path = Path(path)

            def body(f):
                f.write(f"Joint Powers\nversion=1\nnRows={len(self.t)}\nnColumns={len(self.coordinate_names) + 1}\n"
                        f"inDegrees=no\nendheader\n")
                f.write("\t".join(["time"] + [f"{c}_power" for c in self.coordinate_names]) + "\n")
                _rows(f, self.t, self.power, "\t")

            _write_text(path, body, overwrite)
            return path
        return write_storage(path, self, what=what, overwrite=overwrite, generalized_forces=self.tau)


def _feet(cm, feet):
    # {body: [points]} the bodies that may stand on a plate, each with the points its sole has
    if feet is None:
        feet = {b: None for b in cm.body_names if "foot" in b}
        if not feet:
            raise ValueError("lab_inverse_dynamics: the model has no body named like a foot; pass feet= "
                             "{body: [point names]} for the bodies that may stand on the plates")
    elif not isinstance(feet, dict):
        feet = {b: None for b in ([feet] if isinstance(feet, str) else feet)}
    out = {}
    for b, pts in feet.items():
        if b not in cm.body_names:
            raise ValueError(f"lab_inverse_dynamics: feet names {b!r}, not a body of the model {list(cm.body_names)}")
        pts = list(cm.point_names(b)) if pts is None else list(pts)
        if not pts:
            raise ValueError(f"lab_inverse_dynamics: the body {b!r} has no named points to place a plate's "
                             f"centre of pressure against; pass feet={{{b!r}: [points]}}")
        out[b] = pts
    return out


def _body_wrench(cm, q, body, F, c, T):
    """A world force F at world point c with free moment T, as the wrench on ``body`` (force
    first, body axes, about the body origin): f = Rᵀ F, n = Rᵀ (T + (c − o) × F)."""
    P = cm.body_pose(q, body)
    R, o = P[:, :3, :3], P[:, :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    f = np.einsum("nij,nj->ni", Rt, F)
    n = np.einsum("nij,nj->ni", Rt, T + np.cross(c - o, F))
    return np.hstack([f, n])


def lab_inverse_dynamics(cm, markers: MarkerData, reactions=None, names=None, weights=None,
                         cutoff_hz=6.0, order: int = 4, q0=None, feet=None, fill_gaps=None,
                         max_distance: float = 0.25) -> LabResult:
    """Joint angles, moments, powers and reactions of a lab trial, the way a gait lab gets them.

    1. Inverse kinematics (:func:`inverse_kinematics`) of ``markers`` fitted as ``names``.
    2. The coordinates low-passed by the zero-lag Butterworth (:func:`lowpass`, ``order``) at
       ``cutoff_hz`` (Hz), or, with ``cutoff_hz="residual"``, at the cut-off Winter's residual
       analysis (:func:`residual_cutoff`) gives for the fitted markers' coordinates; then
       differentiated twice by central differences (numpy.gradient, second order, the ends
       one-sided).
    3. The plates' reactions (``reactions``: :class:`GroundReaction` items, default the C3D's
       ``markers.ground_reactions``) filtered at the same cut-off (the same filter on the
       forces as on the kinematics avoids the spurious joint-moment peaks of mismatched
       filtering: Kristianslund et al. 2012, J Biomech 45:666) and sampled at the marker frames.
    4. Each stance (a run of loaded frames of a plate) assigned to the foot whose points are
       nearest to the centre of pressure over the stance (``feet``: {body: [points]}, default
       every body named like a foot, with all its points); a stance with no foot within
       ``max_distance`` m is an error, not a guess.
    5. ``cm.inverse_dynamics`` and ``cm.joint_reactions`` with the plates' wrenches on the feet.

    Bad input is named: no force plate (a C3D without one, or an empty ``reactions``), markers
    the model does not name, gaps in the fitted markers (listed; filled by a cubic spline only
    when ``fill_gaps`` gives the longest gap to fill, s), a plate record that does not cover the
    trial. No output holds a NaN.
    """
    plates = markers.ground_reactions if reactions is None else list(reactions)
    if not plates:
        raise ValueError("lab_inverse_dynamics: the trial has no force plates (FORCE_PLATFORM:USED is 0, or "
                         "reactions is empty): joint moments need the ground reactions; pass reactions= (e.g. "
                         "read_grf_mot(...)) or use inverse_kinematics for the angles alone")
    if any(not isinstance(g, GroundReaction) for g in plates):
        raise ValueError("lab_inverse_dynamics: reactions must be GroundReaction items (c3d_ground_reactions, "
                         "read_grf_mot)")
    pairs = _pairs(cm, markers, names)
    labels = [m for m, _ in pairs]
    sub = replace(markers, names=tuple(labels), positions=markers.positions[:, [markers.names.index(m) for m in labels]],
                  ground_reactions=[])
    if fill_gaps is not None:
        sub = sub.fill_gaps(fill_gaps)
    gaps = sub.gaps()
    if gaps:
        text = "; ".join(f"{g.marker} frames {g.start}..{g.stop - 1} ({g.t_start:g}..{g.t_end:g} s)" for g in gaps[:8])
        more = f" and {len(gaps) - 8} more" if len(gaps) > 8 else ""
        raise ValueError(f"lab_inverse_dynamics: the fitted markers have gaps: {text}{more}; pass fill_gaps=<longest "
                         f"gap to interpolate, s> (interior gaps only) or trim the trial")
    t = sub.times
    if len(t) > 1 and sub.rate > 0:
        # a writer's rounded times (OpenSim's TRC: 3 decimals at 60 Hz) are the frame clock's
        tu = t[0] + np.arange(len(t)) / sub.rate
        if np.abs(t - tu).max() < 0.5 / sub.rate:
            t = tu
            sub = replace(sub, times=tu)
    if isinstance(cutoff_hz, str):
        if cutoff_hz != "residual":
            raise ValueError(f"lab_inverse_dynamics: cutoff_hz must be a frequency in Hz or \"residual\", got {cutoff_hz!r}")
        fc = float(residual_cutoff(t, sub.positions.reshape(len(t), -1), order=order).cutoff_hz)
    else:
        fc = float(cutoff_hz)
    ik = inverse_kinematics(cm, sub, weights=weights, q0=q0, names=dict(pairs))
    if not ik.converged.all():
        bad = np.flatnonzero(~ik.converged)
        raise ValueError(f"lab_inverse_dynamics: inverse kinematics did not converge in frames {bad[:10].tolist()}")
    q = lowpass(t, ik.q, fc, order)
    v = np.gradient(q, t, axis=0, edge_order=2)
    a = np.gradient(v, t, axis=0, edge_order=2)
    feet = _feet(cm, feet)
    nb = len(cm.body_names)
    fext = np.zeros((len(t), nb, 6))
    contacts = []
    for g in plates:
        r = g.at(t, cutoff_hz=fc, order=order)
        for s0, s1 in r.stance():
            fr = np.arange(s0, s1 + 1)
            dist = {}
            for b, pts in feet.items():
                P = cm.point_positions(q[fr], pts)                 # (n, npt, 3)
                dist[b] = float(np.mean(np.min(np.linalg.norm(P - r.cop[fr, None, :], axis=2), axis=1)))
            b = min(dist, key=dist.get)
            if dist[b] > max_distance:
                raise ValueError(f"lab_inverse_dynamics: {g.name} is loaded over {t[s0]:g}..{t[s1]:g} s but no foot "
                                 f"is within {max_distance} m of its centre of pressure (nearest {b}: {dist[b]:.3f} m); "
                                 f"check the plate's axes (rotation) or pass feet=")
            contacts.append(Contact(g.name, b, int(s0), int(s1), float(t[s0]), float(t[s1]), dist[b]))
            fext[fr, cm.body_names.index(b)] += _body_wrench(cm, q[fr], b, r.force[fr], r.cop[fr], r.moment[fr])
    if not contacts:
        raise ValueError(f"lab_inverse_dynamics: no plate is loaded (normal force above its threshold) during the "
                         f"trial {t[0]:g}..{t[-1]:g} s; the moments would be those of a body in the air")
    tau = cm.inverse_dynamics(q, v, a, fext)
    wrench = cm.joint_reactions(q, v, a, fext)
    out = LabResult(t.copy(), q, v, a, tau, tau * v, wrench, fext, tuple(cm.coordinate_names),
                    tuple(cm.model.joint_names), tuple(cm.body_names), contacts, fc, ik,
                    float(np.sum(cm.model.body_mass)))
    for k in ("q", "v", "a", "tau", "power", "joint_wrench"):
        if not np.all(np.isfinite(getattr(out, k))):
            raise FloatingPointError(f"lab_inverse_dynamics: {k} has non-finite values")  # pragma: no cover
    return out


# -- marker maps --------------------------------------------------------------------------------
#: Plug-in Gait's lower-body markers on the subject's landmarks (for scaling to a static trial)
PIG_LOWER_LANDMARKS = {f"{S}{m}": f"landmark.{s}.{p}" for S, s in (("L", "l"), ("R", "r")) for m, p in (
    ("ASI", "asis"), ("PSI", "psis"), ("KNE", "knee_lateral"), ("ANK", "ankle_lateral"), ("HEE", "heel"),
    ("TOE", "toe"))}
PIG_LOWER_LANDMARKS["SACR"] = ("landmark.l.psis", "landmark.r.psis")
#: Plug-in Gait's lower-body markers and the bodies they ride on (registered on a static trial)
PIG_LOWER_BODIES = {f"{S}{m}": f"{b}_{s}" if b != "pelvis" else "pelvis" for S, s in (("L", "l"), ("R", "r"))
                    for m, b in (("ASI", "pelvis"), ("PSI", "pelvis"), ("THI", "thigh"), ("KNE", "thigh"),
                                 ("TIB", "shank"), ("ANK", "shank"), ("HEE", "foot"), ("TOE", "foot"))}
PIG_LOWER_BODIES["SACR"] = "pelvis"


@dataclass
class MarkerMap:
    """Which markers mean what: ``landmarks`` {static-trial marker: model point, or a tuple of
    points (their mean)} for scaling, ``bodies`` {trial marker: body} for registration and IK,
    ``weights`` {marker: w} for both fits."""
    landmarks: dict
    bodies: dict
    weights: dict = field(default_factory=dict)


def read_marker_map(path) -> MarkerMap:
    """A marker map from a TOML file::

        [landmarks]                       # static-trial markers -> model points
        "R.ASIS" = "landmark.r.asis"
        "V.Sacral" = ["landmark.l.psis", "landmark.r.psis"]     # their mean
        [bodies]                          # trial markers -> the bodies they ride on
        "R.Thigh.Upper" = "thigh_r"
        [weights]                         # optional, default 1
        "R.ASIS" = 3

    Unknown tables and values of the wrong type are errors naming them."""
    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover
        import tomli as tomllib
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ValueError(f"read_marker_map: cannot read {path}: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"read_marker_map: {path}: malformed TOML: {e}") from None
    extra = set(doc) - {"landmarks", "bodies", "weights"}
    if extra:
        raise ValueError(f"read_marker_map: {path}: unknown tables {sorted(extra)}; expected landmarks, bodies, weights")
    for k in ("landmarks", "bodies"):
        if not isinstance(doc.get(k), dict) or not doc[k]:
            raise ValueError(f"read_marker_map: {path}: [{k}] is missing or empty")
    lm = {}
    for m, p in doc["landmarks"].items():
        if isinstance(p, str):
            lm[m] = p
        elif isinstance(p, list) and p and all(isinstance(x, str) for x in p):
            lm[m] = tuple(p)
        else:
            raise ValueError(f"read_marker_map: {path}: landmark {m!r} must be a point name or a list of them, got {p!r}")
    bad = {m: b for m, b in doc["bodies"].items() if not isinstance(b, str)}
    if bad:
        raise ValueError(f"read_marker_map: {path}: [bodies] values must be body names, got {bad}")
    w = doc.get("weights", {})
    badw = {m: v for m, v in w.items() if isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0}
    if badw:
        raise ValueError(f"read_marker_map: {path}: [weights] must be numbers >= 0, got {badw}")
    return MarkerMap(lm, dict(doc["bodies"]), {m: float(v) for m, v in w.items()})


def process_trial(cm, subject, static: MarkerData, trial: MarkerData, marker_map: MarkerMap, reactions=None,
                  cutoff_hz=6.0, model_of=None, parameters=LEG_SCALE_PARAMETERS, **kw) -> tuple:
    """The lab's whole pipeline on one trial: :func:`scale_to_static` of ``subject`` on the
    static trial's landmarks (the static pose started with the root's translation at the
    landmarks' centroid), :func:`register_markers` of the trial's markers on the scaled model at
    the static pose, then :func:`lab_inverse_dynamics` of the trial (``reactions`` and ``kw``
    passed on). Returns ``(ScaleResult, LabResult)``."""
    if reactions is None and not trial.ground_reactions:
        raise ValueError("process_trial: the trial has no force plates (FORCE_PLATFORM:USED is 0, or a TRC file): "
                         "joint moments need the ground reactions; pass reactions= (hbe mocap --grf FILE.mot)")
    lm = {m: p for m, p in marker_map.landmarks.items() if m in static.names}
    if not lm:
        raise ValueError(f"process_trial: the static trial has none of the map's landmarks {sorted(marker_map.landmarks)}")
    w = marker_map.weights
    q0 = np.zeros(int(cm.nq))
    trans = [k for k, c in enumerate(cm.coordinate_names[:3]) if c.endswith(("_tx", "_ty", "_tz"))]
    if len(trans) == 3:
        X = _static_mean(static, list(lm), "process_trial")
        P = _PointSet(cm, list(lm.values()), "process_trial").positions(q0)
        q0[:3] = X.mean(axis=0) - P.mean(axis=0)
    sc = scale_to_static(cm, subject, static, lm, parameters=parameters, model_of=model_of,
                         weights={m: v for m, v in w.items() if m in lm}, q0=q0)
    on = {m: b for m, b in marker_map.bodies.items() if m in static.names and m in trial.names}
    if not on:
        raise ValueError("process_trial: no marker of the map's [bodies] is in both the static trial and the trial")
    reg = register_markers(sc.cm, sc.q, static, on)
    res = lab_inverse_dynamics(sc.cm, trial, reactions=reactions, names=reg, cutoff_hz=cutoff_hz,
                               weights={m: v for m, v in w.items() if m in reg}, q0=sc.q, **kw)
    return sc, res
