"""PhaseMachine timing rules and program parsing. No SUMO."""
from __future__ import annotations

import numpy as np
import pytest

from dist_tlc.env.phases import PhaseMachine, green_phases, select_greens, yellow_between

NS, EW = "GGgrrrGGgrrr", "rrrGGgrrrGGg"
PAPER_PROGRAM = [NS, "yyyrrryyyrrr", EW, "rrryyyrrryyy"]


def seconds(pm: PhaseMachine, n: int) -> list[str]:
    """The state shown in each of the next n seconds."""
    out = []
    for _ in range(n):
        out.append(pm.state())
        pm.advance(1)
    return out


def test_green_phases_of_a_four_phase_program():
    assert green_phases(PAPER_PROGRAM) == [NS, EW]


def test_green_phases_skip_all_red_and_duplicates_and_need_one_green():
    assert green_phases(["rrrr", "GGrr", "yyrr", "rrGG", "GGrr"]) == ["GGrr", "rrGG"]
    with pytest.raises(ValueError, match="no green"):
        green_phases(["rrrr", "yyyy"])


def test_maximal_greens_leave_out_each_green_another_one_dominates():
    # drt_district's joinedS_2 pattern: a 14-s green, then 5 s of it with some movements ended
    lead, trail, other = "GGGgrrGG", "GGGgrrrr", "rrrrGGrr"
    program = [lead, trail, "yyyyrrrr", other, "rrrryyrr"]
    assert select_greens(green_phases(program), "all") == [lead, trail, other]
    assert select_greens(green_phases(program), "maximal") == [lead, other]
    # 'G' serves more than 'g': a green with a permissive link where another has priority is dominated,
    # the other way round it is not; neither of two greens serving different links is
    assert select_greens(["GgGr", "GGGr"], "maximal") == ["GGGr"]
    assert select_greens(["GGrr", "GgGr"], "maximal") == ["GGrr", "GgGr"]
    assert select_greens(["Grrr", "rGrr", "GGrr"], "maximal") == ["GGrr"]
    with pytest.raises(ValueError, match="greens 'some'"):
        select_greens([lead], "some")


def test_yellow_between():
    assert yellow_between(NS, EW) == "yyyrrryyyrrr"
    assert yellow_between("GGr", "Grr") == "Gyr", "a link that stays green keeps its green"
    assert yellow_between("rrG", "rrG") == "rrG"
    with pytest.raises(ValueError, match="length"):
        yellow_between("GG", "GGr")


def test_switch_inserts_yellow_second_by_second():
    pm = PhaseMachine([NS, EW], yellow_time=3, min_green=5)
    assert seconds(pm, 5) == [NS] * 5
    assert pm.request(1) is True
    assert seconds(pm, 6) == ["yyyrrryyyrrr"] * 3 + [EW] * 3
    assert pm.switches == 1 and pm.green == 1 and pm.green_elapsed == 3


def test_min_green_holds_back_a_request():
    pm = PhaseMachine([NS, EW], yellow_time=3, min_green=5)
    pm.advance(4)
    assert pm.request(1) is False, "4 s of green < min_green"
    assert seconds(pm, 1) == [NS]
    assert pm.request(1) is True, "5 s of green: the switch may start"
    assert seconds(pm, 3) == ["yyyrrryyyrrr"] * 3
    pm.request(0)  # during the yellow and right after it, the new green is not yet min_green old
    assert seconds(pm, 5) == [EW] * 5
    assert pm.request(0) is True


def test_requesting_the_current_green_keeps_it():
    pm = PhaseMachine([NS, EW], yellow_time=3, min_green=5)
    pm.advance(10)
    assert pm.request(0) is False
    assert seconds(pm, 4) == [NS] * 4
    assert pm.switches == 0 and pm.green_elapsed == 14


def test_invalid_action_raises():
    pm = PhaseMachine([NS, EW], yellow_time=3, min_green=5)
    for bad in (2, -1):
        with pytest.raises(ValueError, match="green phase index"):
            pm.request(bad)


def test_zero_yellow_switches_at_once():
    pm = PhaseMachine([NS, EW], yellow_time=0, min_green=0)
    pm.request(1)
    assert seconds(pm, 2) == [EW, EW]
    assert pm.switches == 1


def test_reset_starts_on_the_given_green():
    pm = PhaseMachine(green_phases(PAPER_PROGRAM), yellow_time=3, min_green=5)
    pm.advance(7)
    pm.request(1)
    pm.reset(0)
    assert pm.state() == NS and pm.switches == 0 and not pm.in_yellow and pm.n_actions == 2


def test_all_red_follows_the_yellow_and_holds_back_requests():
    pm = PhaseMachine([NS, EW], yellow_time=3, min_green=5, all_red=2)
    pm.advance(5)
    assert pm.request(1) is True
    assert seconds(pm, 7) == ["yyyrrryyyrrr"] * 3 + ["rrrrrrrrrrrr"] * 2 + [EW] * 2
    pm.request(0)  # 2 s of the new green: not yet min_green
    assert seconds(pm, 3) == [EW] * 3 and pm.green_elapsed == 5
    # with no yellow, the clearance alone still separates the greens
    pm = PhaseMachine([NS, EW], yellow_time=0, min_green=1, all_red=1)
    pm.advance(1)
    assert pm.request(1) is True and seconds(pm, 2) == ["r" * 12, EW]


def held_seconds(pm: PhaseMachine, n: int, occupied) -> list[str]:
    """The state shown in each of the next n seconds, the junction occupied after second i when
    occupied(i) (what SignalControl reads after each simulated second)."""
    out = []
    for i in range(n):
        out.append(pm.state())
        pm.advance(1)
        if pm.change_ending:
            pm.hold(occupied(i))
    return out


def test_clearance_hold_shows_red_while_the_junction_is_occupied_at_most_hold_red_seconds():
    R = "r" * 12
    # occupied throughout: the change's 3 s of yellow and 1 s of all-red, then 4 s held, then the green
    pm = PhaseMachine([NS, EW], yellow_time=3, min_green=5, all_red=1, hold_red=4)
    pm.advance(5)
    assert pm.request(1) is True
    assert held_seconds(pm, 10, lambda i: True) == ["yyyrrryyyrrr"] * 3 + [R] * 5 + [EW] * 2
    assert pm.held == 4 and pm.held_total == 4 and pm.green_elapsed == 2
    # requests wait for the held red like for the yellow: min_green counts from the green
    assert pm.request(0) is False
    # empty after the first held second: one held second, and the green a second sooner
    pm.advance(3)
    assert pm.request(0) is True
    assert held_seconds(pm, 6, lambda i: i < 4) == ["rrryyyrrryyy"] * 3 + [R] * 2 + [NS]
    assert pm.held == 1 and pm.held_total == 5
    # never occupied, or no hold_red: the same seconds as without the rule
    for kw, occ in (({"hold_red": 4}, False), ({}, True)):
        pm = PhaseMachine([NS, EW], yellow_time=3, min_green=5, all_red=1, **kw)
        pm.advance(5)
        pm.request(1)
        assert held_seconds(pm, 6, lambda i: occ) == ["yyyrrryyyrrr"] * 3 + [R] + [EW] * 2 and pm.held_total == 0
    # a held second is red even with no all_red, and the next change's yellow is yellow again
    pm = PhaseMachine([NS, EW], yellow_time=2, min_green=1, hold_red=1)
    pm.advance(1)
    pm.request(1)
    assert held_seconds(pm, 4, lambda i: True) == ["yyyrrryyyrrr"] * 2 + [R, EW]
    pm.request(0)
    assert held_seconds(pm, 2, lambda i: False) == ["rrryyyrrryyy"] * 2


# max_red by lane: a through lane 'a', a left lane 'b' (permissive in T, protected in L), a crossing lane 'c'
LINKS = ["a", "b", "c"]
T, L, C, LC = "Ggr", "rGr", "rrG", "rGG"


def decide(pm: PhaseMachine, action: int, halting, moved, delta_t: int = 5) -> str:
    """One decision: request with each lane's state (in pm.lanes order: a, b, c), then delta_t seconds."""
    pm.request(action, [True] * pm.n_actions, halting=halting, moved=moved)
    shown = pm.state()
    pm.advance(delta_t)
    return shown


def lane_machine(greens, max_red=20, **kw) -> PhaseMachine:
    return PhaseMachine(greens, yellow_time=3, min_green=5, max_red=max_red, max_red_by="lane", link_lanes=LINKS, **kw)


def test_by_lane_a_left_lane_moving_under_its_permissive_green_is_not_starved():
    pm = lane_machine([T, L, C])
    assert pm.lanes == ["a", "b", "c"] and pm.service == [[2, 1, 0], [0, 2, 0], [0, 0, 2]]
    for _ in range(40):  # 200 s of T, lane b halting but a left-turner getting through every decision
        decide(pm, 0, halting=[False, True, False], moved=[False, True, False])
        assert not pm.forced and pm.green == 0
    # the same lanes by phase: L has a halting vehicle and is not shown, so it is forced every max_red
    pm = PhaseMachine([T, L, C], yellow_time=3, min_green=5, max_red=20)
    forced = 0
    for _ in range(40):
        pm.request(0, [True, True, False], halting=[False, True, False], moved=[False, True, False])
        forced += pm.forced
        pm.advance(5)
    assert forced >= 5


def test_by_lane_a_halted_lane_with_no_progress_for_max_red_gets_its_priority_green():
    pm = lane_machine([T, L, C])
    decide(pm, 0, halting=[False, True, False], moved=[False, True, False])  # a left-turner got through
    for i in range(1, 5):  # then none: 5, 10, 15 s without progress, not yet max_red
        shown = decide(pm, 0, halting=[False, True, False], moved=[False, False, False])
        if i < 4:
            assert not pm.forced and shown == T, i
    # at 20 s the permissive green it is shown is not enough: the protected left, 'G' before 'g'
    assert pm.forced and pm.green == 1 and shown == "ygr"  # b keeps its green through the yellow
    assert seconds(pm, 5) == ["rGr"] * 5 and pm.lane_starving[1] == 0
    # served, it does not starve again at once: the action is free again
    decide(pm, 0, halting=[False, True, False], moved=[False, False, False])
    assert not pm.forced and pm.green == 0


def test_by_lane_a_lane_waiting_under_its_priority_green_is_not_starved():
    pm = lane_machine([T, L, C])
    for _ in range(30):  # lane a blocked further on: halting, not moving, but shown its 'G' all along
        decide(pm, 0, halting=[True, False, False], moved=[False, False, False])
        assert not pm.forced and pm.green == 0
    decide(pm, 2, halting=[True, False, False], moved=[False, False, False])  # so the policy may leave it
    assert not pm.forced and pm.green == 2


def test_by_lane_the_green_serving_most_starved_lanes_best_and_ties_to_the_action():
    halted, still = [False, True, True], [False, False, False]
    pm = lane_machine([T, L, C, LC])
    decide(pm, 0, [False, False, False], still)
    for _ in range(3):  # 5, 10, 15 s halted without progress
        decide(pm, 0, halted, still)
        assert not pm.forced
    decide(pm, 2, halted, still)  # at 20 s b and c starve: LC gives both their 'G'; L and C one each
    assert pm.forced and pm.green == 3
    # only b starved: L and LC give it its 'G' equally, T only a 'g'
    for action, longest, expect, forced in ((1, 3, 1, False), (3, 3, 3, False), (0, 3, 3, True), (2, 3, 3, True),
                                            (0, 1, 1, True)):
        pm = lane_machine([T, L, C, LC])
        for _ in range(4):
            decide(pm, 0, [False, True, False], still)
        pm.unserved[longest] += 5  # which of L and LC was shown longest ago, for an action serving neither
        pm.request(action, [True] * 4, halting=[False, True, False], moved=still)
        assert (pm.green, pm.forced) == (expect, forced), (action, longest)


def test_by_lane_every_waiting_lane_gets_its_best_green_within_the_documented_bound():
    # the heavy-left junction's program: lanes of each approach as in configs/nets/four_phase_heavy_left
    greens = ["GGgrrrGGgrrr", "rrGrrrrrGrrr", "rrrGGgrrrGGg", "rrrrrGrrrrrG"]
    links = ["N_0", "N_0", "N_1", "E_0", "E_0", "E_1", "S_0", "S_0", "S_1", "W_0", "W_0", "W_1"]
    delta_t, yellow, all_red, min_green = 5, 3, 2, 5
    service = delta_t * -(-(min_green + yellow + all_red) // delta_t)
    rng = np.random.default_rng(0)

    def worst_gap(rule: int) -> int:
        pm = PhaseMachine(greens, yellow, min_green, max_red=rule, all_red=all_red, max_red_by="lane",
                          link_lanes=links)
        lanes = sorted(set(links))
        n, end = len(lanes), 3000
        last_best = {lane: -1 for lane in lanes}
        worst = 0
        for t in range(0, end, delta_t):  # worst case: every lane always halting, nothing ever leaves
            pm.request(int(rng.integers(len(greens))), [True] * 4, halting=[True] * n, moved=[False] * n)
            for s in range(delta_t):
                state = pm.state()
                for lane in lanes:  # every lane here has a 'G' somewhere: its best is a 'G'
                    if any(state[j] == "G" for j, l in enumerate(links) if l == lane):
                        worst = max(worst, t + s - last_best[lane] - 1)
                        last_best[lane] = t + s
                pm.advance(1)
        return max(worst, *(end - 1 - t for t in last_best.values()))  # seconds a lane went without it

    # 20 s: shorter than the three other services, so the oldest lane must come first (most lanes
    # first alone let a lane wait 75-105 s here)
    for max_red in (20, 30, 60):
        bound = delta_t * -(-max_red // delta_t) + delta_t + (len(greens) - 1) * service + yellow + all_red
        worst = worst_gap(max_red)
        assert max_red < worst <= bound, (max_red, worst, bound)
    assert worst_gap(0) > bound  # without the rule a random policy leaves some lane longer


def test_by_lane_the_longest_starved_lane_comes_first():
    AC = "GrG"  # gives lanes a and c their 'G' at once
    for clocks, action, expect in (([25, 40, 30], 3, 1),  # b waited longest: L, though AC serves two
                                   ([40, 25, 40], 0, 3)):  # a and c longest: AC gives both their 'G'
        pm = lane_machine([T, L, C, AC])
        pm.advance(5)
        pm.lane_starving = list(clocks)
        pm.request(action, [True] * 4, halting=[True] * 3, moved=[False] * 3)
        assert (pm.green, pm.forced) == (expect, True), clocks


def test_by_lane_needs_the_links_lanes_and_each_lanes_state():
    with pytest.raises(ValueError, match="max_red_by"):
        PhaseMachine([T, L], 3, 5, max_red=20, max_red_by="movement")
    with pytest.raises(ValueError, match="link_lanes"):
        PhaseMachine([T, L], 3, 5, max_red=20, max_red_by="lane")
    pm = lane_machine([T, L])
    with pytest.raises(ValueError, match="halting and moved"):
        pm.request(0, [True, True])
    # off (max_red 0), or by phase: the lanes are not read
    assert PhaseMachine([T, L], 3, 5, max_red_by="lane").lanes == []


def test_the_actuated_program_runs_each_signals_greens_with_yellow_and_clearance_between():
    import xml.etree.ElementTree as ET

    from dist_tlc.env.phases import actuated_program
    root = ET.fromstring(actuated_program({"A": ["GGrr", "rrGG"], "B": ["Gr"]}, "mine", min_green=3,
                                          yellow_time=3, all_red=2))
    a, b = root.findall("tlLogic")
    assert (a.get("id"), a.get("programID"), a.get("type")) == ("A", "mine", "actuated")
    rows = [(p.get("state"), p.get("duration"), p.get("minDur"), p.get("maxDur")) for p in a.findall("phase")]
    assert rows == [("GGrr", "5", "5", "50"), ("yyrr", "3", None, None), ("rrrr", "2", None, None),
                    ("rrGG", "5", "5", "50"), ("rryy", "3", None, None), ("rrrr", "2", None, None)], \
        "min green at least 5 s"
    assert [p.get("state") for p in b.findall("phase")] == ["Gr"], "one green: nothing to switch to"
    plain = ET.fromstring(actuated_program({"A": ["GGrr", "rrGG"]}, "mine", min_green=8, yellow_time=0, all_red=0))
    assert [(p.get("state"), p.get("minDur")) for p in plain.iter("phase")] == [("GGrr", "8"), ("rrGG", "8")]
