"""`ours-vlad`, `ours-gem` and their controls `md2-vlad`, `md2-gem`: a pooling head trained by day on F_d's conv5
(baselines.vpr.heads, `vpr-night train-baseline --method ours-vlad|ours-gem`), applied to the conv5 of the
encoder of each domain as ours-c5 routes them (vpr_night.extractors.encoder_c5): ours-* F_d by day and F_n by night,
so the head sees at night the features F_n was trained to give F_d's; md2-* F_d for both.

The head comes from `--weights ours-vlad=FILE` (or ours-gem=FILE; both methods of a head read the same file) and
must have been trained on the F_d it is used with: a head whose recorded F_d weights (their sha256) differ from
this F_d's is refused, naming the file. The head runs in float32. Descriptors: vlad K * 512 through WPCA to at most
4096 dimensions (fewer where it was fitted on fewer frames), gem 512; L2-normalised.
"""

from __future__ import annotations

from pathlib import Path

from adfa.core.errors import UserError
from adfa.core.paths import expand
from adfa.core.runs import weights_source
from baselines.vpr.heads import HEADS
from vpr_night.extractors import encoder_c5, file_fingerprint

LABELS = {"vlad": "NetVLAD", "gem": "GeM"}


class Extractor(encoder_c5.Extractor):
    # head: the trained head of --weights ours-<head>=FILE; day / night: the encoder of each domain (encoder_c5)
    default_conf = {**encoder_c5.Extractor.default_conf, "head": "vlad"}
    choices = {**encoder_c5.Extractor.choices, "head": HEADS}

    def __init__(self, conf, ctx):
        super().__init__(conf, ctx)
        from adfa.core.fileio import state_digest
        from baselines.vpr.heads import load_head

        head, name = self.conf["head"], f"ours-{self.conf['head']}"
        path = ctx.weights.get(name)
        if path is None:
            raise UserError(f"{self.conf['method']} needs a trained {LABELS[head]} head: pass --weights {name}=FILE "
                            f"(vpr-night train-baseline --method {name} --day-model RUN writes one)")
        self.head, record = load_head(Path(path))
        if record["head"] != head:
            raise UserError(f"--weights {name}={path}: holds a {record['head']} head, not a {head} one")
        if record["day_encoder_sha256"] != state_digest(self.encoders["day"].state_dict()):
            trained_on = expand(record["day_model"], Path(path).parent)
            raise UserError(f"{path}: a head trained on the F_d of {trained_on}, not on this F_d ({self.runs['day']}):"
                            f" train one on it (vpr-night train-baseline --method {name} --day-model "
                            f"{self.runs['day']})")
        self.head.to(ctx.device)
        self._head_id = file_fingerprint(Path(path))
        self.weights += f", {LABELS[head]} head {weights_source(path)}"

    def fingerprint(self):
        return {**super().fingerprint(), "head": self._head_id}

    def features(self, images, domain):
        import torch

        conv5 = super().features(images, domain)
        with torch.autocast(conv5.device.type, enabled=False):
            return self.head(conv5.float())
