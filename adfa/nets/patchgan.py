"""PatchGAN discriminators: fully convolutional, one logit per patch of the input (Isola et al. 2017).

Two uses:
- `feature_discriminator(channels, stage)`: ADFA's D_i (paper Sec. 3.2), one per encoder stage cnv-i, telling
  day features F_d(I_d) from night features F_n(I_n). It returns an m x n grid of logits; sigmoid(logit) is the
  paper's probability of "day" for that patch.
- `image_discriminator()`: the 70x70 PatchGAN of pix2pix/CycleGAN for RGB images.

The paper gives no discriminator architecture. Ours follow pix2pix (4x4 stride-2 convs, LeakyReLU 0.2, widths
doubling) and are sized per stage: the first width is the stage's channel count (capped), and a stage is
downsampled until its grid reaches 1/16 of the image (cnv-5, already at 1/32, is not downsampled), so every
D_i sees patches of a similar image extent; each has at least two hidden layers. Feature discriminators use no
normalisation: instance norm would remove the per-channel mean and scale of a feature map, which is the first
thing that tells night from day.
"""

from __future__ import annotations

from collections.abc import Sequence

from torch import Tensor, nn

#: Stride of each encoder stage cnv-1..cnv-5 (conv1, layer1..layer4 of a ResNet) relative to the image.
STAGE_STRIDES = (2, 4, 8, 16, 32)
#: The grid stride the feature discriminators bring each stage to (where the stage allows).
GRID_STRIDE = 16


class PatchDiscriminator(nn.Module):
    """Convs of the given widths and strides (4x4 where stride 2), LeakyReLU 0.2, then a conv to 1 logit map.

    `norm` ("instance" or "none") applies to every layer but the first, as in pix2pix. `stride1_kernel` is the
    kernel of stride-1 layers: 4 for the 70x70 image PatchGAN, 3 (size-preserving) for small feature maps.
    """

    def __init__(self, in_channels: int, widths: Sequence[int], strides: Sequence[int], norm: str = "instance",
                 stride1_kernel: int = 4):
        super().__init__()
        if len(widths) != len(strides) or not widths:
            raise ValueError("widths and strides must be non-empty and of one length")
        if norm not in ("instance", "none"):
            raise ValueError(f"norm must be 'instance' or 'none', not {norm!r}")
        layers: list[nn.Module] = []
        prev = in_channels
        for i, (width, stride) in enumerate(zip(widths, strides, strict=True)):
            kernel = 4 if stride == 2 else stride1_kernel
            layers.append(nn.Conv2d(prev, width, kernel, stride, padding=1, bias=norm == "none" or i == 0))
            if norm == "instance" and i > 0:
                layers.append(nn.InstanceNorm2d(width))
            layers.append(nn.LeakyReLU(0.2, inplace=True))
            prev = width
        layers.append(nn.Conv2d(prev, 1, stride1_kernel, 1, padding=1))
        self.net = nn.Sequential(*layers)

    def forward(self, x: Tensor) -> Tensor:
        """(B, C, H, W) -> (B, 1, m, n) logits, one per patch."""
        return self.net(x)


def receptive_field(disc: PatchDiscriminator) -> int:
    """Side in input pixels of the patch that one output logit sees."""
    field, jump = 1, 1
    for layer in disc.net:
        if isinstance(layer, nn.Conv2d):
            field += (layer.kernel_size[0] - 1) * jump
            jump *= layer.stride[0]
    return field


def image_discriminator(in_channels: int = 3, width: int = 64) -> PatchDiscriminator:
    """The 70x70 PatchGAN of pix2pix/CycleGAN: C64-C128-C256-C512 (instance norm), then a 1-channel conv."""
    return PatchDiscriminator(in_channels, [width, 2 * width, 4 * width, 8 * width], [2, 2, 2, 1])


def feature_discriminator(channels: int, stage: int, max_width: int = 256) -> PatchDiscriminator:
    """D_i for encoder stage `stage` (1..5 = cnv-1..cnv-5) with `channels` feature channels."""
    if not 1 <= stage <= len(STAGE_STRIDES):
        raise ValueError(f"stage must be 1..{len(STAGE_STRIDES)}, not {stage}")
    n_down = 0
    stride = STAGE_STRIDES[stage - 1]
    while stride * 2 ** n_down < GRID_STRIDE:
        n_down += 1
    n_flat = max(1, 2 - n_down)  # at least two hidden layers in all
    widths = [min(channels * 2 ** min(k, n_down), max_width) for k in range(1, n_down + n_flat + 1)]
    return PatchDiscriminator(channels, widths, [2] * n_down + [1] * n_flat, norm="none", stride1_kernel=3)


def build_discriminators(num_ch_enc: Sequence[int], stages: Sequence[int], max_width: int = 256) -> nn.ModuleDict:
    """One D_i per adapted stage, keyed "cnv<i>"; `num_ch_enc` lists the channels of the encoder's five stages."""
    return nn.ModuleDict({f"cnv{s}": feature_discriminator(num_ch_enc[s - 1], s, max_width) for s in stages})
