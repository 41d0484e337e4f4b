"""The compiled simulator: forces, muscles, contacts and integrators running in C."""

from .environment import (Anchor, Belt, ContactPlane, Environment, EnvironmentError, Ground, MovingFrame, contact_sites,
                          settled_on_ground, quiet_stance)
from .result import Result
from .seating import HARNESSES, SEATS, Seat, SeatedState, settled_in_seat
from .simulator import INTEGRATORS, DCMotor, SimulationError, SimulationInterrupted, Simulator

__all__ = ["Simulator", "SimulationError", "SimulationInterrupted", "DCMotor", "INTEGRATORS", "Result", "Environment", "Ground",
           "ContactPlane", "MovingFrame", "Belt", "Anchor", "EnvironmentError", "settled_on_ground", "quiet_stance", "contact_sites",
           "Seat", "SeatedState", "SEATS", "HARNESSES", "settled_in_seat"]
