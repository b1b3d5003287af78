"""`dist-tlc bench a3c`, `bench apex` and `bench prefetch`: the real distributed trainer on the paper
scenario (whole-system decisions/s with 1 and 2 actor processes), what one A3C actor spends per
gradient message, the Ape-X replay's bytes per transition and the capacity that fits a budget, the
Ape-X learner's real path against a bare PyTorch loop, and its updates/s with the minibatch drawn
inline or by the sampler thread.
"""
from __future__ import annotations

import argparse
import cProfile
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ...config import Config
from . import util
from .util import bench_config, write_json


# ----------------------------------------------------------------- shared: the real distributed trainer
def trainer_config(args: argparse.Namespace, overrides: dict) -> Config:
    """--config (the paper config of the algorithm) with camera observations, no evaluator, metrics every 2 s."""
    return bench_config(args.config, args.seed, {"scenario.kind": "paper", "env.observation": "camera",
                                                 "train.log_every_seconds": 2.0, **overrides})


def run_trainer(args: argparse.Namespace, workers: int, overrides: dict) -> dict:
    """One `wiring.run_distributed` run of --seconds wall seconds; rates over its steady window."""
    from ... import wiring
    from ...rundir import RunDir

    with tempfile.TemporaryDirectory(prefix="dist_tlc_bench_") as tmp:
        cfg = trainer_config(args, {**overrides, "train.workers": workers, "train.max_minutes": args.seconds / 60.0,
                                  "train.runs_dir": tmp})
        rd = RunDir(Path(tmp) / "run")
        rd.write_config(cfg)
        load0, cpu0, t0 = util.load_average(), os.times(), time.perf_counter()
        learner = wiring.run_distributed(cfg, workers, rd, echo=False)
        wall, cpu1 = time.perf_counter() - t0, os.times()
        out = util.steady_window(rd.read_rows("metrics"), args.warmup)
    # CPU seconds: this process is the learner (and its zmq threads); joined children are the actors
    learner_cpu = (cpu1.user - cpu0.user) + (cpu1.system - cpu0.system)
    actors_cpu = (cpu1.children_user - cpu0.children_user) + (cpu1.children_system - cpu0.children_system)
    out.update({"workers": workers, "wall_s": wall, "total_decisions": learner.steps,
                "total_updates": learner.core.updates, "dropped": dict(learner.dropped),
                "learner_cpu_share": learner_cpu / wall, "actors_cpu_share": actors_cpu / wall,
                "learner_cpu_ms_per_decision": 1000 * learner_cpu / max(learner.steps, 1),
                "actors_cpu_ms_per_decision": 1000 * actors_cpu / max(learner.steps, 1),
                "load_average_before": load0, "load_average_after": util.load_average()})
    print(f"  {workers} worker(s): {out['decisions_per_s']:7.1f} decisions/s, {out['updates_per_s']:6.2f} updates/s "
          f"over {out['window_s']:.0f} s (load {load0[0]:.2f} -> {out['load_average_after'][0]:.2f}; "
          f"CPU learner {out['learner_cpu_share']:.2f} + actors {out['actors_cpu_share']:.2f} cores)", flush=True)
    return out


def scaling(args: argparse.Namespace, overrides: dict) -> dict:
    """Runs with 1 and 2 workers taking turns, so a load drift on a shared machine hits both."""
    runs: dict[int, list[dict]] = {1: [], 2: []}
    for _ in range(args.repeats):
        for workers in (1, 2):
            runs[workers].append(run_trainer(args, workers, overrides))
    med = {w: {k: statistics.median(r[k] for r in rs) for k in ("decisions_per_s", "updates_per_s", "staleness_mean")}
           for w, rs in runs.items()}
    ratio = med[2]["decisions_per_s"] / med[1]["decisions_per_s"]
    print(f"  median: 1 worker {med[1]['decisions_per_s']:.1f}, 2 workers {med[2]['decisions_per_s']:.1f} decisions/s; "
          f"ratio {ratio:.2f} (target >= 1.7)", flush=True)
    return {"runs": {str(w): rs for w, rs in runs.items()}, "median": {str(w): m for w, m in med.items()},
            "ratio_2_over_1": ratio}


# ----------------------------------------------------------------- a3c
def profile_rows(prof: cProfile.Profile, top: int, per: int) -> list[dict]:
    """The `top` functions by own time, in ms per `per` (rollout)."""
    import pstats
    st = pstats.Stats(prof)
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:top]  # (file, line, name) -> (cc, nc, tt, ct, callers)
    return [{"function": f"{Path(f).name}:{line}({name})", "calls_per_rollout": nc / per,
             "own_ms": 1000 * tt / per, "cum_ms": 1000 * ct / per} for (f, line, name), (cc, nc, tt, ct, _) in rows]


def a3c_torch_split(model, obs) -> dict:
    """Median ms of the three torch parts of A3CActorCore.collect for one rollout's observations:
    a forward per decision to act, then the batch forward and the backward for the gradient."""
    import torch
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        with torch.no_grad():
            for o in obs:
                model(o.unsqueeze(0))
        t1 = time.perf_counter()
        logits, values = model(obs)
        t2 = time.perf_counter()
        model.zero_grad(set_to_none=True)
        (logits.sum() + values.sum()).backward()
        runs.append((t1 - t0, t2 - t1, time.perf_counter() - t2))
    return {"rollout_len": len(obs), **{k: 1000 * statistics.median(r[i] for r in runs)
                                        for i, k in enumerate(("step_forwards", "batch_forward", "backward"))}}


def a3c_actor_costs(args: argparse.Namespace) -> dict:
    """Per gradient message, in one process over real zmq on loopback: the actor's collect (rollout +
    loss + backward) vs building the Message + send (encode + zmq), the learner's receive + decode and
    apply, the parameter publish, and the actor's poll + decode and load_arrays of those parameters."""
    import torch
    from ... import wiring
    from ...algos.a3c import A3CLearnerCore
    from ...env import make_network_env
    from ...models import grads_to_arrays, load_arrays, state_to_arrays
    from ...policy import build_policy
    from ...transport import ActorEndpoint, LearnerEndpoint, Message, encode

    torch.set_num_threads(1)  # as in an actor process
    cfg = trainer_config(args, {"train.algo": "a3c", "a3c.rollout_steps": 32})
    run_id = "bench-a3c"
    t = util.Timers()
    lep = LearnerEndpoint(run_id, "127.0.0.1", 0, 0)
    aep = ActorEndpoint(run_id, lep.data_address, lep.param_address)
    time.sleep(0.3)  # let SUB connect before the first publish (PUB drops messages to no one)
    env = make_network_env(cfg)
    actor = wiring.make_actor(cfg, 0, aep, run_id, env=env, n_actors=1)
    core = actor.core
    learner_core = A3CLearnerCore(cfg, build_policy(cfg, env.observation_space.shape, env.n_actions),
                                  torch.device("cpu"))
    t.wrap(env, "step", "env_step")  # split collect into simulation + camera vs torch
    t.wrap(env, "reset", "env_reset")
    grad_bytes = param_bytes = 0
    prof = cProfile.Profile() if args.profile else None  # where a rollout's time goes, on request

    def first_arrival(recv) -> tuple[Any, float]:
        # busy-poll until the message has crossed loopback and time only the call that returns it
        # (receive + decode); no sleep, which would let the core go cold and slow the next collect
        deadline = time.perf_counter() + 5.0
        while time.perf_counter() < deadline:
            t0 = time.perf_counter()
            msg = recv(0)
            if msg is not None:
                return msg, time.perf_counter() - t0
        raise RuntimeError("a benchmark message did not arrive within 5 s")

    try:
        n = args.rollouts + 3  # the first 3 warm caches and allocators and are not counted
        for i in range(n):
            if i == 3:
                t.reset()
                io0 = time.process_time() - time.thread_time()
            with util.timed(t, "publish"):  # learner: state_to_arrays + encode + PUB send (copy)
                params = Message("params", run_id, 0, learner_core.updates, meta={"config_hash": actor.config_hash},
                                 arrays=state_to_arrays(learner_core.model))
                lep.publish(params)
            param_bytes = sum(a.nbytes for a in params.arrays.values())
            msg, dt = first_arrival(aep.poll_params)
            t.add("param_recv_decode", dt)
            with util.timed(t, "load_arrays"):
                load_arrays(core.model, msg.arrays)
            actor.param_version = msg.param_version
            c0, f0 = time.thread_time(), util.minor_faults()  # CPU time ignores other processes on the cores
            with util.timed(t, "collect"):
                arrays, meta, steps = core.collect(actor.runner)
            t.add("collect_cpu", time.thread_time() - c0)
            t.add("collect_faults", (util.minor_faults() - f0) / 1000)  # ms_per below gives faults/rollout
            t.add("decisions", steps)
            with util.timed(t, "grads_to_arrays"):  # already inside collect; timed again to show its share
                grads_to_arrays(core.model)
            c0 = time.thread_time()
            with util.timed(t, "message_send"):  # what Actor.step does after collect
                out = actor._message(actor.kind, arrays, {**meta, "steps": steps})
                aep.send(out)
            t.add("message_send_cpu", time.thread_time() - c0)
            with util.timed(t, "encode_only"):  # the encode part of the send, measured alone
                encode(out)
            grad_bytes = sum(a.nbytes for a in arrays.values())
            got, dt = first_arrival(lep.recv)
            t.add("grad_recv_decode", dt)
            with util.timed(t, "learner_apply"):  # assign_grads + Adam step
                reason = learner_core.on_message(got)
            if reason is not None:
                raise RuntimeError(f"learner rejected the benchmark gradient: {reason}")
        io_cpu = time.process_time() - time.thread_time() - io0
        last = core.last_rollout["obs"]  # a full-length rollout even if the last one ended an episode
        torch_ms = a3c_torch_split(core.model, last[torch.arange(cfg.a3c.rollout_steps) % len(last)])
        if prof is not None:  # extra rollouts: the profiler slows what it watches, so not the timed ones
            prof.enable()
            for _ in range(args.rollouts):
                core.collect(actor.runner)
            prof.disable()
    finally:
        env.close()
        aep.close()
        lep.close()
    r = args.rollouts
    if prof is not None:
        out_profile = profile_rows(prof, args.profile, r)
    ms = {k: t.ms_per(k, r) for k in t.total if k != "decisions"}
    ms["env"] = ms.pop("env_step", 0.0) + ms.pop("env_reset", 0.0)
    ms["zmq_io_threads_cpu"] = 1000 * io_cpu / r
    share = ms["message_send"] / ms["collect"]
    share_cpu = ms["message_send_cpu"] / ms["collect_cpu"]
    out = {"rollouts": r, "decisions_per_rollout": t.total["decisions"] / r, "gradient_bytes": grad_bytes,
           "param_bytes": param_bytes, "ms_per_rollout": ms, "send_share_of_collect": share,
           "send_share_of_collect_cpu_time": share_cpu,
           "send_plus_params_share_of_collect": (ms["message_send"] + ms["param_recv_decode"] + ms["load_arrays"])
           / ms["collect"], "torch_ms_per_rollout": torch_ms}
    if prof is not None:
        out["profile_ms_per_rollout"] = out_profile
        print(f"  cProfile of {r} more collects, ms per rollout (own time / with callees; inflated by the "
              "profiler), top by own time:")
        for row in out_profile:
            print(f"    {row['own_ms']:7.2f} {row['cum_ms']:7.2f}  {row['function']}")
    print(f"  per rollout of {out['decisions_per_rollout']:.1f} decisions: collect {ms['collect']:.2f} ms "
          f"(env step + reset {ms['env']:.2f}, the rest model, loss, backward; grads_to_arrays {ms['grads_to_arrays']:.2f}); "
          f"message + send {ms['message_send']:.2f} ms (encode {ms['encode_only']:.3f}) = {100 * share:.2f}% "
          f"of collect (target < 5%); in CPU time {ms['message_send_cpu']:.2f} / {ms['collect_cpu']:.2f} ms = "
          f"{100 * share_cpu:.2f}%")
    ms_faults = ms.pop("collect_faults")
    out["minor_page_faults_per_collect"] = ms_faults
    print(f"  page faults (minor) per collect: {ms_faults:.0f}")
    print(f"  learner: recv + decode {ms['grad_recv_decode']:.2f} ms, apply {ms['learner_apply']:.2f} ms, "
          f"publish {ms['publish']:.2f} ms; actor: params recv + decode {ms['param_recv_decode']:.2f} ms, "
          f"load_arrays {ms['load_arrays']:.2f} ms; zmq I/O threads {ms['zmq_io_threads_cpu']:.2f} ms CPU "
          f"({grad_bytes / 1e6:.1f} MB gradient, {param_bytes / 1e6:.1f} MB params)")
    print(f"  torch inside collect, for {torch_ms['rollout_len']} decisions: one-obs forwards {torch_ms['step_forwards']:.2f} ms, "
          f"batch forward {torch_ms['batch_forward']:.2f} ms, backward {torch_ms['backward']:.2f} ms", flush=True)
    return out


def cmd_a3c(args: argparse.Namespace) -> int:
    results: dict[str, Any] = {"command": " ".join(sys.argv), "machine": util.machine(),
                               "seconds": args.seconds, "repeats": args.repeats, "warmup_s": args.warmup}
    if "costs" in args.parts:
        print(f"A3C actor costs per gradient message ({args.rollouts} rollouts, one process, zmq loopback):")
        results["actor_costs"] = a3c_actor_costs(args)
        results["actor_costs"]["load_average_after"] = util.load_average()
    if "scaling" in args.parts:
        print(f"A3C whole system, {args.seconds:g} s per run, 1 and 2 workers alternating:")
        results["scaling"] = scaling(args, {"train.algo": "a3c", "a3c.rollout_steps": 32})
    results["load_average_end"] = util.load_average()
    write_json(args, results)
    return 0


# ----------------------------------------------------------------- apex
GIB = 2**30


def apex_memory(args: argparse.Namespace, cfg: Config) -> dict:
    """Bytes per stored transition of a PrioritizedReplay filled (past capacity, so eviction runs)
    with two actors' batches laid out as ApexActorCore sends them; allocated and as RSS growth."""
    import gc
    from ...replay import PrioritizedReplay

    s, stack, cap = cfg.env.frame_size, cfg.env.frame_stack, args.capacity
    actors = [util.SyntheticApexActor(i, (s, s), stack, cfg.apex.send_every, cfg.scenario.episode_seconds
                                            // cfg.env.delta_t, seed=args.seed) for i in range(2)]
    gc.collect()
    rss0 = util.rss_bytes()
    replay = PrioritizedReplay(cap, (s, s), np.uint8, stack=stack, alpha=cfg.apex.priority_alpha,
                               beta=cfg.apex.priority_beta, seed=args.seed)
    t0 = time.perf_counter()
    util.fill_replay(replay, actors, int(1.25 * cap))
    fill_s = time.perf_counter() - t0
    growth = util.rss_bytes() - rss0
    bpt = replay.bytes_per_transition()
    frame = s * s
    out = {"capacity": cap, "stored": len(replay), "skipped": replay.skipped, "frame_bytes": frame,
           "bytes_per_transition": bpt, "ratio_to_frame": bpt / frame,
           "rss_growth_bytes": growth, "rss_growth_per_transition": growth / cap, "rss_ratio_to_frame": growth / cap / frame,
           "estimate_bytes": PrioritizedReplay.estimate_bytes(cap, (s, s), stack), "fill_s": fill_s,
           "add_ms_per_batch": 1000 * fill_s / (1.25 * cap / cfg.apex.send_every)}
    del replay
    gc.collect()
    print(f"  replay of {cap} transitions ({s}x{s} frames, stack {stack}): {bpt:.0f} B/transition allocated "
          f"({out['ratio_to_frame']:.3f}x one frame), {out['rss_growth_per_transition']:.0f} B as RSS growth "
          f"({out['rss_ratio_to_frame']:.3f}x); target <= 1.1x", flush=True)
    return out



def max_capacity(budget: int, baseline: int, margin: int, frame_shape: tuple[int, int], stack: int) -> int:
    """Largest capacity c with estimate_bytes(c) + baseline + margin <= budget (binary search:
    the sum tree rounds its leaves up to a power of two, so bytes/transition depends on c)."""
    from ...replay import PrioritizedReplay
    lo, hi = 1, budget // (frame_shape[0] * frame_shape[1]) + 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if PrioritizedReplay.estimate_bytes(mid, frame_shape, stack) + baseline + margin <= budget:
            lo = mid
        else:
            hi = mid - 1
    return lo


def bare_update(model, target, optimizer, b: dict, double: bool, huber: bool, max_norm: float) -> None:
    """The arithmetic of ApexLearnerCore.update on ready tensors: no replay, no priorities, no messages."""
    import torch
    from ...algos.a3c import clip_grad_norm
    from ...algos.dqn import dqn_loss, td_targets
    q = model(b["obs"])
    with torch.no_grad():
        next_online = model(b["next_obs"]) if double else None
        targets = td_targets(b["returns"], b["discounts"], b["dones"], target(b["next_obs"]), next_online, double=double)
    loss, td = dqn_loss(q, b["actions"], targets, b["weights"], huber=huber)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    clip_grad_norm(model.parameters(), max_norm)
    optimizer.step()
    td.cpu().numpy()


def apex_learner(args: argparse.Namespace, cfg: Config, checkpoint_every: int) -> dict:
    """Updates/s of the real learner (Learner.step over a LearnerEndpoint: ingest one 32-transition
    message per update from an ActorEndpoint, ApexLearnerCore.update on a full replay, publish every
    train.publish_every updates to a live subscriber) vs bare_update, in alternating rounds."""
    import copy
    import torch
    from ... import wiring
    from ...policy import build_policy
    from ...rundir import RunDir
    from ...transport import ActorEndpoint, LearnerEndpoint, Message

    torch.set_num_threads(1)  # as the learner process runs (run_distributed) and as the actors do
    a, s, stack = cfg.apex, cfg.env.frame_size, cfg.env.frame_stack
    run_id = "bench-apex"
    senders = [util.SyntheticApexActor(i, (s, s), stack, a.send_every, cfg.scenario.episode_seconds
                                             // cfg.env.delta_t, seed=args.seed) for i in range(2)]
    t = util.Timers()
    with tempfile.TemporaryDirectory(prefix="dist_tlc_bench_") as tmp:
        lep = LearnerEndpoint(run_id, "127.0.0.1", 0, 0)
        aep = ActorEndpoint(run_id, lep.data_address, lep.param_address)  # a live subscriber for params, too
        try:
            learner = wiring.make_learner(cfg, lep, RunDir(Path(tmp) / "run"), run_id, echo=False)
            core = learner.core
            util.fill_replay(core.replay, senders, a.capacity)
            for obj, method, key in ((core.replay, "sample", "sample"), (core.replay, "update_priorities", "priorities"),
                                     (core, "update", "update"), (lep, "recv", "ingest_recv_decode"),
                                     (learner, "handle", "ingest_handle"), (learner, "publish", "publish")):
                t.wrap(obj, method, key)
            time.sleep(0.3)  # let the subscriber connect
            seq = [0]

            parts = ("sample", "priorities", "update", "ingest_recv_decode", "ingest_handle", "publish")

            def real_round(seconds: float) -> dict:
                t.reset()
                u0, wall, cpu, faults, end = core.updates, 0.0, 0.0, 0, time.perf_counter() + seconds
                io0 = time.process_time() - time.thread_time()
                while time.perf_counter() < end:
                    src = senders[seq[0] % 2]
                    seq[0] += 1
                    aep.send(Message("transitions", run_id, src.actor_id, core.updates,
                                     meta={"seq": seq[0], "incarnation": 1, "steps": a.send_every},
                                     arrays=src.next_batch()))  # the actors' side: not learner time
                    aep.poll_params(0)  # drain, like an actor: keeps PUB sending to a reader
                    t0, c0, f0 = time.perf_counter(), time.thread_time(), util.minor_faults()
                    learner.step(timeout_ms=0)
                    wall, cpu = wall + time.perf_counter() - t0, cpu + time.thread_time() - c0
                    faults += util.minor_faults() - f0
                n = core.updates - u0
                ms = {k: t.ms_per(k, n) for k in parts}
                ms["step"] = 1000 * wall / n
                ms["compute"] = ms["update"] - ms["sample"] - ms["priorities"]  # forward/backward/Adam (+ target sync)
                ms["other"] = ms["step"] - ms["update"] - ms["ingest_recv_decode"] - ms["ingest_handle"] - ms["publish"]
                ms["zmq_io_threads_cpu"] = 1000 * (time.process_time() - time.thread_time() - io0) / n
                return {"updates": n, "updates_per_s": n / wall, "updates_per_cpu_s": n / cpu, "ms_per_update": ms,
                        "messages_per_update": t.count["ingest_handle"] / n, "minor_faults_per_update": faults / n,
                        "load_average": util.load_average()}

            obs_shape = (stack, s, s)
            model = build_policy(cfg, obs_shape, core.model.n_actions)
            target = copy.deepcopy(model)
            opt = torch.optim.Adam(model.parameters(), lr=a.lr)
            gen = torch.Generator().manual_seed(args.seed)
            bs, n_act = a.batch_size, model.n_actions

            def batch() -> dict:
                return {"obs": torch.randint(0, 256, (bs, *obs_shape), dtype=torch.uint8, generator=gen),
                        "next_obs": torch.randint(0, 256, (bs, *obs_shape), dtype=torch.uint8, generator=gen),
                        "actions": torch.randint(0, n_act, (bs,), generator=gen), "returns": torch.randn(bs, generator=gen),
                        "discounts": torch.full((bs,), a.gamma), "dones": torch.zeros(bs, dtype=torch.bool),
                        "weights": torch.rand(bs, generator=gen)}
            batches = [batch() for _ in range(8)]  # pre-made: generating noise is no learner work

            def bare_round(seconds: float) -> dict:
                n, wall, cpu, faults, end = 0, 0.0, 0.0, 0, time.perf_counter() + seconds
                while time.perf_counter() < end:
                    t0, c0, f0 = time.perf_counter(), time.thread_time(), util.minor_faults()
                    bare_update(model, target, opt, batches[n % len(batches)], a.double, a.huber, a.max_grad_norm)
                    wall, cpu = wall + time.perf_counter() - t0, cpu + time.thread_time() - c0
                    faults += util.minor_faults() - f0
                    n += 1
                return {"updates": n, "updates_per_s": n / wall, "updates_per_cpu_s": n / cpu,
                        "minor_faults_per_update": faults / n,
                        "ms_per_update": 1000 * wall / n, "load_average": util.load_average()}

            real_round(2.0)  # warm-up: first Adam step allocates its state, first samples fault pages in
            bare_round(2.0)
            rounds = [{"real": real_round(args.learner_seconds), "bare": bare_round(args.learner_seconds)}
                      for _ in range(args.learner_rounds)]
            with util.timed(t, "target_sync_once"):  # happens every target_sync_every updates
                core.target.load_state_dict(core.model.state_dict())
            with util.timed(t, "checkpoint_once"):  # every train.checkpoint_every updates
                learner.checkpoint()
            rss = util.rss_bytes()
            replay_bytes = core.replay.bytes_per_transition() * a.capacity
        finally:
            aep.close()
            lep.close()

    def med(f) -> float:
        return statistics.median(f(r) for r in rounds)
    real, bare = med(lambda r: r["real"]["updates_per_s"]), med(lambda r: r["bare"]["updates_per_s"])
    # paired rounds: each real round is compared with the bare round right after it (same load)
    overhead = med(lambda r: r["bare"]["updates_per_s"] / r["real"]["updates_per_s"] - 1)
    overhead_cpu = med(lambda r: r["bare"]["updates_per_cpu_s"] / r["real"]["updates_per_cpu_s"] - 1)
    breakdown = {k: med(lambda r: r["real"]["ms_per_update"][k]) for k in rounds[0]["real"]["ms_per_update"]}
    b = breakdown
    added = b["sample"] + b["priorities"] + b["ingest_recv_decode"] + b["ingest_handle"] + b["publish"] + b["other"]
    amort = {"target_sync": 1000 * t.total["target_sync_once"] / a.target_sync_every,
             "checkpoint": 1000 * t.total["checkpoint_once"] / checkpoint_every}
    out = {"rounds": rounds, "real_updates_per_s": real, "bare_updates_per_s": bare, "overhead": overhead,
           "overhead_cpu_time": overhead_cpu, "added_ms_per_update": added, "added_share_of_bare": added * bare / 1000,
           "real_ms_per_update": breakdown, "bare_ms_per_update": 1000 / bare, "publish_every": cfg.train.publish_every,
           "amortized_ms_per_update": amort, "learner_rss_bytes": rss, "replay_bytes": replay_bytes,
           "learner_baseline_rss_bytes": rss - replay_bytes}
    print(f"  real {real:.1f} updates/s vs bare {bare:.1f} updates/s (medians of {len(rounds)} rounds each); overhead, "
          f"median of paired rounds: {100 * overhead:.1f}% wall time, {100 * overhead_cpu:.1f}% CPU time (target <= 10%)")
    out["minor_faults_per_update"] = {k: med(lambda r: r[k]["minor_faults_per_update"]) for k in ("real", "bare")}
    print(f"  minor page faults per update: real {out['minor_faults_per_update']['real']:.0f}, "
          f"bare {out['minor_faults_per_update']['bare']:.0f}")
    print(f"  ms/update: step {b['step']:.2f} = update {b['update']:.2f} (sample {b['sample']:.2f}, priorities "
          f"{b['priorities']:.2f}, compute {b['compute']:.2f}) + ingest {b['ingest_recv_decode'] + b['ingest_handle']:.2f} "
          f"(recv+decode {b['ingest_recv_decode']:.2f}, replay.add {b['ingest_handle']:.2f}) + publish {b['publish']:.2f} "
          f"+ other {b['other']:.2f}; bare {1000 / bare:.2f}. Added by the real path besides the arithmetic: "
          f"{added:.2f} ms = {100 * out['added_share_of_bare']:.1f}% of a bare update (publish every "
          f"{cfg.train.publish_every}); zmq I/O threads (both ends) {b['zmq_io_threads_cpu']:.2f} ms CPU; amortized "
          f"target sync {amort['target_sync']:.3f}, checkpoint {amort['checkpoint']:.3f} (every {checkpoint_every}; "
          f"timed once, not in the rounds)", flush=True)
    return out


def cmd_apex(args: argparse.Namespace) -> int:
    results: dict[str, Any] = {"command": " ".join(sys.argv), "machine": util.machine(),
                               "seconds": args.seconds, "learner_seconds": args.learner_seconds,
                               "learner_rounds": args.learner_rounds,
                               "repeats": args.repeats, "warmup_s": args.warmup}
    # checkpoint_every: huge, so no checkpoint lands in one round and not the other (its cost is timed once)
    cfg = trainer_config(args, {"train.algo": "apex", "apex.capacity": args.capacity, "train.checkpoint_every": 10**9})
    if "memory" in args.parts:
        print("Ape-X replay memory:")
        results["memory"] = apex_memory(args, cfg)
    if "learner" in args.parts:
        print(f"Ape-X learner, real path vs bare PyTorch ({args.learner_rounds} x {args.learner_seconds:g} s each, "
              "alternating):")
        ckpt_every = trainer_config(args, {"train.algo": "apex"}).train.checkpoint_every  # the run's own setting
        results["learner"] = apex_learner(args, cfg, ckpt_every)
        results["capacity"] = apex_capacity(args, cfg, results["learner"]["learner_baseline_rss_bytes"])
    if "scaling" in args.parts:
        print(f"Ape-X whole system, {args.seconds:g} s per run, 1 and 2 workers alternating (min_replay {args.min_replay}):")
        results["scaling"] = scaling(args, {"train.algo": "apex", "apex.min_replay": args.min_replay,
                                            "apex.capacity": args.capacity})
    results["load_average_end"] = util.load_average()
    write_json(args, results)
    return 0


def apex_capacity(args: argparse.Namespace, cfg: Config, baseline: float) -> dict:
    """Largest replay capacity that fits in --budget-gib next to the learner's other memory."""
    from ...host import available_memory
    from ...replay import PrioritizedReplay
    budget, margin = int(args.budget_gib * GIB), int(args.margin_gib * GIB)
    base = int(max(baseline, 0))
    frame_shape, stack = (cfg.env.frame_size,) * 2, cfg.env.frame_stack
    cap = max_capacity(budget, base, margin, frame_shape, stack)
    avail = available_memory()
    # ApexLearnerCore refuses a capacity whose estimate exceeds 0.8 x MemAvailable at start
    accepted_here = max_capacity(int(0.8 * avail), 0, 0, frame_shape, stack)
    bpt = PrioritizedReplay.estimate_bytes(cap, frame_shape, stack) / cap
    out = {"budget_bytes": budget, "baseline_bytes": base, "margin_bytes": margin, "max_capacity": cap,
           "formula": "largest c with PrioritizedReplay.estimate_bytes(c) + learner baseline RSS + margin <= budget",
           "bytes_per_transition_at_max": bpt, "mem_available_bytes": avail,
           "max_capacity_learner_accepts_here": accepted_here}
    print(f"  capacity in {args.budget_gib:g} GiB: {cap} transitions (learner baseline RSS {base / GIB:.2f} GiB, margin "
          f"{args.margin_gib:g} GiB; ~ ({args.budget_gib:g} GiB - baseline - margin) / {bpt:.0f} B); "
          f"the learner's start-up check (0.8 x MemAvailable {avail / GIB:.1f} GiB) accepts up to {accepted_here} here")
    return out


# ----------------------------------------------------------------- prefetch: Ape-X minibatch inline vs sampler thread
def cmd_prefetch(args: argparse.Namespace) -> int:
    from ...config import load_config
    cfg = load_config(args.config, {"train.algo": "apex", "scenario.kind": "paper", "env.observation": "camera",
                                    "apex.capacity": args.capacity, "apex.min_replay": 1, "train.seed": args.seed,
                                    "train.device": args.device})
    try:
        rates = util.apex_prefetch_rates(cfg, args.batch_sizes, args.seconds, args.rounds, args.seed, args.device)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    res = {"command": " ".join(sys.argv), "machine": util.machine(), **rates}
    print(f"Ape-X learner updates/s on {res['device_name']}, inline vs prefetch ({args.rounds} x {args.seconds:g} s "
          f"rounds each, alternating; frames {res['frame_shape']} x {res['stack']}, 1 torch thread):")
    for bs, r in res["by_batch"].items():
        print(f"  batch {bs:>4}: inline {r['inline_updates_per_s']:.2f}/s, prefetch {r['prefetch_updates_per_s']:.2f}/s "
              f"(paired gain {100 * r['gain']:+.1f}%); CPU ms/update inline {r['inline_cpu_ms_per_update']:.1f}, "
              f"prefetch {r['prefetch_cpu_ms_per_update']:.1f}")
    print(f"  load average at the end: {util.load_average()}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    return 0
