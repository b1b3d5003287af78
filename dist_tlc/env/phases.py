"""The signal's phase state machine: greens from the network's own program (scenario/signals.py),
yellow on a switch, minimum green. Pure Python (no simulator), so its timing rules are
unit-tested directly.
"""
from __future__ import annotations

from ..scenario.signals import GREEN, STOP, green_phases, yellow_between

__all__ = ["GREEN", "STOP", "green_phases", "yellow_between", "PhaseMachine"]


class PhaseMachine:
    """Which state the signal shows each simulated second, given the agent's requests.

    `request(action)` at a decision point asks for green phase `action`. If it differs from the
    current green and the current green has lasted `min_green` seconds, the machine shows the
    yellow for `yellow_time` seconds and then the new green; otherwise the request keeps the
    current green. `advance(seconds)` moves the clock.
    """

    def __init__(self, greens: list[str], yellow_time: int, min_green: int):
        self.greens = greens
        self.yellow_time = yellow_time
        self.min_green = min_green
        self.reset()

    def reset(self, initial: int = 0) -> None:
        self.green = initial  # index of the green shown, or being switched to during a yellow
        self.green_elapsed = 0  # seconds the current green has been shown
        self.yellow_left = 0
        self._yellow_state = ""
        self.switches = 0

    @property
    def in_yellow(self) -> bool:
        return self.yellow_left > 0

    @property
    def n_actions(self) -> int:
        return len(self.greens)

    def can_switch(self) -> bool:
        return not self.in_yellow and self.green_elapsed >= self.min_green

    def request(self, action: int) -> bool:
        """Ask for green `action`; returns True if a switch (yellow) started."""
        if not 0 <= action < len(self.greens):
            raise ValueError(f"action {action} is not a green phase index in [0, {len(self.greens)})")
        if action == self.green or not self.can_switch():
            return False
        self._yellow_state = yellow_between(self.greens[self.green], self.greens[action])
        self.green = action
        self.yellow_left = self.yellow_time
        self.green_elapsed = 0
        self.switches += 1
        return self.yellow_time > 0

    def state(self) -> str:
        """The link state string to show during the coming second."""
        return self._yellow_state if self.in_yellow else self.greens[self.green]

    def advance(self, seconds: int = 1) -> None:
        for _ in range(seconds):
            if self.yellow_left > 0:
                self.yellow_left -= 1
            else:
                self.green_elapsed += 1
