"""The signal's phase state machine: greens from the network's own program (scenario/programs.py),
yellow on a switch, minimum green. Pure Python (no simulator), so its timing rules are
unit-tested directly.
"""
from __future__ import annotations

from typing import Sequence

from ..scenario.programs import GREEN, GREENS, STOP, green_phases, select_greens, yellow_between

__all__ = ["GREEN", "GREENS", "STOP", "select_greens", "MAX_RED_BY", "green_phases", "yellow_between", "PhaseMachine", "actuated_program"]

MAX_RED_BY = ("phase", "lane")  # what max_red protects (env.max_red_by)


class PhaseMachine:
    """Which state the signal shows each simulated second, given the agent's requests.

    `request(action)` at a decision point asks for green phase `action`. If it differs from the
    current green and the current green has lasted `min_green` seconds, the machine shows the
    yellow for `yellow_time` seconds, then red on every link for `all_red` seconds (clearance: what
    is still inside the junction leaves it), then the new green; otherwise the request keeps the
    current green. `advance(seconds)` moves the clock. With `hold_red` > 0 the red after the
    change may last longer: `hold(occupied)`, called after each second, shows red on every link one
    more second when the change has just ended and `occupied` (a vehicle stands inside the
    junction), at most `hold_red` seconds per change (clearance where it is needed, none where the
    junction is empty).

    Safety limits (0: off), applied when `request` is given the greens' demand (a halting vehicle
    on one of a green's lanes) and the current green may end. Below, a service = delta_t x
    ceil((min_green + yellow + all_red) / delta_t): what a green takes from the decision that
    switches to it to the first decision at which it may end.
    - `max_red`, by phase (`max_red_by="phase"`, the default): a demanded green not shown for
      `max_red` seconds is switched to, whatever the action asked (the longest-unserved first). So
      a green whose vehicles keep waiting is shown again within max_red + delta_t +
      (n_greens - 1) x service + yellow + all_red seconds (each other starved green may take one
      service first).
    - `max_red`, by lane (`max_red_by="lane"`; `link_lanes` names each link's incoming lane, and
      `request` is given each lane's `halting` and `moved` since the last request, in the order of
      `lanes`): a lane starves when for `max_red` seconds it has had a halting vehicle at every
      decision, no vehicle has left it across the stop line, and it has not been shown its best
      green (one with a 'G' on a link of the lane where any green has one, else a 'g'). A lane that
      moves under a permissive green, or waits under its priority green (blocked further on,
      which no green can fix), does not starve. The green switched to gives a longest-starved lane
      its best green and, among those that do, the most starved lanes theirs, then serves the most
      starved lanes at all; the action if it is among those, else the longest-unserved of them. So
      a lane that waits without moving is shown its best green within delta_t x ceil(max_red /
      delta_t) + delta_t + (n_greens - 1) x service + yellow + all_red seconds: each other green
      takes at most one service first (showing it resets the lanes it serves best, which are then
      starved for less time than this lane).
    - `max_green`: a green held `max_green` seconds ends when another green is demanded; the
      action is kept if it asks for another green, else the longest-unserved demanded one.
    `forced` says whether the last request was overridden.
    """

    def __init__(self, greens: list[str], yellow_time: int, min_green: int, max_green: int = 0, max_red: int = 0,
                 all_red: int = 0, max_red_by: str = "phase", link_lanes: Sequence[str] | None = None,
                 hold_red: int = 0):
        self.greens = greens
        self.hold_red = hold_red  # at most this many more seconds of red per change while occupied
        self.yellow_time = yellow_time
        self.all_red = all_red  # seconds of red on every link after a yellow (clearance), part of the change
        self.min_green = min_green
        self.max_green, self.max_red = max_green, max_red
        if max_red_by not in MAX_RED_BY:
            raise ValueError(f"max_red_by {max_red_by!r}; expected one of {MAX_RED_BY}")
        self.max_red_by = max_red_by
        self._by_lane = bool(max_red) and max_red_by == "lane"
        self.lanes: list[str] = []
        if self._by_lane:
            self._lane_service(link_lanes)
        self.reset()

    def _lane_service(self, link_lanes: Sequence[str] | None) -> None:
        """Per green, the lanes it gives their best green (what resets their starvation clock)."""
        if link_lanes is None or any(len(link_lanes) != len(g) for g in self.greens):
            got = None if link_lanes is None else len(link_lanes)
            raise ValueError(f"max_red_by='lane' needs link_lanes: one incoming lane ('' for none) per link of "
                             f"the greens ({len(self.greens[0])}), got {got}")
        self.lanes = sorted({lane for lane in link_lanes if lane})
        rank = {"G": 2, "g": 1}  # priority, permissive; anything else does not serve the link
        # service[g][i]: the best link state green g shows lane i (0 none, 1 'g', 2 'G')
        self.service = [[max((rank.get(g[j], 0) for j, l in enumerate(link_lanes) if l == lane), default=0)
                         for lane in self.lanes] for g in self.greens]
        self._best = best = [max(col) for col in zip(*self.service)]
        self._served_best = [[i for i, b in enumerate(best) if b and row[i] == b] for row in self.service]
        self._clocked = [i for i, b in enumerate(best) if b]  # a lane no green serves cannot starve

    def reset(self, initial: int = 0) -> None:
        self.green = initial  # index of the green shown, or being switched to during a yellow
        self.green_elapsed = 0  # seconds the current green has been shown
        self.yellow_left = 0
        self._yellow_state = ""
        self.switches = 0
        self.held = 0  # seconds of red held (hold_red) in the current change
        self.held_total = 0  # and over the episode
        self.unserved = [0] * len(self.greens)  # per green: seconds since it was last shown
        self.lane_starving = [0] * len(self.lanes)  # by lane: seconds waiting without moving or its best green
        self.forced = False

    @property
    def in_yellow(self) -> bool:
        return self.yellow_left > 0

    @property
    def n_actions(self) -> int:
        return len(self.greens)

    def can_switch(self) -> bool:
        return not self.in_yellow and self.green_elapsed >= self.min_green

    def request(self, action: int, demand=None, halting=None, moved=None) -> bool:
        """Ask for green `action` (demand: per green, whether vehicles wait for it, for the safety
        limits; halting, moved: per lane of `lanes`, for max_red by lane); returns True if a switch
        (yellow) started."""
        if not 0 <= action < len(self.greens):
            raise ValueError(f"action {action} is not a green phase index in [0, {len(self.greens)})")
        self.forced = False
        if self._by_lane and demand is not None:
            if halting is None or moved is None:
                raise ValueError("max_red_by='lane': request() needs each lane's halting and moved")
            clock = self.lane_starving
            for i in self._clocked:
                if moved[i] or not halting[i]:
                    clock[i] = 0
        if demand is not None and (self.max_red or self.max_green) and self.can_switch():
            target = self._limited(action, demand)
            self.forced, action = target != action, target
        if action == self.green or not self.can_switch():
            return False
        self._yellow_state = yellow_between(self.greens[self.green], self.greens[action])
        self.green = action
        self.yellow_left = self.yellow_time + self.all_red
        self.held = 0
        self.green_elapsed = 0
        self.switches += 1
        return self.yellow_left > 0

    def _limited(self, action: int, demand) -> int:
        waiting = [g for g in range(len(self.greens)) if g != self.green and demand[g]]
        longest = lambda gs: max(gs, key=lambda g: (self.unserved[g], -g))  # noqa: E731
        if self._by_lane:
            clock = self.lane_starving
            starved = [i for i in self._clocked if clock[i] >= self.max_red]
            if starved:
                oldest = [i for i in starved if clock[i] == max(clock[j] for j in starved)]
                # the greens giving a longest-starved lane its best (which bounds its wait), ranked by
                # the starved lanes they give their best green, then by those they serve at all
                score = {g: (sum(row[i] == self._best[i] for i in starved), sum(row[i] > 0 for i in starved))
                         for g, row in enumerate(self.service) if any(row[i] == self._best[i] for i in oldest)}
                top = max(score.values())
                best = [g for g in score if score[g] == top]
                return action if action in best else longest(best)
        elif self.max_red:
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
        # red: the change's all_red, and any second held after it (a hold starts once the change is over)
        if self.held or self.yellow_left <= self.all_red:
            return "r" * len(self._yellow_state)
        return self._yellow_state

    @property
    def change_ending(self) -> bool:
        """The change's last second has just been shown and red may still be held (hold_red):
        whether the junction is occupied is worth reading now."""
        return self.yellow_left == 0 and self.green_elapsed == 0 and self.held < self.hold_red and self.switches > 0

    def hold(self, occupied: bool) -> bool:
        """After a second: if the change has just ended and `occupied`, one more second of red on
        every link before the green (at most hold_red per change). Returns whether it held."""
        if not (occupied and self.change_ending):
            return False
        self.yellow_left = 1
        self.held += 1
        self.held_total += 1
        return True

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
            if self._by_lane:
                clock = self.lane_starving
                for i in self._clocked:
                    clock[i] += 1
                if shown >= 0:
                    for i in self._served_best[shown]:
                        clock[i] = 0


def actuated_program(layout: dict[str, Sequence[str]], program_id: str, min_green: float, yellow_time: float,
                     all_red: float) -> str:
    """SUMO's actuated controller (an additional file) over each signal's own greens, in program
    order: tls id -> its greens. A green lasts min_green (at least 5) to 50 s; a switch shows its
    yellow for yellow_time and then all_red of red on every link (either left out when 0)."""
    min_dur = max(min_green, 5)
    logics = []
    for tls, greens in layout.items():
        rows = []
        for i, g in enumerate(greens):
            rows.append(f'    <phase duration="{min_dur}" minDur="{min_dur}" maxDur="50" state="{g}"/>')
            y = yellow_between(g, greens[(i + 1) % len(greens)])
            if y != g and yellow_time > 0:
                rows.append(f'    <phase duration="{yellow_time}" state="{y}"/>')
            if y != g and all_red > 0:
                rows.append(f'    <phase duration="{all_red}" state="{"r" * len(g)}"/>')
        logics.append(f'  <tlLogic id="{tls}" programID="{program_id}" type="actuated" offset="0">\n'
                      + "\n".join(rows) + "\n  </tlLogic>")
    return "<additional>\n" + "\n".join(logics) + "\n</additional>\n"
