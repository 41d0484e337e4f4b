"""A run's records as files other tools read: CSV, and OpenSim's storage format (``.sto``, ``.mot``).

OpenSim's storage format (version 1, as OpenSim 4's ``STOFileAdapter`` and ``Storage`` read
it): a header of lines, the first the table's name, then ``key=value`` lines, ended by
``endheader``; then a tab-separated line of column labels, the first ``time``; then one row per
sample::

    Coordinates
    version=1
    nRows=<samples>
    nColumns=<columns, time included>
    inDegrees=yes|no
    endheader
    time	hip_l_rx	hip_l_ry	...
    0	-0.1234	...

Numbers are written with 17 significant digits (they read back bit for bit).

What each quantity holds (``what=``), its columns and units:

=================== ================================================ =====================================
``what``            columns                                          units
=================== ================================================ =====================================
coordinates         the model's coordinate names (``knee_r_ry``)     rad, m (``.mot``: deg, m)
speeds              the coordinate names (OpenSim's ``_u`` files)    rad/s, m/s (``.mot``: deg/s, m/s)
states              ``/jointset/<joint>/<coordinate>/value`` and     as coordinates and speeds
                    ``.../speed`` (OpenSim 4's state names)
generalized_forces  ``<coordinate>_moment`` (rotations),             N m, N
                    ``<coordinate>_force`` (translations), as
                    OpenSim's Inverse Dynamics tool names them
joint_wrenches      ``<joint>_on_<child>_in_<joint>_fx``, ``_fy``,   N, N m
                    ``_fz``, ``_mx``, ``_my``, ``_mz`` (OpenSim's
                    JointReaction names)
contact_forces      ``<point>_force_vx``, ``_vy``, ``_vz`` (world;   N
                    OpenSim's external-load names)
=================== ================================================ =====================================

Degrees and radians: a ``.mot`` file holds rotations in **degrees** (``inDegrees=yes``), as
OpenSim's Inverse Kinematics tool writes motions and its GUI and ``Storage`` expect them; a
``.sto`` file holds them in **radians** (``inDegrees=no``), as OpenSim 4 writes states and
``TimeSeriesTable`` keeps them; CSV is SI (radians) unless ``degrees=True``. Translations are
in metres everywhere. Only coordinates and their speeds are converted: forces and wrenches are
in N and N m in every file.

The joint wrench is the one :class:`hbe_sym.sim.Result` records: what the parent applies to
the child, at the child's origin, in the axes of the joint frame (the parent side of the joint,
before the joint's rotation; docs/injury.md), so ``_in_<joint>`` names the joint frame, not a
body. The generalized forces are that wrench projected on each joint's coordinates
(:func:`hbe_sym.sim.joint_forces.generalized_forces`): what an inverse dynamics gives at the
coordinate, the net of every force the joint transmits. A switching joint's coordinates are
written in its first chart (:meth:`hbe_sym.sim.Result.in_chart`), continuous over the run.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

__all__ = ["QUANTITIES", "table", "write_csv", "write_storage"]

#: the quantities a run exports
QUANTITIES = ("coordinates", "speeds", "states", "generalized_forces", "joint_wrenches", "contact_forces")
_ROTATIONS = ("rx", "ry", "rz")
_WRENCH = ("fx", "fy", "fz", "mx", "my", "mz")
_TITLES = {"coordinates": "Coordinates", "speeds": "Speeds", "states": "States",
           "generalized_forces": "Inverse Dynamics Generalized Forces", "joint_wrenches": "Joint Reactions",
           "contact_forces": "Contact Forces"}


def _is_rotation(name: str) -> bool:
    return name.rsplit("_", 1)[-1] in _ROTATIONS


def _joint_of(name: str) -> str:
    return name.rsplit("_", 1)[0]


def _first_chart(result):
    """The result with every switching joint's coordinates in its first chart."""
    if not np.size(result.charts) or not np.any(np.asarray(result.charts) != 0):
        return result
    q, v = result.in_chart(0)
    return replace(result, q=q, v=v, charts=np.zeros_like(np.asarray(result.charts)))


def table(result, what: str = "coordinates", degrees: bool = False, generalized_forces=None) -> tuple:
    """``(labels, data)`` of one quantity of a run: the column labels (time excluded) and the
    (T, ncol) values (module docstring). ``degrees``: rotations (and their rates) in degrees.
    ``generalized_forces``: the (T, nv) generalized forces, for ``"generalized_forces"``
    (:func:`hbe_sym.sim.joint_forces.generalized_forces`; ``Result.to_sto`` computes them)."""
    if what not in QUANTITIES:
        raise ValueError(f"what = {what!r}: expected one of {', '.join(QUANTITIES)}")
    res = _first_chart(result)
    names = list(res.coordinate_names) or [f"q{i}" for i in range(res.q.shape[1])]
    rot = np.array([_is_rotation(n) for n in names], bool)
    conv = np.where(rot, 180.0 / np.pi, 1.0) if degrees else np.ones(len(names))
    if what in ("coordinates", "speeds", "states"):
        q, v = np.asarray(res.q, float) * conv, np.asarray(res.v, float) * conv
        if what == "coordinates":
            return names, q
        if what == "speeds":
            return names, v
        labels = [f"/jointset/{_joint_of(n)}/{n}/value" for n in names]
        labels += [f"/jointset/{_joint_of(n)}/{n}/speed" for n in names]
        return labels, np.hstack([q, v])
    if what == "generalized_forces":
        tau = None if generalized_forces is None else np.asarray(generalized_forces, float)
        if tau is None or tau.shape != (len(res), len(names)):
            raise ValueError("what = 'generalized_forces' needs the (T, nv) generalized forces "
                             + ("" if tau is None else f"(got shape {tau.shape}, expected {(len(res), len(names))}) ")
                             + "; Result.to_sto/to_mot/to_csv compute them: pass model=<the CompiledModel or Model "
                               "the run used>")
        return [f"{n}_moment" if r else f"{n}_force" for n, r in zip(names, rot)], tau
    if what == "joint_wrenches":
        w = np.asarray(res.joint_wrench, float)
        joints = list(res.joint_names) or [f"joint{i}" for i in range(w.shape[1])]
        bodies = list(res.body_names) if len(res.body_names) == len(joints) else ["child"] * len(joints)
        labels = [f"{j}_on_{b}_in_{j}_{c}" for j, b in zip(joints, bodies) for c in _WRENCH]
        return labels, w.reshape(len(res), -1)
    f = np.asarray(res.contact_force, float)
    points = list(res.point_names) or [f"point{i}" for i in range(f.shape[1])]
    return [f"{p}_force_v{c}" for p in points for c in "xyz"], f.reshape(len(res), -1)


def write_atomically(path: Path, write, binary: bool = False) -> None:
    """Write a file through ``write(f)`` into a temporary beside ``path`` and move it into place,
    with the permissions of a file opened normally (mkstemp makes it private): a failed write
    leaves no partial file and the old one, if any, as it was."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with (os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", encoding="utf-8", newline="\n")) as f:
            write(f)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _write_text(path: Path, text_rows, overwrite: bool) -> None:
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a folder; give a file path")
    write_atomically(path, text_rows)


def _rows(f, t, data, sep: str) -> None:
    np.savetxt(f, np.column_stack([np.asarray(t, float), data]), fmt="%.17g", delimiter=sep)


def write_csv(path, result, what: str = "coordinates", degrees: bool = False, overwrite: bool = False,
              generalized_forces=None) -> Path:
    """One quantity of a run as CSV: a header line ``time,<labels>``, then one row per sample
    (SI units; rotations in degrees with ``degrees=True``); ``generalized_forces`` as for
    :func:`table`. Returns the path."""
    labels, data = table(result, what, degrees, generalized_forces)

    def body(f):
        f.write(",".join(["time"] + labels) + "\n")
        _rows(f, result.t, data, ",")

    _write_text(Path(path), body, overwrite)
    return Path(path)


def write_storage(path, result, what: str = "coordinates", degrees: bool | None = None, overwrite: bool = False,
                  generalized_forces=None) -> Path:
    """One quantity of a run in OpenSim's storage format (module docstring). ``degrees`` None:
    degrees for a ``.mot`` file's coordinates and speeds, radians otherwise;
    ``generalized_forces`` as for :func:`table`. Returns the path."""
    path = Path(path)
    angular = what in ("coordinates", "speeds", "states")
    if degrees is None:
        degrees = angular and path.suffix.lower() == ".mot"
    labels, data = table(result, what, bool(degrees), generalized_forces)
    in_degrees = "yes" if (degrees and angular) else "no"

    def body(f):
        f.write(f"{_TITLES[what]}\nversion=1\nnRows={len(result.t)}\nnColumns={len(labels) + 1}\n"
                f"inDegrees={in_degrees}\nendheader\n")
        f.write("\t".join(["time"] + labels) + "\n")
        _rows(f, result.t, data, "\t")

    _write_text(path, body, overwrite)
    return path
