"""NetworkEnv on small signalised grids (tests/netfixtures.py), with the real libsumo: agents,
observations, masks, phase rules, rewards, metrics, time windows, joined signals, baselines and
the PettingZoo wrapper (issue 12)."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import netfixtures as nf
from dist_tlc.config import load_config
from dist_tlc.scenario import ScenarioError, load_scenario, network_layout

pytestmark = pytest.mark.sumo


def mixed_grid(tmp: Path, probability: float = 0.08, **extra):
    """2x2 grid: J00 one green per approach (4), J01 and J10 two, J11 a T with one per approach (3)."""
    net = nf.grid(tmp, drop={"J11": "N"}, incoming=("J00", "J11"))
    entries, exits = nf.fringe_edges(net)
    pairs = [(a, b) for a in entries for b in exits if a.split("_")[0][1:] != b.split("_")[1][1:]]
    routes = nf.flows(tmp / "g.rou.xml", pairs, probability / len(pairs) * len(entries))
    return load_config(nf.config(tmp, net, routes, **extra))


def test_every_signal_is_an_agent_with_its_own_greens_mask_and_observation(tmp_path):
    from dist_tlc.env import make_network_env
    cfg = mixed_grid(tmp_path)
    layout = network_layout(load_scenario(cfg.scenario))
    with make_network_env(cfg) as env:
        assert env.agents == ["J00", "J01", "J10", "J11"]
        assert env.action_mask.sum(axis=1).tolist() == [4, 2, 2, 3] and env.n_actions == 4
        for s in env.signals:  # the learner's file-only layout agrees with libsumo
            assert (s.greens, s.incoming) == layout[s.tls_id]
        obs, info = env.reset(seed=1)
        n_lanes = max(len(s.incoming) for s in env.signals)
        assert obs.shape == (4, n_lanes + 4) and obs.dtype == np.float32
        assert (obs[:, n_lanes:].sum(axis=1) == 1).all(), "one-hot current green, padded to 4"
        for k in range(4):
            assert info["action_pressures"][k, env.signals[k].n_greens:].tolist() == \
                [-np.inf] * (4 - env.signals[k].n_greens)
        with pytest.raises(ValueError, match="signal 'J01'.*green phases 0..1"):
            env.step(np.array([0, 2, 0, 0]))
        with pytest.raises(ValueError, match="one action per agent"):
            env.step(np.array([0, 0]))


def test_camera_frames_are_centred_on_each_junction(tmp_path):
    from dist_tlc.camera import ROAD
    from dist_tlc.env import make_network_env
    cfg = mixed_grid(tmp_path, **{"env.observation": '"camera"'})
    with make_network_env(cfg) as env:
        obs, _ = env.reset(seed=0)
        assert obs.shape == (4, 4, 128, 128) and obs.dtype == np.uint8
        for _ in range(20):
            obs, *_ = env.step(np.zeros(4, np.int64))
        c = 64
        for k in range(4):
            assert obs[k, -1, c - 2:c + 2, c - 2:c + 2].min() >= ROAD, "the junction is at the centre"
        # J11 is a T (no road to the north), J00 has four arms: the top-centre pixel tells them apart
        bg_j11 = env.signals[3].camera.background
        bg_j00 = env.signals[0].camera.background
        assert bg_j00[5, c] == ROAD and bg_j11[5, c] != ROAD


def record_states(monkeypatch, env) -> list[list[str]]:
    """Every simulated second, the state each controlled signal shows in SUMO."""
    from dist_tlc.env import network_env
    seen: list[list[str]] = []
    real = network_env.libsumo.simulationStep

    def step(*a):
        real(*a)
        seen.append([network_env.libsumo.trafficlight.getRedYellowGreenState(s.tls_id) for s in env.signals])
    monkeypatch.setattr(network_env.libsumo, "simulationStep", step)
    return seen


def runs(states: list[str], greens: list[str]) -> list[tuple[str, int]]:
    """(state, seconds) runs of a signal's shown states."""
    out: list[tuple[str, int]] = []
    for s in states:
        if out and out[-1][0] == s:
            out[-1] = (s, out[-1][1] + 1)
        else:
            out.append((s, 1))
    return out


def test_each_signal_shows_a_yellow_on_every_switch_and_keeps_min_green(tmp_path, monkeypatch):
    from dist_tlc.env import make_network_env
    cfg = mixed_grid(tmp_path, **{"env.min_green": "10", "env.yellow_time": "3"})
    rng = np.random.default_rng(0)
    with make_network_env(cfg) as env:
        env.reset(seed=2)
        seen = record_states(monkeypatch, env)
        for _ in range(40):
            env.step(np.array([rng.integers(n) for n in env.action_mask.sum(axis=1)]))
        for k, s in enumerate(env.signals):
            r = runs([row[k] for row in seen], s.greens)
            switches = 0
            for (a, na), (b, nb) in zip(r, r[1:]):
                if a in s.greens:  # a green is followed by its yellow, never by another green
                    assert b not in s.greens and "y" in b, (s.tls_id, a, b)
                    switches += 1
                if b not in s.greens:  # the yellow lasts yellow_time
                    assert nb == 3 or b == r[-1][0], (s.tls_id, b, nb)
            for state, n in r[1:-1]:
                if state in s.greens:
                    assert n >= 10, (s.tls_id, state, n)
            assert switches >= 2, f"{s.tls_id}: random actions should switch it"


def test_all_red_clears_the_junction_between_yellow_and_green_for_the_agent_and_actuated(tmp_path, monkeypatch):
    from dist_tlc.env import make_network_env
    cfg = mixed_grid(tmp_path, **{"env.min_green": "5", "env.yellow_time": "3", "env.all_red": "2"})
    rng = np.random.default_rng(1)
    with make_network_env(cfg) as env:
        env.reset(seed=2)
        seen = record_states(monkeypatch, env)
        for _ in range(30):
            env.step(np.array([rng.integers(n) for n in env.action_mask.sum(axis=1)]))
        cleared = 0
        for k, s in enumerate(env.signals):
            r = runs([row[k] for row in seen], s.greens)
            for (a, na), (b, nb), (c, nc) in zip(r, r[1:], r[2:]):
                if "y" in a and a not in s.greens:  # yellow, then 2 s of red on every link, then a green
                    assert set(b) == {"r"} and nb == 2 and c in s.greens, (s.tls_id, a, b, nb, c)
                    cleared += 1
        assert cleared >= 3
    with make_network_env(cfg, program="actuated") as env:
        xml = (env.workdir / "actuated.add.xml").read_text()
        for s in env.signals:
            if len(s.greens) > 1:
                assert f'duration="2" state="{"r" * len(s.greens[0])}"' in xml, s.tls_id


def test_max_red_serves_a_waiting_green_and_max_green_ends_a_long_one(tmp_path, monkeypatch):
    from dist_tlc.env import make_network_env
    cfg = mixed_grid(tmp_path, 0.3, **{"env.max_red": "20", "env.max_green": "15", "env.min_green": "5"})
    with make_network_env(cfg) as env:
        _, info = env.reset(seed=3)
        seen = record_states(monkeypatch, env)
        forced = max_red_cases = max_green_cases = 0
        waited = np.zeros((len(env.signals), env.n_actions))  # seconds each green has been waited for, unshown
        longest = np.zeros_like(waited)
        for _ in range(60):  # always ask for green 0 everywhere
            before = [(s.phase.green, s.phase.green_elapsed, list(s.phase.unserved), s.phase.can_switch())
                      for s in env.signals]
            demand = info["demand"]
            *_, info = env.step(np.zeros(4, np.int64))
            forced += int(info["forced"].sum())
            shown = np.arange(env.n_actions)[None, :] == info["green"][:, None]
            waited = np.where(demand & ~shown, waited + 5, 0)
            longest = np.maximum(longest, waited)
            for k, (green, held, unserved, free) in enumerate(before):
                if not free:
                    continue
                starved = [g for g in range(env.signals[k].n_greens) if g != green and demand[k, g]
                           and unserved[g] >= 20]
                waiting = [g for g in range(env.signals[k].n_greens) if g != green and demand[k, g]]
                if starved:  # a waiting green unserved for max_red is switched to, whatever was asked
                    assert info["green"][k] in starved and info["forced"][k] == (0 not in starved), (k, starved)
                    max_red_cases += 1
                elif held >= 15 and waiting:  # a green held max_green ends when another is waited for
                    assert info["green"][k] in waiting and info["switched"][k], (k, held, waiting)
                    max_green_cases += 1
        assert forced > 0 and max_red_cases > 0 and max_green_cases > 0
        for k, s in enumerate(env.signals):
            r = runs([row[k] for row in seen], s.greens)
            assert any(state == s.greens[1] for state, _ in r), f"{s.tls_id}: green 1 was never served"
            # a green waited for at every decision is shown again within the bound of PhaseMachine's
            # docstring: max_red, a decision, and a service (yellow + min green, in whole decisions)
            # for each other green (a green nobody waits for may stay dark: max_red does not apply)
            bound = 20 + 5 + (s.n_greens - 1) * 5 * int(np.ceil((5 + 3) / 5)) + 3
            assert (longest[k, : s.n_greens] <= bound).all(), (s.tls_id, longest[k], bound)
    # without the limits, asking for green 0 keeps green 0
    cfg = mixed_grid(tmp_path, 0.3)
    with make_network_env(cfg) as env:
        env.reset(seed=3)
        for _ in range(30):
            *_, info = env.step(np.zeros(4, np.int64))
            assert not info["forced"].any() and (info["green"] == 0).all()


def test_rewards_are_local_and_neighbours_add_with_their_weight(tmp_path):
    from dist_tlc.env import make_network_env
    net = nf.grid(tmp_path, drop={"J11": "N"}, incoming=("J00", "J11"))
    routes = nf.flows(tmp_path / "one.rou.xml", [("FW00_J00", "J00_FS00")], 0.3)  # traffic at J00 only
    rewards = {}
    for w in ("0.0", "0.5"):
        cfg = load_config(nf.config(tmp_path, net, routes, **{"env.reward": '"queue"',
                                                              "env.neighbour_reward_weight": w}))
        with make_network_env(cfg) as env:
            env.reset(seed=0)
            rs = []
            for _ in range(30):  # J00 green 1 (the W approach has green 0 in the 'incoming' layout)
                _, r, *_ = env.step(np.array([1, 0, 0, 0]))
                rs.append(r)
            rewards[w] = np.array(rs)
            nbrs = [s.neighbours for s in env.signals]
    local = rewards["0.0"]
    assert (local[:, 0] < 0).any() and (local[:, 1:] == 0).all(), "only J00 has a queue"
    assert nbrs == [[1, 2], [0, 3], [0, 3], [1, 2]]
    expect = local + 0.5 * np.stack([local[:, n].sum(axis=1) for n in nbrs], axis=1)
    assert np.array_equal(rewards["0.5"], expect)


def test_vehicles_never_inserted_are_charged_from_their_departure(tmp_path):
    from dist_tlc.env import make_network_env
    net = nf.grid(tmp_path, drop={"J11": "N"}, incoming=("J00", "J11"))
    departs = list(range(0, 60, 2))  # 30 vehicles into J00 from the west, whose green is never shown
    rows = [f'  <vehicle id="v{i:02d}" depart="{t}" departLane="best"><route edges="FW00_J00 J00_J10"/></vehicle>'
            for i, t in enumerate(departs)]
    (tmp_path / "q.rou.xml").write_text("<routes>\n" + "\n".join(rows) + "\n</routes>\n")
    cfg = load_config(nf.config(tmp_path, net, tmp_path / "q.rou.xml", **{"scenario.episode_seconds": "100",
                                                                          "env.time_to_teleport": "-1"}))
    with make_network_env(cfg) as env:
        env.reset(seed=0)
        info = {}
        while "episode_metrics" not in info:
            *_, info = env.step(np.array([1, 0, 0, 0]))
        ep, end = info["episode_metrics"], info["sim_time"]
    k = ep["vehicles_pending"]
    assert k > 1 and ep["vehicles_finished"] == 0 and ep["vehicles_unfinished"] + k == len(departs)
    # a FIFO entry: the last k departures are the ones never inserted, each owed (end - depart)
    owed = sum(end - t for t in departs[-k:])
    assert ep["pending_delay_s"] == pytest.approx(owed)
    assert ep["mean_delay"] * len(departs) >= owed


def test_a_begin_time_from_the_sumocfg_is_honoured_and_an_empty_window_refused(tmp_path):
    from dist_tlc.env import make_network_env
    net = nf.grid(tmp_path)
    entries, exits = nf.fringe_edges(net)
    nf.flows(tmp_path / "am.rou.xml", [(entries[0], exits[-1]), (entries[-1], exits[0])], 0.2, 28800, 29400)
    (tmp_path / "am.sumocfg").write_text(
        '<configuration>\n  <input><net-file value="g.net.xml"/><route-files value="am.rou.xml"/></input>\n'
        '  <time><begin value="28800"/><end value="29100"/></time>\n</configuration>\n')
    (tmp_path / "c.toml").write_text('[scenario]\nkind = "files"\nsumocfg = "am.sumocfg"\ntls_ids = "all"\n'
                                     '[env]\nobservation = "vector"\n')
    cfg = load_config(tmp_path / "c.toml")
    sc = load_scenario(cfg.scenario)
    assert (sc.begin, sc.end) == (28800.0, 29100.0)
    with make_network_env(cfg) as env:
        _, info = env.reset(seed=0)
        assert info["sim_time"] == 28801.0
        steps = 0
        while "episode_metrics" not in info:
            *_, info = env.step(np.full(env.n_agents, (steps // 4) % 2))  # 20 s greens
            steps += 1
    assert steps == 300 // 5 and info["sim_time"] == 29101.0
    assert info["episode_metrics"]["vehicles_finished"] > 0
    for override, named in (({"scenario.begin": 0.0, "scenario.end": 600.0}, "[0, 600)"),
                            ({"scenario.begin": 30000.0, "scenario.end": 30300.0}, "[30000, 30300)")):
        with pytest.raises(ScenarioError, match=r"no vehicle departs in the episode window " + named.replace("[", r"\[")
                           .replace(")", r"\)") + r".*am.rou.xml.*28800-29400"):
            load_scenario(load_config(tmp_path / "c.toml", override).scenario)


def test_a_joined_signal_is_one_agent_over_several_junctions(tmp_path):
    from dist_tlc.env import make_network_env
    net = nf.grid(tmp_path, join=True)
    entries, exits = nf.fringe_edges(net)
    routes = nf.flows(tmp_path / "j.rou.xml", [(a, b) for a in entries for b in exits if a[1:3] != b[-3:-1]], 0.01)
    cfg = load_config(nf.config(tmp_path, net, routes, **{"env.observation": '"camera"'}))
    with make_network_env(cfg) as env:
        assert env.n_agents == 1 and len(env.signals[0].junctions) == 4
        s = env.signals[0]
        assert set(s.incoming) & set(s.outgoing), "the roads between the joined junctions are both"
        assert len(s.camera.geometry.more_junctions) == 3
        obs, info = env.reset(seed=0)
        rng = np.random.default_rng(1)
        while "episode_metrics" not in info:
            obs, _, _, _, info = env.step(np.array([rng.integers(s.n_greens)]))
        assert info["episode_metrics"]["vehicles_finished"] > 0 and len(info["episode_metrics"]["signals"]) == 1


def test_signals_not_controlled_keep_their_program(tmp_path, monkeypatch):
    from dist_tlc.env import make_network_env
    cfg = mixed_grid(tmp_path, **{"scenario.tls_ids": '"J00"'})
    with make_network_env(cfg) as env:
        assert env.agents == ["J00"]
        env.reset(seed=0)
        from dist_tlc.env import network_env
        shown = []
        for _ in range(30):
            env.step(np.array([0]))
            shown.append(network_env.libsumo.trafficlight.getRedYellowGreenState("J01"))
        assert len(set(shown)) > 1, "J01 runs its own fixed-time program"
        assert network_env.libsumo.trafficlight.getRedYellowGreenState("J00") == env.signals[0].greens[0]


@pytest.mark.parametrize("spec", ["fixed-time", "actuated", "network-program", "max-pressure", "random"])
def test_every_baseline_runs_at_every_signal(tmp_path, spec):
    from dist_tlc.episodes import evaluate
    cfg = mixed_grid(tmp_path, 0.2)
    rows = evaluate(cfg, spec, 1, 5)
    (row,) = rows
    assert row["vehicles_finished"] > 20 and not row["sim_error"]
    assert [s["tls_id"] for s in row["signals"]] == ["J00", "J01", "J10", "J11"]
    shares = [s["green_share"] for s in row["signals"]]
    assert [len(g) for g in shares] == [4, 2, 2, 3] and all(abs(sum(g) - 1) < 1e-9 for g in shares)
    if spec not in ("network-program", "actuated"):
        assert all(s["switches"] > 0 for s in row["signals"]), spec


def test_the_pettingzoo_wrapper_passes_pettingzoos_own_api_test(tmp_path):
    from pettingzoo.test import parallel_api_test

    from dist_tlc.env.pettingzoo_env import parallel_env
    cfg = mixed_grid(tmp_path, **{"scenario.episode_seconds": "100"})
    env = parallel_env(cfg)
    try:
        parallel_api_test(env, num_cycles=100)
        obs, infos = env.reset(seed=4)
        assert sorted(obs) == ["J00", "J01", "J10", "J11"] and env.action_space("J11").n == 3
    finally:
        env.close()


def test_one_signal_through_signal_env_is_the_network_env_with_one_agent(tmp_path):
    from dist_tlc.env import SignalEnv, make_network_env
    cfg = mixed_grid(tmp_path, 0.2, **{"scenario.tls_ids": '"J10"'})
    results = []
    for make in ("signal", "network"):
        if make == "signal":
            env = SignalEnv(load_scenario(cfg.scenario), cfg.env)
        else:
            env = make_network_env(cfg)
        with env:
            obs, info = env.reset(seed=7)
            total, trace = 0.0, []
            while "episode_metrics" not in info:
                a = 1 if (len(trace) // 4) % 2 else 0
                obs, r, _, _, info = env.step(a if make == "signal" else np.array([a]))
                total += float(np.asarray(r).reshape(-1)[0])
                trace.append(np.asarray(obs).reshape(-1).copy())
            results.append((total, np.stack(trace), info["episode_metrics"]["mean_waiting_time"]))
    assert results[0][0] == results[1][0] and results[0][2] == results[1][2]
    assert np.array_equal(results[0][1], results[1][1])


def test_a_network_with_several_signals_needs_tls_ids(tmp_path):
    net = nf.grid(tmp_path)
    entries, exits = nf.fringe_edges(net)
    routes = nf.flows(tmp_path / "r.rou.xml", [(entries[0], exits[-1])], 0.1)
    text = nf.config(tmp_path, net, routes).read_text().replace('tls_ids = "all"\n', "")
    (tmp_path / "one.toml").write_text(text)
    with pytest.raises(ScenarioError, match='4 traffic lights.*scenario.tls_ids = "all"'):
        load_scenario(load_config(tmp_path / "one.toml").scenario)
    assert ET.parse(net).getroot().tag == "net"


@pytest.mark.slow
def test_evaluate_prints_a_per_signal_table_and_draws_the_map(tmp_path):
    import subprocess
    import sys
    cfg = mixed_grid(tmp_path, 0.1)
    root = Path(__file__).resolve().parent.parent
    proc = subprocess.run([sys.executable, str(root / "launch" / "evaluate.py"), "--config", str(cfg.source),
                           "--controller", "max-pressure,fixed-time", "--episodes", "1", "--map", str(tmp_path / "m.png"),
                           "--json", str(tmp_path / "rows.json")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "| mean_delay " in proc.stdout and "per signal, mean over episodes:" in proc.stdout
    table = proc.stdout.split("per signal, mean over episodes:")[1]
    for tls in ("J00", "J01", "J10", "J11"):
        assert f"| {tls} " in table
    assert (tmp_path / "m.png").stat().st_size > 10_000


def test_a_sumocfg_brings_its_additional_files_and_names_what_it_ignores(tmp_path, caplog):
    import logging
    net = nf.grid(tmp_path)
    entries, exits = nf.fringe_edges(net)
    (tmp_path / "types.add.xml").write_text('<additional>\n  <vType id="bus" vClass="bus" length="12"/>\n</additional>\n')
    (tmp_path / "b.rou.xml").write_text(f'<routes>\n  <flow id="b" type="bus" from="{entries[0]}" to="{exits[-1]}" '
                                        'begin="0" end="300" probability="0.05"/>\n</routes>\n')
    (tmp_path / "b.sumocfg").write_text(
        '<configuration>\n  <input><net-file value="g.net.xml"/><route-files value="b.rou.xml"/>'
        '<additional-files value="types.add.xml"/></input>\n  <time><step-length value="0.5"/></time>\n'
        '</configuration>\n')
    (tmp_path / "c.toml").write_text('[scenario]\nkind = "files"\nsumocfg = "b.sumocfg"\ntls_ids = "all"\n'
                                     'episode_seconds = 200\n[env]\nobservation = "vector"\n')
    with caplog.at_level(logging.WARNING, logger="dist_tlc.scenario"):
        sc = load_scenario(load_config(tmp_path / "c.toml").scenario)
    assert sc.extra_args == ["--additional-files", str((tmp_path / "types.add.xml").resolve())]
    assert "not used: step-length" in caplog.text
    from dist_tlc.env import make_network_env
    with make_network_env(load_config(tmp_path / "c.toml")) as env:  # SUMO knows the bus type
        _, info = env.reset(seed=0)
        while "episode_metrics" not in info:
            *_, info = env.step(np.zeros(env.n_agents, np.int64))
    assert info["episode_metrics"]["vehicles_finished"] + info["episode_metrics"]["vehicles_unfinished"] > 0


def test_the_pending_penalty_sees_vehicles_that_cannot_enter(tmp_path):
    from dist_tlc.env import make_network_env
    net = nf.grid(tmp_path, drop={"J11": "N"}, incoming=("J00", "J11"))
    departs = list(range(0, 60, 2))
    rows = [f'  <vehicle id="v{i:02d}" depart="{t}" departLane="best"><route edges="FW00_J00 J00_J10"/></vehicle>'
            for i, t in enumerate(departs)]
    (tmp_path / "q.rou.xml").write_text("<routes>\n" + "\n".join(rows) + "\n</routes>\n")
    rewards = {}
    for w in ("0.0", "2.0"):
        cfg = load_config(nf.config(tmp_path, net, tmp_path / "q.rou.xml", **{
            "scenario.episode_seconds": "100", "env.time_to_teleport": "-1", "env.reward": '"queue"',
            "env.pending_weight": w, "env.reward_scale": "0.5"}))
        with make_network_env(cfg) as env:
            env.reset(seed=0)
            out, pending = [], []
            for _ in range(19):
                _, r, *_ = env.step(np.array([1, 0, 0, 0]))  # the west approach of J00 never gets its green
                out.append(r)
                pending.append(env._measure.pending_per_agent(env._sumo))
            rewards[w] = np.array(out)
    p = np.array(pending)
    assert p[-1, 0] > 1 and (p[:, 1:] == 0).all(), "the vehicles wait to enter at J00's west road"
    assert np.allclose(rewards["2.0"], rewards["0.0"] - 0.5 * 2.0 * p)


HEAVY_LEFT = Path(__file__).resolve().parent.parent / "configs" / "four_phase_heavy_left_baselines.toml"


def lane_waits(monkeypatch, overrides: dict, policy, seconds: int = 600, seed: int = 1001000):
    """One episode on the heavy-left four-phase junction: the longest time (s) an incoming lane had a
    halting vehicle, lost none across its stop line and was not shown its best green (measured
    with libsumo's own lane reads, not the env's), the forced switches and the seconds of the
    protected lefts (greens 1 and 3)."""
    from dist_tlc.env import make_network_env, network_env
    cfg = load_config(HEAVY_LEFT, {"scenario.episode_seconds": seconds, "env.all_red": 2, **overrides})
    lane_api = network_env.libsumo.lane
    with make_network_env(cfg) as env:
        s = env.signals[0]
        best = {lane: "G" if any(g[j] == "G" for g in s.greens for j, l in enumerate(s.link_in) if l == lane)
                else "g" for lane in s.incoming}
        edge_of = {lane: lane.rsplit("_", 1)[0] for lane in s.incoming}
        env.reset(seed=seed)
        seen = record_states(monkeypatch, env)
        ids = {lane: set(lane_api.getLastStepVehicleIDs(lane)) for lane in s.incoming}
        halted = {lane: lane_api.getLastStepHaltingNumber(lane) > 0 for lane in s.incoming}
        run = {lane: 0 for lane in s.incoming}
        worst, truncated, t, moved_seen = 0, False, 0, 0
        while not truncated:
            *_, truncated, info = env.step(np.array([policy(t)]))
            states = [row[0] for row in seen[-cfg.env.delta_t:]]
            now = {lane: set(lane_api.getLastStepVehicleIDs(lane)) for lane in s.incoming}
            on_edge = {e: set().union(*(now[l] for l in s.incoming if edge_of[l] == e)) for e in edge_of.values()}
            by_lane = env._lane_rule
            for i, lane in enumerate(s.incoming):
                halting = lane_api.getLastStepHaltingNumber(lane) > 0
                left = bool(ids[lane] - on_edge[edge_of[lane]])
                if by_lane:  # what the rule reads from the env's one vehicle read is what the lanes say
                    at = env._in_idx[0][i]
                    m = env._measure
                    assert m.lane_moved[at] == left and (m.halting_at_decision[at] > 0) == halting, (t, lane)
                    moved_seen += left
                served = any(st[j] == best[lane] for st in states for j, l in enumerate(s.link_in) if l == lane)
                run[lane] = run[lane] + cfg.env.delta_t if halted[lane] and halting and not left and not served else 0
                worst = max(worst, run[lane])
                halted[lane] = halting
            ids, t = now, t + 1
        m = info["episode_metrics"]
        protected = sum(row[0] in (s.greens[1], s.greens[3]) for row in seen)
        assert moved_seen or not env._lane_rule, "no lane lost a vehicle: the check above checked nothing"
        return worst, m["forced_switches"], protected


def test_max_red_by_lane_serves_a_lane_that_cannot_move_within_the_bound(monkeypatch):
    held = lambda t: 0  # noqa: E731  (an untrained policy's failure: one green for the whole episode)
    delta_t, yellow, all_red, min_green, max_red = 5, 3, 2, 5, 30
    service = delta_t * -(-(min_green + yellow + all_red) // delta_t)
    bound = delta_t * -(-max_red // delta_t) + delta_t + 3 * service + yellow + all_red  # PhaseMachine's
    worst, forced, _ = lane_waits(monkeypatch, {"env.max_red": max_red, "env.max_red_by": "lane"}, held)
    assert max_red < worst <= bound and forced > 0, (worst, bound, forced)
    worst, forced, _ = lane_waits(monkeypatch, {}, held)  # no limit: the measurement sees the starvation
    assert worst > bound and forced == 0
    # through phases in turn (20 s each), left-turners going through gaps: by phase the protected lefts
    # are forced whenever one waits; by lane only when a left lane stops moving
    turns = lambda t: 0 if t % 8 < 4 else 2  # noqa: E731
    by = {rule: lane_waits(monkeypatch, {"env.max_red": max_red, "env.max_red_by": rule}, turns)
          for rule in ("phase", "lane")}
    assert by["lane"][1] < by["phase"][1] and by["lane"][2] < by["phase"][2], by


def test_building_the_info_writes_none_of_the_envs_state(tmp_path):
    """info is a report: the next step's phase requests read the demand of the decision itself,
    not a copy that only building the info kept (issue 25)."""
    import pickle
    from dist_tlc.env import make_network_env
    cfg = mixed_grid(tmp_path, probability=0.2)
    with make_network_env(cfg) as env:
        _, info = env.reset(seed=2)
        for t in range(12):
            _, _, _, _, info = env.step(np.array([t % s.n_greens for s in env.signals]))
        assert info["demand"].any(), "no green had a halting vehicle: the check below checks nothing"
        state, written = pickle.dumps(env.__getstate__()), []
        real_setattr = type(env).__setattr__

        def record(obj, name, value):
            written.append(name)
            real_setattr(obj, name, value)
        type(env).__setattr__ = record
        try:
            again = env._info(info["green"], info["switched"], info["wait_added"], info["forced"])
        finally:
            type(env).__setattr__ = real_setattr
        assert written == [], f"building the info set {written}"
        assert pickle.dumps(env.__getstate__()) == state, "building the info changed the env"
        for key in ("demand", "queue", "green", "action_pressures"):
            assert np.array_equal(again[key], info[key]), key
        assert np.array_equal(env._demand(), info["demand"]), "the demand the next request reads is the info's"


@pytest.mark.sumo
def test_clearance_hold_holds_red_only_while_a_vehicle_stands_inside_the_junction():
    """bs3d at 1.4x its demand, switching every decision: with env.clearance_hold the changes that
    end with a vehicle halted on the junction's internal lanes show red longer (and only those);
    without it nothing is held."""
    from dist_tlc.env import make_network_env
    root = Path(__file__).resolve().parents[1]
    over = {"scenario.end": 25200 + 1200, "scenario.sumo_args": ["--scale", "1.4"], "env.observation": "vector"}
    runs = {}
    for hold in (0, 6):
        cfg = load_config(root / "configs" / "bs3d_baselines.toml", {**over, "env.clearance_hold": hold})
        with make_network_env(cfg) as env:
            env.reset(seed=7)
            sig = env.signals[0]
            assert all(lane.startswith(":") for lane in sig.inside) and (len(sig.inside) > 0) == (hold > 0)
            done, k = False, 0
            while not done:
                _, _, term, trunc, info = env.step([k % 2])
                done, k = bool(np.all(term) or np.all(trunc)), k + 1
            runs[hold] = (sig.phase.held_total, info["episode_metrics"]["mean_delay"])
            assert sig.phase.held_total <= hold * sig.phase.switches
    assert runs[0][0] == 0 and runs[6][0] > 0, runs
