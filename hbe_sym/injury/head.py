"""Head criteria: HIC (FMVSS 208), BrIC (Takhounts et al. 2013) and the AIS 3+ head risk.

HIC
---
For any two times t1 < t2 no more than ``window`` apart (49 CFR 571.208 S6.2: 15 ms for
HIC15, 36 ms for HIC36),

    HIC = max (t2 - t1) [ (1 / (t2 - t1)) int_{t1}^{t2} a_r(t) dt ]^2.5,

with a_r the resultant head acceleration at the head's centre of gravity expressed in g
(a_r [m/s^2] / 9.80665) and the times in s. The channel is taken as piecewise linear between
samples, so its integral is the trapezoidal cumulative sum, exact for that interpolation. The
maximum is searched over every pair of samples no more than ``window`` apart (O(N W / dt)
work) and over every interval of exactly ``window`` that starts or ends at a sample (the
other end interpolated exactly), which is where the maximum lies for pulses longer than the
window. Inside a cell the HIC surface is stationary at its maximum (there
a(t1) = a(t2) = 0.6 x the mean, from d/dt_i of I^2.5 / D^1.5), so the search over samples
misses the continuous maximum by O(dt^2) only.

BrIC
----
BrIC = sqrt( (wx/wxC)^2 + (wy/wyC)^2 + (wz/wzC)^2 ), each w the peak magnitude of that
component of the head's angular velocity (rad/s) over the event, with the critical values of
Takhounts et al. (2013), "Development of brain injury criteria (BrIC)", Stapp Car Crash
Journal 57: 243-266 (from CSDM / MPS of the SIMon and GHBMC brain models):
wxC = 66.25, wyC = 56.45, wzC = 42.87 rad/s.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr

from ._common import G, HICResult, channel, option, positive, resultant, time_axis

__all__ = ["hic", "hic15", "hic36", "bric", "hic_ais3_risk", "BRIC_CRITICAL"]

# Takhounts et al. 2013, Stapp Car Crash J. 57, Table 5 (CSDM-based): rad/s about x, y, z
BRIC_CRITICAL = (66.25, 56.45, 42.87)


def _cumulative_at(tau, t, a, c):
    """Integral of the piecewise-linear ``a`` from t[0] to ``tau`` (exact)."""
    j = np.clip(np.searchsorted(t, tau, side="right") - 1, 0, t.size - 2)
    s = tau - t[j]
    h = t[j + 1] - t[j]
    slope = (a[j + 1] - a[j]) / h
    return c[j] + a[j] * s + 0.5 * slope * s * s


def hic(t, a, window: float = 0.015) -> HICResult:
    """Head Injury Criterion of a head acceleration channel (FMVSS 208 S6.2).

    Parameters
    ----------
    t : array_like, shape (T,)
        Strictly increasing time (s); uniform sampling is not required.
    a : array_like, shape (T,) or (T, 3)
        Resultant head acceleration (m/s^2, >= 0), or its three components (m/s^2) from
        which the resultant is formed. Filter the components first (CFC 1000, see
        :func:`hbe_sym.injury.cfc`).
    window : float
        Largest interval t2 - t1 (s): 0.015 for HIC15, 0.036 for HIC36.

    Returns
    -------
    HICResult
        ``(value, t1, t2)``; HIC is dimensionless (acceleration in g = a / 9.80665, time in s).

    Raises
    ------
    ValueError
        Non-finite or mismatched input, non-increasing ``t``, a negative resultant, or
        ``window`` <= 0.
    """
    t = time_axis(t, "t")
    acc = channel(a, t.size, "a", ncols=3)
    window = positive(window, "window", "s")
    if acc.ndim == 1 and np.any(acc < 0.0):
        i = int(np.flatnonzero(acc < 0.0)[0])
        raise ValueError(
            f"a must be the resultant head acceleration (>= 0) or its (T, 3) components; "
            f"a[{i}] = {acc[i]!r}"
        )
    # resultant in g; trapezoidal cumulative integral (g s) at the samples
    ag = resultant(acc) / G
    c = np.concatenate(([0.0], np.cumsum(0.5 * (ag[1:] + ag[:-1]) * np.diff(t))))
    best, t1, t2 = 0.0, float(t[0]), float(t[0])
    tol = window * 1e-12

    def consider(d, integral, start, stop):
        nonlocal best, t1, t2
        ok = (d > 0.0) & (d <= window + tol) & (integral > 0.0)
        if not ok.any():
            return
        val = np.where(ok, np.maximum(integral, 0.0) ** 2.5 / np.where(ok, d, 1.0) ** 1.5, -1.0)
        k = int(np.argmax(val))
        if val[k] > best:
            best, t1, t2 = float(val[k]), float(start[k]), float(stop[k])

    # every sample pair (i, i + k) no more than `window` apart
    reach = np.searchsorted(t, t + window + tol, side="right") - 1 - np.arange(t.size)
    for k in range(1, int(reach.max()) + 1):
        consider(t[k:] - t[:-k], c[k:] - c[:-k], t[:-k], t[k:])
    # intervals of exactly `window` starting or ending at a sample
    if t[-1] - t[0] > window:
        starts = t[t + window <= t[-1]]
        consider(np.full(starts.size, window), _cumulative_at(starts + window, t, ag, c)
                 - _cumulative_at(starts, t, ag, c), starts, starts + window)
        stops = t[t - window >= t[0]]
        consider(np.full(stops.size, window), _cumulative_at(stops, t, ag, c)
                 - _cumulative_at(stops - window, t, ag, c), stops - window, stops)
    return HICResult(best, t1, t2, window)


def hic15(t, a) -> HICResult:
    """HIC with a 15 ms window (FMVSS 208 S6.2(b), limit 700). See :func:`hic`."""
    return hic(t, a, 0.015)


def hic36(t, a) -> HICResult:
    """HIC with a 36 ms window (FMVSS 208 S6.2(a), limit 1000). See :func:`hic`."""
    return hic(t, a, 0.036)


def bric(t, omega, *, critical=BRIC_CRITICAL) -> float:
    """Brain Injury Criterion of a head angular-velocity channel (Takhounts et al. 2013).

    Parameters
    ----------
    t : array_like, shape (T,)
        Strictly increasing time (s).
    omega : array_like, shape (T, 3)
        Head angular velocity (rad/s) about the head's anatomical x, y, z axes.
    critical : sequence of 3 floats
        Critical angular velocities (rad/s); default the 50th male values of Takhounts et al.
        (2013): 66.25, 56.45, 42.87.

    Returns
    -------
    float
        BrIC (dimensionless).
    """
    t = time_axis(t, "t")
    w = channel(omega, t.size, "omega", ncols=3, allow_1d=False)
    crit = np.array([positive(c, "critical angular velocity", "rad/s") for c in critical])
    if crit.size != 3:
        raise ValueError(f"critical needs 3 values (x, y, z) in rad/s, got {crit.size}")
    peak = np.max(np.abs(w), axis=0)
    return float(np.sqrt(np.sum((peak / crit) ** 2)))


def hic_ais3_risk(hic_value, form: str = "hic15") -> np.ndarray | float:
    """Probability of an AIS 3+ head injury from HIC.

    Parameters
    ----------
    hic_value : float or array_like
        HIC (>= 0).
    form : {"hic15", "nhtsa1995"}
        ``"hic15"``: the log-normal curve for HIC15 of Eppinger et al. (1999), NHTSA,
        "Development of improved injury criteria for the assessment of advanced automotive
        restraint systems - II", used for the FMVSS 208 final rule (65 FR 30680, 2000) and in
        NCAP since 2011: p = Phi((ln HIC15 - 7.45231) / 0.73998).
        ``"nhtsa1995"``: the logistic curve for HIC36 that NHTSA adopted in 1995 for NCAP
        (after Prasad & Mertz 1985): p = 1 / (1 + exp(3.39 + 200/HIC - 0.00372 HIC)).

    Returns
    -------
    float or ndarray
        Probability in [0, 1].
    """
    form = option(form, ("hic15", "nhtsa1995"), "form")
    h = np.asarray(hic_value, dtype=float)
    if not np.all(np.isfinite(h)) or np.any(h < 0.0):
        raise ValueError(f"hic_value must be finite and >= 0, got {hic_value!r}")
    # exp overflows to inf for HIC near 0: the risk is then 0, as written
    with np.errstate(divide="ignore", over="ignore"):
        if form == "hic15":
            p = ndtr((np.log(h) - 7.45231) / 0.73998)
        else:
            p = 1.0 / (1.0 + np.exp(3.39 + 200.0 / h - 0.00372 * h))
    p = np.where(h == 0.0, 0.0, p)
    return float(p) if p.ndim == 0 else p

