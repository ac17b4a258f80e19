"""CycleGAN's ResNet generator (Zhu et al. 2017, after Johnson et al. 2016): c7s1-k, d2k, d4k, n x R4k, u2k, uk,
c7s1-3 with instance norm, reflection padding and a tanh output in [-1, 1]."""

from __future__ import annotations

from torch import Tensor, nn


def _conv_block(in_ch: int, out_ch: int, kernel: int, stride: int = 1, pad: int = 0) -> list[nn.Module]:
    layers: list[nn.Module] = [nn.ReflectionPad2d(pad)] if pad else []
    return layers + [nn.Conv2d(in_ch, out_ch, kernel, stride, padding=0 if pad else 1), nn.InstanceNorm2d(out_ch),
                     nn.ReLU(inplace=True)]


class ResidualBlock(nn.Module):
    def __init__(self, channels: int):
        super().__init__()
        self.body = nn.Sequential(*_conv_block(channels, channels, 3, pad=1), nn.ReflectionPad2d(1),
                                  nn.Conv2d(channels, channels, 3), nn.InstanceNorm2d(channels))

    def forward(self, x: Tensor) -> Tensor:
        return x + self.body(x)


class ResnetGenerator(nn.Module):
    """Image-to-image translator; `ngf` base width, `n_blocks` residual blocks (9 at 256 px, 6 at 128 px)."""

    def __init__(self, ngf: int = 64, n_blocks: int = 9, channels: int = 3):
        super().__init__()
        layers = _conv_block(channels, ngf, 7, pad=3)
        layers += _conv_block(ngf, 2 * ngf, 3, stride=2) + _conv_block(2 * ngf, 4 * ngf, 3, stride=2)
        layers += [ResidualBlock(4 * ngf) for _ in range(n_blocks)]
        for width in (4 * ngf, 2 * ngf):
            layers += [nn.ConvTranspose2d(width, width // 2, 3, stride=2, padding=1, output_padding=1),
                       nn.InstanceNorm2d(width // 2), nn.ReLU(inplace=True)]
        layers += [nn.ReflectionPad2d(3), nn.Conv2d(ngf, channels, 7), nn.Tanh()]
        self.net = nn.Sequential(*layers)

    def forward(self, x: Tensor) -> Tensor:
        """(B, 3, H, W) in [-1, 1], H and W multiples of 4 -> the translated image, same size, in [-1, 1]."""
        return self.net(x)
