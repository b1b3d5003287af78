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


GREENS = ("all", "maximal")  # which of a program's greens are actions (env.greens)
_LEVEL = {"G": 2, "g": 1}  # a priority green serves a link more than a permissive one


def dominated(a: str, b: str) -> bool:
    """Does green `b` serve every link `a` serves, each at least as much ('G' over 'g' over a stop),
    and more? Then `a` is a sub-phase of `b`: in SUMO programs typically the few seconds of a green
    after some of its movements have ended (a joined cluster clears its inside this way)."""
    return a != b and all(_LEVEL.get(x, 0) <= _LEVEL.get(y, 0) for x, y in zip(a, b))


def select_greens(greens: list[str], which: str = "all") -> list[str]:
    """The greens that are actions: 'all' of them, or the 'maximal' ones (each green another green
    dominates left out, program order kept)."""
    if which == "all":
        return greens
    if which != "maximal":
        raise ValueError(f"greens {which!r}; expected one of {GREENS}")
    return [a for a in greens if not any(dominated(a, b) for b in greens)]


def yellow_between(current: str, nxt: str) -> str:
    """Links that lose their green show yellow; every other link keeps its current state."""
    if len(current) != len(nxt):
        raise ValueError(f"phase states differ in length: {current!r} vs {nxt!r}")
    return "".join("y" if c in GREEN and n in STOP else c for c, n in zip(current, nxt))
