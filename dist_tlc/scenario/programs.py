"""Reading a signal program: which phases are greens, and the yellow between two of them.

Pure string logic on SUMO's link-state strings ('G', 'g' green; 'y' yellow; 'r', 's', ... stop),
shared by the scenario loader (which reads programs from the network file) and the env's phase
machine.
"""
from __future__ import annotations

GREEN = "Gg"
STOP = "rRsu"


def green_phases(states: list[str]) -> list[str]:
    """Green phases of a signal program, in program order, without duplicates.

    A green phase shows at least one green ('G'/'g') and no yellow; all-red and yellow phases are
    transitions the machine builds itself.
    """
    greens: list[str] = []
    for s in states:
        if any(c in GREEN for c in s) and not any(c in "yY" for c in s) and s not in greens:
            greens.append(s)
    if not greens:
        raise ValueError(f"signal program has no green phase: {states}")
    return greens


def yellow_between(current: str, nxt: str) -> str:
    """Links that lose their green show yellow; every other link keeps its current state."""
    if len(current) != len(nxt):
        raise ValueError(f"phase states differ in length: {current!r} vs {nxt!r}")
    return "".join("y" if c in GREEN and n in STOP else c for c, n in zip(current, nxt))
