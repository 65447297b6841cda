import numpy as np
import pytest
import torch

from model import losses
from model.network import PVRED
from model.rotations_torch import expmap_to_quat
from pvred_blender.core.engine import position_embedding


def test_position_embedding_is_eq7():
    d = 96
    P = position_embedding(np.arange(1, 76), d)
    assert P.shape == (75, d)
    for t in (1, 10, 75):
        for i in range(1, d // 2 + 1):  # 1-based as in the paper
            w = t / 10000 ** (2 * i / d)
            assert P[t - 1, 2 * i - 1] == pytest.approx(np.sin(w))  # p_t(2i), 1-based -> column 2i-1
            assert P[t - 1, 2 * i - 2] == pytest.approx(np.cos(w))  # p_t(2i-1)
    assert position_embedding(np.arange(1, 4), 9).shape == (3, 9)  # odd dimension: ceil(d/2) pairs, cut


def small_net(**kw):
    torch.manual_seed(0)
    return PVRED(12, 16, **kw).eval()


def test_switch_input_sizes():
    assert small_net().cell.input_weights.in_features == 36
    assert small_net(use_velocity=False).cell.input_weights.in_features == 24
    assert small_net(use_position=False).cell.input_weights.in_features == 24
    residual_gru = small_net(use_velocity=False, use_position=False)
    assert residual_gru.cell.input_weights.in_features == 12


def test_decoder_feeds_back_its_velocity_every_step():
    """Algorithm 1 line 11: v_{t+1} = x_{t+1} - x_t at every decoder step (the official code feeds 0)."""
    net = small_net()
    seen = []
    orig = net.cell.forward
    net.cell.forward = lambda inputs, h: (seen.append(inputs.detach().clone()), orig(inputs, h))[1]
    obs = torch.randn(2, 10, 12) * 0.3
    with torch.no_grad():
        out = net(obs, 5)
    assert len(seen) == 5  # the decoder steps (the encoder uses step() on precomputed inputs)
    xs = [obs[:, -1]] + [out[:, k] for k in range(5)]
    for k, inp in enumerate(seen):
        torch.testing.assert_close(inp[:, :12], xs[k])                        # pose input
        prev = obs[:, -2] if k == 0 else xs[k - 1]
        torch.testing.assert_close(inp[:, 12:24], xs[k] - prev)               # velocity input
        assert inp[:, 12:24].abs().sum() > 0
    # residual decoder: each prediction is the previous pose plus a velocity (Eq. 9)
    assert torch.allclose(out[:, 0] - obs[:, -1], seen[1][:, 12:24], atol=1e-6)


def test_encoder_and_decoder_share_one_cell_and_predictions_feed_back():
    net = small_net()
    assert sum(isinstance(m, torch.nn.Linear) for m in net.modules()) == 4
    obs = torch.randn(1, 10, 12) * 0.3
    with torch.no_grad():
        a = net(obs, 6)
        b = net(obs, 3)
    torch.testing.assert_close(a[:, :3], b)  # predicting longer does not change earlier frames


def test_active_mask_keeps_zero_dims_zero():
    mask = np.ones(12, dtype=bool)
    mask[[1, 5, 7]] = False
    net = PVRED(12, 16, active_mask=mask).eval()
    obs = torch.randn(3, 10, 12) * 0.3
    obs[:, :, [1, 5, 7]] = 0
    with torch.no_grad():
        out = net(obs, 8)
    assert torch.all(out[:, :, [1, 5, 7]] == 0)


def test_dropout_only_in_training():
    net = PVRED(12, 16, dropout=0.5)
    obs = torch.randn(2, 10, 12)
    net.train()
    assert not torch.equal(net(obs, 4), net(obs, 4))
    net.eval()
    with torch.no_grad():
        assert torch.equal(net(obs, 4), net(obs, 4))


def test_losses(rng):
    pred = torch.tensor(rng.normal(size=(4, 5, 12)) * 0.5)
    tgt = torch.tensor(rng.normal(size=(4, 5, 12)) * 0.5)
    qp, qg = expmap_to_quat(pred.reshape(4, 5, 4, 3)), expmap_to_quat(tgt.reshape(4, 5, 4, 3))
    assert losses.qt_l1(pred, tgt).item() == pytest.approx((qp - qg).abs().mean().item())
    assert losses.qt_l1(tgt, tgt).item() == pytest.approx(0.0, abs=1e-12)
    assert losses.expmap_l1(pred, tgt).item() == pytest.approx((pred - tgt).abs().mean().item())
    assert losses.expmap_l2(pred, tgt).item() == pytest.approx(((pred - tgt) ** 2).mean().item())
    # the same rotation written as e and as the flipped exp map e - 2 pi e/|e|
    e = torch.tensor([[[0.0, 0.0, 3.1]]])
    flipped = e - 2 * np.pi * e / e.norm()
    assert losses.qt_l1(e, flipped).item() > 0.4
    assert losses.qt_l1_sign(e, flipped).item() == pytest.approx(0.0, abs=1e-6)
    assert losses.qt_l1_sign(pred, tgt).item() <= losses.qt_l1(pred, tgt).item() + 1e-12
    with pytest.raises(ValueError):
        losses.get_loss("nope")


def test_qt_loss_gradient_flows(rng):
    net = small_net()
    net.train()
    obs = torch.randn(2, 10, 12) * 0.3
    loss = losses.qt_l1(net(obs, 4), torch.randn(2, 4, 12) * 0.3)
    loss.backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in net.parameters())
