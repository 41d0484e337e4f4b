"""Neck criteria: Nij (FMVSS 208 / Eppinger et al.), peak tension and compression, AIS 3+ risk.

Nij
---
From the upper-neck load cell's shear force Fx, axial force Fz and moment My (SAE J211/1 sign
convention: Fz > 0 tension, My > 0 flexion), the moment about the occipital condyles is

    M_OCy = My - D Fx,

with D the distance from the load cell's sensing axis to the condyle axis (SAE J1727; Eppinger
et al. 1999: D = 0.01778 m for the Hybrid III upper-neck load cell). At each instant one of
the four loading modes holds (tension or compression, flexion or extension) and

    Nij = Fz / Fzc + M_OCy / Myc

with the intercepts (Fzc, Myc) of that mode taken with the sign of the load, so Nij >= 0;
the other three modes are zero at that instant (49 CFR 571.208 S6.6(a), S15.3.6(a)).
Channels are filtered at CFC 600 first (S6.6(a)(1)).

Intercepts (N, N m) and D (m)
-----------------------------
hybrid3-50m : 6806 tension, 6160 compression, 310 flexion, 135 extension
              (49 CFR 571.208 S6.6(a)(3), verified against the eCFR text)
hybrid3-5f  : 4287, 3880, 155, 67 (49 CFR 571.208 S15.3.6(a)(3), verified)
hybrid3-95m : 8216, 7440, 415, 179 (Eppinger et al. 2000, NHTSA, "Supplement: development of
              improved injury criteria ... II", scaled from the 50th male; not in FMVSS 208;
              taken from the supplement's table as recalled, not re-verified here)
D = 0.01778 m for all three Hybrid III sizes (same upper-neck load-cell geometry; SAE J1727).
"""

from __future__ import annotations

import numpy as np

from ._common import NijResult, Peak, option, series, time_axis
from .filters import cfc as cfc_filter

__all__ = ["nij", "nij_history", "neck_axial_peaks", "nij_ais3_risk", "NIJ_DUMMIES"]

# dummy: (Fzc tension N, Fzc compression N, Myc flexion N m, Myc extension N m, D m,
#         peak tension limit N, peak compression limit N)
NIJ_DUMMIES = {
    # 49 CFR 571.208 S6.6(a)(3), S6.6(b), S6.6(c)
    "hybrid3-50m": (6806.0, 6160.0, 310.0, 135.0, 0.01778, 4170.0, 4000.0),
    # 49 CFR 571.208 S15.3.6(a)(3), S15.3.6(b), S15.3.6(c)
    "hybrid3-5f": (4287.0, 3880.0, 155.0, 67.0, 0.01778, 2620.0, 2520.0),
    # Eppinger et al. 2000 (supplement), scaled; FMVSS 208 has no 95th male peak limits
    "hybrid3-95m": (8216.0, 7440.0, 415.0, 179.0, 0.01778, None, None),
}

MODES = ("NTE", "NTF", "NCE", "NCF")


def _filtered(t, x, cfc):
    return x if cfc is None else cfc_filter(t, x, cfc)


def _nij_curve(t, fx, fz, my, dummy, cfc):
    # the instantaneous Nij of the mode that holds, and the mode's (tension, flexion) flags
    dummy = option(dummy, NIJ_DUMMIES, "dummy")
    fx = series(fx, t.size, "fx")
    fz = series(fz, t.size, "fz")
    my = series(my, t.size, "my")
    fzc_t, fzc_c, myc_f, myc_e, d = NIJ_DUMMIES[dummy][:5]
    # filter, then transfer the moment to the occipital condyles
    fx, fz, my = (_filtered(t, x, cfc) for x in (fx, fz, my))
    moc = my - d * fx
    tension, flexion = fz >= 0.0, moc >= 0.0
    value = np.abs(fz) / np.where(tension, fzc_t, fzc_c) + np.abs(moc) / np.where(flexion, myc_f, myc_e)
    return value, tension, flexion


def nij_history(t, fx, fz, my, dummy: str = "hybrid3-50m", cfc: float | None = 600) -> np.ndarray:
    """(T,) the Nij of the loading mode that holds at each sample (the curve :func:`nij` takes
    the peak of); the arguments as for :func:`nij`."""
    t = time_axis(t, "t")
    return _nij_curve(t, fx, fz, my, dummy, cfc)[0]


def nij(t, fx, fz, my, dummy: str = "hybrid3-50m", cfc: float | None = 600) -> NijResult:
    """Four-mode neck injury criterion Nij (FMVSS 208 S6.6).

    Parameters
    ----------
    t : array_like, shape (T,)
        Time (s); uniform when ``cfc`` is not None.
    fx, fz : array_like, shape (T,)
        Upper-neck shear and axial force (N), J211 signs (Fz > 0 tension).
    my : array_like, shape (T,)
        Upper-neck moment about y at the load cell (N m), J211 signs (My > 0 flexion).
    dummy : {"hybrid3-50m", "hybrid3-5f", "hybrid3-95m"}
        Selects the intercepts and the condyle offset D.
    cfc : float or None
        Channel class of the J211 filter applied to all three channels (600 in FMVSS 208);
        None uses the channels as given.

    Returns
    -------
    NijResult
        ``(value, mode, time)`` of the largest Nij, plus ``.modes``, the peak of each mode.
    """
    t = time_axis(t, "t")
    value, tension, flexion = _nij_curve(t, fx, fz, my, dummy, cfc)
    # per-mode peaks (a mode that never occurs peaks at 0)
    masks = {
        "NTE": tension & ~flexion,
        "NTF": tension & flexion,
        "NCE": ~tension & ~flexion,
        "NCF": ~tension & flexion,
    }
    modes = {}
    for name in MODES:
        m = masks[name]
        if m.any():
            k = int(np.flatnonzero(m)[np.argmax(value[m])])
            modes[name] = Peak(float(value[k]), float(t[k]))
        else:
            modes[name] = Peak(0.0, float("nan"))
    top = max(MODES, key=lambda n: modes[n].value)
    return NijResult(modes[top].value, top, modes[top].time, modes)


def neck_axial_peaks(t, fz, cfc: float | None = 600, dummy: str = "hybrid3-50m") -> dict:
    """Peak upper-neck tension and compression (FMVSS 208 S6.6(b), (c)).

    Parameters
    ----------
    t : array_like, shape (T,)
        Time (s).
    fz : array_like, shape (T,)
        Upper-neck axial force (N), J211 sign (Fz > 0 tension).
    cfc : float or None
        J211 channel class applied first (600 as for Nij), or None.
    dummy : str
        Selects the limits reported (see :data:`NIJ_DUMMIES`).

    Returns
    -------
    dict
        ``{"tension": Peak, "compression": Peak, "tension_limit": N or None,
        "compression_limit": N or None}``; both peaks are positive magnitudes (N), 0 if the
        channel never pulls (or pushes).
    """
    dummy = option(dummy, NIJ_DUMMIES, "dummy")
    t = time_axis(t, "t")
    fz = _filtered(t, series(fz, t.size, "fz"), cfc)
    kt, kc = int(np.argmax(fz)), int(np.argmin(fz))
    return {
        "tension": Peak(max(float(fz[kt]), 0.0), float(t[kt])),
        "compression": Peak(max(-float(fz[kc]), 0.0), float(t[kc])),
        "tension_limit": NIJ_DUMMIES[dummy][5],
        "compression_limit": NIJ_DUMMIES[dummy][6],
    }


def nij_ais3_risk(nij_value) -> np.ndarray | float:
    """Probability of an AIS 3+ neck injury from Nij (Eppinger et al. 1999/2000).

    p = 1 / (1 + exp(3.2269 - 1.9688 Nij)), the curve of the FMVSS 208 final rule (22 % at
    Nij = 1.0) and of NCAP since 2011.
    """
    n = np.asarray(nij_value, dtype=float)
    if not np.all(np.isfinite(n)) or np.any(n < 0.0):
        raise ValueError(f"nij_value must be finite and >= 0, got {nij_value!r}")
    p = 1.0 / (1.0 + np.exp(3.2269 - 1.9688 * n))
    return float(p) if p.ndim == 0 else p
