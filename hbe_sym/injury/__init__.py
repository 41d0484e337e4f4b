"""Injury criteria on plain arrays (simulated runs or measured crash-dummy channels).

SI in, SI out: time in s, accelerations in m/s^2, forces in N, moments in N m, angular
velocities in rad/s, deflections in m. Criteria defined on accelerations in g (HIC, DRI, the
60 g chest limit) divide by g = 9.80665 m/s^2 internally (:data:`G`). See docs/injury.md for
each criterion's formula, source, tolerance values and risk curves.

Filtering: :func:`cfc` is the SAE J211/1 channel-frequency-class filter. :func:`nij`,
:func:`neck_axial_peaks`, :func:`lumbar_load`, :func:`chest_3ms` and
:func:`viscous_criterion` filter at the class their standard uses unless ``cfc=None``;
:func:`hic`, :func:`bric` and :func:`dri` take the channel as given (filter head
accelerations at CFC 1000 first).
"""

from ._common import G, HICResult, NijResult, Peak
from .body import SPINE_LEVELS, proper_acceleration, spine_compression, spine_loads, upper_neck
from .chest import CHEST_3MS_LIMIT, chest_3ms, viscous_criterion
from .filters import J211_CORRIDOR, cfc, cfc_coefficients, cfc_response_db, j211_corridor_db
from .head import BRIC_CRITICAL, bric, hic, hic15, hic36, hic_ais3_risk
from .covariant import CovariantJolt, covariant_jolt, generalized_joint_forces
from .jolt import JoltPeak, jolt_peaks, wrench_rate
from .neck import NIJ_DUMMIES, neck_axial_peaks, nij, nij_ais3_risk, nij_history
from .spine import (
    DRI_OMEGA,
    DRI_ZETA,
    LUMBAR_LIMIT,
    LumbarResult,
    dri,
    dri_history,
    dri_spinal_injury_risk,
    lumbar_load,
)

__all__ = [
    "G",
    "spine_compression",
    "spine_loads",
    "upper_neck",
    "proper_acceleration",
    "SPINE_LEVELS",
    "cfc",
    "cfc_coefficients",
    "cfc_response_db",
    "j211_corridor_db",
    "J211_CORRIDOR",
    "hic",
    "hic15",
    "hic36",
    "hic_ais3_risk",
    "HICResult",
    "bric",
    "BRIC_CRITICAL",
    "nij",
    "nij_ais3_risk",
    "nij_history",
    "neck_axial_peaks",
    "NijResult",
    "NIJ_DUMMIES",
    "dri",
    "dri_history",
    "dri_spinal_injury_risk",
    "DRI_OMEGA",
    "DRI_ZETA",
    "lumbar_load",
    "LumbarResult",
    "LUMBAR_LIMIT",
    "chest_3ms",
    "CHEST_3MS_LIMIT",
    "viscous_criterion",
    "jolt_peaks",
    "covariant_jolt",
    "generalized_joint_forces",
    "CovariantJolt",
    "wrench_rate",
    "JoltPeak",
    "Peak",
]
