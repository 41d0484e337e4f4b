"""Input and output: model export to URDF and MJCF (independent oracles, other tools); a run's
records as CSV and OpenSim storage files (``.sto``, ``.mot``); motion capture in
(:mod:`hbe_sym.io.mocap`: markers, force plates, scaling, IK and a lab's inverse dynamics)."""

from .export import to_mjcf, to_urdf
from .storage import QUANTITIES, write_csv, write_storage

__all__ = ["to_urdf", "to_mjcf", "write_csv", "write_storage", "QUANTITIES"]
