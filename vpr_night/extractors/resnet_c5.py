"""`obj-c5` (ResNet50, torchvision weights) and `sem-c5` (RefineNet's ResNet101 encoder): layer4 flattened.

Descriptor size 2048 (H/32) (W/32): 262,144 at 256x512, 16,384 at 64x128. ImageNet normalisation inside the
encoder; L2 normalisation of the flattened map. The same encoder describes day and night images. Without a
weights file (and always for the `-untrained` controls) the network is torchvision's random initialisation
under a fixed seed, so that cached descriptors and indices stay valid between runs.
"""

from __future__ import annotations

import torch

from adfa.core.runs import weights_source
from vpr_night.extractors import BaseExtractor, file_fingerprint


class Extractor(BaseExtractor):
    # depth 50: ResNet50 (obj-c5), 101: RefineNet's ResNet101 (sem-c5); untrained: the random-init control,
    # whatever weights file is given; seed: of the random initialisation
    default_conf = {"depth": 50, "untrained": False, "seed": 0}
    choices = {"depth": (50, 101)}

    def __init__(self, conf, ctx):
        super().__init__(conf, ctx)
        conf = self.conf
        path = None if conf["untrained"] else ctx.weights.get(conf["method"])
        seed = conf["seed"]
        with torch.random.fork_rng():
            torch.manual_seed(seed)
            if conf["depth"] == 50:
                from baselines.vpr.obj_c5 import resnet50_encoder

                self.encoder, self.weights = resnet50_encoder(path)
            else:
                from baselines.vpr.refinenet import resnet101_encoder

                self.encoder, self.weights = resnet101_encoder(path)
        self.weights = weights_source(path, self.weights) if path else f"random init (seed {seed})"
        self._id = file_fingerprint(path) if path else f"seed {seed}"
        self.encoder.to(ctx.device)

    def fingerprint(self):
        return {"weights": self.weights, "id": self._id, "depth": self.conf["depth"]}

    def features(self, images, domain):
        return self.encoder(images)[-1]
