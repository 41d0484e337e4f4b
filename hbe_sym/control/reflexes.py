"""Spinal reflexes (Ivancevic, "Human–Robot Biodynamics", sec. 2.6): the autogenetic motor servo
(Houk 1979): per muscle a stretch reflex (positive length and velocity feedback above a
gamma-set threshold) and a Golgi tendon reflex (negative force feedback), each through a
neural transmission delay. :meth:`SpinalReflexes.pack` produces the reflex table of the
compiled simulator (:mod:`hbe_sym.sim.layout`, ``RFX``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..codegen import layout as L

__all__ = ["SpinalReflexes", "reflex_delays", "REGION_DELAY"]


#: short-latency reflex loop delay (s) by body region (:data:`hbe_sym.body.skeleton.REGIONS`):
#: latencies grow with the conduction distance to the spinal segment, about 10 ms for neck
#: muscles, 15 ms for trunk, 20 ms for arm (biceps) and 30 ms for leg (soleus) muscles
#: (order-of-magnitude values after Matthews 1991, "The human stretch reflex and the motor
#: cortex", Trends Neurosci 14:87); a joint of no region takes the longest, the leg's
REGION_DELAY = {"cervical": 0.010, "thoracic": 0.015, "lumbar": 0.015, "pelvis": 0.015, "arm": 0.020, "leg": 0.030,
                "": 0.030}


def reflex_delays(model) -> np.ndarray:
    """(nv,) loop delay (s) of the short-latency stretch reflex per coordinate, by the region of
    its joint (``model.joint_region``, from the skeleton's joint groups; :data:`REGION_DELAY`)."""
    unknown = sorted(set(model.joint_region) - set(REGION_DELAY))
    if unknown:
        raise ValueError(f"reflex delays: unknown joint regions {unknown}; known are {sorted(REGION_DELAY)}")
    return np.array([REGION_DELAY[r] for r in model.coord_group])


@dataclass
class SpinalReflexes:
    """Stretch and Golgi reflexes for every muscle (scalars apply to all muscles).

    Attributes
    ----------
    k_length : stimulation per rad of stretch beyond the threshold (the positional stiffness
        gain G ≈ dF/dx of the paper, in units of stimulation).
    k_velocity : stimulation per rad/s of lengthening rate.
    k_golgi : stimulation removed per unit of F/F₀ (negative force feedback).
    threshold : rad, the stretch above which the spindle fires; a gamma (fusimotor) bias lowers
        it (negative values make the reflex active at the reference posture).
    delay : s, per muscle or per coordinate (None: :func:`reflex_delays`).
    q_ref : the posture the lengths are measured from (None: the run's q0).
    """

    k_length: Any = 2.0
    k_velocity: Any = 0.1
    k_golgi: Any = 0.0
    threshold: Any = 0.0
    delay: Any = None
    q_ref: Any = None

    def pack(self, model, muscle_table: np.ndarray, q0: np.ndarray, dt: float) -> tuple:
        """(per-muscle table (nmus, 6), history length) for the simulator."""
        nmus = len(muscle_table)
        coords = muscle_table[:, L.MUS.col("coord")].astype(int)
        delays = reflex_delays(model) if self.delay is None else self.delay
        delays = np.asarray(delays, float)
        if delays.ndim == 1 and delays.shape == (model.nv,):
            delays = delays[coords]
        delays = np.broadcast_to(delays, (nmus,)).astype(float)
        if np.any(delays < dt * (1 - 1e-9)):
            raise ValueError(f"reflex delays must be at least one step (dt = {dt}); got {delays.min()}")
        q_ref = q0 if self.q_ref is None else np.broadcast_to(np.asarray(self.q_ref, float), (model.nq,))
        cols = []
        for name in ("k_length", "k_velocity", "k_golgi"):
            a = np.broadcast_to(np.asarray(getattr(self, name), float), (nmus,)).astype(float)
            if np.any(a < 0) or not np.all(np.isfinite(a)):
                raise ValueError(f"reflex {name} must be non-negative and finite")
            cols.append(a)
        thr = np.broadcast_to(np.asarray(self.threshold, float), (nmus,)).astype(float)
        table = L.RFX.pack(nmus, k_length=cols[0], k_velocity=cols[1], k_golgi=cols[2], threshold=thr, delay=delays,
                           q_ref=q_ref[coords])
        nhist = int(np.ceil(delays.max() / dt)) + 3
        return table, nhist
