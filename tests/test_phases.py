"""PhaseMachine timing rules and program parsing. No SUMO."""
from __future__ import annotations

import pytest

from dist_tlc.env.phases import PhaseMachine, green_phases, yellow_between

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
