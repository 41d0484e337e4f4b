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
def read_c3d(path, rotation="z_up") -> MarkerData:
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
    raw arrays (file units and lab axes, not mapped: ``force_plates``, ``platforms``).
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
    plates, platforms = {}, []
    fp = par.get("FORCE_PLATFORM", {})
    used = np.asarray(fp.get("USED", {}).get("value", [0])).ravel()
    if used.size and int(used[0]) > 0:
        for k, v in fp.items():
            if k != "__METADATA__" and isinstance(v, dict) and "value" in v:
                plates[k] = np.array(v["value"])
        # ezc3d's per-plate force, moment, centre of pressure and free moment, (Ta, 3) each, in
        # the file's lab axes and units (unit_force, unit_moment, unit_position): not mapped
        for p in ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"]:
            platforms.append({k: (np.asarray(v, float).T if np.ndim(v) == 2 and k not in ("corners", "cal_matrix")
                                  else (np.asarray(v) if np.ndim(v) else v)) for k, v in p.items()})
    return MarkerData(times, labels, X @ R.T, rate, units=str(units), rotation=R, analogs=analogs,
                      analog_names=alabels, analog_rate=arate, force_plates=plates, platforms=platforms)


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


def _pairs(cm, markers: MarkerData, names):
    # (marker label, model point) pairs; unknown markers and points refused by name
    model_points = set(cm.point_names())
    if names is None:
        pairs = [(m, m) for m in markers.names]
    elif isinstance(names, dict):
        pairs = list(names.items())
    else:
        pairs = [(m, m) for m in ([names] if isinstance(names, str) else names)]
    absent = [m for m, _ in pairs if m not in markers.names]
    if absent:
        raise ValueError(f"inverse_kinematics: the trial has no markers {absent}; it has {list(markers.names)}")
    unknown = [f"{m!r}" + (f" (as {p!r})" if p != m else "") for m, p in pairs if p not in model_points]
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
        same name), a list of markers, or a dict {marker: model point}.

    Markers missing in a frame (NaN) are left out of that frame's fit and get NaN residuals;
    a marker of weight 0 is not fitted but its residual is reported.
    Joint limits are not imposed. Frames whose fit does not converge are flagged in
    ``converged``, never hidden.
    """
    from scipy.optimize import least_squares

    pairs = _pairs(cm, markers, names)
    labels = tuple(m for m, _ in pairs)
    points = [p for _, p in pairs]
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
        pts = [p for p, v in zip(points, vis) if v]
        xk, swk = X[k, vis], sw[vis][:, None]

        def fun(qq):
            return ((cm.point_positions(qq, pts) - xk) * swk).ravel()

        def jac(qq):
            return (cm.point_jacobians(qq, pts) * swk[:, :, None]).reshape(-1, nv)

        method = "lm" if 3 * len(pts) >= nq else "trf"
        sol = least_squares(fun, q, jac=jac, method=method, xtol=tol, ftol=tol, gtol=tol,
                            max_nfev=max_iter * (nq + 1))
        q = sol.x
        Q[k] = q
        # every marker seen in the frame gets its residual, a zero-weight one too
        d = cm.point_positions(q, [p for p, v in zip(points, seen) if v]) - X[k, seen]
        res[k, seen] = np.linalg.norm(d, axis=1)
        rms[k] = np.sqrt(np.sum(w[vis] * res[k, vis] ** 2) / np.sum(w[vis]))
        its[k], conv[k] = sol.nfev, sol.status > 0
    return IKResult(markers.times.copy(), Q, res, labels, tuple(points), tuple(cm.coordinate_names), rms, its, conv)
