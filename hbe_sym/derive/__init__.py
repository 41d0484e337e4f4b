"""Symbolic mechanics on SE(3) trees: kinematics, dynamics, energies (generic over scalars)."""

from . import geometry
from .dynamics import (Params, aba, body_states, body_velocities, com_position, crba, forward_kinematics,
                       hamiltonian, hybrid_dynamics, kinetic_energy, lagrangian, momentum, potential_energy, rnea)

__all__ = ["geometry", "Params", "aba", "body_states", "body_velocities", "com_position", "crba", "forward_kinematics",
           "hamiltonian", "hybrid_dynamics", "kinetic_energy", "lagrangian", "momentum", "potential_energy", "rnea"]
