"""Scenarios: what users run.

Impact (:mod:`.impact`): a seated pilot ejected at 15 g, a belted occupant in a 70 km/h frontal
crash. Movements on the ground (:mod:`.movement`): quiet standing under noise and pushes, and
the shipped reference motions (squat, step, jump-kick), each judged in the world as well as in
joint space (did the body fall, its centre of mass over the support, ground forces in body
weights, joint torques against the subject's strengths).

Each is a function ``scenarios.<name>(model, **options) -> ScenarioResult`` with ``.result``
(the :class:`hbe_sym.sim.Result`) and ``.report`` (named figures, SI units). :data:`SCENARIOS`
lists them with their options (``hbe run --list``).
"""

from .impact import SCENARIOS as _IMPACT
from .impact import ScenarioResult, ejection, frontal_crash, pulse_table
from .movement import jump_kick, movement_report, squat, stand, step, support_margin

#: scenario name (as ``hbe run`` spells it) -> (function, its options with defaults)
SCENARIOS = dict(_IMPACT)
SCENARIOS.update({
    "stand": (stand, dict(duration=10.0, noise=2.0, push=None)),
    "squat": (squat, dict(duration=0.0, muscles=False)),
    "step": (step, dict(duration=0.0, muscles=False)),
    "jump-kick": (jump_kick, dict(duration=0.0, muscles=False)),
})

__all__ = ["ScenarioResult", "ejection", "frontal_crash", "pulse_table", "stand", "squat", "step", "jump_kick",
           "movement_report", "support_margin", "SCENARIOS"]
