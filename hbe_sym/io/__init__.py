"""Input and output: model export to URDF and MJCF (independent oracles, other tools)."""

from .export import to_mjcf, to_urdf

__all__ = ["to_urdf", "to_mjcf"]
