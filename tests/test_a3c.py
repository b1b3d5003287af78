import math

import numpy as np
import pytest
import torch

from dist_tlc.algos.a3c import a3c_loss, n_step_returns


def test_n_step_returns_done_in_middle_and_bootstrap():
    # gamma 0.5, rewards 1,2,3,4, episode ends after step 1, bootstrap V(s_4) = 10
    # R_3 = 4 + 0.5*10 = 9
    # R_2 = 3 + 0.5*9 = 7.5
    # R_1 = 2 (done after step 1: nothing later is added)
    # R_0 = 1 + 0.5*2 = 2
    r = torch.tensor([1.0, 2.0, 3.0, 4.0])
    d = torch.tensor([False, True, False, False])
    out = n_step_returns(r, d, 10.0, gamma=0.5)
    assert torch.allclose(out, torch.tensor([2.0, 2.0, 7.5, 9.0]))
    # terminal at the end: the caller passes 0
    out0 = n_step_returns(r, torch.tensor([0.0, 0.0, 0.0, 1.0]), torch.tensor(0.0), gamma=0.5)
    # R_3 = 4, R_2 = 3+2 = 5, R_1 = 2+2.5 = 4.5, R_0 = 1+2.25 = 3.25
    assert torch.allclose(out0, torch.tensor([3.25, 4.5, 5.0, 4.0]))


def test_n_step_returns_bad_shapes():
    with pytest.raises(ValueError, match="dones"):
        n_step_returns(torch.zeros(3), torch.zeros(2), 0.0, 0.9)


def test_a3c_loss_matches_hand_computation():
    logits = torch.tensor([[0.0, 0.0], [math.log(3.0), 0.0], [0.0, math.log(4.0)]])
    # pi = [0.5,0.5], [0.75,0.25], [0.2,0.8]
    values = torch.tensor([1.0, 0.0, 2.0], requires_grad=True)
    actions = torch.tensor([0, 1, 1])
    returns = torch.tensor([2.0, -1.0, 2.0])
    loss, stats = a3c_loss(logits, values, actions, returns, value_coef=0.5, entropy_coef=0.01)
    # advantages R - V = [1, -1, 0]; log pi(a) = [ln .5, ln .25, ln .8]
    policy = -(math.log(0.5) * 1 + math.log(0.25) * -1) / 3  # = -ln2/3 = -0.231049
    value = 0.5 * (1.0 + 1.0 + 0.0) / 3  # = 0.166667
    # entropies: ln2 = 0.693147, H(.75,.25) = 0.562335, H(.2,.8) = 0.500402 -> mean 0.585295
    entropy = 0.585295
    expected = -0.231049 + 0.5 * value - 0.01 * entropy  # = -0.070235
    assert expected == pytest.approx(-0.070235, abs=1e-6)
    assert stats["policy_loss"] == pytest.approx(policy, abs=1e-6)
    assert stats["value_loss"] == pytest.approx(value, abs=1e-6)  # reported without value_coef
    assert stats["entropy"] == pytest.approx(entropy, abs=1e-6)
    assert stats["advantage_mean"] == pytest.approx(0.0, abs=1e-6)
    assert float(loss.detach()) == pytest.approx(expected, abs=1e-6)
    assert set(stats) == {"policy_loss", "value_loss", "entropy", "advantage_mean"}


def test_value_gradient_sign_and_no_policy_leak():
    logits = torch.zeros(3, 2, requires_grad=True)
    values = torch.tensor([0.0, 5.0, 1.0], requires_grad=True)
    returns = torch.tensor([1.0, 3.0, 1.0])
    loss, _ = a3c_loss(logits, values, torch.tensor([0, 1, 0]), returns, value_coef=1.0, entropy_coef=0.0)
    loss.backward()
    # d/dV 0.5*mean((R-V)^2) = -(R-V)/T : V below R -> negative grad (descent raises V)
    assert torch.allclose(values.grad, torch.tensor([-1.0, 2.0, 0.0]) / 3)
    # policy gradient alone must not touch the critic (advantage uses values.detach())
    values.grad = None
    loss2, _ = a3c_loss(logits, values, torch.tensor([0, 1, 0]), returns, value_coef=0.0, entropy_coef=0.0)
    loss2.backward()
    assert values.grad is None or torch.all(values.grad == 0)


def test_a3c_loss_rejects_column_values():
    with pytest.raises(ValueError, match="values"):
        a3c_loss(torch.zeros(3, 2), torch.zeros(3, 1), torch.zeros(3, dtype=torch.long), torch.zeros(3))


# ------------------------------------------------------------------ a3c.accumulate: gradients that arrive together
def _learner(accumulate: int, max_staleness: int = 8):
    import torch
    from torch import nn

    from dist_tlc.algos.a3c import A3CLearnerCore
    from dist_tlc.config import load_config
    torch.manual_seed(0)
    cfg = load_config(None, {"a3c.accumulate": accumulate, "a3c.max_staleness": max_staleness, "a3c.lr": 1e-2})
    return A3CLearnerCore(cfg, nn.Linear(3, 2), torch.device("cpu"))


def _gradient(version: int, seed: int, shape_of_bias=(2,)):
    from dist_tlc.transport.messages import Message
    rng = np.random.default_rng(seed)
    arrays = {"weight": rng.normal(size=(2, 3)).astype(np.float32), "bias": rng.normal(size=shape_of_bias).astype(np.float32)}
    return Message("gradients", "run", 0, version, {"policy_loss": 1.0}, arrays)


def _params(core):
    return {k: v.detach().clone() for k, v in core.model.named_parameters()}


def test_accumulated_gradients_are_one_adam_step_on_their_mean():
    import torch
    batched, single = _learner(accumulate=4), _learner(accumulate=1)
    grads = [_gradient(0, s) for s in range(3)]
    for g in grads:
        assert batched.on_message(g) is None
    assert batched.updates == 0, "held until the loop's update()"
    assert batched.update() is True and batched.updates == 1
    assert batched.update() is False, "nothing left to apply"
    mean = {k: np.mean([g.arrays[k] for g in grads], axis=0) for k in grads[0].arrays}
    from dist_tlc.transport.messages import Message
    assert single.on_message(Message("gradients", "run", 0, 0, {}, mean)) is None
    for k, v in _params(batched).items():
        assert torch.allclose(v, _params(single)[k], atol=1e-6), k
    assert batched.metrics()["train/gradients_per_update"] == 3.0


def test_the_nth_gradient_of_a_batch_applies_it_at_once_and_one_alone_is_the_plain_update():
    import torch
    batched, single = _learner(accumulate=2), _learner(accumulate=1)
    g0, g1 = _gradient(0, 0), _gradient(0, 1)
    batched.on_message(g0)
    batched.on_message(g1)
    assert batched.updates == 1 and batched.update() is False
    # one gradient per pass: the same bits as applying it on its own
    batched2 = _learner(accumulate=8)
    batched2.on_message(g0)
    batched2.update()
    single.on_message(g0)
    for k, v in _params(batched2).items():
        assert torch.equal(v, _params(single)[k]), k


def test_accumulation_keeps_many_simultaneous_gradients_within_max_staleness():
    """Twelve gradients computed on version 0, handled in one pass: one at a time, each step makes
    the next older and those past max_staleness 2 are dropped; batched, the version does not move
    within the pass and all of them count."""
    plain, batched = _learner(accumulate=1, max_staleness=2), _learner(accumulate=16, max_staleness=2)
    plain_drops = [plain.on_message(_gradient(0, s)) for s in range(12)]
    batched_drops = [batched.on_message(_gradient(0, s)) for s in range(12)]
    batched.update()
    assert plain_drops.count("stale") == 9 and plain.updates == 3
    assert batched_drops == [None] * 12 and batched.updates == 1


def test_a_mis_shaped_gradient_is_dropped_and_leaves_the_batch_as_it_was():
    import torch
    batched, clean = _learner(accumulate=4), _learner(accumulate=4)
    assert batched.on_message(_gradient(0, 0)) is None
    assert batched.on_message(_gradient(0, 1, shape_of_bias=(3,))) == "shape"
    batched.update()
    clean.on_message(_gradient(0, 0))
    clean.update()
    for k, v in _params(batched).items():
        assert torch.equal(v, _params(clean)[k]), k


def test_accumulate_is_checked():
    from dist_tlc.config import ConfigError, load_config
    with pytest.raises(ConfigError, match="a3c.accumulate"):
        load_config(None, {"a3c.accumulate": 0})


# ------------------------------------------------------------------ a3c.late_gradients: weight late gradients, not drop them
def _late_learner(late: str, max_staleness: int = 2, limit: int = 256, accumulate: int = 1):
    import torch
    from torch import nn

    from dist_tlc.algos.a3c import A3CLearnerCore
    from dist_tlc.config import load_config
    torch.manual_seed(0)
    cfg = load_config(None, {"a3c.late_gradients": late, "a3c.max_staleness": max_staleness,
                             "a3c.staleness_limit": limit, "a3c.accumulate": accumulate, "a3c.lr": 1e-2})
    return A3CLearnerCore(cfg, nn.Linear(3, 2), torch.device("cpu"))


def _advance(core, n: int) -> None:
    """n fresh gradients: the learner's version moves to n."""
    for s in range(n):
        assert core.on_message(_gradient(core.updates, 100 + s)) is None
    core.update()


@pytest.mark.parametrize("accumulate", [1, 4])
def test_a_late_gradient_is_applied_weighted_by_max_staleness_over_its_staleness(accumulate):
    """Version 8, a gradient computed on version 0 (staleness 8) with max_staleness 2: 'drop'
    drops it; 'scale' applies it as a fresh gradient of a quarter its size would be."""
    import torch
    from dist_tlc.transport.messages import Message
    scaled, reference, dropped = (_late_learner(m, accumulate=accumulate) for m in ("scale", "drop", "drop"))
    for core in (scaled, reference, dropped):
        for _ in range(8):  # one update per pass, whatever accumulate
            assert core.on_message(_gradient(core.updates, 100 + core.updates)) is None
            core.update()
        assert core.updates == 8
    late = _gradient(0, 7)
    assert dropped.on_message(late) == "stale" and dropped.updates == 8
    assert scaled.on_message(late) is None
    quarter = Message("gradients", "run", 0, 8, {}, {k: v * np.float32(0.25) for k, v in late.arrays.items()})
    assert reference.on_message(quarter) is None
    scaled.update(), reference.update()
    assert scaled.updates == reference.updates == 9
    for k, v in _params(scaled).items():
        assert torch.equal(v, _params(reference)[k]), k
    assert late.arrays["bias"].tolist() == _gradient(0, 7).arrays["bias"].tolist(), "the message is not changed"
    assert scaled.metrics()["train/late_weight_mean"] == pytest.approx((8 * 1.0 + 0.25) / 9)
    assert "train/late_weight_mean" in scaled.metric_names and "train/late_weight_mean" not in dropped.metric_names


def test_within_max_staleness_scale_is_drop_bit_for_bit_and_past_the_limit_it_drops():
    import torch
    scaled, dropped = _late_learner("scale", max_staleness=2, limit=5), _late_learner("drop", max_staleness=2)
    for core in (scaled, dropped):
        for version in (0, 0, 1, 0):  # staleness 0, 1, 1, 3 ... in turn as the version advances
            core.on_message(_gradient(version, version + 3))
    # the last one was 3 versions old: dropped by 'drop', applied at 2/3 by 'scale'
    assert dropped.updates == 3 and scaled.updates == 4
    a, b = _late_learner("scale", max_staleness=2), _late_learner("drop", max_staleness=2)
    for version in (0, 1, 1, 2, 3):  # every one within max_staleness
        assert a.on_message(_gradient(version, version)) is None and b.on_message(_gradient(version, version)) is None
    for k, v in _params(a).items():
        assert torch.equal(v, _params(b)[k]), k
    _advance(scaled, 6)
    assert scaled.on_message(_gradient(0, 1)) == "stale", "10 versions old, past staleness_limit 5"
    assert scaled.on_message(_gradient(scaled.updates + 1, 1)) == "future_version"


def test_late_gradients_is_checked():
    from dist_tlc.config import ConfigError, load_config
    with pytest.raises(ConfigError, match="a3c.late_gradients"):
        load_config(None, {"a3c.late_gradients": "keep"})
    with pytest.raises(ConfigError, match="max_staleness must be at least 1"):
        load_config(None, {"a3c.late_gradients": "scale", "a3c.max_staleness": 0})
    with pytest.raises(ConfigError, match="staleness_limit"):
        load_config(None, {"a3c.late_gradients": "scale", "a3c.max_staleness": 8, "a3c.staleness_limit": 4})
