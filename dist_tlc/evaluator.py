"""The in-training evaluator (paper protocol): when the learner asks for epoch k, run the greedy
policy of that epoch's parameters for `eval_episodes` episodes on the held-out evaluation seeds
and send the rows back. The episodes are `episodes.run_episodes`, the loop `launch/evaluate.py`
runs, so training-time rows carry the same columns. Runs as its own process, or shares the
actor's env in the debug mode."""
from __future__ import annotations

import time
from typing import Any, Callable

from torch import nn

from .config import Config
from .episodes import run_episodes
from .events import EVALUATOR_ID
from .models import load_arrays
from .policy import GreedyPolicy
from .transport import Message
from .transport.messages import ActorTransport

__all__ = ["EVALUATOR_ID", "Evaluator", "eval_seeds"]


def eval_seeds(cfg: Config) -> list[int]:
    return [cfg.train.eval_seed + j for j in range(cfg.train.eval_episodes)]


class Evaluator:
    def __init__(self, cfg: Config, model: nn.Module, env: Any, transport: ActorTransport, run_id: str,
                 env_free: Callable[[], bool] = lambda: True, last_epoch: int = 0):
        self.cfg, self.model, self.env, self.transport, self.run_id = cfg, model, env, transport, run_id
        self.policy = GreedyPolicy(model, name=f"{cfg.train.algo}-{cfg.env.observation}")
        self.env_free = env_free
        self.last_epoch = last_epoch
        self.pending: Message | None = None
        self.stopped = False
        self.seq = 0
        self.incarnation = int(time.time() * 1000) % (1 << 40)
        self._last_sent = 0.0

    def _send(self, kind: str, param_version: int, meta: dict) -> None:
        self.seq += 1
        self.transport.send(Message(kind, self.run_id, EVALUATOR_ID, param_version,
                                    meta={**meta, "seq": self.seq, "incarnation": self.incarnation}))
        self._last_sent = time.monotonic()

    def heartbeat(self) -> None:
        """Tell the supervisor the evaluator is alive (while idle, and during long network episodes)."""
        if time.monotonic() - self._last_sent >= self.cfg.transport.heartbeat_seconds:
            self._send("heartbeat", -1, {})

    def step(self, timeout_ms: int = 0) -> bool:
        """Run an evaluation if one is due and the env is free; True if one ran."""
        msg = self.transport.poll_params(timeout_ms)
        if msg is not None:
            self.stopped = bool(msg.meta.get("stop"))
            if msg.meta.get("eval_epoch", 0) > self.last_epoch and msg.arrays:
                self.pending = msg
        if self.pending is None or not self.env_free():
            return False
        msg, self.pending = self.pending, None
        load_arrays(self.model, msg.arrays)
        t0 = time.monotonic()
        rows = run_episodes(self.env, self.policy, eval_seeds(self.cfg), on_step=self.heartbeat)
        epoch = int(msg.meta["eval_epoch"])
        for row in rows:
            row.update(epoch=epoch, param_version=msg.param_version, train_steps=msg.meta.get("steps", 0),
                       train_episodes=msg.meta.get("episodes", 0), params_elapsed_s=msg.meta.get("elapsed_s", 0.0))
        self.last_epoch = epoch
        self._send("eval", msg.param_version, {"rows": rows, "epoch": epoch, "seconds": time.monotonic() - t0})
        return True

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> None:
        while not self.stopped and not should_stop():
            self.step(timeout_ms=200)
            self.heartbeat()
