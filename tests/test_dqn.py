import numpy as np
import pytest
import torch

from dist_tlc.algos.dqn import (
    NStepAccumulator,
    apex_epsilons,
    dqn_loss,
    initial_priorities,
    td_targets,
)


def test_apex_epsilons():
    assert apex_epsilons(1) == [0.4]
    eps = apex_epsilons(8)
    assert len(eps) == 8
    assert eps[0] == pytest.approx(0.4)
    assert eps[-1] == pytest.approx(0.4 ** 8)
    assert eps[1] == pytest.approx(0.4 ** 2)  # 1 + 7*1/7 = 2
    assert all(a > b for a, b in zip(eps, eps[1:]))
    with pytest.raises(ValueError, match="n_actors"):
        apex_epsilons(0)


def _run(acc, rewards, last_flag, explicit_next=True):
    out = []
    for t, r in enumerate(rewards):
        last = t == len(rewards) - 1
        kw = {"next_obs_ref": t + 1} if explicit_next else {}
        out += acc.push(t, action=10 + t, reward=r, done=last and last_flag == "done",
                        truncated=last and last_flag == "trunc", **kw)
    return out


@pytest.mark.parametrize("explicit_next", [True, False])
def test_nstep_episode_ending_in_done(explicit_next):
    g = 0.5
    acc = NStepAccumulator(n=3, gamma=g)
    out = _run(acc, [1.0, 2.0, 3.0, 4.0, 5.0], "done", explicit_next)
    # obs refs are step indices; obs after step 4 is ref 5 (or ref 4 as placeholder when implicit)
    term_next = 5 if explicit_next else 4
    expected = [
        (0, 10, 1 + 0.5 * 2 + 0.25 * 3, 0.125, 3, False),  # 2.75
        (1, 11, 2 + 0.5 * 3 + 0.25 * 4, 0.125, 4, False),  # 4.5
        (2, 12, 3 + 0.5 * 4 + 0.25 * 5, 0.125, term_next, True),  # 6.25
        (3, 13, 4 + 0.5 * 5, 0.25, term_next, True),  # 6.5
        (4, 14, 5.0, 0.5, term_next, True),
    ]
    assert [tuple(tr) for tr in out] == expected  # gamma=0.5: exact in binary floats
    assert out[0].n_step_return == 2.75 and out[2].done and not out[1].done
    assert len(acc) == 0


def test_nstep_emits_as_soon_as_next_known():
    acc = NStepAccumulator(n=2, gamma=0.9)
    assert acc.push(0, 0, 1.0, False, next_obs_ref=1) == []
    out = acc.push(1, 0, 1.0, False, next_obs_ref=2)
    assert len(out) == 1 and out[0].next_obs_ref == 2
    # implicit mode lags one push
    acc = NStepAccumulator(n=2, gamma=0.9)
    assert acc.push(0, 0, 1.0, False) == [] and acc.push(1, 0, 1.0, False) == []
    out = acc.push(2, 0, 1.0, False)
    assert len(out) == 1 and out[0].obs_ref == 0 and out[0].next_obs_ref == 2


def test_nstep_truncation_bootstraps():
    acc = NStepAccumulator(n=3, gamma=0.5)
    out = _run(acc, [1.0, 2.0], "trunc")
    # both flushed with done=False, bootstrapping from the final next obs (ref 2)
    assert [tuple(tr) for tr in out] == [(0, 10, 2.0, 0.25, 2, False), (1, 11, 2.0, 0.5, 2, False)]
    with pytest.raises(ValueError, match="next_obs_ref"):
        NStepAccumulator(3, 0.5).push(0, 0, 1.0, done=False, truncated=True)


def test_nstep_reset_drops_partial():
    acc = NStepAccumulator(n=3, gamma=0.5)
    acc.push(0, 0, 1.0, False, next_obs_ref=1)
    acc.push(1, 0, 1.0, False, next_obs_ref=2)
    acc.reset()
    assert len(acc) == 0
    out = acc.push(100, 0, 7.0, True, next_obs_ref=101)
    assert [tuple(tr) for tr in out] == [(100, 0, 7.0, 0.5, 101, True)]


def test_td_targets_plain_vs_double():
    rewards = torch.tensor([1.0, 2.0])
    discounts = torch.tensor([0.5, 0.25])
    dones = torch.tensor([False, True])
    q_t = torch.tensor([[1.0, 4.0], [3.0, 8.0]])
    q_o = torch.tensor([[5.0, 0.0], [0.0, 1.0]])
    plain = td_targets(rewards, discounts, dones, q_t)
    # a* = argmax q_t = 1 -> 1 + 0.5*4 = 3 ; terminal -> 2
    assert torch.allclose(plain, torch.tensor([3.0, 2.0]))
    double = td_targets(rewards, discounts, dones, q_t, q_o, double=True)
    # a* = argmax q_o = 0 -> 1 + 0.5*1 = 1.5
    assert torch.allclose(double, torch.tensor([1.5, 2.0]))
    with pytest.raises(ValueError, match="next_q_online"):
        td_targets(rewards, discounts, dones, q_t, double=True)


def test_dqn_loss_weights_and_huber():
    q = torch.tensor([[0.0, 1.0], [2.0, 0.0]], requires_grad=True)
    actions = torch.tensor([1, 0])
    targets = torch.tensor([1.5, 5.0])  # td = [0.5, 3.0]
    loss, td = dqn_loss(q, actions, targets)
    # huber: 0.5*0.25 = 0.125 ; 3 - 0.5 = 2.5 -> mean 1.3125
    assert float(loss.detach()) == pytest.approx(1.3125)
    assert torch.allclose(td, torch.tensor([0.5, 3.0])) and not td.requires_grad
    loss_w, _ = dqn_loss(q, actions, targets, weights=torch.tensor([1.0, 0.2]))
    assert float(loss_w.detach()) == pytest.approx((0.125 + 0.2 * 2.5) / 2)  # 0.3125
    loss_sq, _ = dqn_loss(q, actions, targets, weights=torch.tensor([0.0, 1.0]), huber=False)
    assert float(loss_sq.detach()) == pytest.approx(0.5 * 9 / 2)
    loss_w.backward()
    # d loss / d q[0,1] = -0.5 * 1 / 2 ; d / d q[1,0] = -1 (clipped) * 0.2 / 2
    assert torch.allclose(q.grad, torch.tensor([[0.0, -0.25], [-0.1, 0.0]]))


def test_initial_priorities_numpy_and_torch():
    q_s = np.array([[1.0, 2.0], [0.0, 3.0]])
    q_next = np.array([[4.0, 1.0], [9.0, 9.0]])
    args = (np.array([1, 0]), np.array([1.0, 2.0]), np.array([0.5, 0.5]), np.array([False, True]))
    # |1 + 0.5*4 - 2| = 1 ; |2 - 0| = 2 (terminal)
    pri = initial_priorities(q_s, *args, q_next)
    assert pri.dtype == np.float32 and np.allclose(pri, [1.0, 2.0])
    pri_t = initial_priorities(torch.tensor(q_s), *[torch.tensor(a) for a in args], torch.tensor([4.0, 9.0]))
    assert np.allclose(pri_t, [1.0, 2.0])
