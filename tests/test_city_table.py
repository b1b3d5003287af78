"""launch/city_table.py: the tables of docs/results_cities.md from evaluate's rows. No SUMO."""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def city_table():
    sys.path.insert(0, str(ROOT / "launch"))  # its `import _path`
    try:
        spec = importlib.util.spec_from_file_location("city_table", ROOT / "launch" / "city_table.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    finally:
        sys.path.remove(str(ROOT / "launch"))


def row(controller: str, seed: int, delay: float, **kw) -> dict:
    return {"controller": controller, "seed": seed, "mean_delay": delay, "teleports_blocked": 0,
            "vehicles_pending": 0, **kw}


def test_tags_name_the_same_controllers_under_two_settings_and_ratios_count_seeds(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps([row("agent@best3", 1, 10.0), row("max-pressure", 1, 20.0),
                             row("agent@best3", 2, 30.0), row("max-pressure", 2, 25.0)]))
    b.write_text(json.dumps([row("max-pressure", 1, 40.0, teleports_blocked=7, vehicles_pending=12),
                             row("max-pressure", 2, 50.0)]))
    out = tmp_path / "merged.json"
    lines = city_table().rows_table([f"{a}@hold=6", f"{b}@hold=0"], out).splitlines()
    assert lines[0] == "| seed | agent@best3 hold=6 | max-pressure hold=6 | max-pressure hold=0 |"
    assert "| 1 | **10.00** | 20.00 | 40.00 (7 blocked teleports, 12 locked out) |" in lines
    # the agent against each baseline: mean ratio, seeds lower, worst ratio; baselines get none
    assert "- agent@best3 hold=6 against max-pressure hold=6: 0.889x, lower on 1 of 2 seeds, worst ratio 1.200" in lines
    assert "- agent@best3 hold=6 against max-pressure hold=0: 0.444x, lower on 2 of 2 seeds, worst ratio 0.600" in lines
    assert not any(line.startswith("- max-pressure hold=6 against") for line in lines)
    assert "- max-pressure hold=0: 7 blocked teleports over 2 episodes; 1 episodes with more than one vehicle locked out" in lines
    merged = json.loads(out.read_text())
    assert sorted({r["controller"] for r in merged}) == ["agent@best3 hold=6", "max-pressure hold=0", "max-pressure hold=6"]
