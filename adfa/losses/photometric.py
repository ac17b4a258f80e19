"""Self-supervised photometric losses of the day model (Monodepth2's, which the paper trains F_d, G_d with).

pe(I_a, I_b) = alpha/2 (1 - SSIM(I_a, I_b)) + (1 - alpha) |I_a - I_b|_1, alpha = 0.85, SSIM over 3x3
windows with reflection padding; per-pixel minimum over the source frames; auto-masking by letting the
unwarped sources (plus a 1e-5 Gaussian tie-breaker) compete in the same minimum; edge-aware smoothness
|d_x d*| e^-|d_x I| + |d_y d*| e^-|d_y I| on the mean-normalised disparity d* = d / mean(d).
"""

from __future__ import annotations

import torch

SSIM_C1 = 0.01**2
SSIM_C2 = 0.03**2


def _sum3(x: torch.Tensor, dim: int, transpose: bool = False) -> torch.Tensor:
    """x[i-1] + x[i] + x[i+1] along `dim` with reflection at the ends (x[-1] = x[1], x[n] = x[n-2]); with
    `transpose`, the adjoint of that linear map (the reflected terms fold back onto x[1] and x[n-2]).

    The interior sums are two passes over the flat contiguous memory, shifted by the stride of `dim`; the
    two ends, where the shifts wrap into the neighbouring row or image, are then overwritten.
    """
    x = x.contiguous()
    n, shift = x.shape[dim], x.stride(dim)
    out = torch.empty_like(x)
    flat, out_flat = x.view(-1), out.view(-1)
    torch.add(flat[:-shift], flat[shift:], out=out_flat[shift:])
    out_flat[:shift] = flat[:shift]
    out_flat[:-shift] += flat[shift:]
    first, second, last, second_last = (x.narrow(dim, i, 1) for i in (0, 1, n - 1, n - 2))
    if transpose:  # M^T: x[0] + x[1] and x[n-2] + x[n-1] at the ends, x[0] and x[n-1] once more inwards
        torch.add(first, second, out=out.narrow(dim, 0, 1))
        torch.add(last, second_last, out=out.narrow(dim, n - 1, 1))
        out.narrow(dim, 1, 1).add_(first)
        out.narrow(dim, n - 2, 1).add_(last)
    else:  # M: x[0] + 2 x[1] and 2 x[n-2] + x[n-1] at the ends
        torch.add(first, second, alpha=2, out=out.narrow(dim, 0, 1))
        torch.add(last, second_last, alpha=2, out=out.narrow(dim, n - 1, 1))
    return out


def _local_means(x: torch.Tensor, transpose: bool = False) -> torch.Tensor:
    """3x3 box means M x with reflection padding over the last two axes; M^T x with `transpose`.

    Separable sums of shifted views: on CPU ~4x faster than the reflection-padded depthwise convolution,
    whose backward was the largest kernel of the training step after the networks' convolutions.
    """
    return _sum3(_sum3(x, -2, transpose), -1, transpose).mul_(1 / 9)


class _PhotometricError(torch.autograd.Function):
    """pe per pixel and channel, alpha (1 - SSIM) / 2 + (1 - alpha) |x - y| with the SSIM term clamped to [0, 1],
    and its gradient written out: a few passes over memory forward and backward instead of autograd's ~60
    (the elementwise loss, not the networks, bounded the bf16 training step).

    With the local means a = mu_x, b = mu_y, p = E[x^2], q = E[y^2], r = E[xy] (Wang et al. 2004, eq. 13):
    A1 = 2ab + C1, A2 = 2(r - ab) + C2, B1 = a^2 + b^2 + C1, B2 = (p - a^2) + (q - b^2) + C2,
    S = A1 A2 / (B1 B2) and
    dS/da = 2 [b (A2 - A1) + a S (B1 - B2)] / (B1 B2),  dS/dp = -S B1 / (B1 B2),  dS/dr = 2 A1 / (B1 B2),
    dL/dx = M^T g_a + 2 x M^T g_p + y M^T g_r + (1 - alpha) sign(x - y) g  (M the box filter).
    The target y is a constant.
    """

    @staticmethod
    def forward(ctx, x: torch.Tensor, y: torch.Tensor, alpha: float) -> torch.Tensor:
        c = x.shape[2]
        mu_y, yy = _local_means(torch.cat([y, y * y], dim=1)).split(c, dim=1)
        stats = torch.empty(*x.shape[:2], 3 * c, *x.shape[3:], dtype=x.dtype, device=x.device)
        mu_x, xx, xy = stats.split(c, dim=2)
        mu_x.copy_(x)
        torch.mul(x, x, out=xx)
        torch.mul(x, y, out=xy)
        mu_x, xx, xy = _local_means(stats).split(c, dim=2)
        ab = mu_x * mu_y
        a1 = ab.mul(2).add_(SSIM_C1)
        a2 = xy.sub_(ab).mul_(2).add_(SSIM_C2)
        aa = mu_x * mu_x
        b1 = aa + (mu_y * mu_y + SSIM_C1)
        b2 = xx.sub_(aa).add_(yy - mu_y * mu_y + SSIM_C2)
        inv = (b1 * b2).reciprocal_()
        s = (a1 * a2).mul_(inv)
        d = (1 - s).mul_(0.5)
        lo, hi = torch.aminmax(d)
        ctx.alpha, ctx.clamped = alpha, bool(lo < 0 or hi > 1)  # (1 - S) / 2 leaves [0, 1] only by rounding
        ctx.save_for_backward(x, y, mu_x, mu_y, a1, a2, b1, b2, inv, s, d)
        pe = d.clamp(0, 1)
        if alpha == 1:
            return pe
        return pe.mul_(alpha).add_(torch.sub(x, y).abs_(), alpha=1 - alpha)

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[torch.Tensor, None, None]:
        x, y, mu_x, mu_y, a1, a2, b1, b2, inv, s, d = ctx.saved_tensors
        c, alpha = x.shape[2], ctx.alpha
        inside = torch.where((d >= 0) & (d <= 1), grad, 0) if ctx.clamped else grad
        n = torch.mul(inside, inv).mul_(-alpha)  # 2 alpha dL/dS / (B1 B2)
        grads = torch.empty(*x.shape[:2], 3 * c, *x.shape[3:], dtype=x.dtype, device=x.device)
        g_a, g_p, g_r = grads.split(c, dim=2)
        torch.sub(a2, a1, out=g_a).mul_(mu_y).addcmul_(torch.sub(b1, b2).mul_(mu_x), s).mul_(n)
        torch.mul(n, s, out=g_p).mul_(b1).mul_(-0.5)
        torch.mul(n, a1, out=g_r)
        m_a, m_p, m_r = _local_means(grads, transpose=True).split(c, dim=2)
        dx = torch.addcmul(m_a, x, m_p, value=2).addcmul_(m_r, y)
        if alpha != 1:
            dx.addcmul_(torch.sub(x, y).sign_(), grad, value=1 - alpha)
        return dx, None, None


def _constant_target(y: torch.Tensor) -> None:
    if y.requires_grad and torch.is_grad_enabled():
        raise ValueError("the photometric target is a constant here (no gradient); detach it")


def ssim_dissimilarity(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """(1 - SSIM) / 2 clamped to [0, 1], per pixel and channel, with gradients for x only.

    x: (K, B, C, H, W), K candidate images per target; y: (B, C, H, W), the target, whose local statistics are
    computed once for all K candidates.
    """
    _constant_target(y)
    return _PhotometricError.apply(x, y, 1.0)


def photometric_error(pred: torch.Tensor, target: torch.Tensor, alpha: float = 0.85) -> torch.Tensor:
    """pe per pixel: pred (K, B, 3, H, W), target (B, 3, H, W) -> (K, B, H, W); gradients for pred only."""
    _constant_target(target)
    if alpha == 0:
        return (pred - target).abs().mean(dim=2)
    return _PhotometricError.apply(pred, target, alpha).mean(dim=2)


def min_reprojection(reprojection: torch.Tensor, identity: torch.Tensor | None,
                     noise: float = 1e-5) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-pixel minimum over sources (Monodepth2 eq. 4) with auto-masking (its eq. 5 as a joint minimum).

    reprojection, identity: (S, B, H, W) errors of the warped and the unwarped source frames. Returns the
    (B, H, W) minimum and the (B, H, W) boolean mask of pixels where a warped frame won (auto-mask).
    """
    if identity is None:
        return reprojection.min(dim=0).values, torch.ones_like(reprojection[0], dtype=torch.bool)
    identity = identity + noise * torch.randn_like(identity)
    best, idx = torch.cat([identity, reprojection]).min(dim=0)
    return best, idx >= identity.shape[0]


def smoothness_loss(disp: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Edge-aware smoothness of the mean-normalised disparity: disp (B, 1, H, W), image (B, 3, H, W)."""
    disp = disp / (disp.mean(dim=(2, 3), keepdim=True) + 1e-7)
    grad_disp_x = (disp[..., :, :-1] - disp[..., :, 1:]).abs()
    grad_disp_y = (disp[..., :-1, :] - disp[..., 1:, :]).abs()
    grad_img_x = (image[..., :, :-1] - image[..., :, 1:]).abs().mean(1, keepdim=True)
    grad_img_y = (image[..., :-1, :] - image[..., 1:, :]).abs().mean(1, keepdim=True)
    return (grad_disp_x * torch.exp(-grad_img_x)).mean() + (grad_disp_y * torch.exp(-grad_img_y)).mean()
