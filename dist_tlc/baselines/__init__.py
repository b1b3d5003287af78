"""Baseline controllers (fixed-time, SUMO actuated, max-pressure, random) and the spec registry."""
from .controllers import (Actuated, Controller, FixedTime, MaxPressure, Random, make_controller,
                          register_controller, registered_controllers)

__all__ = ["Actuated", "Controller", "FixedTime", "MaxPressure", "Random", "make_controller",
           "register_controller", "registered_controllers"]
