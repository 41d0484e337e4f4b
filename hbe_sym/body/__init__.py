"""Body trees: the frozen model, the default skeleton's topology, small example trees."""

from .model import COORD_SUFFIXES, BodySpec, Model, ModelError, rot_xyz

__all__ = ["Model", "BodySpec", "ModelError", "COORD_SUFFIXES", "rot_xyz"]
