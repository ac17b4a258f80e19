"""`vpr-night train-baseline`: NetVLAD, Obj-C5's ResNet50 or Sem-C5's ResNet101 trained for its own task on
the town's day traverses, when no published weights are at hand, and the pooling heads of ours-vlad / ours-gem on
a day model's F_d (each trainer in `baselines.vpr`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

from adfa.data.bad_input import FrameOptions, skip_summary
from vpr_night.methods import HEAD_TRAININGS, confs

METHODS = ("nv", "obj-c5", "sem-c5", *HEAD_TRAININGS)   # the heads train on F_d's conv5: --day-model


@dataclasses.dataclass(frozen=True)
class BaselineSettings:
    """One baseline's training: `method` (METHODS) into the run folder `out`, on `traverses`, scored during
    training on `val_traverse` (default: day-val; nv and the heads: queries of night-val-query-by-day against
    `val_database`), the town's validation streets, which no test or place-recognition frame drives. The heads
    (HEAD_TRAININGS) train on the F_d of `day_model`, which no other method takes."""

    method: str
    out: Path
    traverses: tuple[str, ...] = ("day-train", "day-train-2")
    val_traverse: str | None = None
    val_database: str = "day-val-ref"
    profile: str = "demo"
    steps: int | None = None      # obj-c5, sem-c5: override the profile's
    vgg16: Path | None = None     # nv: start from this torchvision VGG16 state_dict
    seed: int = 0
    resume: bool = False
    device: str = "cpu"
    frames: FrameOptions = FrameOptions()
    stop_at_plateau: bool | None = None  # the stopping and selection rule's switches (None: the profile's)
    select_best: bool | None = None
    day_model: Path | None = None  # the heads: the day-depth run whose F_d they pool

    @property
    def stopping(self) -> dict[str, bool | None]:
        return {"stop_at_plateau": self.stop_at_plateau, "select_best": self.select_best}


def _traverses(names, s: BaselineSettings, problems: list):
    """The traverses `names`, opened with the frame options; what each leaves out is added to `problems`."""
    from adfa.data import Traverse, resolve_traverse

    traverses = [Traverse(resolve_traverse(name, s.profile), **s.frames.keywords()) for name in names]
    problems.extend(t.problems for t in traverses)
    return traverses


def _vpr_frames(s: BaselineSettings, problems: list):
    """(the training traverses' frames, (validation queries, database)) as place recognition samples them."""
    from adfa.data import resolve_traverse
    from vpr_night.frames import traverse_frames
    from vpr_night.settings import PROFILES as VPR_PROFILES

    vpr = VPR_PROFILES[s.profile]

    def frames(name):
        chosen = traverse_frames(resolve_traverse(name, s.profile), vpr.spacing_m, **s.frames.keywords())
        problems.append(chosen.problems)
        return chosen

    validation = (frames(s.val_traverse or "night-val-query-by-day"), frames(s.val_database))
    return [frames(t) for t in s.traverses], validation, (vpr.height, vpr.width)


def _train_netvlad(s: BaselineSettings, problems: list) -> Path:
    from adfa.core.config import override
    from baselines.vpr.netvlad_train import PROFILES, train_netvlad

    train, validation, size = _vpr_frames(s, problems)
    return train_netvlad(train, s.out, size, override(PROFILES[s.profile], **s.stopping), s.profile, s.vgg16,
                         s.device, validation=validation, seed=s.seed, resume=s.resume)


def _train_head(s: BaselineSettings, problems: list) -> Path:
    from adfa.core.config import override
    from baselines.vpr.head_train import PROFILES, train_head

    train, validation, size = _vpr_frames(s, problems)
    cfg = override(PROFILES[confs[s.method]["head"]][s.profile], **s.stopping)
    return train_head(train, s.out, s.day_model, size, cfg, s.profile, s.device, validation=validation, seed=s.seed,
                      resume=s.resume)


def check_day_model(s: BaselineSettings) -> None:
    """A head needs a day-depth run (`--day-model`), which no other method takes; UserError otherwise."""
    from adfa.core.errors import UserError
    from adfa.core.runs import RunDir
    from vpr_night.extractors.encoder_c5 import DAY_KINDS

    if s.method in HEAD_TRAININGS and s.day_model is None:
        raise UserError(f"--method {s.method} trains a head on F_d's conv5: pass --day-model RUN (an `adfa "
                        "train-day` run; the head then serves ours-* and md2-* with that F_d)")
    if s.method not in HEAD_TRAININGS and s.day_model is not None:
        raise UserError(f"--day-model is for the heads on F_d ({', '.join(HEAD_TRAININGS)}); --method {s.method} "
                        "trains its own network")
    if s.day_model is not None:
        RunDir(s.day_model).require_kind("--day-model", DAY_KINDS)


def _train_supervised(s: BaselineSettings, problems: list) -> Path:
    from adfa.core.config import override, select_profile
    from adfa.core.preprocessing import Preprocessing
    from adfa.core.runs import RunDir
    from baselines.vpr.supervised import train_supervised

    train = _traverses(s.traverses, s, problems)
    held_out = _traverses([s.val_traverse or "day-val"], s, problems)
    if s.method == "obj-c5":
        from baselines.vpr.obj_c5_train import PROFILES, collect_crops, object_task

        chosen = select_profile(PROFILES, s.profile)
        data, config = chosen.data, override(chosen.train, steps=s.steps, **s.stopping)
        task = object_task(collect_crops(train, data.max_frames, data, "object crops"),
                           collect_crops(held_out, data.val_frames, data, "held-out crops"), config, s.seed)
        settings, size = {"crops": dataclasses.asdict(data)}, (data.crop_size, data.crop_size)
    else:
        from baselines.vpr.sem_c5_train import PROFILES, collect_frames, segmentation_task

        chosen = select_profile(PROFILES, s.profile)
        data, config = chosen.data, override(chosen.train, steps=s.steps, **s.stopping)
        task = segmentation_task(collect_frames(train, data.max_frames, data.size, "labelled frames"),
                                 collect_frames(held_out, data.val_frames, data.size, "held-out frames"), data,
                                 config, s.seed)
        settings, size = {"segmentation": dataclasses.asdict(data)}, data.size
    inputs = {"traverses": [str(t.path) for t in train], "val_traverse": str(held_out[0].path)}
    preprocessing = Preprocessing(size, normalisation="imagenet").to_dict()
    return train_supervised(RunDir(s.out), task, config, inputs, settings, preprocessing, s.profile,
                            seed=s.seed, resume=s.resume, device=s.device)


def train_baseline(s: BaselineSettings, log: Callable[[str], None] = print) -> Path:
    """Train the baseline `s` asks for; returns its weights file (for `--weights METHOD=FILE`)."""
    check_day_model(s)
    problems: list = []
    trainer = _train_netvlad if s.method == "nv" else _train_head if s.method in HEAD_TRAININGS else _train_supervised
    path = trainer(s, problems)
    log(f"{s.method}: {path}\nuse it with: --weights {s.method}={path}")
    if s.frames.skip_bad:
        log(skip_summary(problems))
    return path
