"""Baseline controllers (fixed-time, SUMO actuated, the network's own program, max-pressure, random)
and the spec registry."""
from .controllers import (Actuated, Controller, FixedTime, MaxPressure, NetworkProgram, Random, make_controller,
                          register_controller, registered_controllers)

__all__ = ["Actuated", "Controller", "FixedTime", "MaxPressure", "NetworkProgram", "Random", "make_controller",
           "register_controller", "registered_controllers"]
