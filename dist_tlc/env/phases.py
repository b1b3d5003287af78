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
    yellow for `yellow_time` seconds, then red on every link for `all_red` seconds (clearance: what
    is still inside the junction leaves it), then the new green; otherwise the request keeps the
    current green. `advance(seconds)` moves the clock.

    Safety limits (0: off), applied when `request` is given the greens' demand (a halting vehicle
    on one of a green's lanes) and the current green may end:
    - `max_red`: a demanded green not shown for `max_red` seconds is switched to, whatever the
      action asked (the longest-unserved first). So a green whose vehicles keep waiting is shown
      again within max_red + delta_t + (n_greens - 1) x service + yellow seconds, where a service
      = delta_t x ceil((min_green + yellow) / delta_t) is what each other starved green may take
      first (with two greens: max_red + delta_t + service + yellow).
    - `max_green`: a green held `max_green` seconds ends when another green is demanded; the
      action is kept if it asks for another green, else the longest-unserved demanded one.
    `forced` says whether the last request was overridden.
    """

    def __init__(self, greens: list[str], yellow_time: int, min_green: int, max_green: int = 0, max_red: int = 0,
                 all_red: int = 0):
        self.greens = greens
        self.yellow_time = yellow_time
        self.all_red = all_red  # seconds of red on every link after a yellow (clearance), part of the change
        self.min_green = min_green
        self.max_green, self.max_red = max_green, max_red
        self.reset()

    def reset(self, initial: int = 0) -> None:
        self.green = initial  # index of the green shown, or being switched to during a yellow
        self.green_elapsed = 0  # seconds the current green has been shown
        self.yellow_left = 0
        self._yellow_state = ""
        self.switches = 0
        self.unserved = [0] * len(self.greens)  # per green: seconds since it was last shown
        self.forced = False

    @property
    def in_yellow(self) -> bool:
        return self.yellow_left > 0

    @property
    def n_actions(self) -> int:
        return len(self.greens)

    def can_switch(self) -> bool:
        return not self.in_yellow and self.green_elapsed >= self.min_green

    def request(self, action: int, demand=None) -> bool:
        """Ask for green `action` (demand: per green, whether vehicles wait for it, for the safety
        limits); returns True if a switch (yellow) started."""
        if not 0 <= action < len(self.greens):
            raise ValueError(f"action {action} is not a green phase index in [0, {len(self.greens)})")
        self.forced = False
        if demand is not None and (self.max_red or self.max_green) and self.can_switch():
            target = self._limited(action, demand)
            self.forced, action = target != action, target
        if action == self.green or not self.can_switch():
            return False
        self._yellow_state = yellow_between(self.greens[self.green], self.greens[action])
        self.green = action
        self.yellow_left = self.yellow_time + self.all_red
        self.green_elapsed = 0
        self.switches += 1
        return self.yellow_left > 0

    def _limited(self, action: int, demand) -> int:
        waiting = [g for g in range(len(self.greens)) if g != self.green and demand[g]]
        longest = lambda gs: max(gs, key=lambda g: (self.unserved[g], -g))  # noqa: E731
        if self.max_red:
            starved = [g for g in waiting if self.unserved[g] >= self.max_red]
            if starved:
                return action if action in starved else longest(starved)
        if self.max_green and self.green_elapsed >= self.max_green and action == self.green and waiting:
            return longest(waiting)
        return action

    def state(self) -> str:
        """The link state string to show during the coming second."""
        if not self.in_yellow:
            return self.greens[self.green]
        return self._yellow_state if self.yellow_left > self.all_red else "r" * len(self._yellow_state)

    def advance(self, seconds: int = 1) -> None:
        for _ in range(seconds):
            shown = -1
            if self.yellow_left > 0:
                self.yellow_left -= 1
            else:
                self.green_elapsed += 1
                shown = self.green
            if self.max_red or self.max_green:  # only the limits read it
                for g in range(len(self.unserved)):
                    self.unserved[g] = 0 if g == shown else self.unserved[g] + 1
