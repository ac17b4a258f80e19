"""SSIM, photometric error, minimum reprojection with auto-masking, edge-aware smoothness."""

import numpy as np
import torch

from adfa.losses.photometric import min_reprojection, photometric_error, smoothness_loss, ssim_dissimilarity


def _naive_ssim(x, y):
    """Per-pixel (1 - SSIM)/2 with explicit 3x3 windows over a reflection-padded image (one channel)."""
    xp, yp = np.pad(x, 1, mode="reflect"), np.pad(y, 1, mode="reflect")
    out = np.zeros_like(x)
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            a, b = xp[i:i + 3, j:j + 3], yp[i:i + 3, j:j + 3]
            mx, my = a.mean(), b.mean()
            sx, sy, sxy = (a * a).mean() - mx**2, (b * b).mean() - my**2, (a * b).mean() - mx * my
            s = (2 * mx * my + 1e-4) * (2 * sxy + 9e-4) / ((mx**2 + my**2 + 1e-4) * (sx + sy + 9e-4))
            out[i, j] = np.clip((1 - s) / 2, 0, 1)
    return out


def test_ssim_matches_explicit_windows_for_every_candidate():
    gen = torch.Generator().manual_seed(0)
    y = torch.rand(2, 3, 6, 7, generator=gen, dtype=torch.float64)
    x = torch.rand(3, 2, 3, 6, 7, generator=gen, dtype=torch.float64)
    got = ssim_dissimilarity(x, y)
    for k in range(3):
        for b in range(2):
            for c in range(3):
                np.testing.assert_allclose(got[k, b, c].numpy(), _naive_ssim(x[k, b, c].numpy(), y[b, c].numpy()),
                                           atol=1e-10)
    assert ssim_dissimilarity(y.unsqueeze(0), y).abs().max() < 1e-12


def test_photometric_error_mixes_ssim_and_l1():
    gen = torch.Generator().manual_seed(1)
    y, x = torch.rand(1, 3, 5, 5, generator=gen), torch.rand(2, 1, 3, 5, 5, generator=gen)
    pe = photometric_error(x, y)
    want = 0.85 * ssim_dissimilarity(x, y).mean(2) + 0.15 * (x - y).abs().mean(2)
    torch.testing.assert_close(pe, want)
    assert pe.shape == (2, 1, 5, 5)
    torch.testing.assert_close(photometric_error(x, y, alpha=0), (x - y).abs().mean(2))


def test_min_reprojection_automask():
    reproj = torch.tensor([[[[0.2, 0.5]]], [[[0.3, 0.4]]]])  # (S=2, B=1, H=1, W=2)
    ident = torch.tensor([[[[0.1, 0.9]]], [[[0.8, 0.9]]]])
    best, mask = min_reprojection(reproj, ident)
    torch.testing.assert_close(best, torch.tensor([[[0.1, 0.4]]]), atol=1e-4, rtol=0)
    assert mask.tolist() == [[[False, True]]]  # a static pixel (identity wins) is masked out
    best, mask = min_reprojection(reproj, None)
    torch.testing.assert_close(best, torch.tensor([[[0.2, 0.4]]]))
    assert mask.all()


def test_min_reprojection_noise_breaks_ties_between_equal_errors():
    torch.manual_seed(0)
    equal = torch.full((2, 1, 8, 8), 0.5)
    _, mask = min_reprojection(equal, equal.clone())
    assert 0 < mask.float().mean() < 1


def test_smoothness_is_scale_invariant_and_edge_aware():
    disp = torch.ones(1, 1, 8, 8)
    disp[..., 4:] = 2.0  # a vertical disparity edge
    flat = torch.zeros(1, 3, 8, 8)
    edge = flat.clone()
    edge[..., 4:] = 1.0  # an image edge at the same place
    assert smoothness_loss(torch.full((1, 1, 8, 8), 0.3), flat) == 0
    torch.testing.assert_close(smoothness_loss(disp * 7, flat), smoothness_loss(disp, flat))
    assert smoothness_loss(disp, edge) < 0.5 * smoothness_loss(disp, flat)
