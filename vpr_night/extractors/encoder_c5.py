"""`ours-c5`, `ours-c5-fn`, `md2-c5`: the depth encoders' last stage (cnv-5 = layer4), flattened.

ours-c5 describes day images with F_d and night images with F_n (paper Sec. 4.4, Fig. 5); ours-c5-fn uses
F_n for both and md2-c5 F_d for both (no adaptation). Monodepth2's input normalisation lives in the encoder.
Descriptor size 512 (H/32) (W/32) for ResNet18: 65,536 at 256x512 (the paper's 512x8x16), 4,096 at 64x128;
L2-normalised.

F_n comes from a night-encoder run (`--night-model`), F_d from a day-depth run (`--day-model`, defaulting to
the day model the night run was trained from); frames are cut to the runs' crop (one crop for both) first.
"""

from __future__ import annotations

from pathlib import Path

from adfa.core.errors import UserError
from adfa.core.run_kinds import DAY_DEPTH, MONODEPTH2, NIGHT_ENCODER
from adfa.core.runs import RunDir, weights_source
from vpr_night.extractors import DOMAINS, BaseExtractor, file_fingerprint

NIGHT_KINDS = {NIGHT_ENCODER: "adfa train-night"}
DAY_KINDS = {DAY_DEPTH: "adfa train-day", MONODEPTH2: "adfa import-monodepth2"}


def _run_id(run_dir: Path) -> str:
    run = RunDir(run_dir)
    return f"{run.info()['kind']} {file_fingerprint(run.require_checkpoint())}"


class Extractor(BaseExtractor):
    # the encoder that describes images of each domain: "day" = F_d, "night" = F_n
    default_conf = {"day": "day", "night": "night"}
    choices = {"day": DOMAINS, "night": DOMAINS}

    def __init__(self, conf, ctx, encoders: dict | None = None):
        """`encoders` {"day": F_d, "night": F_n} built by the caller (random ones in a benchmark) instead of
        the runs of `ctx`."""
        super().__init__(conf, ctx)
        if encoders is None:
            from adfa.inference.predictor import load_predictor

            self.runs = runs = self._runs(ctx)
            self.crop = self._crop(runs)
            encoders = {which: load_predictor(run, ctx.device).encoder.eval() for which, run in runs.items()}
            self.ids = {which: _run_id(run) for which, run in runs.items()}
            self.weights = ", ".join(f"{'F_d' if which == 'day' else 'F_n'} {weights_source(run)}"
                                     for which, run in sorted(runs.items()))
        else:
            self.runs, self.ids, self.weights = {}, {}, "encoders given by the caller"
        self.encoders = encoders

    def _runs(self, ctx) -> dict[str, Path]:
        """The run folders of the encoders the conf uses: {"day": F_d's run, "night": F_n's run}."""
        conf = self.conf
        needs = {conf["day"], conf["night"]}
        runs: dict[str, Path] = {}
        if "night" in needs:
            if ctx.night_model is None:
                raise UserError(f"{conf['method']} needs F_n: pass --night-model RUN (an `adfa train-night` run)")
            runs["night"] = Path(ctx.night_model)
            RunDir(ctx.night_model).require_kind("--night-model", NIGHT_KINDS)
        if "day" in needs:
            day, flag = ctx.day_model, "--day-model"
            if day is None and ctx.night_model is not None:
                night = RunDir(ctx.night_model)
                night.require_kind("--night-model", NIGHT_KINDS)
                day, flag = night.day_model(), f"the day model of --night-model {ctx.night_model}:"
            if day is None:
                raise UserError(f"{conf['method']} needs F_d: pass --day-model RUN (an `adfa train-day` run)")
            runs["day"] = Path(day)
            RunDir(day).require_kind(flag, DAY_KINDS)
        return runs

    def _crop(self, runs: dict[str, Path]) -> str | None:
        """The crop preset the runs' encoders were trained on, one for both."""
        crops = {which: RunDir(run).crop() for which, run in runs.items()}
        if len(set(crops.values())) > 1:
            raise UserError(f"{self.conf['method']}: F_d ({runs['day']}) sees the crop {crops['day'] or 'none'}, F_n "
                            f"({runs['night']}) the crop {crops['night'] or 'none'}; pass a --day-model of F_n's crop")
        return next(iter(crops.values()))

    def fingerprint(self):
        return {"weights": self.weights, "ids": self.ids, "day": self.conf["day"], "night": self.conf["night"]}

    def features(self, images, domain):
        return self.encoders[self.conf[domain]](images)[-1]
