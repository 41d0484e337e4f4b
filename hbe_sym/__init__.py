"""HBE-Sym: a symbolic model compiler and simulator for human biodynamics on SE(3) trees."""

__version__ = "0.1.0"

from .body import BodySpec, Model, ModelError  # noqa: E402

__all__ = ["Model", "BodySpec", "ModelError", "__version__"]
