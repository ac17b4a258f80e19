"""`nv` (VGG16 + NetVLAD 64 clusters + whitening PCA, 4096-d) and `nv-c5` (the same VGG16's conv5_3, flattened).

Weights: a Patch-NetVLAD `.pth.tar` from a local file (`--weights nv=FILE`, used by both methods); without
one, NetVLAD is trained here on the day-train traverses (baselines.vpr.netvlad_train), starting from ImageNet VGG16
if `--weights vgg16=FILE` is given, else from random init. ImageNet normalisation (torchvision). nv-c5 is
conv5_3 before ReLU, 512 (H/16) (W/16)-d (131,072 at 128x256), L2-normalised; nv is L2-normalised WPCA output
(4096-d, or fewer when WPCA was fitted on fewer frames).
"""

from __future__ import annotations

from adfa.core.errors import UserError
from adfa.core.runs import weights_source
from vpr_night.extractors import BaseExtractor, file_fingerprint


class Extractor(BaseExtractor):
    # wpca: NetVLAD + whitening PCA (nv); conv5: VGG16's conv5_3 (nv-c5)
    default_conf = {"output": "wpca"}
    choices = {"output": ("wpca", "conv5")}

    def __init__(self, conf, ctx, model=None):
        """`model`: a NetVLAD network built by the caller (a random one in a benchmark) instead of the weights
        file of `ctx` or one trained here."""
        super().__init__(conf, ctx)
        if model is not None:
            self.model, self.weights, self._id = model, "network given by the caller", ""
            return
        from baselines.vpr.netvlad import load_patchnetvlad

        path = ctx.weights.get("nv") or self._train()
        self.weights = weights_source(path, f"Patch-NetVLAD file {path.name}")
        self.model = load_patchnetvlad(path).to(ctx.device).eval()
        if self.conf["output"] == "wpca" and not hasattr(self.model, "WPCA"):
            raise UserError(f"{path}: has no WPCA layer; nv needs one (nv-c5 does not)")
        self._id = file_fingerprint(path)

    def _train(self):
        from baselines.vpr.netvlad_train import PROFILES, train_netvlad

        if self.ctx.train_frames is None:
            raise UserError("nv/nv-c5 without --weights nv=FILE train NetVLAD on the town's day-train traverses, "
                            "which are not available here; pass --train-traverse or a Patch-NetVLAD checkpoint")
        frames = self.ctx.train_frames()
        vgg = self.ctx.weights.get("vgg16")
        cfg = PROFILES[self.ctx.profile]
        run_dir = self.ctx.workdir / "netvlad-train"
        return train_netvlad(frames, run_dir, self.ctx.size, cfg, self.ctx.profile, vgg, self.ctx.device,
                             resume=True)  # the workdir's own NetVLAD: continued or reused

    def fingerprint(self):
        return {"weights": self.weights, "id": self._id, "output": self.conf["output"]}

    def features(self, images, domain):
        if self.conf["output"] == "conv5":
            return self.model.conv5(images)
        return self.model(images)
