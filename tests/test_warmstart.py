"""Warm start (dist_tlc/warmstart.py): the shared policy imitates a baseline before it learns."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from dist_tlc import warmstart as ws
from dist_tlc.algos import get_algo
from dist_tlc.algos.core import SignalSpecs
from dist_tlc.config import ConfigError, load_config
from dist_tlc.models import takes_agent
from dist_tlc.policy import build_policy
from dist_tlc.wiring import network_spec


def test_discounted_returns_by_hand():
    r = np.array([[1.0, 0.0], [0.0, 2.0], [3.0, 0.0]])
    g = ws.discounted(r, 0.5)
    assert np.allclose(g[:, 0], [1 + 0.25 * 3, 1.5, 3.0]) and np.allclose(g[:, 1], [1.0, 2.0, 0.0])


def test_stacks_are_rebuilt_as_the_env_stacks_them():
    frames = np.arange(5 * 2 * 1, dtype=np.uint8).reshape(5, 2, 1)  # T=5 decisions, K=2 signals, 1 "pixel"
    e = ws.Episode("t", 0, frames, np.zeros((5, 2), np.int64), np.zeros((5, 2)))
    d = ws.Demonstrations([e], stack=3, stacked=True, gamma=0.9, holdout=0.0)
    obs, agents, _, _ = d.batch(np.array([[0, 0, 1], [0, 1, 1], [0, 3, 0]]))
    assert obs[0].reshape(-1).tolist() == [1, 1, 1]  # decision 0 of signal 1: its first frame fills the stack
    assert obs[1].reshape(-1).tolist() == [1, 1, 3]  # then the newest frame last
    assert obs[2].reshape(-1).tolist() == [2, 4, 6] and agents.tolist() == [1, 1, 0]


@pytest.fixture(scope="module")
def recorded_episodes() -> dict:
    """(teacher, seed) -> Episode, shared by the module's tests: recording reads the env, the
    scenario and the teacher, never train.algo, so a3c and apex learn from the same episodes."""
    return {}


def _record_once(cfg, cache: dict):
    """ws.record_in_this_process(cfg), each (teacher, seed) recorded once in the module."""
    def run(jobs):
        missing = [job for job in jobs if job not in cache]
        cache.update(zip(missing, ws.record_in_this_process(cfg)(missing)))
        return [cache[job] for job in jobs]
    return run


@pytest.mark.sumo
@pytest.mark.slow
@pytest.mark.parametrize("algo", ["a3c", "apex"])
def test_a_cloned_policy_picks_max_pressures_green_on_unseen_episodes(algo, recorded_episodes):
    cfg = load_config("configs/grid2x2_baselines.toml", {
        "env.observation": "traffic", "train.algo": algo, "warm_start.teacher": "max-pressure",
        "warm_start.updates": 2000, "warm_start.lr": 1e-3, "warm_start.episodes": 4, "warm_start.holdout": 0.0})
    # 2000 updates at lr 1e-3 (was 3000 at the default 5e-4): a third less training; agreement
    # on the unseen seeds was a3c 0.977 -> 0.990, apex 0.985 -> 0.973, both still clear of 0.95
    torch.manual_seed(0)
    observation, mask = network_spec(cfg)
    model = build_policy(cfg, observation.shape, mask.shape[1], mask.shape[0])
    core = get_algo(algo).make_learner_core(cfg, model, SignalSpecs(observation, mask), torch.device("cpu"))
    record = _record_once(cfg, recorded_episodes)
    figures = ws.warm_start(cfg, core, algo, observation, mask, record)
    assert figures["teacher"] == "max-pressure" and figures["episodes"] == 4
    unseen = record([("max-pressure", seed, True) for seed in (999001, 999002)])  # seeds it never saw
    demos = ws.Demonstrations(unseen, observation.stack, observation.stacked, 0.9, 0.0)
    agree = ws.agreement(core.model, demos, demos.train, torch.from_numpy(mask), takes_agent(core.model))
    # keeping the current green would agree on every decision the teacher held: the clone must do far better
    held = np.mean([np.mean(e.actions[1:] == e.actions[:-1]) for e in unseen])
    assert held < 0.9, f"the teacher switches too rarely ({held:.2f} held) for agreement to mean anything"
    assert agree >= 0.95, f"{algo}: the clone agrees with max-pressure on {agree:.3f} of unseen decisions"
    if algo == "apex":  # the target network starts where the cloned network is
        for a, b in zip(core.model.state_dict().values(), core.target.state_dict().values()):
            assert torch.equal(a, b)


def test_keep_imitating_steps_every_k_updates_and_fades_out():
    """warm_start.keep_weight: one imitation step every keep_every updates of the core, weighted
    keep_weight x (1 - updates / keep_updates), none once the weight is 0; it lowers the imitation
    loss on demonstrations the network has not learned yet."""
    from dist_tlc.algos.core import SignalSpecs as Sig
    cfg = load_config(None, {"env.observation": "vector", "warm_start.teacher": "max-pressure",
                             "warm_start.keep_weight": 2.0, "warm_start.keep_every": 3,
                             "warm_start.keep_updates": 300, "warm_start.batch_size": 32, "warm_start.lr": 0.02})
    torch.manual_seed(0)
    observation, mask = network_spec(cfg)
    model = build_policy(cfg, observation.shape, mask.shape[1], mask.shape[0])
    core = get_algo("a3c").make_learner_core(cfg, model, Sig(observation, mask), torch.device("cpu"))
    rng = np.random.default_rng(0)
    frames = rng.random((200, 1, *observation.shape)).astype(np.float32)
    actions = (frames[:, :, 0] > frames[:, :, 1]).astype(np.int64)  # a rule the network can learn
    demos = ws.Demonstrations([ws.Episode("t", 0, frames, actions, np.zeros((200, 1)))], 1, False, 0.9, 0.0)
    keep = ws.KeepImitating(core, "a3c", demos, mask, cfg)
    mask_t = torch.from_numpy(mask)
    before = float(ws.losses(core.model, "a3c", demos.batch(demos.train), mask_t, False, 0.8)[0])
    for u in range(1, 151):  # the core's own updates, as applied gradients would count them
        core.updates = u
        keep.after_update()
    assert keep.steps == 50, keep.steps
    assert keep.weight() == pytest.approx(2.0 * (1 - 150 / 300))
    after = float(ws.losses(core.model, "a3c", demos.batch(demos.train), mask_t, False, 0.8)[0])
    assert after < before - 0.05, (before, after)
    core.updates = 300  # faded out: no more steps
    keep._seen = 296
    keep.after_update()
    assert keep.steps == 50 and keep.weight() == 0.0
    keep.on_evaluation(5.0)
    assert keep.weight() == 0.0 and keep.rearms == 0, "keep_rearm 0: never re-armed"


def test_keep_rearm_restarts_the_decay_after_an_evaluation_worse_than_the_clones():
    from types import SimpleNamespace
    cfg = load_config(None, {"warm_start.teacher": "max-pressure", "warm_start.keep_weight": 2.0,
                             "warm_start.keep_updates": 100, "warm_start.keep_rearm": 0.03})
    core = SimpleNamespace(updates=0, model=torch.nn.Linear(2, 2), metrics=lambda: {}, update=lambda: True,
                           state_dict=lambda: {})
    demos = ws.Demonstrations([ws.Episode("t", 0, np.zeros((4, 1, 2), np.float32), np.zeros((4, 1), np.int64),
                                          np.zeros((4, 1)))], 1, False, 0.9, 0.0)
    keep = ws.KeepImitating(core, "apex", demos, np.ones((1, 2), bool), cfg)
    keep.install()
    core.updates = 150
    assert keep.weight() == 0.0
    core.on_evaluation(0.02)  # within 3% of the clone's evaluation: left alone
    assert keep.weight() == 0.0 and keep.rearms == 0
    core.on_evaluation(0.05)
    assert keep.weight() == 2.0 and keep.rearms == 1
    core.updates = 200
    assert keep.weight() == pytest.approx(1.0), "decays again over keep_updates from the re-arm"
    assert core.metrics()["warm_start/rearms"] == 1.0
    with pytest.raises(ConfigError, match="keep_weight"):
        load_config(None, {"warm_start.keep_rearm": 0.03})


def test_the_anchors_checkpointed_state_continues_as_the_uninterrupted_run():
    """KeepImitating's state in the core's checkpoint (decay, re-arms, its Adam and sampling stream):
    a new anchor on the checkpoint's network with that state takes the same steps as the one that
    went on, to the bit; one without it (what a resumed run had before) does not."""
    import io

    from dist_tlc.algos.core import SignalSpecs as Sig
    cfg = load_config(None, {"env.observation": "vector", "warm_start.teacher": "max-pressure",
                             "warm_start.keep_weight": 2.0, "warm_start.keep_every": 2, "warm_start.keep_rearm": 0.02,
                             "warm_start.keep_updates": 300, "warm_start.batch_size": 16, "warm_start.lr": 0.02})
    observation, mask = network_spec(cfg)
    rng = np.random.default_rng(0)
    frames = rng.random((100, 1, *observation.shape)).astype(np.float32)
    actions = (frames[:, :, 0] > frames[:, :, 1]).astype(np.int64)
    episodes = [ws.Episode("max-pressure", 7, frames, actions, np.zeros((100, 1)))]

    def anchored():
        torch.manual_seed(0)
        model = build_policy(cfg, observation.shape, mask.shape[1], mask.shape[0])
        core = get_algo("a3c").make_learner_core(cfg, model, Sig(observation, mask), torch.device("cpu"))
        keep = ws.KeepImitating(core, "a3c", ws.Demonstrations(episodes, 1, False, 0.9, 0.0), mask, cfg)
        keep.install()
        return core, keep

    def updates(core, keep, first, last):
        for u in range(first, last):
            core.updates = u
            keep.after_update()

    core, keep = anchored()
    updates(core, keep, 1, 40)
    keep.on_evaluation(0.05)  # a re-arm before the checkpoint
    buffer = io.BytesIO()
    torch.save(core.state_dict(), buffer)
    buffer.seek(0)
    saved = torch.load(buffer, weights_only=True)  # what a checkpoint holds, read as --resume reads it
    assert saved["keep_imitating"]["teacher"] == "max-pressure" and saved["keep_imitating"]["seeds"] == [7]
    assert saved["keep_imitating"]["armed_at"] == 39 and saved["keep_imitating"]["rearms"] == 1
    updates(core, keep, 40, 80)
    went_on = [p.detach().clone() for p in core.model.parameters()]

    def resumed(restore: bool):
        core2, keep2 = anchored()
        core2.load_state_dict(saved)
        if restore:
            keep2.load_state_dict(saved["keep_imitating"])
        assert keep2.digest == saved["keep_imitating"]["actions_digest"]
        updates(core2, keep2, 40, 80)
        return keep2, [p.detach() for p in core2.model.parameters()]

    keep2, params = resumed(True)
    assert keep2.steps == keep.steps and keep2.rearms == 1 and keep2.weight() == keep.weight()
    assert all(torch.equal(a, b) for a, b in zip(went_on, params))
    _, fresh = resumed(False)
    assert not all(torch.equal(a, b) for a, b in zip(went_on, fresh)), "the test must see a lost state"
    assert ws.anchor_can_act(cfg, 10_000, saved["keep_imitating"])  # keep_rearm can restart it
    faded = load_config(None, {"warm_start.teacher": "max-pressure", "warm_start.keep_weight": 2.0,
                               "warm_start.keep_updates": 300})
    assert ws.anchor_can_act(faded, 338, saved["keep_imitating"]) and not ws.anchor_can_act(faded, 339, saved["keep_imitating"])


@pytest.mark.parametrize("metric, first, value, worse_by", [
    ("mean_delay", 40.0, 42.0, 0.05), ("mean_delay", 40.0, 38.0, -0.05),
    ("mean_reward", -0.5, -0.6, 0.2), ("mean_reward", -0.5, -0.4, -0.2)])
def test_an_evaluation_is_measured_against_epoch_0s_the_warm_started_policys(metric, first, value, worse_by):
    from types import SimpleNamespace

    from dist_tlc.eval_schedule import EvalSchedule
    cfg = load_config(None, {"train.best_metric": metric})  # warm_start.keep_rearm_evals 1: each evaluation alone
    history = [{"epoch": 0, metric: first}, {"epoch": 3, metric: first * 0.5}]  # a better epoch is not the reference
    assert EvalSchedule._worse_by(SimpleNamespace(cfg=cfg, history=history), {"epoch": 5, metric: value}) \
        == pytest.approx(worse_by)
    assert EvalSchedule._worse_by(SimpleNamespace(cfg=cfg, history=history), {"epoch": 0, metric: first}) is None
    later_only = [{"epoch": 2, metric: first}]  # epoch 0's result not in yet
    assert EvalSchedule._worse_by(SimpleNamespace(cfg=cfg, history=later_only), {"epoch": 5, metric: value}) is None


def test_keep_rearm_evals_takes_the_median_of_the_last_evaluations():
    """keep_rearm_evals = 3: the median of the last 3 evaluations after epoch 0 against epoch 0's,
    none before there are 3: a gridlocked evaluation or a noisy one alone does not re-arm, a drift
    does (evaluations may arrive out of epoch order: the window is by epoch, up to the answer's)."""
    from types import SimpleNamespace

    from dist_tlc.eval_schedule import EvalSchedule
    cfg = load_config(None, {"warm_start.teacher": "max-pressure", "warm_start.keep_weight": 1.0,
                             "warm_start.keep_rearm": 0.02, "warm_start.keep_rearm_evals": 3})

    def worse_by(delays: dict[int, float], epoch: int) -> float | None:
        history = [{"epoch": e, "mean_delay": d} for e, d in sorted(delays.items())]
        return EvalSchedule._worse_by(SimpleNamespace(cfg=cfg, history=history),
                                      {"epoch": epoch, "mean_delay": delays[epoch]})

    assert worse_by({0: 11.0, 1: 11.5, 2: 11.6}, 2) is None  # two evaluations after the clone: not yet
    assert worse_by({0: 11.0, 1: 11.0, 2: 264.0, 3: 11.1}, 3) == pytest.approx(0.1 / 11.0)  # a gridlock alone
    assert worse_by({0: 11.0, 1: 10.9, 2: 11.5, 3: 11.0, 4: 11.6}, 4) == pytest.approx(0.5 / 11.0)
    assert worse_by({0: 50.0, 1: 47.0, 2: 53.0, 3: 55.0, 4: 54.0}, 4) == pytest.approx(0.08)  # a drift
    assert worse_by({0: 50.0, 1: 47.0, 2: 53.0, 3: 55.0, 4: 54.0}, 3) == pytest.approx(0.06)  # epochs 1-3, not 4
    one = load_config(None, {"warm_start.keep_rearm_evals": 1})
    assert EvalSchedule._worse_by(SimpleNamespace(cfg=one, history=[{"epoch": 0, "mean_delay": 11.0}]),
                                  {"epoch": 2, "mean_delay": 264.0}) == pytest.approx(23.0)
    with pytest.raises(ConfigError, match="keep_rearm_evals"):
        load_config(None, {"warm_start.keep_rearm_evals": 0})


@pytest.mark.slow
@pytest.mark.sumo
def test_a_debug_run_evaluates_the_warm_started_policy_as_epoch_0(tmp_path):
    import json
    from dist_tlc.commands.train import main as train
    run = tmp_path / "run"
    # a3c.lr 0.05 and short rollouts: the greedy policy changes between evaluations, the last worse than the clone
    assert train(["--config", "grid2x2_baselines", "--debug", "--max-steps", "260", "--run-dir", str(run),
                  "--set", 'env.observation="traffic"', "--set", 'warm_start.teacher="max-pressure"',
                  "--set", "warm_start.updates=400", "--set", "warm_start.episodes=1",
                  "--set", "train.eval_every_episodes=1", "--set", "train.eval_episodes=1",
                  "--set", "warm_start.keep_weight=1.0", "--set", "warm_start.keep_rearm=1e-9",
                  "--set", "warm_start.keep_rearm_evals=1",
                  "--set", "a3c.lr=0.05", "--set", "a3c.rollout_steps=8"]) == 0
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    kinds = [e["event"] for e in events]
    assert kinds.index("warm_start") < kinds.index("start"), "the warm start comes before the first parameters"
    evals = [e for e in events if e["event"] == "eval"]
    assert evals and evals[0]["epoch"] == 0 and evals[0]["param_version"] == 0, evals[:1]
    # keep_rearm: every evaluation worse than epoch 0's (the clone's) re-armed the imitation, and no other
    first = evals[0]["mean_delay"]
    worse = sum(e["mean_delay"] > first * (1 + 1e-9) for e in evals[1:])
    import csv
    rows = list(csv.DictReader(open(run / "metrics.csv")))
    assert worse >= 1, [e["mean_delay"] for e in evals]
    assert float(rows[-1]["warm_start/rearms"]) == worse, (worse, [e["mean_delay"] for e in evals])
    # --resume: the anchor goes on from the checkpoint's state (its teacher episode recorded again,
    # the same one), not from nothing as before
    assert train(["--resume", str(run), "--debug", "--max-steps", "340"]) == 0
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    resumed = [e for e in events if e["event"] == "warm_start_resumed"]
    assert len(resumed) == 1 and resumed[0]["restored"] and resumed[0]["same_demonstrations"], resumed
    assert resumed[0]["rearms"] == worse
    assert [e["event"] for e in events].count("warm_start") == 1, "the clone is not trained again"
    later = list(csv.DictReader(open(run / "metrics.csv")))[len(rows):]
    assert later and float(later[-1]["warm_start/keep_steps"]) > float(rows[-1]["warm_start/keep_steps"]), \
        "the anchor's steps go on from the checkpoint's count"
    assert float(later[-1]["warm_start/rearms"]) >= worse
    assert "imitation anchor restored" in (run / "log.txt").read_text()


def test_teacher_best_is_chosen_on_every_demonstration_seed_not_the_first():
    """'best' compares max-pressure and actuated by their mean delay over all demonstration seeds:
    here max-pressure wins the first seed but loses the mean, so actuated must teach, and its own
    episodes (every seed, in order) are the demonstrations."""
    from dist_tlc.config import load_config
    from dist_tlc.warmstart import CANDIDATES, choose_and_record, demo_seeds

    cfg = load_config(None, {"warm_start.teacher": "best", "warm_start.episodes": 3})
    seeds = demo_seeds(cfg, 3)
    delay = {("max-pressure", seeds[0]): 20.0, ("actuated", seeds[0]): 25.0,
             ("max-pressure", seeds[1]): 40.0, ("actuated", seeds[1]): 30.0,
             ("max-pressure", seeds[2]): 40.0, ("actuated", seeds[2]): 30.0}
    asked, record_fn = _fake_recorder(delay)
    said = []
    teacher, episodes = choose_and_record(cfg, record_fn, said.append)
    assert set(asked) == {(c, s, True) for c in CANDIDATES for s in seeds}  # every candidate, every seed, once
    assert len(asked) == len(set(asked))
    assert teacher == "actuated"
    assert [(e.teacher, e.seed) for e in episodes] == [("actuated", s) for s in seeds]
    assert "actuated 28.33" in said[0] and "max-pressure 33.33" in said[0]
    fixed = load_config(None, {"warm_start.teacher": "max-pressure", "warm_start.episodes": 2})
    asked.clear()
    teacher, episodes = choose_and_record(fixed, record_fn)
    assert teacher == "max-pressure" and asked == [("max-pressure", s, True) for s in demo_seeds(fixed, 2)]


def _fake_recorder(delay):
    """A record_fn whose episodes have the given (teacher, seed) delays, and the jobs it was asked."""
    import numpy as np

    from dist_tlc.warmstart import Episode
    asked = []

    def record_fn(jobs):
        asked.extend(jobs)
        return [Episode(t, s, np.zeros((1 if f else 0, 1, 2)), np.zeros((1, 1), np.int64), np.zeros((1, 1)),
                        {"mean_delay": delay[t, s]}) for t, s, f in jobs]
    return asked, record_fn


def test_teacher_best_chooses_on_choose_episodes_seeds_and_keeps_only_the_demonstrations_frames():
    """warm_start.choose_episodes: both candidates run the demonstration seeds and more; the extra
    seeds run without frames, decide the choice by the mean over all of them (here they turn it from
    max-pressure, better on the 2 demonstration seeds, to actuated), and are not demonstrations."""
    from dist_tlc.config import load_config
    from dist_tlc.warmstart import CANDIDATES, choose_and_record, demo_seeds

    cfg = load_config(None, {"warm_start.teacher": "best", "warm_start.episodes": 2,
                             "warm_start.choose_episodes": 5})
    seeds = demo_seeds(cfg, 5)
    assert seeds[:2] == demo_seeds(cfg, 2)
    delay = {("max-pressure", s): d for s, d in zip(seeds, (22.0, 23.0, 40.0, 38.0, 35.0))}
    delay.update({("actuated", s): d for s, d in zip(seeds, (24.0, 25.0, 28.0, 30.0, 29.0))})
    asked, record_fn = _fake_recorder(delay)
    said = []
    teacher, episodes = choose_and_record(cfg, record_fn, said.append)
    assert sorted(asked) == sorted((c, s, s in seeds[:2]) for c in CANDIDATES for s in seeds)
    assert teacher == "actuated" and "over 5 seed(s)" in said[0]
    assert [(e.teacher, e.seed) for e in episodes] == [("actuated", s) for s in seeds[:2]]
    assert all(e.frames.shape[0] == 1 for e in episodes)
    # at most `episodes`: the demonstration seeds alone, as before (max-pressure wins those)
    few = load_config(None, {"warm_start.teacher": "best", "warm_start.episodes": 2, "warm_start.choose_episodes": 1})
    asked.clear()
    assert choose_and_record(few, record_fn)[0] == "max-pressure" and len(asked) == 4


@pytest.mark.sumo
def test_an_episode_recorded_without_frames_has_the_same_decisions_rewards_and_row():
    """record(frames=False), for the seeds that only choose the teacher: the same episode as with
    its frames (same decisions, rewards, metrics), without them."""
    cfg = load_config("configs/grid2x2_baselines.toml", {"env.observation": "traffic",
                                                         "scenario.episode_seconds": 300})
    full, bare = (ws.record(cfg, "max-pressure", 7, frames=f) for f in (True, False))
    assert full.frames.shape[0] == full.actions.shape[0] > 10 and bare.frames.shape[0] == 0
    assert np.array_equal(full.actions, bare.actions) and np.array_equal(full.rewards, bare.rewards)
    assert full.metrics == bare.metrics
