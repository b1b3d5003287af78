"""dist-tlc compare (dist_tlc/tools/compare.py, run by commands/compare.py) on hand-made evaluate rows: the tail a mean hides."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from dist_tlc.tools.compare import episode_tail as compare

ROOT = Path(__file__).resolve().parents[1]


def row(controller, seed, wait, pending=0, teleports=0, collisions=0):
    return {"controller": controller, "seed": seed, "mean_waiting_time": wait, "vehicles_pending": pending,
            "teleports": teleports, "teleports_blocked": teleports - collisions, "collisions": collisions}


ROWS = [row("agent", 1, 3.0), row("agent", 2, 4.0), row("agent", 3, 170.0, pending=55, teleports=2),
        row("ref", 1, 10.0), row("ref", 2, 11.0), row("ref", 3, 12.0, pending=1)]


def test_a_collision_teleport_is_a_gridlock_sign_and_is_named_as_the_only_one():
    rows = [row("a", 1, 3.0, teleports=1, collisions=1),  # a collision alone
            row("a", 2, 3.0, teleports=2, collisions=1),  # a collision and a blocked vehicle
            row("a", 3, 3.0, pending=5, teleports=1, collisions=1),  # a collision and a spill-back
            row("a", 4, 3.0), row("ref", 1, 4.0)]
    old = {k: v for k, v in row("a", 5, 3.0, teleports=1).items() if k not in ("teleports_blocked", "collisions")}
    (t,) = [t for t in compare(rows + [old], "ref") if t["controller"] == "a"]
    assert t["gridlock_signs"] == 4, "every teleport stays a gridlock sign"
    assert t["collision_only"] == 1, "only seed 1 had nothing but a collision; a row without the split never counts"


def test_median_worst_and_seeds_worse_than_the_reference():
    by = {t["controller"]: t for t in compare(ROWS, "ref")}
    agent = by["agent"]
    assert (agent["median"], agent["worst"], agent["worse_than_ref"], agent["shared_seeds"]) == (4.0, 170.0, 1, 3)
    assert agent["gridlock_signs"] == 1
    assert by["ref"]["gridlock_signs"] == 0, "one vehicle due in the last second is not a spill-back"


def test_cli_table_and_a_clear_error_for_an_unknown_reference(tmp_path):
    path = tmp_path / "rows.json"
    path.write_text(json.dumps(ROWS))
    cli = [sys.executable, str(ROOT / "launch" / "compare_episodes.py"), str(path)]
    ok = subprocess.run([*cli, "--against", "ref"], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "| agent | 3 | 4.00 | 170.0 | 1/3 | 1 | 0 |" in ok.stdout, ok.stdout
    bad = subprocess.run([*cli, "--against", "actuated"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "no rows for it; controllers are agent, ref" in bad.stderr
    with pytest.raises(ValueError, match="no rows"):
        compare(ROWS, "actuated")
