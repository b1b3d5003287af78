import sys

import numpy as np
import pytest

from dist_tlc.replay import PrioritizedReplay, SumTree

STACK = 4


# ------------------------------------------------------------------ sum tree

def test_sumtree_total_and_update():
    tree = SumTree(5)  # not a power of two
    tree.update(np.arange(5), np.array([1.0, 2.0, 3.0, 4.0, 5.0]))
    assert tree.total == pytest.approx(15.0)
    tree.update(np.array([1, 4]), np.array([0.0, 10.0]))
    assert tree.total == pytest.approx(1 + 3 + 4 + 10)
    # prefix sums 1 | 1 | 4 | 8 | 18 -> v in [1, 4) lands on leaf 2 (leaf 1 has 0 priority)
    assert list(tree.find_prefix(np.array([0.0, 0.99, 1.0, 3.99, 4.0, 7.99, 8.0, 17.99]))) == [0, 0, 2, 2, 3, 3, 4, 4]
    with pytest.raises(ValueError, match="indices"):
        tree.update(np.array([5]), np.array([1.0]))
    with pytest.raises(ValueError, match="priorities"):
        tree.update(np.array([0]), np.array([-1.0]))


def test_sumtree_sampling_proportions():
    p = np.array([1.0, 2.0, 0.0, 3.0, 4.0, 10.0])
    tree = SumTree(6)
    tree.update(np.arange(6), p)
    rng = np.random.default_rng(0)
    draws = np.concatenate([tree.sample(100, rng) for _ in range(200)])  # 20000 draws
    counts = np.bincount(draws, minlength=6)
    assert counts[2] == 0  # zero priority never drawn
    expected = 20000 * p / p.sum()
    nz = p > 0
    chi2 = float((((counts - expected) ** 2)[nz] / expected[nz]).sum())
    assert chi2 < 20.5  # chi-square 4 dof, p = 0.0004


def per_item_update(tree: np.ndarray, size: int, indices, priorities) -> None:
    """The reference: one leaf at a time, walking up to the root."""
    for i, p in zip(indices, priorities):
        node = int(i) + size
        tree[node] = p
        while node > 1:
            node //= 2
            tree[node] = tree[2 * node] + tree[2 * node + 1]


@pytest.mark.parametrize("capacity", [1, 5, 64, 1000, 4099])
def test_sumtree_vectorised_updates_equal_the_per_item_one(capacity):
    """update (index arrays, repeats allowed) and update_range (a run that may wrap) give the tree,
    every node bit for bit, that updating leaf by leaf does, on random priorities."""
    rng = np.random.default_rng(capacity)
    tree = SumTree(capacity)
    ref = np.zeros_like(tree._tree)
    for _ in range(60):
        n = int(rng.integers(1, 2 * capacity + 2))
        pri = rng.random(n) * 10.0 ** rng.integers(-6, 6)
        pri[rng.random(n) < 0.1] = 0.0
        if rng.random() < 0.5:
            idx = rng.integers(0, capacity, n)  # random leaves, some repeated: the last value wins
            keep = np.unique(idx[::-1], return_index=True)[1]  # the reference sees each leaf's last value once
            per_item_update(ref, tree._size, idx[::-1][keep], pri[::-1][keep])
            tree.update(idx, pri)
        else:
            n = min(n, capacity)
            start = int(rng.integers(0, 3 * capacity))
            per_item_update(ref, tree._size, (start + np.arange(n)) % capacity, pri[:n])
            tree.update_range(start, pri[:n])
        assert np.array_equal(tree._tree, ref)
    with pytest.raises(ValueError, match="capacity"):
        tree.update_range(0, np.ones(capacity + 1))
    with pytest.raises(ValueError, match="priorities"):
        tree.update_range(0, np.array([np.nan]))


def test_frame_ring_writes_wrap_like_index_writes():
    """add() writes a batch's frames as at most two slices of the ring; every frame still in the
    ring is the one with that global index, across many wraps and a batch longer than the ring."""
    rng = np.random.default_rng(3)
    rb = PrioritizedReplay(10, (2,), np.float32, stack=1, frames_per_transition=1.3, ref_window=64)  # 13 frames
    serial, written = 0, []
    for f in [1, 3, 5, 13, 2, 7, 20, 4, 13, 1, 6, 9]:
        frames = rng.random((f, 2), dtype=np.float32)
        refs = serial + np.arange(f - 1, dtype=np.int64)[:, None]
        rb.add(0, serial + np.arange(f), frames, refs, refs + 1, np.zeros(f - 1, np.int64), np.zeros(f - 1),
               np.ones(f - 1), np.zeros(f - 1, bool), np.ones(f - 1))
        written += list(frames)
        serial += f
        for g in range(max(0, rb.frames_added - rb.frame_capacity), rb.frames_added):
            assert np.array_equal(rb._frames[g % rb.frame_capacity], written[g])


# ------------------------------------------------------------------ fake actors

def make_actor_batches(actor_id, rng, episode_lengths, batch_frames, frame_fn, n=3, first_serial=0):
    """Simulate one actor: every step yields one new frame; obs stack at step t holds the last 4
    frame serials of the episode (first frame repeated at the start); n-step transitions.
    Returns a list of add() kwargs and the ground truth {serial: frame}."""
    frames, transitions = {}, []  # transitions: (obs serials, next serials, action, done, disc)
    serial = first_serial
    for ep_len in episode_lengths:
        ep = [serial + i for i in range(ep_len + 1)]  # reset frame + one per step
        for s in ep:
            frames[s] = frame_fn(actor_id, s)
        serial += ep_len + 1

        def stack_at(i):
            return [ep[max(0, i - k)] for k in range(STACK - 1, -1, -1)]

        for t in range(ep_len):
            j = min(t + n, ep_len)
            transitions.append((stack_at(t), stack_at(j), int(rng.integers(3)), j == ep_len, 0.99 ** (j - t)))
    serials = sorted(frames)
    batches, start = [], 0
    while start < len(serials):
        chunk = serials[start : start + batch_frames]
        hi = chunk[-1]
        # a transition goes in the batch that carries its newest referenced frame
        mine = [tr for tr in transitions if chunk[0] <= max(tr[1]) <= hi]
        batches.append(dict(
            actor_id=actor_id,
            frame_serials=np.array(chunk, dtype=np.int64),
            frames=np.stack([frames[s] for s in chunk]),
            obs_refs=np.array([tr[0] for tr in mine], dtype=np.int64).reshape(-1, STACK),
            next_obs_refs=np.array([tr[1] for tr in mine], dtype=np.int64).reshape(-1, STACK),
            actions=np.array([tr[2] for tr in mine], dtype=np.int64),
            returns=np.zeros(len(mine), dtype=np.float32),  # filled with unique ids by caller
            discounts=np.array([tr[4] for tr in mine], dtype=np.float32),
            dones=np.array([tr[3] for tr in mine], dtype=bool),
            priorities=np.ones(len(mine), dtype=np.float32),
        ))
        start += batch_frames
    return batches, frames


def interleave(*lists):
    out = []
    for i in range(max(len(x) for x in lists)):
        out += [x[i] for x in lists if i < len(x)]
    return out


def label(batches):
    """Give every transition a unique id in `returns`; return id -> (actor, obs, next, batch row)."""
    truth, next_id = {}, 0
    for b in batches:
        k = len(b["actions"])
        b["returns"] = np.arange(next_id, next_id + k, dtype=np.float32)
        for r in range(k):
            truth[next_id + r] = (b["actor_id"], b["obs_refs"][r], b["next_obs_refs"][r],
                                  b["actions"][r], b["dones"][r], b["discounts"][r])
        next_id += k
    return truth


def check_batch(sample, truth, frames_by_actor):
    for i, tid in enumerate(sample["returns"].astype(int)):
        actor, obs, nxt, act, done, disc = truth[tid]
        gt = frames_by_actor[actor]
        assert np.array_equal(sample["obs"][i], np.stack([gt[s] for s in obs]))
        assert np.array_equal(sample["next_obs"][i], np.stack([gt[s] for s in nxt]))
        assert sample["actions"][i] == act and sample["dones"][i] == done
        assert sample["discounts"][i] == disc


# ------------------------------------------------------------------ replay

def test_dedup_round_trip_two_actors():
    rng = np.random.default_rng(1)
    shape = (16, 16)

    def rand_frame(a, s):
        return rng.integers(0, 256, shape, dtype=np.uint8)

    b1, f1 = make_actor_batches(1, rng, [13, 20, 7], 6, rand_frame)
    b2, f2 = make_actor_batches(2, rng, [25, 9], 5, rand_frame, first_serial=1000)
    batches = interleave(b1, b2)
    truth = label(batches)
    replay = PrioritizedReplay(1000, shape, stack=STACK, seed=0)
    added = sum(replay.add(**b) for b in batches)
    assert added == len(truth) == 40 + 34 and len(replay) == added and replay.skipped == 0
    assert replay._frame_count == len(f1) + len(f2)  # each frame stored exactly once
    seen = set()
    for _ in range(5):
        s = replay.sample(len(replay))
        assert s["obs"].shape == (len(replay), STACK, *shape) and s["obs"].dtype == np.uint8
        check_batch(s, truth, {1: f1, 2: f2})
        seen |= set(s["returns"].astype(int))
    assert seen == set(truth)


def test_bad_references_are_skipped_not_fatal():
    replay = PrioritizedReplay(100, (2,), frame_dtype=np.int64, stack=2, seed=0)
    frames = np.arange(10, dtype=np.int64).reshape(5, 2)
    refs = np.array([[0, 1], [3, 4], [4, 99], [-1, 0], [2, 2]])
    nxt = np.array([[1, 2], [4, 4], [4, 4], [0, 1], [2, 3]])
    n = replay.add(7, np.arange(5), frames, refs, nxt, np.zeros(5), np.zeros(5), np.ones(5),
                   np.zeros(5, bool), np.ones(5))
    assert n == 3 and replay.skipped == 2 and len(replay) == 3
    # a later batch may reference earlier serials of the same actor, but not of another actor
    n = replay.add(7, np.array([5]), frames[:1], np.array([[3, 4]]), np.array([[4, 5]]),
                   [0], [0.0], [1.0], [False], [1.0])
    assert n == 1
    n = replay.add(8, np.array([0]), frames[:1], np.array([[0, 1]]), np.array([[1, 1]]),
                   [0], [0.0], [1.0], [False], [1.0])
    assert n == 0 and replay.skipped == 3
    with pytest.raises(ValueError, match="obs_refs"):
        replay.add(7, np.array([6]), frames[:1], np.zeros((1, 3)), np.zeros((1, 2)), [0], [0.0], [1.0], [False], [1.0])
    with pytest.raises(ValueError, match="frame_serials"):
        replay.add(7, np.array([9, 8]), frames[:2], np.zeros((0, 2)), np.zeros((0, 2)), [], [], [], [], [])


def test_refs_to_already_overwritten_frames_are_skipped():
    replay = PrioritizedReplay(4, (1,), frame_dtype=np.int64, stack=1, seed=0)  # ring of 5 frames
    assert replay.frame_capacity == 5
    # 8 frames in one batch: serials 0..2 are overwritten by 5..7 before the refs are resolved
    n = replay.add(0, np.arange(8), np.arange(8).reshape(8, 1), np.array([[1], [3], [6]]),
                   np.array([[2], [4], [7]]), [0, 0, 0], [0.0, 1.0, 2.0], [1.0] * 3, [False] * 3, [1.0] * 3)
    assert n == 2 and replay.skipped == 1
    s = replay.sample(20)
    assert np.array_equal(s["obs"][:, 0, 0], s["returns"].astype(int) * 3)


def test_refs_older_than_window_are_skipped_and_restart():
    replay = PrioritizedReplay(100, (1,), frame_dtype=np.int64, stack=1, seed=0, ref_window=8)
    replay.add(0, np.arange(20), np.arange(20).reshape(20, 1), np.zeros((0, 1)), np.zeros((0, 1)),
               [], [], [], [], [])
    # newest serial 19, window 8: 12 is the oldest referencable serial
    n = replay.add(0, np.zeros(0), np.zeros((0, 1), np.int64), np.array([[11], [12]]), np.array([[12], [13]]),
                   [0, 0], [0.0, 1.0], [1.0, 1.0], [False, False], [1.0, 1.0])
    assert n == 1 and replay.skipped == 1
    # serials restart from 0: the actor restarted, its old serials are forgotten
    n = replay.add(0, np.array([0, 1]), np.array([[100], [101]]), np.array([[0], [15]]), np.array([[1], [16]]),
                   [0, 0], [2.0, 3.0], [1.0, 1.0], [False, False], [1.0, 1.0])
    assert n == 1 and replay.skipped == 2
    s = replay.sample(50)
    assert set(s["returns"]) == {1.0, 2.0}
    assert np.all(s["obs"][s["returns"] == 2.0] == 100)


def test_eviction_never_returns_overwritten_frame():
    """frames_per_transition=1 and only every other transition sent: frames wrap faster than
    transitions, so old transitions must be dropped when their oldest frame is overwritten."""
    rng = np.random.default_rng(2)
    ident = lambda a, s: np.array([a, s], dtype=np.int64)  # frame content names its source
    b1, f1 = make_actor_batches(1, rng, [30, 41, 17, 50], 4, ident)
    b2, f2 = make_actor_batches(2, rng, [45, 33, 60], 7, ident, first_serial=5000)
    batches = interleave(b1, b2)
    for b in batches:  # drop every other transition (but keep its frames)
        keep = np.arange(len(b["actions"])) % 2 == 0
        for key in ("obs_refs", "next_obs_refs", "actions", "returns", "discounts", "dones", "priorities"):
            b[key] = b[key][keep]
    truth = label(batches)
    cap = 40
    replay = PrioritizedReplay(cap, (2,), frame_dtype=np.int64, stack=STACK, seed=3, frames_per_transition=1.0)
    g_of, stored, n_frames, dropped_by_frames = {}, [], 0, 0
    for b in batches:
        for s in b["frame_serials"]:
            g_of[(b["actor_id"], int(s))] = n_frames
            n_frames += 1
        replay.add(**b)
        stored += [int(x) for x in b["returns"]]
        # brute-force expectation: among the last `cap` stored, those whose frames are all in the ring
        live = [t for t in stored[-cap:]
                if min(g_of[(truth[t][0], int(s))] for s in np.concatenate(truth[t][1:3])) >= n_frames - cap]
        dropped_by_frames += len(stored[-cap:]) - len(live)
        assert len(replay) == len(live)
        if len(replay):
            s = replay.sample(64)
            assert set(s["returns"].astype(int)) <= set(live)
            check_batch(s, truth, {1: f1, 2: f2})
    assert replay.skipped == 0 and len(stored) > 3 * cap
    assert dropped_by_frames > 0  # the frame-overwrite rule was exercised, not only FIFO


def test_fifo_eviction_at_capacity():
    rng = np.random.default_rng(4)
    ident = lambda a, s: np.array([a, s], dtype=np.int64)
    b1, f1 = make_actor_batches(1, rng, [40, 40, 40], 8, ident)
    truth = label(b1)
    # slack for the 3 older frames of each stack and the episode-final frames (55 frames for 50)
    replay = PrioritizedReplay(50, (2,), frame_dtype=np.int64, stack=STACK, seed=0, frames_per_transition=1.2)
    for b in b1:
        replay.add(**b)
    assert len(replay) == 50
    s = replay.sample(200)
    assert s["returns"].min() >= 120 - 50  # only the newest 50 of 120 remain
    check_batch(s, truth, {1: f1})


def test_bytes_per_transition_camera():
    frame = 128 * 128
    replay = PrioritizedReplay(2000, (128, 128), stack=4)
    bpt = replay.bytes_per_transition()
    assert bpt <= 1.1 * frame  # vs 8 frames (131072 B) for naive obs+next_obs stacks
    assert PrioritizedReplay.estimate_bytes(2000, (128, 128), 4, np.uint8) == pytest.approx(bpt * 2000)
    assert PrioritizedReplay.estimate_bytes(10**6, (128, 128), 4, np.uint8) < 1.1 * frame * 10**6


def _filled(seed=0):
    rng = np.random.default_rng(5)
    rand_frame = lambda a, s: rng.integers(0, 256, (8, 8), dtype=np.uint8)
    b1, f1 = make_actor_batches(1, rng, [20, 15], 5, rand_frame)
    b2, f2 = make_actor_batches(2, rng, [30], 6, rand_frame, first_serial=77)
    batches = interleave(b1, b2)
    for b in batches:
        b["priorities"] = rng.random(len(b["actions"])).astype(np.float32) * 3
    label(batches)
    return batches


def test_state_dict_round_trip_identical_samples():
    batches = _filled()
    half = len(batches) - 3
    a = PrioritizedReplay(60, (8, 8), stack=STACK, seed=11)
    for b in batches[:half]:
        a.add(**b)
    a.sample(16)  # advance the RNG; the state dict must carry it
    a.update_priorities(a.sample(8)["indices"], np.linspace(0, 5, 8))
    state = a.state_dict()
    b = PrioritizedReplay(60, (8, 8), stack=STACK, seed=11)
    b.load_state_dict(state)
    assert len(a) == len(b) and a.skipped == b.skipped
    for _ in range(3):
        sa, sb = a.sample(16), b.sample(16)
        assert all(np.array_equal(sa[k], sb[k]) for k in sa)
    # actor tables were restored: later batches referencing earlier frames resolve identically
    for bt in batches[half:]:
        assert a.add(**bt) == b.add(**bt) > 0
    sa, sb = a.sample(32), b.sample(32)
    assert all(np.array_equal(sa[k], sb[k]) for k in sa)
    with pytest.raises(ValueError, match="layout"):
        PrioritizedReplay(61, (8, 8), stack=STACK).load_state_dict(state)


def test_update_priorities_changes_sampling_and_weights():
    replay = PrioritizedReplay(10, (1,), frame_dtype=np.float32, stack=1, alpha=1.0, beta=1.0, eps=0.0, seed=0)
    frames = np.arange(4, dtype=np.float32).reshape(4, 1)
    n = replay.add(0, np.arange(4), frames, np.arange(3).reshape(3, 1), np.arange(1, 4).reshape(3, 1),
                   [0, 1, 2], [0.0, 1.0, 2.0], [0.9] * 3, [False] * 3, [1.0, 1.0, 1.0])
    assert n == 3
    s = replay.sample(3000)
    assert np.all(s["weights"] == 1.0)  # equal priorities -> uniform, weights 1
    assert abs(np.mean(s["returns"] == 2.0) - 1 / 3) < 0.01
    tid = s["indices"][s["returns"] == 2.0][:1]
    replay.update_priorities(tid, np.array([-8.0]))  # |td| = 8 -> p = 8 of total 10
    s = replay.sample(3000)
    assert abs(np.mean(s["returns"] == 2.0) - 0.8) < 0.01
    # w = (N P)^-1 / max: P = [.1, .1, .8] -> (0.3)^-1 and (2.4)^-1, normalized by 1/0.3
    w = dict(zip(s["returns"], s["weights"]))
    assert w[0.0] == pytest.approx(1.0) and w[2.0] == pytest.approx(0.3 / 2.4)
    assert s["obs"].shape == (3000, 1, 1) and np.array_equal(s["next_obs"][:, 0, 0], s["obs"][:, 0, 0] + 1)


def test_late_priority_update_for_overwritten_slot_is_ignored():
    replay = PrioritizedReplay(2, (1,), frame_dtype=np.float32, stack=1, alpha=1.0, eps=0.0, seed=0,
                               frames_per_transition=2.0)  # 2 frames per add
    add = lambda serials, ret: replay.add(0, np.array(serials), np.zeros((len(serials), 1), np.float32),
                                          np.array([[serials[0]]]), np.array([[serials[-1]]]),
                                          [0], [ret], [1.0], [False], [1.0])
    add([0, 1], 0.0)
    old = replay.sample(1)["indices"]
    add([2, 3], 1.0)
    add([4, 5], 2.0)  # overwrites the slot of transition `old`
    replay.update_priorities(old, np.array([100.0]))
    assert replay._tree.total == pytest.approx(2.0)


def test_every_transition_of_a_16_signal_actor_is_kept():
    """The real Ape-X actor core on the 16-signal grid (canned observations, no SUMO) numbers the
    frames of all its signals with one counter; the learner's replay must still resolve every
    transition's frames. With the old fixed 256-serial tables, 208 of these 1280 were skipped."""
    import torch

    from dist_tlc.algos.apex import ApexLearnerCore
    from dist_tlc.algos.core import SignalSpecs
    from dist_tlc.config import load_config
    from dist_tlc.policy import build_policy, network_spec
    from dist_tlc.tools.bench.scale import build_canned
    from dist_tlc.transport import Message

    cfg = load_config("apex_grid4x4", {"scenario.episode_seconds": 400, "env.observation": "vector",
                                       "apex.capacity": 20000})
    canned, _ = build_canned(cfg, 0)
    observation, mask = network_spec(cfg)
    specs = SignalSpecs(observation, mask)
    core = ApexLearnerCore(cfg, build_policy(cfg, observation.shape, specs.n_actions, specs.n_agents), specs,
                           torch.device("cpu"))
    sent = 0
    for arrays, meta in canned.messages:
        sent += len(arrays["actions"])
        assert core.on_message(Message("transitions", "r", 0, 0, arrays=arrays, meta=meta)) is None
    assert specs.n_agents == 16 and sent == 16 * 80
    assert core.replay.skipped == 0 and core.inserted == sent


def _resident_bytes() -> int:
    import mmap
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * mmap.PAGESIZE


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="madvise(MADV_POPULATE_WRITE) is Linux's")
def test_prefault_makes_the_frame_ring_resident_and_changes_nothing_else():
    """apex.prefault: a thread faults the ring's pages in (their memory becomes resident at once,
    not as frames arrive), and the replay stores and samples exactly what one without it does,
    frames written while the thread runs included."""
    from dist_tlc.replay import populate
    # ~315 MB of frames: over the 256 MiB mmap threshold a run's processes set (wiring._keep_freed_memory),
    # so the ring is always fresh pages of its own, not heap memory an earlier test left resident
    ring = 4800 * 256 * 256
    before = _resident_bytes()
    big = PrioritizedReplay(4800, (256, 256), stack=STACK, seed=3, frames_per_transition=1.0, prefault=True)
    assert big.prefaulted.wait(30) and big.prefault_ok is True
    assert _resident_bytes() - before > 0.9 * ring, "the ring's pages are resident after the prefault"
    assert not big._frames.any()  # contents kept (zeros)
    assert populate(np.zeros(0, np.uint8)) is False
    batches = _filled()
    a = PrioritizedReplay(60, (8, 8), stack=STACK, seed=11, prefault=True)  # adds race the thread
    b = PrioritizedReplay(60, (8, 8), stack=STACK, seed=11)
    for bt in batches:
        assert a.add(**bt) == b.add(**bt)
    assert a.prefaulted.wait(30)
    assert np.array_equal(a._frames, b._frames)
    sa, sb = a.sample(32), b.sample(32)
    assert all(np.array_equal(sa[k], sb[k]) for k in sa)
