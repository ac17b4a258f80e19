"""The one-command demo: the paper's two studies on the embedded night town.

Each stage is one toolkit command, built from its settings (`Stage`) and run in-process through its CLI on the
command line those settings render to, so the demo does exactly what a user typing the lines it shows would.
A stage is done when its marker `<workdir>/stages/<name>.done` exists; trainers are
re-entered with `--resume`, so a second run after an interruption continues where the first stopped.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from adfa.core.cli import render_argv
from adfa.core.errors import UserError
from adfa.core.fileio import read_json, write_json, write_text
from adfa.core.paths import default_town_dir
from vpr_night.methods import HEAD_TRAININGS, TRAINED_HEADS
from vpr_night.studies.profiles import DEMO_PROFILES, DemoPlan
from vpr_night.studies.profiles import profile as profile_settings

# The paper's Fig. 5 methods: ours, the unadapted day encoder, NetVLAD and its conv5, ResNet50, RefineNet.
VPR_METHODS = ("ours-c5", "md2-c5", "nv", "nv-c5", "obj-c5", "sem-c5")
# Obj-C5 and Sem-C5 are trained here (vpr-night train-baseline); their random-init networks stay as controls
UNTRAINED_CONTROLS = ("obj-c5-untrained", "sem-c5-untrained")

# the reference study's weights, shipped in the repository
SHIPPED_WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "reference"


@dataclasses.dataclass(frozen=True)
class Stage:
    """One step of the demo: `cli`'s (adfa or vpr-night) `command` with its `settings` (the command's argparse
    dests, in the order shown); `estimate_s` feeds the ETA. `argv`, what the stage runs and the demo shows, is
    rendered from the settings by the command's own parser, so each flag is spelled once, in its command."""

    name: str
    cli: str
    command: str
    settings: Mapping[str, Any]
    estimate_s: float

    @property
    def argv(self) -> tuple[str, ...]:
        return (self.command, *render_argv(stage_parser(self), self.settings))


def stage_parser(stage: Stage):
    """The parser of the stage's command alone."""
    from adfa.cli import parser_of as adfa_parser
    from vpr_night.cli import parser_of as vpr_parser

    return (adfa_parser if stage.cli == "adfa" else vpr_parser)(stage.command)


def _format_duration(seconds: float) -> str:
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes}m{secs:02d}s" if minutes else f"{secs}s"


def _trained(run: Path, **settings: Any) -> dict[str, Any]:
    """A trainer's settings, resuming when its run folder was started by an earlier, interrupted demo."""
    return {**settings, "out": run, "resume": (run / "run.json").exists()}


def _validated(traverse: str, gt: Path, every: int) -> dict[str, Any]:
    """Held-out validation of a trainer on `traverse` against its GT file every `every` steps, the stopping and
    selection rule on (adfa.training.stopping): it stops at its plateau or budget and keeps its best checkpoint."""
    return {"val_traverse": traverse, "val_gt": gt, "val_every": every, "stop_at_plateau": True,
            "select_best": True}


# the town's validation traverses (its own streets): every trainer is validated and selected on them; the test
# traverses are scored once, at the end
VALIDATION = {"day": "day-val", "night": "night-val"}


def _town_stages(profile: str, est: dict[str, float], gt: Path) -> list[Stage]:
    """The town, its day twins and the GT files: night-test, day-test, day-train (the median-depth prior) and
    the validation traverses."""
    town = default_town_dir(profile)
    return [
        Stage("town", "adfa", "make-town", {"profile": profile, "preview": True}, est["town"]),
        Stage("day-twins", "adfa", "make-town", {"profile": profile, "day_twins": True}, est["town"] / 3),
        *[Stage(f"gt-{name}", "adfa", "export-gt", {"traverse": name, "profile": profile,
                                                   "split": town / "splits" / f"{name}.txt",
                                                   "out": gt / f"{name}.npz"}, est["eval"] / 4)
          for name in ("night-test", "day-test", "day-train", *VALIDATION.values())],
    ]


def _training_stages(profile: str, plan: DemoPlan, runs: Path, gt: Path) -> list[Stage]:
    """The day model, ADFA (the shipped pair, first), the night-train day model (the day model's budget) and
    CycleGAN, each validated and selected on the validation traverses; then ADFA's repeats with other seeds."""
    est, every = plan.estimates_s, plan.validate_every
    day_val = _validated(VALIDATION["day"], gt / f"{VALIDATION['day']}.npz", every)
    night_val = _validated(VALIDATION["night"], gt / f"{VALIDATION['night']}.npz", every)
    return [
        Stage("md2-day", "adfa", "train-day", _trained(runs / "md2-day", traverse=["day-train"], profile=profile,
                                                       **day_val), est["train"]),
        # the trivial adaptation: F_d's BatchNorm statistics re-estimated on night-train (rewritten on a rerun)
        Stage("md2-day-adabn", "adfa", "adabn", {"day_model": runs / "md2-day", "traverse": "night-train",
                                                 "profile": profile, "out": runs / "md2-day-adabn",
                                                 "overwrite": True}, est["eval"] / 4),
        Stage("adfa", "adfa", "train-night", _trained(runs / "adfa", day_model=runs / "md2-day", profile=profile,
                                                      **night_val), est["adapt"]),
        Stage("md2-night", "adfa", "train-day", _trained(runs / "md2-night", traverse=["night-train"],
                                                         profile=profile, **night_val), est["train"]),
        Stage("cyclegan", "adfa", "train-cyclegan", _trained(runs / "cyclegan", day_model=runs / "md2-day",
                                                             profile=profile, **night_val), est["cyclegan"]),
        *[Stage(f"adfa-repeat{seed}", "adfa", "train-night", _trained(
            runs / f"adfa-repeat{seed}", day_model=runs / "md2-day", profile=profile, seed=seed, **night_val),
            est["adapt"]) for seed in plan.adfa_seeds[1:]],
    ]


def _baseline_stages(profile: str, est: dict[str, float], runs: Path) -> list[Stage]:
    """NetVLAD, Obj-C5 and Sem-C5 trained for their own task on the day traverses (vpr-night train-baseline),
    validated on the town's validation streets (the command's defaults) under the same rule; then the heads of
    ours-vlad and ours-gem on the day model's F_d."""
    rule = {"profile": profile, "stop_at_plateau": True, "select_best": True}
    return [*[Stage(f"train-{method}", "vpr-night", "train-baseline", _trained(
                runs / f"baseline-{method}", method=method, **rule), est["baseline"])
              for method in ("nv", "obj-c5", "sem-c5")],
            *[Stage(f"train-{method}", "vpr-night", "train-baseline", _trained(
                runs / f"baseline-{method}", method=method, day_model=runs / "md2-day", **rule), est["baseline"])
              for method in HEAD_TRAININGS]]


def _eval(model: Path, traverse: str | Path, gt: Path, row: str, json: Path, profile: str | None = None
          ) -> dict[str, Any]:
    """eval-depth's settings: `model` on `traverse` against `gt`, as table row `row`, into `json`."""
    return {"model": model, "traverse": traverse, "profile": profile, "gt_depths": gt, "name": row, "json": json}


def _other_town_stages(profile: str, plan: DemoPlan, workdir: Path, runs: Path, gt: Path,
                       depth: Path) -> list[Stage]:
    """A town of another seed and the main day model and ADFA on its night-test, which neither was trained on."""
    other_town, est = workdir / "town-seed1", plan.estimates_s
    return [
        Stage("town-seed1", "adfa", "make-town", {"profile": plan.other_town_profile or profile, "seed": 1,
                                                  "out": other_town}, est["town"]),
        Stage("gt-night-test-seed1", "adfa", "export-gt", {
            "traverse": other_town / "night-test", "split": other_town / "splits" / "night-test.txt",
            "out": gt / "night-test-seed1.npz"}, est["eval"] / 4),
        *[Stage(f"seed1-{name}", "adfa", "eval-depth", _eval(
            runs / name, other_town / "night-test", gt / "night-test-seed1.npz", row, depth / f"seed1-{name}.json"),
            est["eval"] / 2) for name, row in (("md2-day", "Monodepth2 (Day)"), ("adfa", "ADFA"))],
    ]


def _full_stages(profile: str, plan: DemoPlan, workdir: Path, runs: Path, gt: Path,
                 depth: Path) -> list[Stage]:
    """The other-town ADFA row, Table 2 and the paired-feature reference."""
    est, other_town, settings = plan.estimates_s, workdir / "town-seed1", profile_settings(profile)

    def train(steps):   # the full-length runs' estimates, in proportion to the steps of these shorter ones
        return est["train"] * (steps or settings.day.steps) / settings.day.steps

    def adapt(steps):
        return est["adapt"] * (steps or settings.night.steps) / settings.night.steps

    return [
        Stage("md2-day-seed1", "adfa", "train-day", _trained(
            runs / "md2-day-seed1", traverse=[other_town / "day-train"], profile=profile,
            steps=plan.other_town_steps), train(plan.other_town_steps)),
        # the paper's ADFA-with-KITTI row: F_d, G_d and the D_i's day features from the other town
        Stage("adfa-other", "adfa", "train-night", _trained(
            runs / "adfa-other", day_model=runs / "md2-day-seed1", day=other_town / "day-train", profile=profile,
            steps=plan.other_town_steps), adapt(plan.other_town_steps)),
        Stage("ablate-stages", "adfa", "ablate-stages", {
            "day_model": runs / "md2-day", "profile": profile, "steps": plan.ablation_steps,
            "gt_depths": gt / "night-test.npz", "out": depth / "ablation"}, 4 * adapt(plan.ablation_steps)),
        Stage("paired", "adfa", "train-night", _trained(
            runs / "paired", objective="paired", day_model=runs / "md2-day", day="night-train-by-day",
            profile=profile, steps=plan.paired_steps), adapt(plan.paired_steps)),
    ]


def _shipped_weight_stages(profile: str, est: dict[str, float], gt: Path, depth: Path) -> list[Stage]:
    """The shipped reference weights (weights/reference/, trained on the reference town) on this profile's
    night-test and day-test, beside the demo's own short training: rows "... (reference weights)"."""
    if not (SHIPPED_WEIGHTS / "manifest.json").exists():
        return []
    runs = (("md2-day", "Monodepth2 (Day)", "day-test"), ("md2-day", "Monodepth2 (Day)", "night-test"),
            ("adfa", "ADFA", "night-test"))
    return [Stage(f"shipped-{name}-{test}", "adfa", "eval-depth", _eval(
        SHIPPED_WEIGHTS / name, test, gt / f"{test}.npz", f"{row} (reference weights)",
        depth / f"shipped-{name}-{test}.json", profile), est["eval"] / 2) for name, row, test in runs]


# the queries' sequences of SeqSLAM matching (issue 24): 10 frames, 20 m of route at the town's 2 m sampling
SEQUENCE_LENGTH = 10


def _vpr_stages(profile: str, plan: DemoPlan, runs: Path, vpr: Path) -> list[Stage]:
    """Place recognition: the references indexed and the queries searched per method, single images and
    sequences of SEQUENCE_LENGTH (METHOD+seqL), under l2, centred on day-train / night-train (--normalize
    center) and centred then whitened (--normalize whiten), the queries' day twins (each method's ceiling), and
    the recall curve."""
    from baselines.vpr.heads import HEAD_FILE

    est = plan.estimates_s
    files = (("nv", "netvlad_wpca.pth.tar"), ("obj-c5", "encoder.pth"), ("sem-c5", "encoder.pth"),
             *((m, HEAD_FILE) for m in HEAD_TRAININGS))
    weights = [f"{m}={runs / f'baseline-{m}' / f}" for m, f in files]
    models = {"method": [*VPR_METHODS, *UNTRAINED_CONTROLS, *TRAINED_HEADS], "day_model": runs / "md2-day",
              "night_model": runs / "adfa", "weights": weights, "profile": profile, "workdir": vpr}
    return [
        Stage("vpr-index", "vpr-night", "index", {"traverse": "day", **models}, est["vpr"]),
        Stage("vpr-query", "vpr-night", "query", {"traverse": "night", **models, "save_matches": 6,
                                                  "sequence": SEQUENCE_LENGTH}, est["vpr"] / 2),
        Stage("vpr-index-center", "vpr-night", "index", {"traverse": "day", **models, "normalize": "center"},
              est["vpr"]),
        Stage("vpr-query-center", "vpr-night", "query", {"traverse": "night", **models, "normalize": "center",
                                                         "sequence": SEQUENCE_LENGTH}, est["vpr"]),
        Stage("vpr-index-whiten", "vpr-night", "index", {"traverse": "day", **models, "normalize": "whiten",
                                                         "whiten_dims": plan.whiten_dims}, est["vpr"] / 2),
        Stage("vpr-query-whiten", "vpr-night", "query", {"traverse": "night", **models, "normalize": "whiten",
                                                         "sequence": SEQUENCE_LENGTH}, est["vpr"] / 2),
        Stage("vpr-query-ceiling", "vpr-night", "query", {"traverse": "night-query-by-day", **models,
                                                          "day_queries": True}, est["vpr"] / 2),
        Stage("recall-curve", "vpr-night", "recall-curve", {"workdir": vpr}, est["vpr"] / 10),
    ]


# the full plan's extra rows a study may go without to fit its budget (`vpr-night demo --without`): their stages
# and what the results lose
OPTIONAL_ROWS = {"adfa-other": (("md2-day-seed1", "adfa-other"), "Table 1's ADFA (other town) row"),
                 "ablation": (("ablate-stages",), "Table 2, the stage ablation"),
                 "paired": (("paired",), "Table 1's paired-features reference row")}


def build_stages(profile: str, workdir: Path, full: bool = False, without: tuple[str, ...] = ()) -> list[Stage]:
    """The demo's stages in order; `full` (always for the reference profile) adds the stage ablation
    (Table 2), the other-town ADFA row and the paired-feature reference, less the OPTIONAL_ROWS named in
    `without`. Table 1 always has the day model on night-test's day twin (the ceiling of any adaptation of the
    night encoder) and the median-depth prior."""
    if profile not in DEMO_PROFILES:
        raise UserError(f"the demo runs the {', '.join(DEMO_PROFILES)} profile, not {profile!r}")
    plan = profile_settings(profile).demo
    full = full or profile == "reference"
    unknown = sorted(set(without) - set(OPTIONAL_ROWS))
    if unknown:
        raise UserError(f"--without {', '.join(unknown)}: the rows a study may go without are "
                        f"{', '.join(OPTIONAL_ROWS)}")
    if without and not full:
        raise UserError(f"--without {', '.join(without)}: drops rows of the full plan, which the {profile} profile "
                        "runs only with --full")
    cut = {name for row in without for name in OPTIONAL_ROWS[row][0]}
    est = plan.estimates_s
    runs, gt, depth, vpr = workdir / "runs", workdir / "gt", workdir / "depth", workdir / "vpr"
    stages = [*_town_stages(profile, est, gt), *_training_stages(profile, plan, runs, gt),
              *_baseline_stages(profile, est, runs),
              Stage("eval-day-test", "adfa", "eval-depth", _eval(
                  runs / "md2-day", "day-test", gt / "day-test.npz", "Monodepth2 (Day)", depth / "day-test.json",
                  profile), est["eval"] / 2),
              Stage("eval-prior", "adfa", "eval-depth", {"prior": gt / "day-train.npz",
                                                         "gt_depths": gt / "night-test.npz", "name": "prior",
                                                         "json": depth / "prior.json"}, est["eval"] / 4),
              *[Stage(f"eval-adfa-repeat{seed}", "adfa", "eval-depth", _eval(
                  runs / f"adfa-repeat{seed}", "night-test", gt / "night-test.npz", f"ADFA (repeat, seed {seed})",
                  depth / f"adfa-repeat{seed}.json", profile), est["eval"] / 2) for seed in plan.adfa_seeds[1:]]]
    if full:
        stages += _other_town_stages(profile, plan, workdir, runs, gt, depth)
    stages += _vpr_stages(profile, plan, runs, vpr)
    # the extra trainings last, so that a run cut short still has the day model, ADFA and place recognition
    if full:
        stages += [s for s in _full_stages(profile, plan, workdir, runs, gt, depth) if s.name not in cut]
    others = {key: runs / name for key, name in (("adfa_other", "adfa-other"), ("paired", "paired"))
              if full and name not in cut}
    stages.append(Stage("compare", "adfa", "compare", {
        "md2_day": runs / "md2-day", "md2_night": runs / "md2-night", "cyclegan": runs / "cyclegan",
        "adabn": runs / "md2-day-adabn",
        "adfa": runs / "adfa", **others, "day_twin": "night-test-by-day", "profile": profile,
        "gt_depths": gt / "night-test.npz", "out": depth}, est["eval"]))
    if profile != "reference":
        stages += _shipped_weight_stages(profile, est, gt, depth)
    return stages


def workdir_profile(workdir: Path) -> tuple[str, Path] | None:
    """(the profile a demo workdir was made with, the file saying so): its demo.json, else (a workdir of before
    demo.json) the `--profile` of its town stage's marker; None when neither tells."""
    record, marker = workdir / "demo.json", workdir / "stages" / "town.done"
    if record.is_file():
        found = read_json(record)
        if not isinstance(found, dict) or not isinstance(found.get("profile"), str):
            raise UserError(f"{record}: not a demo record (a JSON object with the demo's profile)")
        return found["profile"], record
    words = marker.read_text().split() if marker.is_file() else []
    if "--profile" in words[:-1]:
        return words[words.index("--profile") + 1], marker
    return None


def record_cuts(workdir: Path, without: tuple[str, ...]) -> None:
    """Keep in demo.json which OPTIONAL_ROWS this invocation went without (the results say so)."""
    record = workdir / "demo.json"
    write_json(record, {**read_json(record), "without": sorted(without)})


def recorded_cuts(workdir: Path) -> list[str]:
    """What the study's newest invocation went without (`record_cuts`), as the results should say it."""
    record = workdir / "demo.json"
    found = read_json(record).get("without", []) if record.is_file() else []
    return [f"{OPTIONAL_ROWS[row][1]} (`--without {row}`)" for row in found if row in OPTIONAL_ROWS]


def record_profile(workdir: Path, profile: str) -> None:
    """Write `profile` into the workdir's demo.json; a workdir of another profile is refused (its finished
    stages would be taken for this profile's)."""
    found = workdir_profile(workdir)
    if found is not None and found[0] != profile:
        raise UserError(f"--workdir {workdir}: made by the {found[0]!r} profile ({found[1]}), not {profile!r}; "
                        "use another --workdir (the finished stages would be mixed)")
    if found is None or found[1].name != "demo.json":
        write_json(workdir / "demo.json", {"profile": profile})


def _run_cli(stage: Stage) -> None:
    if stage.cli == "adfa":
        from adfa.cli import main
    else:
        from vpr_night.cli import main
    code = main(list(stage.argv))
    if code:
        raise UserError(f"demo stage {stage.name} failed (exit {code}): {stage.cli} {' '.join(stage.argv)}")


def host_record() -> dict[str, Any]:
    """The machine this invocation of the demo runs on: CPU, cores, torch threads, its fp32 matrix-product
    rate measured now (2 products of 2048^2: the hosts' speeds differ by 2x and more from session to session),
    the code's version and the start time."""
    import datetime
    import os

    import torch

    from adfa.core.host import cpu_name, peak_gflops
    from adfa.core.runs import code_version

    return {"started": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "cpu": cpu_name(), "cores": os.cpu_count(), "threads": torch.get_num_threads(),
            "fp32_gflops": round(peak_gflops(repeats=2, side=2048), 1), "code_version": code_version(),
            "stages": {}}


@dataclasses.dataclass
class Pace:
    """This invocation's speed against the plan's estimates (which come from one development host; others run
    2-5x faster or slower): the ETA of a stage and of all remaining ones, scaled by the ratio of measured to
    estimated seconds over the stages finished so far, once they cover at least MIN_ESTIMATE_S."""

    MIN_ESTIMATE_S = 300.0
    estimated_s: float = 0.0
    measured_s: float = 0.0

    def finished(self, estimate_s: float, measured_s: float) -> None:
        self.estimated_s += estimate_s
        self.measured_s += measured_s

    def ratio(self) -> float | None:
        """Measured over estimated seconds so far; None until the finished stages' estimates are long enough."""
        return self.measured_s / self.estimated_s if self.estimated_s >= self.MIN_ESTIMATE_S else None

    def describe(self, stage_s: float, remaining_s: float) -> str:
        ratio = self.ratio()
        if ratio is None:
            return f"about {_format_duration(stage_s)} (all remaining stages: about {_format_duration(remaining_s)})"
        return (f"about {_format_duration(stage_s * ratio)} (all remaining stages: about "
                f"{_format_duration(remaining_s * ratio)}, at this run's pace so far: {ratio:.2f}x the estimates)")


def run_stages(stages: list[Stage], workdir: Path, run: Callable[[Stage], None] = _run_cli,
               log: Callable[[str], None] = print, stop_after: str | None = None,
               host: Callable[[], dict[str, Any]] = host_record) -> dict[str, float]:
    """Run the stages not yet done, in order, up to and including `stop_after` (default: all); returns and
    records (`timings.json`) each one's seconds. `hosts.json` gains one `host` record per invocation that runs a
    stage, with the seconds of each stage it finished: which machine each timing came from."""
    names = [s.name for s in stages]
    if stop_after is not None:
        if stop_after not in names:
            raise UserError(f"--stop-after {stop_after!r}: no such stage; the stages are {', '.join(names)}")
        stages = stages[:names.index(stop_after) + 1]
    markers = workdir / "stages"
    timings_path = workdir / "timings.json"
    timings: dict[str, float] = read_json(timings_path) if timings_path.exists() else {}
    remaining = sum(s.estimate_s for s in stages if not (markers / f"{s.name}.done").exists())
    hosts_path, this_host, pace = workdir / "hosts.json", None, Pace()
    for number, stage in enumerate(stages, 1):
        prefix = f"[{number}/{len(stages)}] {stage.name}"
        marker = markers / f"{stage.name}.done"
        if marker.exists():
            log(f"{prefix}: done already")
            continue
        if this_host is None:
            hosts = read_json(hosts_path) if hosts_path.exists() else []
            hosts.append(this_host := host())
            log(f"host: {this_host['cpu']}, {this_host['cores']} cores, {this_host['threads']} threads, "
                f"fp32 {this_host['fp32_gflops']:g} GFLOP/s now")
        log(f"{prefix}: {stage.cli} {' '.join(stage.argv)}\n{prefix}: {pace.describe(stage.estimate_s, remaining)}")
        start = time.perf_counter()
        run(stage)
        timings[stage.name] = this_host["stages"][stage.name] = round(time.perf_counter() - start, 1)
        pace.finished(stage.estimate_s, timings[stage.name])
        remaining -= stage.estimate_s
        write_json(timings_path, timings)
        write_json(hosts_path, hosts)
        write_text(marker, f"{stage.cli} {' '.join(stage.argv)}\n")
        log(f"{prefix}: done in {_format_duration(timings[stage.name])}")
    return timings
