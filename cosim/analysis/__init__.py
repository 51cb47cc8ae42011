"""Frequency-domain analysis of a connected system of FMUs: linearization, modes, frequency response,
spectral RMS on random roads.  Above ``cosim.simulation`` (an operating point can come from a run)."""

from .linear_system import EXCITATIONS, LinearSystem, OperatingPoint
from .linearize import Linearizer, linearize

__all__ = ["EXCITATIONS", "LinearSystem", "Linearizer", "OperatingPoint", "linearize"]
