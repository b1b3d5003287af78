"""transport.param_dtype = "float16": half the broadcast bytes, float32 master weights."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from dist_tlc.config import ConfigError, load_config
from dist_tlc.models import load_arrays, state_to_arrays
from dist_tlc.rundir import RunDir, load_checkpoint
from dist_tlc.transport import InProcHub, encode
from dist_tlc.wiring import make_learner, run_debug

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"


def _broadcast(cfg, tmp_path):
    hub = InProcHub("run")
    learner = make_learner(cfg, hub.learner_side(), RunDir(tmp_path / "run"), "run", echo=False)
    actor = hub.actor_side(0)
    learner.publish(force=True)
    return learner, actor.poll_params(0)


@pytest.mark.parametrize("algo", ["a3c", "apex"])
def test_float16_broadcast_halves_the_bytes_and_keeps_float32_masters(tmp_path, algo):
    cfg32 = load_config(SMOKE, {"train.algo": algo})
    cfg16 = load_config(SMOKE, {"train.algo": algo, "transport.param_dtype": "float16"})
    learner, msg32 = _broadcast(cfg32, tmp_path / "a")
    learner16, msg16 = _broadcast(cfg16, tmp_path / "b")
    assert all(a.dtype == np.float32 for a in msg32.arrays.values())
    assert all(a.dtype == np.float16 for a in msg16.arrays.values())
    size = lambda m: sum(len(memoryview(f)) for f in encode(m)[1:])  # noqa: E731  (the array frames)
    assert size(msg16) * 2 == size(msg32)
    # the learner's own weights stay float32, and an actor's model gets them rounded to float16
    masters = state_to_arrays(learner16.core.model)
    assert all(p.dtype == torch.float32 for p in learner16.core.model.parameters())
    target = {k: v.copy() for k, v in masters.items()}
    for name, a in msg16.arrays.items():
        np.testing.assert_array_equal(a.astype(np.float32), target[name].astype(np.float16).astype(np.float32))
    load_arrays(learner.core.model, msg16.arrays)  # what an actor does with it: a float32 model, rounded values
    for name, t in learner.core.model.state_dict().items():
        assert t.dtype == torch.float32
        np.testing.assert_array_equal(t.numpy(), masters[name].astype(np.float16).astype(np.float32))


def test_float16_falls_back_to_float32_for_an_array_out_of_its_range(tmp_path):
    cfg = load_config(SMOKE, {"transport.param_dtype": "float16"})
    hub = InProcHub("run")
    learner = make_learner(cfg, hub.learner_side(), RunDir(tmp_path / "run"), "run", echo=False)
    actor = hub.actor_side(0)
    name, param = next(iter(learner.core.model.named_parameters()))
    with torch.no_grad():
        param.view(-1)[0] = 1e6  # beyond float16's 65504
    learner.publish(force=True)
    msg = actor.poll_params(0)
    assert msg.arrays[name].dtype == np.float32 and msg.arrays[name].reshape(-1)[0] == 1e6
    assert sum(a.dtype == np.float16 for a in msg.arrays.values()) == len(msg.arrays) - 1


@pytest.mark.slow
def test_a_float16_debug_run_trains_and_checkpoints_float32(tmp_path):
    cfg = load_config(SMOKE, {"transport.param_dtype": "float16", "train.max_steps": 400,
                              "train.eval_every_episodes": 0})
    learner = run_debug(cfg, RunDir(tmp_path / "run"), echo=False)
    assert learner.core.updates > 0
    state = load_checkpoint(RunDir(tmp_path / "run").checkpoints()[-1])
    assert all(t.dtype == torch.float32 for t in state["model"].values())


def test_param_dtype_is_checked():
    with pytest.raises(ConfigError, match="transport.param_dtype"):
        load_config(SMOKE, {"transport.param_dtype": "bfloat16"})
