"""HBE-Sym: a symbolic model compiler and simulator for human biodynamics on SE(3) trees.

>>> import hbe_sym                                             # doctest: +SKIP
>>> model = hbe_sym.build()                                    # default subject
>>> model = hbe_sym.build(hbe_sym.Subject(height=1.62, mass=58.0, sex="female"))  # doctest: +SKIP
"""

from ._version import __version__
from .body import BodySpec, Model, ModelError  # noqa: E402
from .api import CompiledModel, ExternalForce, build, load_model  # noqa: E402
from .codegen import BuildError  # noqa: E402

__all__ = ["Model", "BodySpec", "ModelError", "CompiledModel", "ExternalForce", "build", "load_model", "BuildError",
           "Subject", "Simulator", "Environment", "Result", "SimulationError", "__version__"]


def __getattr__(name):
    # the subject generator pulls in its data tables: load on first use
    if name == "Subject":
        from .body.subject import Subject

        return Subject
    if name in ("Simulator", "Environment", "Result", "SimulationError"):
        from . import sim

        return getattr(sim, name)
    if name in ("inspect", "population", "equations"):
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'hbe_sym' has no attribute {name!r}")
