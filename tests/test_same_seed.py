"""Same seed, same result: an episode is a function of its files, config and seed alone, whatever
the process, its hash seed, its memory layout, or the episodes before it (docs/design.md, "Same
seed, same result"; launch/same_seed.py measures it at scale, docs/reliability.md).

SUMO draws a vehicle's randomness from its lane's generator, lane i using generator i mod
--thread-rngs (64 by default). On sumo-rl's 3x3 grid (276 lanes) the first episode of a process
gave one of two rows depending on the address layout; one generator per lane made it repeat."""
from __future__ import annotations

import libsumo
import pytest

from dist_tlc.config import load_config
from dist_tlc.tools.same_seed import check

from netfixtures import city_like, flows, fringe_edges, grid

pytestmark = pytest.mark.sumo


def _shared_lane_grid(tmp_path):
    """3x3 signals, 2 lanes a road: through and left share the inner lane, through and right the
    outer one (netconvert's default), permissive lefts; Poisson flows between all fringe pairs."""
    net = grid(tmp_path, 3, 3, lanes=2)
    entries, exits = fringe_edges(net)
    pairs = [(a, b) for a in entries for b in exits if a.split("_")[0] != b.split("_")[1]]
    flows(tmp_path / "g.rou.xml", pairs, 0.015, end=600)
    cfg = tmp_path / "g.toml"
    cfg.write_text('[scenario]\nkind = "files"\nnet_file = "g.net.xml"\nroute_file = "g.rou.xml"\n'
                   'tls_ids = "all"\nepisode_seconds = 400\n\n[env]\nobservation = "vector"\n')
    return cfg


def test_every_lane_has_its_own_random_stream(tmp_path):
    from dist_tlc.env import make_network_env
    with make_network_env(load_config(_shared_lane_grid(tmp_path))) as env:
        args = env._sumo_args(seed=3)
        n_lanes = len(libsumo.lane.getIDList())  # internal lanes included: each has a generator index
        assert n_lanes > 64, "the grid must have more lanes than SUMO's default generators, or this checks nothing"
        assert int(args[args.index("--thread-rngs") + 1]) >= n_lanes


def test_a_small_network_keeps_sumos_default_generators(tmp_path):
    """The paper junction (and any network of 64 lanes or fewer) keeps SUMO's default, so its
    episodes (and the paper scenario's digests) are unchanged."""
    from dist_tlc.env import make_network_env
    with make_network_env(load_config(None)) as env:
        assert len(libsumo.lane.getIDList()) <= 64
        assert "--thread-rngs" not in env._sumo_args(seed=3)


@pytest.mark.slow
@pytest.mark.parametrize("network, controller", [("city", "max-pressure"), ("grid", "fixed-time")])
def test_fresh_processes_hash_seeds_and_memory_layouts_give_one_row_per_seed(tmp_path, network, controller):
    cfg = city_like(tmp_path) if network == "city" else _shared_lane_grid(tmp_path)
    out = check(str(cfg), controller, processes=3, episodes=2, first_seed=11, draw_seed=5)
    rows = out["rows"]
    assert len(rows[11]) == 3 and len(rows[12]) == 4, "seed 12 ran first in one process and second in three"
    last = rows[12][0]
    assert last["vehicles_finished"] > 0 and last["vehicles_unfinished"] > 0, "too little traffic to show a difference"
    assert not out["differ"], f"{network}, {controller}: rows differ across processes: {out['differ']}"


def _sumo_child(env):
    proc = getattr(env._sumo, "_process", None)
    assert proc is not None, "an isolated env drives a SUMO process of its own"
    return proc


@pytest.mark.slow
def test_isolated_engine_runs_each_episode_in_a_fresh_sumo_without_address_randomisation(tmp_path):
    """env.engine = "isolated": SUMO's own address-dependent decisions (docs/reliability.md) cannot
    move an episode, because each one runs in a new SUMO process whose address layout is fixed."""
    from dist_tlc.env import make_network_env
    cfg = load_config(city_like(tmp_path, seconds=120), {"env.engine": "isolated"})
    from dist_tlc.baselines import MaxPressure
    rows, pids = [], []
    with make_network_env(cfg) as env:
        for seed in (11, 12):
            obs, info = env.reset(seed=seed)
            proc = _sumo_child(env)
            pids.append(proc.pid)
            personality = int(open(f"/proc/{proc.pid}/personality").read(), 16)
            assert personality & 0x0040000, "the SUMO process runs with ADDR_NO_RANDOMIZE"
            controller = MaxPressure()
            controller.reset(env)
            while "episode_metrics" not in info:
                obs, _, _, _, info = env.step(controller.act(obs, info))
            rows.append(info["episode_metrics"])
        last = _sumo_child(env)
    assert pids[0] != pids[1], "every episode has a SUMO process of its own"
    assert last.poll() is not None, "closing the env ends its SUMO"
    with make_network_env(cfg) as env:  # seed 12 alone, in a new env
        obs, info = env.reset(seed=12)
        controller = MaxPressure()
        controller.reset(env)
        while "episode_metrics" not in info:
            obs, _, _, _, info = env.step(controller.act(obs, info))
    assert info["episode_metrics"] == rows[1]
    assert rows[1]["vehicles_finished"] > 0
