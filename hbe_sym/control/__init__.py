"""Neural control levels (Ivancevic, "Human–Robot Biodynamics", secs. 2.6–2.8), set up in Python
and run inside the compiled simulator.

* :mod:`.reflexes` — :class:`SpinalReflexes`, the autogenetic motor servo (stretch and Golgi
  reflexes through neural delays);
* :mod:`.tracking` — :class:`Tracking`, the cerebellar Lie-derivative controller, its
  :class:`Reference` and :func:`tracking_efficiency`;
* :mod:`.balance` — :class:`Balance`, the capture-point balance layer (ankle and hip strategies)
  that shifts the tracking controller's references;
* :mod:`.cortex` — :class:`FuzzyController`, the cortical fuzzy-topological controller;
* :mod:`.motions` — target movements from keyframe files (:func:`load_motion`).

Each ``pack`` method produces the flat tables of the compiled simulator, laid out as
:mod:`hbe_sym.sim.layout` describes.
"""

from .balance import Balance
from .cortex import LINGUISTIC, NMF, FuzzyController, default_fam, default_weights, mamdani
from .motions import MOTIONS_DIR, keyframe_path, load_motion, motion_names
from .reflexes import SpinalReflexes, reflex_delays
from .tracking import Reference, Tracking, tracking_efficiency

__all__ = ["SpinalReflexes", "Tracking", "Balance", "Reference", "FuzzyController", "mamdani", "default_fam",
           "default_weights", "reflex_delays", "load_motion", "motion_names", "keyframe_path",
           "tracking_efficiency", "MOTIONS_DIR", "NMF", "LINGUISTIC"]
