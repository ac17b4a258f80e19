"""CycleGAN (Zhu et al. 2017): the night -> day translator of the paper's Table 1 "Cycle-GAN" row.

Domain A is night, B is day. G_A: night -> day (the translator the cascade uses), G_B: day -> night. D_A judges
day images (real vs G_A's), D_B night images, each the 70x70 PatchGAN (`adfa.nets.patchgan.image_discriminator`).
Losses as the CycleGAN paper and its reference code: least-squares GAN, cycle consistency weighted 10,
identity loss weighted 0.5 x 10, discriminators trained on a history of 50 generated images at half weight;
Adam 2e-4, betas (0.5, 0.999), constant for the first half of the steps and decaying linearly to 0 after.
Images are in [-1, 1] inside; `to_gan`/`from_gan` convert from and to the toolkit's [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from adfa.core.config import profile_table, require_at_least, require_betas, require_positive
from adfa.core.precision import autocast
from adfa.nets.patchgan import image_discriminator
from adfa.training.stopping import StoppingSettings
from baselines.depth.cyclegan_generator import ResnetGenerator


@dataclass(frozen=True)
class CycleGANConfig(StoppingSettings):
    steps: int = 600
    batch_size: int = 1  # CycleGAN's
    lr: float = 2e-4
    betas: tuple[float, float] = (0.5, 0.999)
    ngf: int = 16
    ndf: int = 16
    n_blocks: int = 6
    lambda_cycle: float = 10.0
    lambda_identity: float = 0.5  # times lambda_cycle
    pool_size: int = 50
    amp: bool = True  # bfloat16 autocast of the networks on CUDA and bf16-capable CPUs (adfa.core.precision)
    log_every: int = 10
    checkpoint_every: int = 100
    keep_checkpoints: int = 1  # the newest checkpoints kept (adfa.core.runs)
    num_workers: int = 0

    def validate(self) -> CycleGANConfig:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        require_at_least(self, 1, "steps", "batch_size", "ngf", "ndf", "n_blocks", "log_every", "checkpoint_every",
                         "keep_checkpoints")
        require_at_least(self, 0, "lambda_cycle", "lambda_identity", "pool_size", "num_workers")
        require_positive(self, "lr")
        require_betas(self.betas)
        return self


PROFILES = profile_table(
    tiny=CycleGANConfig(steps=4, ngf=4, ndf=4, n_blocks=1, pool_size=3, log_every=2, checkpoint_every=2),
    # a narrow generator at 64x128, ~2.6 steps/s on the 2-core CPU: 400 steps (~2.6 min) keep the demo within
    # its 20 minutes (600 steps took 3.8 min)
    demo=CycleGANConfig(steps=400, ngf=16, ndf=16, n_blocks=6),
    # ADFA's 8,000 steps, at CycleGAN's batch of 1 (8,000 images a side), validated and stopped by the rule
    # (adfa.training.stopping). ADFA's 64,000 samples would cost ~12 h here: a width-16 step at batch 1 takes
    # 0.65 s on the 2-core AMD EPYC of 2026-12-22, batch 4 or 8 no less per image (2.1 and 4.1 s: `python -m
    # benchmarks.step_times cyclegan --width 16 --batch B`), and the step is 78% convolutions (`python -m
    # benchmarks.profile_steps --steps-of cyclegan --batch-size 1`); the 5-hour study affords ~1.5 h. The demo's
    # widths, since a width-64 step costs ~3x a width-16 one (docs/benchmarks.md)
    reference=CycleGANConfig(steps=8_000, ngf=16, ndf=16, n_blocks=6, log_every=100, checkpoint_every=500),
    # the CycleGAN paper's networks: 9 blocks, width 64; 200 epochs are far more than 60k steps at batch 1
    paper=CycleGANConfig(steps=60_000, ngf=64, ndf=64, n_blocks=9, log_every=100, checkpoint_every=5000,
                         num_workers=4),
)


def to_gan(images: Tensor) -> Tensor:
    return images * 2 - 1


def from_gan(images: Tensor) -> Tensor:
    return ((images + 1) / 2).clamp(0, 1)


def linear_decay_factor(step: int, total_steps: int) -> float:
    """CycleGAN's "linear" policy: 1 for the first half, then down linearly, reaching 1/(n+1) at the end."""
    keep = total_steps // 2
    return 1.0 - max(0, step - keep) / float(total_steps - keep + 1)


def lsgan_loss(logits: Tensor, real: bool) -> Tensor:
    """Least-squares GAN loss (Mao et al. 2017): mean (D(x) - 1)^2 for real targets, mean D(x)^2 for fake."""
    return F.mse_loss(logits, torch.full_like(logits, 1.0 if real else 0.0))


class ImagePool:
    """A history of generated images (Shrivastava et al. 2017): once full, each new image is swapped with
    probability 1/2 for a stored one, which the discriminator sees instead."""

    def __init__(self, size: int, seed: int):
        self.size = size
        self.images: list[Tensor] = []
        self.generator = torch.Generator().manual_seed(seed)

    def query(self, images: Tensor) -> Tensor:
        if self.size == 0:
            return images
        out = []
        for image in images.detach():
            if len(self.images) < self.size:
                self.images.append(image.clone())
                out.append(image)
            elif torch.rand((), generator=self.generator) < 0.5:
                i = int(torch.randint(self.size, (), generator=self.generator))
                out.append(self.images[i].clone())
                self.images[i] = image.clone()
            else:
                out.append(image)
        return torch.stack(out)

    def state(self) -> dict:
        return {"images": torch.stack(self.images) if self.images else torch.empty(0),
                "rng": self.generator.get_state()}

    def load_state(self, state: dict) -> None:
        self.images = list(state["images"].unbind(0)) if state["images"].numel() else []
        self.generator.set_state(state["rng"])


class CycleGAN(nn.Module):
    """G_A (night -> day), G_B (day -> night), D_A (day), D_B (night)."""

    def __init__(self, config: CycleGANConfig):
        super().__init__()
        self.gen_a = ResnetGenerator(config.ngf, config.n_blocks)
        self.gen_b = ResnetGenerator(config.ngf, config.n_blocks)
        self.disc_a = image_discriminator(width=config.ndf)
        self.disc_b = image_discriminator(width=config.ndf)
        for m in self.modules():  # CycleGAN's "normal" init: N(0, 0.02) weights, zero biases
            if isinstance(m, nn.Conv2d | nn.ConvTranspose2d):
                nn.init.normal_(m.weight, 0.0, 0.02)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

    @torch.no_grad()
    def night_to_day(self, images: Tensor) -> Tensor:
        """Translated images in [0, 1] from night images (B, 3, H, W) in [0, 1]."""
        return from_gan(self.gen_a(to_gan(images)))


class CycleGANStep:
    """One CycleGAN update: both generators on GAN + cycle + identity losses, then both discriminators."""

    def __init__(self, model: CycleGAN, config: CycleGANConfig, seed: int = 0):
        self.model = model
        self.config = config
        gens = list(model.gen_a.parameters()) + list(model.gen_b.parameters())
        discs = list(model.disc_a.parameters()) + list(model.disc_b.parameters())
        self.opt_gen = torch.optim.Adam(gens, lr=config.lr, betas=config.betas)
        self.opt_disc = torch.optim.Adam(discs, lr=config.lr, betas=config.betas)
        self.pool_a = ImagePool(config.pool_size, seed + 1)  # generated day images
        self.pool_b = ImagePool(config.pool_size, seed + 2)  # generated night images

    def set_lr(self, lr: float) -> None:
        for opt in (self.opt_gen, self.opt_disc):
            for group in opt.param_groups:
                group["lr"] = lr

    def train_mode(self) -> None:
        self.model.train()

    def __call__(self, day01: Tensor, night01: Tensor) -> dict[str, float]:
        m, c = self.model, self.config
        real_a, real_b = to_gan(night01), to_gan(day01)
        discs = (m.disc_a, m.disc_b)
        for d in discs:
            d.requires_grad_(False)
        with autocast(c.amp, night01.device):
            fake_b, fake_a = m.gen_a(real_a), m.gen_b(real_b)  # night -> day, day -> night
            rec_a, rec_b = m.gen_b(fake_b), m.gen_a(fake_a)
            gan = lsgan_loss(m.disc_a(fake_b), True) + lsgan_loss(m.disc_b(fake_a), True)
            cycle = F.l1_loss(rec_a, real_a) + F.l1_loss(rec_b, real_b)
            identity = F.l1_loss(m.gen_a(real_b), real_b) + F.l1_loss(m.gen_b(real_a), real_a)
            loss_g = gan + c.lambda_cycle * cycle + c.lambda_identity * c.lambda_cycle * identity
        self.opt_gen.zero_grad(set_to_none=True)
        loss_g.backward()
        self.opt_gen.step()
        for d in discs:
            d.requires_grad_(True)

        with autocast(c.amp, night01.device):
            loss_d_a = 0.5 * (lsgan_loss(m.disc_a(real_b), True)
                              + lsgan_loss(m.disc_a(self.pool_a.query(fake_b)), False))
            loss_d_b = 0.5 * (lsgan_loss(m.disc_b(real_a), True)
                              + lsgan_loss(m.disc_b(self.pool_b.query(fake_a)), False))
        self.opt_disc.zero_grad(set_to_none=True)
        (loss_d_a + loss_d_b).backward()
        self.opt_disc.step()
        return {"loss_g_gan": gan.item(), "loss_cycle": cycle.item(), "loss_identity": identity.item(),
                "loss_g": loss_g.item(), "loss_d_day": loss_d_a.item(), "loss_d_night": loss_d_b.item()}

    def state(self) -> dict:
        return {"model": self.model.state_dict(), "opt_gen": self.opt_gen.state_dict(),
                "opt_disc": self.opt_disc.state_dict(), "pool_a": self.pool_a.state(), "pool_b": self.pool_b.state()}

    def load_state(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        self.opt_gen.load_state_dict(state["opt_gen"])
        self.opt_disc.load_state_dict(state["opt_disc"])
        self.pool_a.load_state(state["pool_a"])
        self.pool_b.load_state(state["pool_b"])
