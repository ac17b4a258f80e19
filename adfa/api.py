"""Depth from Python, one call per step; the `adfa` commands parse their flags and call these.

    from adfa import api

    api.export_gt("gt/night-test.npz", "night-test", profile="tiny")
    day = api.train_day("runs/md2-day", ["day-train"], profile="tiny")
    api.train_night("runs/adfa", "runs/md2-day", profile="tiny")
    api.evaluate("gt/night-test.npz", model="runs/adfa", traverse="night-test")["results"]["40"]
    api.adabn("runs/md2-day-adabn", "runs/md2-day", traverse="night-train")
    api.compare("depth", {"md2_day": "runs/md2-day", "adfa": "runs/adfa"}, gt_depths="gt/night-test.npz")

Settings are the trainers' frozen dataclasses (`TrainDayConfig`, `NightConfig`: a profile's, by default),
`GTSettings`, `ValidationSpec` and `FrameOptions`; results are the files the commands write and what the calls
return. Progress lines go to `log` (default print), as the commands print them. Bad input raises `UserError`.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from adfa.core.errors import UserError
from adfa.data.bad_input import FrameOptions, skip_summary
from adfa.data.ground_truth import GTSettings
from adfa.train_day.config import TrainDayConfig
from adfa.train_night.config import NightConfig
from adfa.training.validation import ValidationSpec

__all__ = ["ABLATION_VARIANTS", "FrameOptions", "GTSettings", "NightConfig", "TrainDayConfig", "ValidationSpec",
           "ablate_stages", "adabn", "compare", "evaluate", "export_gt", "predict", "train_day", "train_night"]

Log = Callable[[str], None]
NO_OPTIONS = FrameOptions()

#: Table 2's rows (paper Sec. 4.3): (row name, run folder, adapted stages)
ABLATION_VARIANTS = (("Full conv layers", "all-stages", (1, 2, 3, 4, 5)),
                     ("without cnv-1", "without-cnv1", (2, 3, 4, 5)),
                     ("without cnv-1,2", "without-cnv1-2", (3, 4, 5)),
                     ("without cnv-1,2,3", "without-cnv1-3", (4, 5)))


def train_day(out: str | Path, traverses: Sequence[str | Path] = ("day-train",), config: TrainDayConfig | None = None,
              *, profile: str = "demo", split: str | Path | None = None, crop: str | None = None, seed: int = 0,
              resume: bool = False, device: str = "cpu", validation: ValidationSpec | None = None,
              frames: FrameOptions = NO_OPTIONS, log: Log = print):
    """The day depth model F_d, G_d (and the pose network) in the run folder `out`, trained on `traverses`
    (night-town names of `profile` or folders; with `split`, its frames only) by `config` (default: the profile's);
    under torchrun each process trains its share. Returns the loop's `TrainResult`."""
    from adfa.core.config import select_profile
    from adfa.core.preprocessing import Preprocessing
    from adfa.core.runs import RunDir
    from adfa.data import Traverse, TripletDataset, read_split, resolve_traverse
    from adfa.train_day.config import PROFILES
    from adfa.train_day.loop import LOSS_CURVE, describe_run
    from adfa.train_day.loop import train_day as train
    from adfa.training.distributed import on_main, setup, teardown
    from adfa.training.validation import held_out

    config = (config or select_profile(PROFILES, profile)).validate()
    ctx = setup(device)
    try:
        folders = on_main(ctx, lambda: [resolve_traverse(t, profile) for t in traverses])  # rank 0 first, once
        stamps = read_split(split) if split else None
        opened = [Traverse(folder, **frames.keywords()) for folder in folders]
        size = (config.height, config.width)
        dataset = TripletDataset(opened, size, augment=config.augment, crop=crop, timestamps=stamps,
                                 pose_source=config.poses if config.known_poses else None)
        if ctx.is_main:
            log(f"train-day: {len(dataset)} samples from {', '.join(map(str, folders))} "
                f"({dataset.dropped_static} static frames left out); {describe_run(config, len(dataset))}")
        run_dir = RunDir(out)
        scoring = on_main(ctx, lambda: held_out(validation, profile, size, crop))
        inputs = {"traverses": [str(f.resolve()) for f in folders],
                  "split": str(Path(split).resolve()) if split else None}
        result = train(run_dir, config, dataset, ctx, inputs, Preprocessing(size, crop).to_dict(), profile=profile,
                       seed=seed, resume=resume, validation=scoring)
        if ctx.is_main:
            log(f"day model: {run_dir.path} (step {result.step}, loss {result.record.get('loss', float('nan')):.4f});"
                f" loss curve {run_dir.path / LOSS_CURVE}")
            if frames.skip_bad:
                log(skip_summary([t.problems for t in opened]))
        return result
    finally:
        teardown(ctx)


def train_night(out: str | Path, day_model: str | Path, config: NightConfig | None = None, *, day: str = "day-train",
                night: str = "night-train", profile: str = "demo", seed: int = 0, resume: bool = False,
                device: str = "cpu", validation: ValidationSpec | None = None, frames: FrameOptions = NO_OPTIONS,
                log: Log = print):
    """ADFA's night encoder F_n in the run folder `out`, adapted by `config` (default: the profile's) against the
    frozen day run `day_model` on the `day` and `night` traverses. Returns the trained `NightNetworks`."""
    from adfa.core.config import select_profile
    from adfa.core.runs import RunDir
    from adfa.train_night.config import PROFILES
    from adfa.train_night.loop import CURVE_FILE
    from adfa.train_night.loop import train_night as train
    from adfa.training.sources import open_sources
    from adfa.training.validation import FrozenDecoderValidation, held_out

    config = (config or select_profile(PROFILES, profile)).validate()
    sources = open_sources(day_model, day, night, profile, device, **frames.keywords())
    run_dir = RunDir(out)
    scoring = held_out(validation, profile, sources.day_predictor.input_size, sources.crop)
    nets = train(run_dir, sources.day_predictor.encoder, sources.day_images, sources.night_images, config,
                 sources.inputs, sources.preprocessing, profile, seed=seed, resume=resume, device=device,
                 validation=None if scoring is None else FrozenDecoderValidation(scoring, sources.day_predictor))
    stages = ",".join(map(str, config.adapt_stages))
    log(f"night encoder ({config.objective}): {run_dir.path} (adapted stages {stages}); training curve "
        f"{run_dir.path / CURVE_FILE}")
    if frames.skip_bad:
        log(skip_summary(sources.problems))
    return nets


def ablate_stages(out: str | Path, day_model: str | Path, config: NightConfig | None = None, *,
                  day: str = "day-train", night: str = "night-train", test: str = "night-test",
                  gt_depths: str | Path | None = None, profile: str = "demo", protocol: str = "monodepth2",
                  max_depth: Sequence[float] = (40.0,), batch_size: int = 8, device: str = "cpu",
                  frames: FrameOptions = NO_OPTIONS, log: Log = print) -> list[dict[str, Any]]:
    """Table 2: one night encoder per row of ABLATION_VARIANTS in `out` (each continued where it stopped), by
    `config` (default: the profile's) with that row's stages, scored on `test`; writes table2.{md,csv,json} and
    returns the rows."""
    import copy

    from adfa.core.config import override, select_profile
    from adfa.core.runs import RunDir
    from adfa.evaluation.protocols import get_protocol
    from adfa.evaluation.report import to_markdown
    from adfa.evaluation.tables import evaluate_run, open_test_set, write_tables
    from adfa.inference.predict import input_crop
    from adfa.train_night.config import PROFILES
    from adfa.train_night.loop import train_night as train
    from adfa.training.sources import open_sources

    base = (config or select_profile(PROFILES, profile)).validate()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scoring = get_protocol(protocol)
    sources = open_sources(day_model, day, night, profile, device, **frames.keywords())
    test_set = open_test_set(test, profile, gt_depths, out).cut(  # fail early on a bad test set
        input_crop(sources.day_predictor), scoring, day_model)
    rows = []
    for name, folder, stages in ABLATION_VARIANTS:
        log(f"{name}: adapting cnv-{','.join(map(str, stages))} -> {out / folder}")
        run_dir = RunDir(out / folder)
        nets = train(run_dir, sources.day_predictor.encoder, sources.day_images, sources.night_images,
                     override(base, adapt_stages=stages), sources.inputs, sources.preprocessing, profile, resume=True,
                     device=device)
        # G_d(F_n): the day predictor with the F_n just trained (what load_predictor would rebuild from the run)
        predictor = copy.copy(sources.day_predictor)
        predictor.encoder = nets.night_encoder.eval()
        rows.append(evaluate_run(name, run_dir.path, test_set, scoring, list(max_depth), batch_size, device,
                                 predictor).row)
    written = write_tables(rows, out, "table2")
    log(to_markdown(rows))
    log("wrote " + ", ".join(str(p) for p in written))
    if frames.skip_bad:
        log(skip_summary(sources.problems))
    return rows


def export_gt(out: str | Path, traverse: str | Path = "night-test", settings: GTSettings | None = None, *,
              profile: str = "demo", split: str | Path | None = None, compare_depth: bool = False,
              frames: FrameOptions = NO_OPTIONS, wait: bool = False, log: Log = print) -> dict[str, Any]:
    """Ground-truth depth of `traverse` (its `split`'s frames, default all) as the .npz `out`, made by `settings`
    (source None: depth/ where the traverse has it, else the lidar); returns export's summary."""
    import dataclasses

    from adfa.data import Traverse, resolve_traverse
    from adfa.data.ground_truth import export_gt as export

    settings = settings or GTSettings(source=None)
    opened = Traverse(resolve_traverse(traverse, profile), **frames.keywords())
    for stamp, reason in opened.skipped:
        log(f"skipped {stamp}: {reason}")
    stamps = _split_frames(split, opened, frames.skip_bad, log) if split else None
    source = settings.source or ("depth" if (opened.path / "depth").is_dir() else "lidar")
    summary = export(opened, out, dataclasses.replace(settings, source=source), stamps=stamps,
                     compare_depth=compare_depth, wait=wait)
    log(f"wrote {out}: {summary['frames']} frames at {summary['size'][0]}x{summary['size'][1]} from {source}"
        f"{f' ({settings.poses} poses)' if source == 'lidar' else ''}; ground truth covers "
        f"{100 * summary['coverage_mean']:.1f}% of pixels on average (min {100 * summary['coverage_min']:.1f}%), "
        f"{summary['frames_without_gt']} frames have none")
    if compare_depth:
        log(f"agreement with depth/: {100 * summary['within_2pct']:.1f}% of covered pixels within 2%, "
            f"{100 * summary['within_5pct']:.1f}% within 5%")
    if frames.skip_bad:
        log(skip_summary([opened.problems]))
    return summary


def _split_frames(split: str | Path, traverse, skip_bad: bool, log: Log) -> list[int]:
    """The timestamps of `split`; those that are no frames of `traverse` refused, or left out with `skip_bad`."""
    from adfa.data import read_split

    stamps = read_split(split)
    known = set(traverse.timestamps.tolist())
    missing = [int(s) for s in stamps if int(s) not in known]
    if missing and not skip_bad:
        raise UserError(f"{split}: {len(missing)} timestamps are not frames of {traverse.path} "
                        f"(first {missing[0]}); pass --skip-bad to leave them out")
    if missing:
        log(f"left out {len(missing)} split timestamps that are not usable frames")
        return [int(s) for s in stamps if int(s) in known]
    return stamps


def evaluate(gt_depths: str | Path, *, model: str | None = None, traverse: str | None = None,
             pred_depths: str | None = None, prior: str | None = None, gt_at: Sequence[int] | None = None,
             protocol: str = "monodepth2", max_depth: Sequence[float] = (40.0, 60.0), name: str | None = None,
             batch_size: int = 8, device: str = "cpu", strict: bool = False, profile: str | None = None,
             frames: FrameOptions = NO_OPTIONS, json: str | Path | None = None, log: Log = print) -> dict[str, Any]:
    """Table 1's metrics against `gt_depths` of one of: the depth run `model` on `traverse`, saved `pred_depths`,
    the median-depth `prior` of a GT file, or the GT itself at `gt_at` (H, W); the result row (also into `json`)."""
    from adfa.core.fileio import write_json
    from adfa.core.paths import portable_record
    from adfa.evaluation import predictions
    from adfa.evaluation.depth_files import load_gt_depths
    from adfa.evaluation.evaluate import evaluate_depths
    from adfa.evaluation.protocols import get_protocol
    from adfa.evaluation.report import result_row, summary_lines, to_markdown

    if sum(x is not None for x in (model, pred_depths, prior, gt_at)) != 1:
        raise UserError("evaluate one of: a model, predicted depths, a prior or the GT at a size")
    gt = load_gt_depths(gt_depths)
    warning = gt.check_valid(strict)
    if warning:
        print(warning, file=sys.stderr)
    chosen = get_protocol(protocol)
    if model is not None:
        if not traverse:
            raise UserError("--model needs --traverse (the traverse the GT frames come from)")
        pred = predictions.of_model(gt, model, traverse, chosen, profile, batch_size, device, frames)
    elif prior is not None:
        pred = predictions.of_prior(gt, prior)
    elif gt_at is not None:
        pred = predictions.of_reduced_gt(gt, tuple(gt_at))
    else:
        pred = predictions.of_saved(gt, pred_depths, chosen)
    evaluation = evaluate_depths(pred.gt.depth, pred.depth, chosen, list(max_depth), pred.gt.timestamps, pred.what,
                                 progress=True, strict=strict)
    result = result_row(name or pred.name, evaluation, model=model, pred_depths=pred_depths, prior=prior,
                        gt_at=list(gt_at) if gt_at is not None else None, traverse=traverse,
                        gt_depths=str(pred.gt.path))
    log(f"protocol {chosen.name} ({chosen.source})")
    log(to_markdown([result]))
    log("\n".join(summary_lines(result)))
    if json:
        write_json(json, portable_record(result, Path(json).parent))
    if pred.problems is not None and frames.skip_bad:
        log(skip_summary([pred.problems]))
    return result


def compare(out: str | Path, runs: Mapping[str, str | Path], *, day_twin: str | None = None,
            test: str = "night-test", gt_depths: str | Path | None = None, profile: str = "demo",
            protocol: str = "monodepth2", max_depth: Sequence[float] = (40.0, 60.0), figure_frames: int = 4,
            failure_frames: int = 5, batch_size: int = 8, device: str = "cpu", log: Log = print) -> dict[str, Any]:
    """Table 1 of the `runs` by row id (`adfa.evaluation.tables.TABLE1_ROWS`: md2_day, adabn, md2_night,
    cyclegan, adfa_other, adfa, paired) on `test`, with the ceiling row on `day_twin`; each row's Abs Rel per cap
    with its frame-bootstrap interval and (row - ADFA)'s paired one (`adfa.evaluation.intervals`) and, where `test`
    has semantic labels, each row's Abs Rel per class (`adfa.evaluation.by_class`: table1.json's "classes").
    Writes table1.{md,csv,json}, bounds.json and the figures into `out` and returns {"rows", "classes", "bounds",
    "written"} ("classes" None without labels)."""
    from adfa.core.fileio import write_json
    from adfa.evaluation.by_class import class_table, classes_markdown
    from adfa.evaluation.comparison import FAILURE_ROW, ceiling_bounds, check_rows, common_crop, comparison_figures
    from adfa.evaluation.intervals import add_intervals, intervals_markdown
    from adfa.evaluation.protocols import get_protocol
    from adfa.evaluation.report import to_markdown
    from adfa.evaluation.tables import (
        REFERENCE_ROWS,
        TABLE1_ROWS,
        TestSet,
        evaluate_run,
        open_day_twin,
        open_test_set,
        write_tables,
    )

    chosen = check_rows(runs, day_twin)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scoring, caps = get_protocol(protocol), list(max_depth)
    test_set = open_test_set(test, profile, gt_depths, out).cut(common_crop(chosen), scoring, "the compared runs")
    results = {row: evaluate_run(TABLE1_ROWS[row][0], run_dir, test_set, scoring, caps, batch_size, device)
               for row, run_dir in chosen.items()}
    if day_twin:
        twin = TestSet(open_day_twin(day_twin, profile), test_set.gt)
        results["ceiling"] = evaluate_run(TABLE1_ROWS["ceiling"][0], chosen["md2_day"], twin, scoring, caps,
                                          batch_size, device, predictor=results["md2_day"].predictor)
    for row, r in results.items():
        r.row.update(id=row, reference=row in REFERENCE_ROWS)
    add_intervals(results)
    rows = [r.row for r in results.values()]
    classes = class_table(results, test_set)
    sections = [intervals_markdown(rows), classes_markdown(classes) if classes else ""]
    written = write_tables(rows, out, "table1", sections, {"classes": classes} if classes else None)
    bounds = ceiling_bounds(*(results[row].row if row in results else None for row in ("md2_day", "ceiling")))
    write_json(out / "bounds.json", bounds)
    written += [out / "bounds.json"]
    written += comparison_figures(list(results.values()), test_set, out, figure_frames, failure_frames,
                                  failure=results.get(FAILURE_ROW))
    log(f"protocol {scoring.name}; {len(test_set.gt.timestamps)} frames of {test_set.traverse.path}")
    log(to_markdown(rows))
    for section in sections:
        if section:
            log(section)
    for line in bounds["bounds"]:
        log(f"note {line}")
    log("wrote " + ", ".join(str(p) for p in written))
    return {"rows": rows, "classes": classes, "bounds": bounds, "written": written}


def adabn(out: str | Path, day_model: str | Path, *, traverse: str = "night-train", profile: str | None = None,
          frames: int | None = None, batch_size: int = 8, device: str = "cpu", overwrite: bool = False,
          wait: bool = False, log: Log = print) -> dict[str, Any]:
    """"Monodepth2 (Day) + AdaBN" in the run folder `out`: `day_model` with F_d's BatchNorm statistics
    re-estimated on `traverse` (of `profile`, by default the day model's; `frames` of it spread evenly, all by
    default), no weight trained (`adfa.inference.adabn`); returns the run's `adabn` record."""
    from adfa.data import Traverse, resolve_traverse
    from adfa.inference.adabn import adapt_batchnorm
    from adfa.inference.predict import run_profile

    opened = Traverse(resolve_traverse(traverse, profile or run_profile(day_model)))
    record = adapt_batchnorm(day_model, opened, out, frames=frames, batch_size=batch_size, device=device,
                             overwrite=overwrite, wait=wait)
    log(f"adabn: {out}: {day_model} with F_d's BatchNorm statistics re-estimated on {record['frames']} frames of "
        f"{opened.path}")
    return record


def predict(model: str | Path, out: str | Path, *, images: str | None = None, gps: str | None = None,
            traverse: str | None = None, profile: str | None = None, batch_size: int = 8, device: str = "cpu",
            overwrite: bool = False, wait: bool = False, frames: FrameOptions = NO_OPTIONS, log: Log = print) -> int:
    """Depth maps (.npy metres, magma PNG) of a folder of `images` (with its `gps` table: named by timestamp) or
    of a `traverse` (of the run's profile unless `profile`) into `out`, resuming; returns how many were predicted."""
    import adfa.inference.predict as p
    from adfa.core.locks import locked
    from adfa.inference.image_sources import folder_loader, traverse_loader

    if gps and not images:
        raise UserError("--gps goes with --images (a traverse brings its own gps/ins.csv)")
    if (images is None) == (traverse is None):
        raise UserError("predict a folder of images or a traverse, one of them")
    predictor = p.load_model(model, device)
    if images:
        source = folder_loader(predictor, images, gps)
    else:
        source = traverse_loader(predictor, traverse, profile or p.run_profile(model), frames)
    with locked(out, wait=wait):
        p.open_output(Path(out), {"model": str(Path(model).resolve()), "source": source.name,
                                  "input_size": list(predictor.input_size),
                                  "preprocessing": p.input_preprocessing(predictor).to_dict()}, overwrite)
        done = p.predict_to_folder(predictor, source.stems, source.load, out, batch_size, overwrite)
    log(f"adfa predict: {done} images predicted, {len(source.stems) - done} already in {out}")
    if traverse and frames.skip_bad:
        log(skip_summary([source.problems]))
    return done
