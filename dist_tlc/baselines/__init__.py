"""Baseline controllers: fixed-time, SUMO actuated, the network's own program, max-pressure, random."""
from .controllers import Actuated, Controller, FixedTime, MaxPressure, NetworkProgram, Random

__all__ = ["Actuated", "Controller", "FixedTime", "MaxPressure", "NetworkProgram", "Random"]
