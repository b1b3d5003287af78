"""Helpers of the benchmarks (`dist-tlc bench`; `machine` also for the soak): the one benchmark
config, process memory, machine facts, timers, synthetic Ape-X batches, the steady-state window of
a run's metrics.csv, generated grids, and the Ape-X learner's updates inline vs prefetched."""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import time
from collections import defaultdict
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ...scenario.netconvert import sumo_binary
from ...host import PACKAGE_ROOT, git_commit, load_average, meminfo_bytes, proc_status_bytes


# ----------------------------------------------------------------- configs and results
def bench_config(config: str | Path, seed: int, overrides: dict[str, Any]) -> Any:
    """A benchmark's config: `config` (a shipped config's name or a TOML path) with train.seed, no
    evaluation (a benchmark scores no episode) and `overrides` on top."""
    from ...config import load_config
    return load_config(config, {"train.eval_every_episodes": 0, "train.seed": seed, **overrides})


def write_json(args: argparse.Namespace, results: dict) -> None:
    """--json, when given: every figure of a benchmark command, and a line saying where."""
    if args.json:
        args.json.write_text(json.dumps(results, indent=1, default=float))
        print(f"raw numbers: {args.json}")


# ----------------------------------------------------------------- machine and process
def rss_bytes() -> int:
    """Resident set size of this process now (VmRSS)."""
    return proc_status_bytes("VmRSS") or 0


def peak_rss_bytes() -> int:
    """Highest resident set size this process has had (VmHWM)."""
    return proc_status_bytes("VmHWM") or 0


def minor_faults() -> int:
    """Minor page faults of this process so far: each is a fresh page the kernel had to map and zero."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def machine() -> dict[str, Any]:
    """What a reader needs to compare figures: date, CPU count and model, memory, load, code."""
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines()[:15]
    except OSError:
        lscpu = []
    info = {k.strip(): v.strip() for k, _, v in (line.partition(":") for line in lscpu)}
    return {"date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "nproc": os.cpu_count(),
            "cpu": ", ".join(f"{k} {info[k]}" for k in ("Model name", "CPU family", "Thread(s) per core",
                                                          "Core(s) per socket", "Socket(s)") if k in info),
            "mem_total_gib": round(meminfo_bytes("MemTotal") / 2**30, 1), "load_average_start": load_average(),
            "code": {"path": str(PACKAGE_ROOT), **git_commit()}}


# ----------------------------------------------------------------- timing
class Timers:
    """Named wall-clock accumulators; `wrap` times a method of one object (the class is untouched)."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)
        self.count: dict[str, int] = defaultdict(int)

    def add(self, key: str, seconds: float) -> None:
        self.total[key] += seconds
        self.count[key] += 1

    def wrap(self, obj: Any, method: str, key: str | None = None) -> None:
        inner: Callable = getattr(obj, method)
        key = key or method

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                self.add(key, time.perf_counter() - t0)

        setattr(obj, method, timed)  # an instance attribute shadows the class's method

    def reset(self) -> None:
        self.total.clear()
        self.count.clear()

    def ms_per(self, key: str, n: int) -> float:
        return 1000.0 * self.total.get(key, 0.0) / max(n, 1)


class timed:
    """`with timed(timers, "key"):` adds the block's wall time to timers[key]."""

    def __init__(self, timers: Timers, key: str):
        self.timers, self.key = timers, key

    def __enter__(self) -> "timed":
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.timers.add(self.key, time.perf_counter() - self.t0)


# ----------------------------------------------------------------- synthetic Ape-X actor batches
class SyntheticApexActor:
    """Transition batches laid out exactly as `ApexActorCore._pack` sends them (n_step 1): every
    decision adds one new frame and one transition whose obs / next_obs stacks reference the last
    `stack` frame serials; an episode starts with its first frame repeated to fill the stack.
    Frames are random noise drawn from a small pool (content does not change memory or copy cost)."""

    def __init__(self, actor_id: int, frame_shape: tuple[int, ...] = (128, 128), stack: int = 4,
                 batch: int = 32, episode_decisions: int = 200, n_actions: int = 2, seed: int = 0):
        self.actor_id, self.stack, self.batch, self.episode_decisions = actor_id, stack, batch, episode_decisions
        self.rng = np.random.default_rng([seed, actor_id])
        self.pool = self.rng.integers(0, 256, size=(64, *frame_shape), dtype=np.uint8)
        self.n_actions = n_actions
        self.serial = 1_000_000 * (actor_id + 1)
        self.t_in_episode = 0
        self.refs: list[int] = []

    def _frame(self) -> tuple[int, np.ndarray]:
        self.serial += 1
        return self.serial, self.pool[self.serial % len(self.pool)]

    def next_batch(self) -> dict[str, np.ndarray]:
        serials, frames, obs_refs, next_refs, dones = [], [], [], [], []
        for _ in range(self.batch):
            if self.t_in_episode == 0:  # episode start: one frame fills the whole stack
                s, f = self._frame()
                serials.append(s)
                frames.append(f)
                self.refs = [s] * self.stack
            obs = list(self.refs)
            s, f = self._frame()
            serials.append(s)
            frames.append(f)
            self.refs = self.refs[1:] + [s]
            obs_refs.append(obs)
            next_refs.append(list(self.refs))
            self.t_in_episode += 1
            done = self.t_in_episode >= self.episode_decisions
            dones.append(False)  # the episode ends on a time limit: truncated, not terminal
            if done:
                self.t_in_episode = 0
                break  # batches end at episode ends, as the real actor's do
        t = len(obs_refs)
        return {"frame_serials": np.array(serials, np.int64), "frames": np.stack(frames),
                "obs_refs": np.array(obs_refs, np.int64), "next_obs_refs": np.array(next_refs, np.int64),
                "actions": self.rng.integers(0, self.n_actions, t).astype(np.int64),
                "returns": self.rng.normal(size=t).astype(np.float32),
                "discounts": np.full(t, 0.99, np.float32), "dones": np.array(dones, np.bool_),
                "priorities": np.abs(self.rng.normal(size=t)).astype(np.float32) + 0.01}


def fill_replay(replay: Any, actors: list[SyntheticApexActor], transitions: int) -> int:
    """Add batches from the actors in turn until `transitions` were offered; returns batches added."""
    offered = batches = 0
    while offered < transitions:
        actor = actors[batches % len(actors)]
        b = actor.next_batch()
        replay.add(actor.actor_id, b["frame_serials"], b["frames"], b["obs_refs"], b["next_obs_refs"],
                   b["actions"], b["returns"], b["discounts"], b["dones"], b["priorities"])
        offered += len(b["actions"])
        batches += 1
    return batches


# ----------------------------------------------------------------- steady window of a run
def steady_window(rows: list[dict[str, str]], warmup_s: float) -> dict[str, float]:
    """Rates between the first metrics row at least `warmup_s` after decisions started arriving
    and the last row (so process start-up, imports and the first reset are excluded)."""
    num = [{k: float(v) for k, v in r.items() if v not in ("", None)} for r in rows]
    started = [r for r in num if r.get("train/steps", 0) > 0]
    if len(started) < 2:
        raise RuntimeError(f"too few metrics rows with decisions ({len(started)}); run longer")
    t_first = started[0]["time_s"]
    window = [r for r in started if r["time_s"] >= t_first + warmup_s] or started[-2:]
    a, b = (window[0], window[-1]) if len(window) >= 2 else (started[0], started[-1])
    dt = b["time_s"] - a["time_s"]
    stal = [r["train/staleness_mean"] for r in num[num.index(a):num.index(b) + 1] if "train/staleness_mean" in r]
    return {"window_s": dt, "first_decision_at_s": t_first, "decisions": b["train/steps"] - a["train/steps"],
            "updates": b["train/updates"] - a["train/updates"],
            "decisions_per_s": (b["train/steps"] - a["train/steps"]) / dt,
            "updates_per_s": (b["train/updates"] - a["train/updates"]) / dt,
            "staleness_mean": float(np.mean(stal)) if stal else float("nan")}


# ----------------------------------------------------------------- generated grids (bench grid)
def build_grid(out_dir: Any, side: int, lanes: int = 2, entry_rate: float = 0.08, seconds: int = 3600,
               seed: int = 0) -> tuple[Any, Any]:
    """A side x side grid of signals (netgenerate, 200 m blocks, 200 m fringe roads, `lanes` lanes, its
    guessed fixed-time programs) and <flow>s from every fringe entry to random fringe exits, `entry_rate`
    vehicles per second per entry in all. Returns (net file, route file)."""
    import xml.etree.ElementTree as ET
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    net = out / f"grid{side}x{side}.net.xml"
    proc = subprocess.run([sumo_binary("netgenerate"), "--grid", "--grid.x-number", str(side), "--grid.y-number",
                           str(side), "--grid.length", "200", "--grid.attach-length", "200", "--default.lanenumber",
                           str(lanes), "--tls.guess", "true", "--no-turnarounds", "true", "--seed", str(seed),
                           "--xml-validation", "never", "-o", str(net)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"netgenerate failed: {proc.stderr}")
    root = ET.parse(net).getroot()
    dead = {j.get("id") for j in root.iter("junction") if j.get("type") == "dead_end"}
    edges = [e for e in root.iter("edge") if e.get("function") != "internal"]
    entries = sorted((e.get("id"), e.get("from")) for e in edges if e.get("from") in dead)
    exits = sorted((e.get("id"), e.get("to")) for e in edges if e.get("to") in dead)
    rng = np.random.default_rng(seed)
    rows = []
    for k, (a, origin) in enumerate(entries):
        others = [x for x, end in exits if end != origin]  # never back out where it came in
        for j, b in enumerate(rng.choice(others, size=min(3, len(others)), replace=False)):
            rows.append(f'  <flow id="f{k}_{j}" from="{a}" to="{b}" begin="0" end="{seconds}" '
                        f'probability="{entry_rate / 3:.5f}" departLane="best" departSpeed="max"/>')
    routes = out / f"grid{side}x{side}.rou.xml"
    routes.write_text("<routes>\n" + "\n".join(rows) + "\n</routes>\n")
    return net, routes


# ----------------------------------------------------------------- Ape-X learner: inline vs prefetch
def apex_prefetch_rates(cfg: Any, batch_sizes: list[int], seconds: float, rounds: int, seed: int = 0,
                        device: str = "cpu") -> dict:
    """Updates/s of ApexLearnerCore.update on a full replay of synthetic camera transitions, with the
    minibatch drawn inline and by the sampler thread (apex.prefetch), in alternating rounds of
    `seconds` each (after one warm-up round of each), per batch size. Updates only: no ingest, no
    publish (`bench apex` times those). One torch thread, as the learner process runs.
    `device` "cuda" puts the learner on the GPU (pinned batches, non-blocking copies); every
    update reads its TD errors back to the host, so the timing needs no extra synchronisation."""
    import copy
    import statistics

    import torch

    from ...algos.apex import ApexLearnerCore
    from ...algos.core import SignalSpecs
    from ...observations import make_observation
    from ...policy import build_policy

    torch.set_num_threads(1)
    a = cfg.apex
    observation = make_observation(cfg.env, 4, 2)  # the paper junction's shapes: 4 lanes, 2 greens
    s, stack = cfg.env.frame_size, observation.stack
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda: torch sees no CUDA device")
    dev = torch.device(device)
    out: dict[str, Any] = {"frame_shape": list(observation.frame_shape), "stack": stack, "capacity": a.capacity,
                           "seconds": seconds, "rounds": rounds, "torch_threads": 1, "device": device,
                           "device_name": torch.cuda.get_device_name() if device == "cuda" else "cpu", "by_batch": {}}
    for bs in batch_sizes:
        torch.manual_seed(seed)
        cfg = copy.deepcopy(cfg)
        cfg.apex.batch_size, cfg.apex.max_replay_ratio, cfg.apex.min_replay = bs, 0.0, 1  # every call updates
        core = ApexLearnerCore(cfg, build_policy(cfg, observation.shape, 2, 1),
                               SignalSpecs(observation, np.ones((1, 2), bool)), dev)
        actors = [SyntheticApexActor(i, (s, s), stack, a.send_every, cfg.scenario.episode_seconds // cfg.env.delta_t,
                                     seed=seed) for i in range(2)]
        fill_replay(core.replay, actors, a.capacity)
        _update_round(core, False, min(seconds, 2.0))  # warm-up: Adam's state, the replay's pages
        _update_round(core, True, min(seconds, 2.0))
        rows = [{"inline": _update_round(core, False, seconds), "prefetch": _update_round(core, True, seconds)}
                for _ in range(rounds)]
        core.close()
        med = {f"{mode}_{key}": statistics.median(r[mode][key] for r in rows)
               for mode in ("inline", "prefetch") for key in ("updates_per_s", "cpu_ms_per_update")}
        gain = statistics.median(r["prefetch"]["updates_per_s"] / r["inline"]["updates_per_s"] - 1 for r in rows)
        out["by_batch"][str(bs)] = {"rounds": rows, **med, "gain": gain,
                                    "samples_per_s": {m: bs * med[f"{m}_updates_per_s"] for m in ("inline", "prefetch")}}
    return out


def _update_round(core: Any, prefetch: bool, seconds: float) -> dict:
    """ApexLearnerCore.update() for `seconds` (at least 2 updates), batches inline or prefetched."""
    core.stop_sampler()
    core.prefetch = prefetch
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds or n < 2:
        if not core.update():
            raise RuntimeError("ApexLearnerCore.update() did not update on a full replay")
        n += 1
    core.stop_sampler()  # inside the timing: a prefetching learner pays for its thread's start and stop
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"updates": n, "updates_per_s": n / wall, "ms_per_update": 1000 * wall / n,
            "cpu_ms_per_update": 1000 * cpu / n, "load_average": load_average()}
