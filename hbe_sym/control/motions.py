"""Target movements: keyframe files (``hbe_sym/data/motions/*.toml``) joined by quintic Hermite
segments and turned into a :class:`~hbe_sym.control.tracking.Reference` for tracking.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import numpy as np

from .tracking import Reference, Tracking

__all__ = ["load_motion", "motion_names", "keyframe_path", "MOTIONS_DIR"]


#: the shipped movements (``hbe_sym/data/motions``, a resource of the installed package)
MOTIONS_DIR = importlib.resources.files("hbe_sym") / "data" / "motions"


def motion_names() -> list:
    """Names of the target movements shipped in ``hbe_sym/data/motions``."""
    return sorted(p.name[:-len(".toml")] for p in MOTIONS_DIR.iterdir() if p.name.endswith(".toml"))


def keyframe_path(times, frames, t) -> np.ndarray:
    """Keyframes (K,), (K, n) joined by quintic Hermite segments: at each key the rate of the
    shape-preserving PCHIP interpolant (Fritsch & Carlson 1980: no overshoot between keys) and
    zero acceleration, at rest at both ends. C² in time; the reference built from its samples
    smooths the jerk. Returns the path at times ``t``, (len(t), n)."""
    from scipy.interpolate import PchipInterpolator

    times, frames, t = np.asarray(times, float), np.asarray(frames, float), np.asarray(t, float)
    rate = PchipInterpolator(times, frames).derivative()(times)
    rate[0] = rate[-1] = 0.0
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    h = (times[k + 1] - times[k])[:, None]
    s = np.clip((t - times[k])[:, None] / h, 0.0, 1.0)
    # the quintic Hermite basis with zero end accelerations
    h0 = 1 - 10 * s**3 + 15 * s**4 - 6 * s**5
    h1 = s - 6 * s**3 + 8 * s**4 - 3 * s**5
    h4 = -4 * s**3 + 7 * s**4 - 3 * s**5
    h5 = 10 * s**3 - 15 * s**4 + 6 * s**5
    return h0 * frames[k] + h1 * h * rate[k] + h4 * h * rate[k + 1] + h5 * frames[k + 1]


def load_motion(name, model, q0=None, coordinates="joints", samples_per_s: int = 200,
                check_range: bool = True) -> tuple:
    """A target movement as ``(Reference, coordinate selection)`` for :class:`Tracking`.

    ``name`` is a shipped movement (:func:`motion_names`) or a path to a keyframe TOML file
    (``[[key]]`` tables with ``t`` and a ``[key.q]`` table of coordinate values; unnamed
    coordinates keep their value in ``q0``). The keyframes are joined by :func:`keyframe_path`
    (quintic Hermite segments with shape-preserving rates: no overshoot past the keys), sampled
    at ``samples_per_s``, and the samples make a :class:`Reference` (a quintic spline, so y_R‴
    is continuous, as tracking through the muscles needs).

    ``coordinates``: any coordinate set of :class:`Tracking` (``"joints"``, ``"all"``,
    ``"rotations"``, ``"root+rotations"``, or a list of names).

    ``check_range``: the movement (keyframes and the spline
    between them) must stay inside the subject's ranges of motion; a ValueError names the
    first coordinate that leaves it, when and by how much (a motion past a range fights the
    range-of-motion barrier, which muscles cannot overcome).
    """
    from ..body.tomlio import check_keys, read_toml

    path = Path(name) if str(name).endswith(".toml") else MOTIONS_DIR / f"{name}.toml"
    if not path.is_file():
        raise ValueError(f"no movement {name!r}; shipped: {motion_names()}")
    doc = read_toml(path)  # a malformed file raises an error naming it (a ValueError)
    # unknown keys in any table name the file, the table and the closest known key
    check_keys(f"{path}: top level", doc, {"name", "description", "duration", "key"}, ValueError)
    keys = doc.get("key")
    if not isinstance(keys, list) or len(keys) < 2:
        raise ValueError(f"{path}: needs at least two [[key]] frames")
    for k, key in enumerate(keys):
        if not isinstance(key, dict) or not isinstance(key.get("q", {}), dict):
            raise ValueError(f"{path}: [[key]] #{k + 1} must be a table with t and a [key.q] table")
        check_keys(f"{path}: [[key]] #{k + 1}", key, {"t", "q"}, ValueError)
        check_keys(f"{path}: [key.q] of [[key]] #{k + 1} (coordinate names)", key.get("q", {}),
                   model.coordinate_names, ValueError)
    q0 = np.zeros(model.nq) if q0 is None else np.asarray(q0, float)
    times, frames = [], []
    for k, key in enumerate(keys):
        if "t" not in key:
            raise ValueError(f"{path}: key #{k + 1} has no t")
        q = q0.copy()
        for cname, val in key.get("q", {}).items():
            if cname not in model.coordinate_names:
                raise ValueError(f"{path}: key #{k + 1}: unknown coordinate {cname!r}")
            q[model.coordinate_id(cname)] = float(val)
        times.append(float(key["t"]))
        frames.append(q)
    times = np.array(times)
    if np.any(np.diff(times) <= 0):
        raise ValueError(f"{path}: key times must increase")
    grid = np.linspace(times[0], times[-1], max(6, int((times[-1] - times[0]) * samples_per_s) + 1))
    samples = keyframe_path(times, np.array(frames), grid)
    if check_range:
        lo, hi = model.coord_range[:, 0], model.coord_range[:, 1]
        over = np.where(np.isfinite(hi), samples - hi, 0.0)
        under = np.where(np.isfinite(lo), lo - samples, 0.0)
        excess = np.maximum(over, under)
        if excess.max() > 1e-9:
            k, i = np.unravel_index(np.argmax(excess), excess.shape)
            raise ValueError(f"{path}: {model.coordinate_names[i]} = {samples[k, i]:.3f} rad at t = {grid[k]:.3f} s "
                             f"leaves its range of motion [{lo[i]:.3f}, {hi[i]:.3f}] by {excess[k, i]:.3f} rad")
    sel = Tracking(coordinates, None).indices(model)
    return Reference(grid, samples[:, sel], at_rest=True), coordinates
