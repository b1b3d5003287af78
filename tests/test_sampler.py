"""The Ape-X replay sampler thread (apex.prefetch), the replay's lock, and the pinned-memory paths
(run on CPU with pinning stubbed out: no GPU here)."""
from __future__ import annotations

import io
import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from dist_tlc.algos.apex import ApexLearnerCore, ReplaySampler
from dist_tlc.algos.core import SignalSpecs
from dist_tlc.config import ConfigError, load_config, merge_for_resume
from dist_tlc.observations import make_observation
from dist_tlc.policy import build_policy
from dist_tlc.replay import PrioritizedReplay
from dist_tlc.transport import Message

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"
APEX = {"train.algo": "apex", "env.observation": "vector", "apex.min_replay": 32, "apex.capacity": 512,
        "apex.batch_size": 8, "apex.lr": 1e-3, "apex.target_sync_every": 50, "train.eval_every_episodes": 0}
SAMPLER = "dtlc-replay-sampler"


def sampler_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == SAMPLER]


def within(seconds: float, fn, *args):
    """fn(*args) in a helper thread; fails (instead of hanging the suite) if it takes longer."""
    out: dict = {}

    def run():
        try:
            out["value"] = fn(*args)
        except BaseException as e:  # noqa: BLE001
            out["error"] = e
    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"{getattr(fn, '__name__', fn)} did not return within {seconds} s"
    if "error" in out:
        raise out["error"]
    return out.get("value")


def make_core(prefetch: str = "false", seed: int = 0, device: str = "cpu", **overrides) -> ApexLearnerCore:
    torch.manual_seed(seed)
    cfg = load_config(SMOKE, {**APEX, "apex.prefetch": prefetch, "train.seed": seed, **overrides})
    observation = make_observation(cfg.env, 4, 2)  # 4 lanes + 2 phases: a (6,) vector, stack 1
    specs = SignalSpecs(observation, np.ones((1, 2), bool))
    return ApexLearnerCore(cfg, build_policy(cfg, observation.shape, 2, 1), specs, torch.device(device))


def bandit_message(n: int, seed: int, first_serial: int = 0, actor_id: int = 0) -> Message:
    """n one-step transitions of a contextual bandit: action 0 is worth obs[0], action 1 -obs[0]
    (episode ends, so the TD target is the return). Frame serial s holds frame s; transition i
    goes from frame i to frame i + 1."""
    rng = np.random.default_rng(seed)
    frames = rng.standard_normal((n + 1, 6)).astype(np.float32)
    serials = first_serial + np.arange(n + 1, dtype=np.int64)
    actions = rng.integers(0, 2, n)
    returns = np.where(actions == 0, frames[:-1, 0], -frames[:-1, 0]).astype(np.float32)
    arrays = {"frame_serials": serials, "frames": frames, "obs_refs": serials[:-1, None],
              "next_obs_refs": serials[1:, None], "actions": actions, "returns": returns,
              "discounts": np.ones(n, np.float32), "dones": np.ones(n, bool), "priorities": np.ones(n, np.float32)}
    return Message("transitions", "r", actor_id, 0, arrays=arrays)


def filled(prefetch: str, n: int = 200, seed: int = 0, **overrides) -> ApexLearnerCore:
    core = make_core(prefetch, seed, **overrides)
    assert core.on_message(bandit_message(n, seed)) is None
    return core


def train(core: ApexLearnerCore, updates: int) -> list[float]:
    losses = []
    for _ in range(updates):
        assert core.update()
        losses.append(core.stats["td_loss"][-1])
    return losses


# ------------------------------------------------------------------ config

def test_prefetch_key_auto_is_off_on_cpu_and_is_a_learner_setting():
    assert make_core("auto").prefetch is False  # the CPU default: one thread, as before
    assert make_core("false").prefetch is False
    assert make_core("true").prefetch is True
    with pytest.raises(ConfigError, match="apex.prefetch"):
        load_config(SMOKE, {**APEX, "apex.prefetch": "yes"})
    on, off = (load_config(SMOKE, {**APEX, "apex.prefetch": v}) for v in ("true", "auto"))
    assert on.fingerprint() == off.fingerprint(), "actors need not agree on a learner setting"
    assert merge_for_resume(off, on).apex.prefetch == "true", "--resume may change it"
    assert load_config(SMOKE, {**APEX, "apex.lr": 0.5}).fingerprint() != off.fingerprint()


@pytest.mark.sumo
def test_debug_run_with_prefetch_trains_and_leaves_no_thread(tmp_path):
    from dist_tlc.rundir import RunDir
    from dist_tlc.wiring import run_debug
    cfg = load_config(SMOKE, {**APEX, "apex.prefetch": "true", "train.max_steps": 120, "train.runs_dir": str(tmp_path),
                              "train.log_every_seconds": 600.0})
    learner = within(120, lambda: run_debug(cfg, RunDir(tmp_path / "run"), echo=False))
    assert learner.core.prefetch and learner.core.updates > 0
    assert learner.core._sampler is None and not sampler_threads(), "the final checkpoint stopped the sampler"


def test_default_cpu_learner_starts_no_thread():
    before = len(sampler_threads())
    core = filled("auto")
    train(core, 20)
    assert core._sampler is None and len(sampler_threads()) == before


# ------------------------------------------------------------------ the sampler thread

def test_prefetched_batches_come_from_replay_and_priorities_land_on_their_indices():
    core = filled("true")
    replay = core.replay
    drawn, written = [], []
    sample, update_priorities = replay.sample, replay.update_priorities

    def recording_sample(*args, **kwargs):
        b = sample(*args, **kwargs)
        drawn.append((threading.current_thread().name, {k: np.array(v) for k, v in b.items()}))
        return b

    def recording_update(indices, td):
        written.append((threading.current_thread().name, np.array(indices), np.array(td)))
        update_priorities(indices, td)
    replay.sample, replay.update_priorities = recording_sample, recording_update
    within(30, train, core, 40)
    core.close()
    assert {name for name, _ in drawn} == {SAMPLER}, "sampled in the sampler thread"
    learner_thread = {name for name, _, _ in written}
    assert len(learner_thread) == 1 and SAMPLER not in learner_thread, "priorities from the learner's thread"
    assert 40 <= len(drawn) <= 42  # the queue's one batch and the one waiting to be put, dropped by close()
    msg = bandit_message(200, 0).arrays
    for k, ((_, b), (_, indices, _td)) in enumerate(zip(drawn, written)):
        assert np.array_equal(indices, b["indices"]), f"update {k} wrote priorities of another batch"
        tid = b["indices"]  # one message of 200 transitions: transition id i is transition i
        np.testing.assert_array_equal(b["obs"][:, 0], msg["frames"][tid])
        np.testing.assert_array_equal(b["next_obs"][:, 0], msg["frames"][tid + 1])
        np.testing.assert_array_equal(b["actions"], msg["actions"][tid])
        np.testing.assert_array_equal(b["returns"], msg["returns"][tid])
    last: dict[int, float] = {}
    for _, indices, td in written:
        last.update(zip(indices.tolist(), td.tolist()))
    ids = np.array(sorted(last))
    expected = (np.abs([last[i] for i in ids]) + replay.eps) ** replay.alpha
    np.testing.assert_allclose(replay._tree.priorities(ids % replay.capacity), expected, rtol=1e-12)


def test_prefetch_learns_the_bandit_like_inline():
    inline = train(filled("false"), 250)
    core = filled("true")
    ahead = within(60, train, core, 250)
    core.close()
    first, inline_end, ahead_end = np.mean(inline[:20]), np.mean(inline[-50:]), np.mean(ahead[-50:])
    assert inline_end < 0.3 * first and ahead_end < 0.3 * np.mean(ahead[:20])
    assert ahead_end < 1.5 * inline_end + 1e-3, (inline_end, ahead_end)
    assert inline[0] == ahead[0], "the first batch is drawn from the same stream and priorities"


def test_sampler_thread_is_gone_after_close_and_restarts_after_a_checkpoint():
    core = filled("true")
    within(30, train, core, 5)
    assert core._sampler is not None and core._sampler.alive
    thread = core._sampler._thread
    core.state_dict()  # a checkpoint stops it ...
    assert not thread.is_alive() and core._sampler is None
    within(30, train, core, 3)  # ... and the next update starts a new one
    thread = core._sampler._thread
    within(10, core.close)
    assert not thread.is_alive() and core._sampler is None
    core.close()  # twice is fine


def test_an_exception_in_sampling_is_raised_by_update():
    core = filled("true")
    sample, calls = core.replay.sample, [0]

    def failing(*args, **kwargs):
        calls[0] += 1
        if calls[0] == 4:
            raise FloatingPointError("replay broke in the sampler thread")
        return sample(*args, **kwargs)
    core.replay.sample = failing

    def until_error():
        for _ in range(10):
            core.update()
    with pytest.raises(FloatingPointError, match="replay broke"):
        within(30, until_error)
    assert core.updates == 3, "the three good batches were used, then the error"
    thread = core._sampler._thread
    assert not thread.is_alive()
    within(10, core.close)


def test_sampler_get_raises_when_the_thread_ended_without_error():
    s = ReplaySampler(lambda u: u, dict, 0)
    assert s.get() == 0 and s.get() == 1
    s.stop()
    with pytest.raises(RuntimeError, match="stopped"):
        within(10, s.get)


# ------------------------------------------------------------------ checkpoints

def test_checkpoint_rewinds_the_replay_stream_to_the_batches_used():
    core = filled("true")
    within(30, train, core, 10)
    assert len(core._sampler._queue.queue) + (core._sampler._held is not None) >= 1  # drawn ahead
    states = core.rng_states()  # stops the thread, rewinds
    expected = np.random.default_rng(0)  # replay_for seeds the stream with train.seed
    for _ in range(10):
        expected.random(core.cfg.batch_size)  # one stratified draw per batch
    assert json.loads(states["replay"]) == expected.bit_generator.state


def test_state_dict_round_trip_with_prefetch_continues_identically():
    core = filled("true", **{"apex.save_replay": True})
    within(30, train, core, 15)
    buf = io.BytesIO()
    torch.save(core.state_dict(), buf)  # a checkpoint file: no tensors shared with the live core
    buf.seek(0)
    state, rng = torch.load(buf, weights_only=True), core.rng_states()
    again = make_core("true", seed=1, **{"apex.save_replay": True})  # other weights, empty replay
    again.load_state_dict(state)
    again.set_rng_states(rng)
    assert again.updates == core.updates == 15 and len(again.replay) == len(core.replay)
    # the first update after the checkpoint draws from the same stream and priorities in both
    within(30, train, core, 1)
    within(30, train, again, 1)
    for x, y in zip(core.model.parameters(), again.model.parameters()):
        assert torch.equal(x, y)
    np.testing.assert_array_equal(core.replay._tree.priorities(), again.replay._tree.priorities())
    threads = [core._sampler._thread, again._sampler._thread]
    core.close()
    again.close()
    assert not any(t.is_alive() for t in threads)


# ------------------------------------------------------------------ the replay across threads

def counting_replay(capacity: int = 64, stack: int = 4) -> PrioritizedReplay:
    return PrioritizedReplay(capacity, (3,), np.float32, stack=stack, seed=0, frames_per_transition=1.0)


def counting_batch(first: int, n: int, stack: int = 4) -> dict:
    """n frames whose values are their serials; transition s has the obs stack s-stack+1 .. s, the
    next stack one frame later and return s: a row rebuilt from a foreign frame cannot match."""
    serials = np.arange(first, first + n, dtype=np.int64)
    newest = serials[stack - 1:-1]  # transitions whose two stacks are inside this batch
    obs = np.stack([newest - stack + 1 + j for j in range(stack)], axis=1)
    t = len(newest)
    return {"frame_serials": serials, "frames": np.repeat(serials[:, None], 3, axis=1).astype(np.float32),
            "obs_refs": obs, "next_obs_refs": obs + 1, "actions": np.zeros(t, np.int64),
            "returns": newest.astype(np.float32), "discounts": np.ones(t, np.float32),
            "dones": np.zeros(t, bool), "priorities": np.ones(t, np.float32)}


def consistent(b: dict) -> bool:
    newest = b["returns"][:, None]
    return bool(np.all(b["obs"][:, -1] == newest) and np.all(b["next_obs"][:, -1] == newest + 1)
                and np.all(np.diff(b["obs"][..., 0], axis=1) == 1))


def test_a_frame_overwritten_while_it_is_copied_makes_sample_draw_again():
    replay = counting_replay()
    serial = 0
    for _ in range(4):
        replay.add(0, **counting_batch(serial, 24))
        serial += 24
    gather, calls = replay._gather, [0]

    def add_during_copy(g, out):  # the first copy runs without the lock: an add lands in the middle of it
        calls[0] += 1
        if calls[0] == 1:
            replay.add(0, **counting_batch(serial, 40))
        return gather(g, out)
    replay._gather = add_during_copy
    b = replay.sample(32)
    assert calls[0] == 2, "the overwrite was noticed and the batch drawn again"
    assert consistent(b)


def test_sample_into_a_given_buffer_matches_and_checks_its_layout():
    a, b = counting_replay(), counting_replay()
    for r in (a, b):
        r.add(0, **counting_batch(0, 60))
    out = np.empty((16, 8, 3), np.float32)
    x, y = a.sample(16), b.sample(16, frames_out=out)
    assert np.shares_memory(y["obs"], out) and np.shares_memory(y["next_obs"], out)
    for k in x:
        np.testing.assert_array_equal(x[k], y[k])
    with pytest.raises(ValueError, match="frames_out"):
        b.sample(16, frames_out=np.empty((16, 8, 3), np.float64))
    with pytest.raises(ValueError, match="frames_out"):
        b.sample(8, frames_out=out)


def test_add_sample_and_priorities_from_three_threads():
    replay = counting_replay(capacity=256)
    replay.add(0, **counting_batch(0, 64))
    stop, errors, bad, samples = threading.Event(), [], [], []

    def adder():
        serial = 64
        try:
            while not stop.is_set():
                replay.add(0, **counting_batch(serial, 16))
                serial += 16
        except BaseException as e:  # noqa: BLE001
            errors.append(e)

    def sampler():
        try:
            while not stop.is_set():
                b = replay.sample(32)
                samples.append(b["indices"])
                if not consistent(b):
                    bad.append(b)
        except BaseException as e:  # noqa: BLE001
            errors.append(e)
    threads = [threading.Thread(target=f, daemon=True) for f in (adder, sampler)]
    for t in threads:
        t.start()
    end, n = time.monotonic() + 1.0, 0
    while time.monotonic() < end:
        if samples:
            replay.update_priorities(samples[-1], np.full(32, 0.5))
            n += 1
    stop.set()
    for t in threads:
        t.join(10)
    assert not errors and not bad and len(samples) > 10 and n > 10


# ------------------------------------------------------------------ pinned paths, pinning stubbed out

@pytest.fixture
def no_pinning(monkeypatch):
    """torch without CUDA cannot pin: let pin_memory=True and .pin_memory() make plain CPU tensors,
    so the CUDA-only assembly code runs here."""
    empty = torch.empty

    def plain_empty(*args, pin_memory=False, **kwargs):
        return empty(*args, **kwargs)
    monkeypatch.setattr(torch, "empty", plain_empty)
    monkeypatch.setattr(torch.Tensor, "pin_memory", lambda self: self.clone())


def test_pinned_batch_assembly_gives_the_inline_update(no_pinning):
    cam = {"env.observation": "camera", "env.frame_size": 36, "apex.batch_size": 4}

    def core(pinned: bool) -> ApexLearnerCore:
        torch.manual_seed(0)
        cfg = load_config(SMOKE, {**APEX, **cam})
        observation = make_observation(cfg.env, 4, 2)
        c = ApexLearnerCore(cfg, build_policy(cfg, observation.shape, 2, 1), SignalSpecs(observation, np.ones((1, 2), bool)),
                            torch.device("cpu"))
        c.pinned = pinned
        rng = np.random.default_rng(0)
        serials = np.arange(41, dtype=np.int64)
        obs = np.stack([np.maximum(serials[:-1] - 3 + j, 0) for j in range(4)], axis=1)
        c.on_message(Message("transitions", "r", 0, 0, arrays={
            "frame_serials": serials, "frames": rng.integers(0, 256, (41, 36, 36), dtype=np.uint8),
            "obs_refs": obs, "next_obs_refs": np.minimum(obs + 1, 40), "actions": rng.integers(0, 2, 40),
            "returns": rng.random(40).astype(np.float32), "discounts": np.full(40, 0.9, np.float32),
            "dones": np.zeros(40, bool), "priorities": np.ones(40, np.float32)}))
        return c
    plain, pinned = core(False), core(True)
    for _ in range(3):
        assert plain.update() and pinned.update()
    for x, y in zip(plain.model.parameters(), pinned.model.parameters()):
        torch.testing.assert_close(x, y, rtol=1e-5, atol=1e-6)
    drawn = pinned._draw(3)
    assert drawn["frames"].shape == (4, 8, 36, 36) and "obs" not in drawn


def test_a3c_pinned_gradient_copy_assigns_the_gradients(no_pinning):
    from dist_tlc.algos.a3c import assign_grads_pinned
    net = torch.nn.Linear(3, 2)
    arrays = {"weight": np.arange(6, dtype=np.float32).reshape(2, 3), "bias": np.array([1.0, -1.0], np.float32)}
    arrays["weight"].flags.writeable = False  # decoded messages can be read-only views
    assign_grads_pinned(net, arrays)
    assert torch.equal(net.weight.grad, torch.from_numpy(arrays["weight"].copy()))
    assert torch.equal(net.bias.grad, torch.tensor([1.0, -1.0]))
    with pytest.raises(ValueError, match="bias"):
        assign_grads_pinned(net, {**arrays, "bias": np.zeros(3, np.float32)})


def test_bench_prefetch_command_measures_both_modes(tmp_path):
    """`dist-tlc bench prefetch`: both modes ran updates, and the gain is their paired ratio."""
    import json

    from dist_tlc.commands.bench import main
    out = tmp_path / "prefetch.json"
    assert main(["prefetch", "--batch-sizes", "8", "--seconds", "0.3", "--rounds", "1", "--capacity", "64",
                 "--json", str(out)]) == 0
    r = json.loads(out.read_text())["by_batch"]["8"]
    assert r["inline_updates_per_s"] > 0 and r["prefetch_updates_per_s"] > 0
    assert r["gain"] == pytest.approx(r["prefetch_updates_per_s"] / r["inline_updates_per_s"] - 1, rel=1e-6)
    assert r["samples_per_s"]["inline"] == pytest.approx(8 * r["inline_updates_per_s"])


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="checks the error on a machine without CUDA")
def test_bench_prefetch_on_cuda_without_a_gpu_is_one_error(capsys):
    from dist_tlc.commands.bench import main
    assert main(["prefetch", "--device", "cuda", "--batch-sizes", "8", "--seconds", "0.1", "--rounds", "1",
                 "--capacity", "64"]) == 2
    assert "torch sees no CUDA device" in capsys.readouterr().err


def test_one_signal_batch_goes_to_replay_whole_as_its_masked_copy_did():
    """A batch of one signal reaches replay.add unmasked (no copy of its frames); the replay ends up
    exactly as with the masked arrays add() used to get, and frame_agents of another length than
    the frames is still refused as "shape"."""
    from dist_tlc.algos.apex import MAX_SIGNALS
    msg = bandit_message(50, 1, actor_id=3)
    msg.arrays["frame_agents"] = np.zeros(51, np.int64)
    msg.arrays["agents"] = np.zeros(50, np.int64)
    fast, masked = make_core(), make_core()
    assert fast.on_message(msg) is None
    a, f, t = msg.arrays, np.ones(51, bool), np.ones(50, bool)
    masked.replay.add(3 * MAX_SIGNALS, a["frame_serials"][f], a["frames"][f], a["obs_refs"][t], a["next_obs_refs"][t],
                      a["actions"][t], a["returns"][t], a["discounts"][t], a["dones"][t], a["priorities"][t],
                      agents=a["agents"][t])
    x, y = fast.replay.state_dict(), masked.replay.state_dict()
    assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
    bad = bandit_message(5, 2, first_serial=100)
    bad.arrays["frame_agents"] = np.zeros(5, np.int64)  # 6 frames
    assert fast.on_message(bad) == "shape"


# ------------------------------------------------------------------ on a real GPU (skipped here)
# These run only where torch sees CUDA (launch/gpu_check.sh on a lent device machine): the same
# updates on cuda (pinned batches, non-blocking copies, prefetch on by "auto") as on the CPU.
cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")


@cuda
def test_cuda_learner_prefetches_by_default_and_matches_the_cpu_update():
    cpu = filled("false")
    gpu = make_core("auto", device="cuda")  # same seed: same initial weights, same replay stream
    assert gpu.prefetch and gpu.pinned
    assert gpu.on_message(bandit_message(200, 0)) is None
    assert cpu.update() and gpu.update()  # the first batch: drawn before any priority changed
    for x, y in zip(cpu.model.parameters(), gpu.model.parameters()):
        torch.testing.assert_close(x, y.cpu(), rtol=1e-4, atol=1e-5)
    losses = train(gpu, 300)
    assert np.mean(losses[-20:]) < 0.3 * losses[0]  # it learns the bandit on the GPU too
    within(10, gpu.close)
    assert not sampler_threads()


@cuda
def test_a3c_gradient_copy_to_cuda():
    from dist_tlc.algos.a3c import assign_grads_pinned
    net = torch.nn.Linear(3, 2).cuda()
    arrays = {"weight": np.arange(6, dtype=np.float32).reshape(2, 3), "bias": np.array([1.0, -1.0], np.float32)}
    assign_grads_pinned(net, arrays)
    torch.cuda.synchronize()
    assert net.weight.grad.is_cuda and torch.equal(net.weight.grad.cpu(), torch.from_numpy(arrays["weight"]))
