"""The old name of scenario/programs.py (reading a signal program's greens and yellows), kept for code that imports it."""
from .programs import GREEN, STOP, green_phases, yellow_between

__all__ = ["GREEN", "STOP", "green_phases", "yellow_between"]
