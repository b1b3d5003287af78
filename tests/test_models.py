import numpy as np
import pytest
import torch

from dist_tlc.models import (
    ActorCritic,
    PaperCNN,
    QNetwork,
    SNNTorso,
    assign_grads,
    build_model,
    grads_to_arrays,
    load_arrays,
    state_to_arrays,
)


def _frames(b=2, size=128, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (b, 4, size, size), dtype=torch.uint8, generator=g)


def test_paper_cnn_param_count_by_hand():
    # conv1: 4*16*8*8 + 16 = 4112; out (128-8)/4+1 = 31
    # conv2: 16*32*4*4 + 32 = 8224; out floor((31-4)/2)+1 = 14 -> flatten 32*14*14 = 6272
    # fc:    6272*256 + 256 = 1605888
    # total  4112 + 8224 + 1605888 = 1618224
    cnn = PaperCNN(in_channels=4)
    assert sum(p.numel() for p in cnn.parameters()) == 1618224
    assert cnn.out_dim == 256


def test_camera_shapes_actor_critic_and_q():
    torch.manual_seed(0)
    ac = build_model("actor_critic", (4, 128, 128), n_actions=4)
    logits, value = ac(_frames())
    assert logits.shape == (2, 4) and value.shape == (2,)
    q = build_model("q", (4, 128, 128), n_actions=3, dueling=True)
    assert q(_frames()).shape == (2, 3)


def test_camera_other_square_size_and_too_small():
    cnn = PaperCNN(in_channels=4, input_size=36)  # 36 -> 8 -> 3 spatial
    assert cnn(_frames(size=36)).shape == (2, 256)
    with pytest.raises(ValueError, match="input_size"):
        PaperCNN(input_size=20)
    with pytest.raises(ValueError, match="obs"):
        cnn(_frames(size=40))


def test_uint8_scaled_by_255():
    cnn = PaperCNN(in_channels=4, input_size=36)
    x = _frames(size=36)
    assert torch.allclose(cnn(x), cnn(x.float()))  # same result: both divided by 255 inside
    # x/255 is not the identity: passing pre-scaled floats gives a different output
    assert not torch.allclose(cnn(x), cnn(x.float() / 255.0))


def test_vector_shapes():
    torch.manual_seed(0)
    net = build_model("actor_critic", (12,), n_actions=4)
    assert isinstance(net.torso, SNNTorso) and net.torso.out_dim == 64
    logits, value = net(torch.rand(5, 12))
    assert logits.shape == (5, 4) and value.shape == (5,)
    q = build_model("q", (12,), n_actions=4, hidden=32)
    assert q(torch.rand(5, 12)).shape == (5, 4)
    # 12*32+32 + 32*4+4 = 416 + 132
    assert sum(p.numel() for p in q.parameters()) == 548


def test_build_model_bad_arguments():
    with pytest.raises(ValueError, match="no torso"):
        build_model("q", (4, 12), 4)  # neither frames nor a flat vector
    with pytest.raises(ValueError, match="head"):
        build_model("pi", (12,), 4)
    with pytest.raises(ValueError, match="dueling"):
        build_model("actor_critic", (12,), 4, dueling=True)
    with pytest.raises(ValueError, match=r"\(stack, S, S\)"):
        build_model("q", (4, 128, 64), 4)


def test_dueling_identity():
    torch.manual_seed(0)
    net = QNetwork(SNNTorso(6), n_actions=3, dueling=True)
    x = torch.rand(7, 6)
    h = net.torso(x)
    v, a = net.value(h), net.advantage(h)
    q = net(x)
    assert torch.allclose(q, v + a - a.mean(dim=1, keepdim=True))
    # mean over actions of Q equals V
    assert torch.allclose(q.mean(dim=1), v.squeeze(1), atol=1e-6)


def test_deterministic_init():
    torch.manual_seed(3)
    a = state_to_arrays(build_model("q", (4, 64, 64), 3))
    torch.manual_seed(3)
    b = state_to_arrays(build_model("q", (4, 64, 64), 3))
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_arrays_round_trip_gives_identical_outputs():
    torch.manual_seed(0)
    src = build_model("actor_critic", (4, 64, 64), 4)
    torch.manual_seed(1)
    dst = build_model("actor_critic", (4, 64, 64), 4)
    x = _frames(size=64)
    assert not torch.allclose(src(x)[0], dst(x)[0])
    arrays = state_to_arrays(src)
    assert all(a.dtype == np.float32 and a.flags.c_contiguous for a in arrays.values())
    load_arrays(dst, arrays)
    for s, d in zip(src(x), dst(x)):
        assert torch.equal(s, d)
    # arrays are copies: training src afterwards does not change what was sent
    with torch.no_grad():
        next(src.parameters()).add_(1.0)
    load_arrays(dst, arrays)
    assert not torch.equal(src(x)[0], dst(x)[0])


def test_load_arrays_strict_mismatch():
    net = build_model("q", (6,), 3)
    arrays = state_to_arrays(net)
    bad = dict(arrays)
    bad["q.weight"] = np.zeros((4, 64), dtype=np.float32)
    with pytest.raises(ValueError, match="q.weight"):
        load_arrays(net, bad)
    missing = dict(arrays)
    del missing["q.bias"]
    with pytest.raises(ValueError, match="missing.*q.bias"):
        load_arrays(net, missing)
    extra = dict(arrays, bogus=np.zeros(1, dtype=np.float32))
    with pytest.raises(ValueError, match="unexpected.*bogus"):
        load_arrays(net, extra)


def test_grads_round_trip_and_zeros_for_unused():
    torch.manual_seed(0)
    net = ActorCritic(SNNTorso(6), n_actions=3)
    _, value = net(torch.rand(4, 6))
    value.sum().backward()  # the policy head gets no gradient
    grads = grads_to_arrays(net)
    assert np.all(grads["policy.weight"] == 0) and np.any(grads["value.weight"] != 0)
    other = ActorCritic(SNNTorso(6), n_actions=3)
    assign_grads(other, grads)
    for (name, p) in other.named_parameters():
        assert np.array_equal(p.grad.numpy(), grads[name])
    bad = dict(grads, **{"value.bias": np.zeros(2, dtype=np.float32)})
    with pytest.raises(ValueError, match="value.bias"):
        assign_grads(other, bad)
