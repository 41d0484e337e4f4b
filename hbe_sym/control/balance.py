"""The balance layer: the capture point of the centre of mass feeds the ankle and hip strategies.

The capture point (extrapolated centre of mass) of the linear inverted pendulum,
ξ = c + ċ / ω₀ with ω₀ = √(g / h) (Hof, Gazendam & Sinke 2005, J Biomech 38:1; Pratt et al.
2006, "Capture point", IEEE-RAS Humanoids), is where the centre of pressure would have to be for
the body to come to rest over it. The layer compares it, every evaluation of the compiled
controller, with a target over the support (by default the centre of mass at the start) and
shifts the references of the tracked ankle and hip rotations by gain × (ξ − target) in the
horizontal plane (their rates by gain × ċ): the ankle strategy tilts the whole body about the
ankles, the hip strategy the upper body about the hips, each towards bringing the centre of mass
back (Horak & Nashner 1986, J Neurophysiol 55:1369, describe both strategies in people).

With the feet flat, an ankle rotation δ moves the centre of mass by about h_a δ (h_a its height
above the ankles) and a hip rotation by about s_u h_u δ (s_u the share of the mass above the
hips, h_u its centre's height above them), so a gain of ``ankle / h_a`` rad per metre moves the
centre of mass by the share ``ankle`` of the capture point's error. The signs follow this
project's coordinates (x forward, y left, z up; ankle ry+ plantar flexion, hip ry+ extension:
both move the centre of mass backwards; ankle rx+ tilts the body above the foot to the left).

The layer acts on outputs driven by generalized forces (relative degree 2). It has no stepping
strategy: a push that carries the capture point out of the feet's support still topples the body.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["Balance"]

#: bodies of a leg (below the hip), by name prefix, for the hip strategy's upper-body share
LEG_PREFIXES = ("thigh_", "shank_", "foot_", "toes_")


@dataclass
class Balance:
    """The capture-point balance layer of :class:`hbe_sym.control.Tracking` (``balance=``).

    Attributes
    ----------
    ankle : the share of the capture point's error the ankles' references move the centre of
        mass by (0: no ankle strategy).
    hip : the same for the hips' sagittal references (0: no hip strategy).
    target : world (x, y) the capture point is brought to (m); None: the centre of mass at the
        run's start (the body's own support point).
    omega0 : 1/s, the inverted pendulum's √(g / h); None: from the start's centre-of-mass height
        above the ankles.
    """

    ankle: float = 0.3
    hip: float = 0.0
    target: Sequence[float] | None = None
    omega0: float | None = None

    def __post_init__(self):
        for nm in ("ankle", "hip"):
            v = getattr(self, nm)
            if not (np.isfinite(v) and 0 <= v <= 20):
                raise ValueError(f"Balance.{nm} must lie in [0, 20], got {v!r}")
        if self.omega0 is not None and not (np.isfinite(self.omega0) and self.omega0 > 0):
            raise ValueError(f"Balance.omega0 must be positive and finite, got {self.omega0!r}")
        if self.target is not None:
            t = np.asarray(self.target, float)
            if t.shape != (2,) or not np.all(np.isfinite(t)):
                raise ValueError(f"Balance.target must be a finite (x, y), got {self.target!r}")

    def _geometry(self, cm, q0) -> dict:
        m = cm.model
        need = [n for n in ("ankle_l_ry", "ankle_r_ry", "hip_l_ry", "hip_r_ry") if n not in m.coordinate_names]
        if need:
            raise ValueError(f"Balance needs the coordinates {need} (a body with two legs)")
        oMi = cm.forward_kinematics(q0)
        com = cm.com(q0)
        feet = [m.body_id(b) for b in ("foot_l", "foot_r")]
        thighs = [m.body_id(b) for b in ("thigh_l", "thigh_r")]
        ankle = oMi[feet, :3, 3].mean(axis=0)
        hip = oMi[thighs, :3, 3].mean(axis=0)
        g = float(np.linalg.norm(m.gravity))
        # the mass above the hips: every body not in a leg (the pelvis turns with the trunk)
        upper = [i for i, b in enumerate(m.body_names) if not b.startswith(LEG_PREFIXES)]
        cb = np.einsum("bij,bj->bi", oMi[:, :3, :3], m.body_com) + oMi[:, :3, 3]
        mu = m.body_mass[upper]
        s_h = float(mu @ (cb[upper, 2] - hip[2])) / m.total_mass
        h_a = float(com[2] - ankle[2])
        if h_a <= 0 or s_h <= 0:
            raise ValueError("Balance: the centre of mass must lie above the ankles and the upper body above the hips")
        return dict(h_a=h_a, s_h=s_h, com=com, g=g)

    def config(self, cm, q0) -> dict:
        """The run's configuration entries (``bal_omega0``, ``bal_px``, ``bal_py``)."""
        geo = self._geometry(cm, q0)
        w0 = self.omega0 if self.omega0 is not None else math.sqrt(geo["g"] / geo["h_a"])
        tx, ty = (geo["com"][:2] if self.target is None else np.asarray(self.target, float))
        return dict(bal_omega0=float(w0), bal_px=float(tx), bal_py=float(ty))

    def feeds(self, cm, q0, idx) -> tuple:
        """(axis, gain) per tracked output (``idx``: coordinate indices): the capture point's
        horizontal axis it answers (-1: none) and the reference shift per metre (rad/m)."""
        m = cm.model
        geo = self._geometry(cm, q0)
        names = [m.coordinate_names[i] for i in idx]
        axis = np.full(len(idx), -1.0)
        gain = np.zeros(len(idx))
        for k, n in enumerate(names):
            if n in ("ankle_l_ry", "ankle_r_ry") and self.ankle > 0:
                axis[k], gain[k] = 0, self.ankle / geo["h_a"]
            elif n in ("ankle_l_rx", "ankle_r_rx") and self.ankle > 0:
                axis[k], gain[k] = 1, -self.ankle / geo["h_a"]
            elif n in ("hip_l_ry", "hip_r_ry") and self.hip > 0:
                axis[k], gain[k] = 0, self.hip / geo["s_h"]
        if not np.any(axis >= 0):
            raise ValueError("Balance: the tracking controller tracks none of the ankle or hip rotations it feeds")
        return axis, gain
