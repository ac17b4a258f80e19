"""The hand-written gradient of SSIM and of the photometric error (adfa.losses.photometric) against autograd through the
textbook formulas."""

import pytest
import torch
import torch.nn.functional as F

from adfa.losses.photometric import SSIM_C1, SSIM_C2, _local_means, photometric_error, ssim_dissimilarity


def _autograd_ssim(x, y):
    """(1 - SSIM) / 2 by autograd: five reflection-padded 3x3 average pools (Monodepth2's SSIM module)."""
    k, b, c, h, w = x.shape
    x, y = x.reshape(k * b, c, h, w), y.repeat(k, 1, 1, 1)

    def mean(t):
        return F.avg_pool2d(F.pad(t, (1, 1, 1, 1), mode="reflect"), 3, 1)

    mu_x, mu_y = mean(x), mean(y)
    sigma_x, sigma_y, sigma_xy = mean(x * x) - mu_x**2, mean(y * y) - mu_y**2, mean(x * y) - mu_x * mu_y
    num = (2 * mu_x * mu_y + SSIM_C1) * (2 * sigma_xy + SSIM_C2)
    den = (mu_x**2 + mu_y**2 + SSIM_C1) * (sigma_x + sigma_y + SSIM_C2)
    return ((1 - num / den) / 2).clamp(0, 1).view(k, b, c, h, w)


def _inputs(dtype, shape=(3, 2, 3, 6, 7)):
    gen = torch.Generator().manual_seed(0)
    x = torch.rand(shape, generator=gen, dtype=dtype)
    y = torch.rand(shape[1:], generator=gen, dtype=dtype)
    return x, y


def _autograd_pe(x, y):
    """Monodepth2's pe: 0.85 SSIM term + 0.15 L1, channel means of each."""
    return 0.85 * _autograd_ssim(x, y).mean(2) + 0.15 * (x - y).abs().mean(2)


FUNCTIONS = [(ssim_dissimilarity, _autograd_ssim), (photometric_error, _autograd_pe)]


@pytest.mark.parametrize("fn", [f for f, _ in FUNCTIONS], ids=["ssim", "pe"])
def test_gradient_passes_gradcheck(fn):
    x, y = _inputs(torch.float64)
    assert torch.autograd.gradcheck(lambda x: fn(x, y), (x.requires_grad_(),))


@pytest.mark.parametrize("fn, reference", FUNCTIONS, ids=["ssim", "pe"])
@pytest.mark.parametrize("dtype, tol", [(torch.float64, 1e-12), (torch.float32, 2e-5)])
def test_value_and_gradient_match_autograd(fn, reference, dtype, tol):
    x, y = _inputs(dtype, (4, 2, 3, 16, 24))
    weights = torch.rand(x.shape[:2] + x.shape[3:], generator=torch.Generator().manual_seed(1), dtype=dtype)
    results = []
    for f in (fn, reference):
        leaf = x.clone().requires_grad_()
        out = f(leaf, y)
        (out.view(*weights.shape[:2], -1, *weights.shape[2:]).mean(2) * weights).sum().backward()  # per-pixel
        results.append((out, leaf.grad))
    (got, got_grad), (want, want_grad) = results
    torch.testing.assert_close(got, want, atol=tol, rtol=0)
    torch.testing.assert_close(got_grad, want_grad, atol=tol, rtol=tol)


def test_box_filter_transpose_is_the_adjoint():
    gen = torch.Generator().manual_seed(2)
    x, g = torch.rand(2, 2, 3, 5, 9, generator=gen, dtype=torch.float64)
    assert torch.dot(_local_means(x).flatten(), g.flatten()).item() == pytest.approx(
        torch.dot(x.flatten(), _local_means(g, transpose=True).flatten()).item(), rel=1e-12)


def test_photometric_error_needs_a_constant_target():
    x, y = _inputs(torch.float32)
    with pytest.raises(ValueError, match="constant"):
        photometric_error(x, y.requires_grad_())
    with torch.no_grad():
        assert photometric_error(x, y).shape == (3, 2, 6, 7)


def test_identical_images_have_zero_error_and_gradient():
    """SSIM is stationary at x = y, where rounding can push (1 - S) / 2 just below 0 (the clamped branch)."""
    y = _inputs(torch.float32, (1, 2, 3, 32, 32))[0][0]
    x = y.unsqueeze(0).clone().requires_grad_()
    pe = photometric_error(x, y)
    pe.sum().backward()
    assert pe.abs().max() < 1e-6 and x.grad.abs().max() < 1e-4


def _day_batch(b=2, h=64, w=128):
    gen = torch.Generator().manual_seed(4)  # no near-ties in the per-pixel minimum (there the two may pick apart)
    K = torch.tensor([[0.58 * w, 0, 0.5 * w, 0], [0, 1.92 * h, 0.5 * h, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    K = K.expand(b, 4, 4).contiguous()
    color = torch.rand(b, 3, 3, h, w, generator=gen)
    disps = [torch.rand(b, 1, h // 2**s, w // 2**s, generator=gen).mul_(0.5).add_(0.05).requires_grad_()
             for s in range(4)]
    poses = torch.eye(4).repeat(2, b, 1, 1)
    poses[0, :, :3, 3], poses[1, :, :3, 3] = torch.tensor([0.02, 0.0, -0.05]), torch.tensor([-0.03, 0.01, 0.06])
    return {"color": color, "K": K, "inv_K": torch.linalg.inv(K)}, disps, poses.requires_grad_()


def test_day_loss_and_gradients_equal_the_monodepth2_pattern_step(monkeypatch):
    """The batched train-day loss (all scales and sources in one warp and one photometric call) against the
    scale-by-scale, source-by-source Monodepth2 pattern, in float32: value and gradients within 1e-5."""
    from adfa.train_day.config import TrainDayConfig
    from adfa.train_day.step import day_loss
    from benchmarks.bench_train import peer_loss

    monkeypatch.setattr(torch, "randn_like", torch.zeros_like)  # no tie-breaking noise: the two draw it apart
    batch, disps, poses = _day_batch()
    ours, _ = day_loss(disps, poses, batch, TrainDayConfig())
    ours_grads = torch.autograd.grad(ours, [*disps, poses])
    peer = peer_loss(disps, {1: poses[0], 2: poses[1]}, batch, noise=0.0)
    peer_grads = torch.autograd.grad(peer, [*disps, poses])
    torch.testing.assert_close(ours, peer, rtol=1e-5, atol=0)
    for a, b in zip(ours_grads, peer_grads, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5 * b.abs().max().item())
