"""env.pending_weight: vehicles that cannot enter the network (the entry road is full back to its
start) cost the reward of the first signal on their route, however far upstream they enter."""
from __future__ import annotations

import numpy as np
import pytest

from dist_tlc.config import load_config
from dist_tlc.scenario.netconvert import run_netconvert

pytestmark = pytest.mark.sumo


def _net(tmp_path):
    """An entry road, an unsignalised junction U, a 60 m link into signal J, and a cross street at J.
    The main road's traffic enters two roads upstream of J, so its first edge is not J's."""
    nodes = ['<node id="S" x="-260" y="0" type="priority"/>', '<node id="U" x="-60" y="0" type="priority"/>',
             '<node id="J" x="0" y="0" type="traffic_light"/>', '<node id="E" x="200" y="0" type="priority"/>',
             '<node id="N" x="0" y="200" type="priority"/>', '<node id="X" x="0" y="-200" type="priority"/>']
    edges = ['<edge id="S_U" from="S" to="U" numLanes="1" speed="13.89"/>',
             '<edge id="U_J" from="U" to="J" numLanes="1" speed="13.89"/>',
             '<edge id="J_E" from="J" to="E" numLanes="1" speed="13.89"/>',
             '<edge id="N_J" from="N" to="J" numLanes="1" speed="13.89"/>',
             '<edge id="J_X" from="J" to="X" numLanes="1" speed="13.89"/>']
    (tmp_path / "p.nod.xml").write_text("<nodes>" + "".join(nodes) + "</nodes>")
    (tmp_path / "p.edg.xml").write_text("<edges>" + "".join(edges) + "</edges>")
    run_netconvert(["-n", str(tmp_path / "p.nod.xml"), "-e", str(tmp_path / "p.edg.xml"), "-o", str(tmp_path / "p.net.xml"),
                    "--no-turnarounds", "true", "--tls.default-type", "static"])
    (tmp_path / "p.rou.xml").write_text(
        '<routes><flow id="main" from="S_U" to="J_E" begin="0" end="600" probability="0.5" departSpeed="max"/>'
        '<flow id="cross" from="N_J" to="J_X" begin="0" end="600" probability="0.05" departSpeed="max"/></routes>')
    cfg = tmp_path / "p.toml"
    cfg.write_text('[scenario]\nkind = "files"\nnet_file = "p.net.xml"\nroute_file = "p.rou.xml"\ntls_id = "J"\n'
                   'episode_seconds = 400\n\n[env]\nobservation = "vector"\nreward = "wait_added"\n')
    return cfg


def _rewards_and_pending(cfg_path, weight):
    from dist_tlc.env import make_network_env
    cfg = load_config(cfg_path, {"env.pending_weight": weight})
    with make_network_env(cfg) as env:
        main = next(g for g, state in enumerate(env.signals[0].greens)
                    if any(env.signals[0].link_in[i].startswith("U_J") and c in "Gg" for i, c in enumerate(state)))
        hold_cross = 1 - main  # two greens: hold the cross street's, so the main road spills back
        env.reset(seed=1)
        rewards, pending = [], []
        for _ in range(80):
            _, r, _, _, info = env.step(np.array([hold_cross]))
            rewards.append(float(r[0]))
            import libsumo
            pending.append(float(len(libsumo.simulation.getPendingVehicles())))  # every route here crosses J
        return np.array(rewards), np.array(pending), info


def test_vehicles_that_cannot_enter_cost_the_first_signal_on_their_route(tmp_path):
    cfg = _net(tmp_path)
    plain, pending, info = _rewards_and_pending(cfg, 0.0)
    weighted, pending_w, _ = _rewards_and_pending(cfg, 5.0)
    assert np.array_equal(pending, pending_w), "the weight must not change the traffic"
    assert pending.max() >= 5, f"the held road must spill back past its entry (pending at most {pending.max()})"
    scale = load_config(cfg).env.reward_scale
    assert np.allclose(weighted, plain - 5.0 * pending * scale), "reward = the plain reward - weight x pending"


def test_the_traffic_observation_shows_the_signal_its_locked_out_vehicles(tmp_path):
    from dist_tlc.env import make_network_env
    cfg = load_config(_net(tmp_path), {"env.observation": "traffic"})
    with make_network_env(cfg) as env:
        s = env.signals[0]
        main = next(g for g, state in enumerate(s.greens)
                    if any(s.link_in[i].startswith("U_J") and c in "Gg" for i, c in enumerate(state)))
        obs, _ = env.reset(seed=1)
        assert obs[0, -1] == 0.0
        seen = []
        for _ in range(80):
            obs, *_ = env.step(np.array([1 - main]))
            seen.append((obs[0, -1], min(env._pending_now[0] / 20.0, 5.0)))
        assert all(a == pytest.approx(b) for a, b in seen)
        assert max(a for a, _ in seen) >= 0.25, "the held road's locked-out vehicles show in the last feature"
