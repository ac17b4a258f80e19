"""A model's preprocessing (its crop) is applied by every consumer: a day model trained on the centre crop
predicts, is evaluated, adapted, validated and describes places on that crop of each frame, its GT is cut to the
same crop, and an input the crop cannot apply to is refused with the file named."""


import numpy as np
import pytest
import torch
from cli_fixtures import parse
from data_fixtures import write_traverse
from depth_fixtures import make_day_run, make_night_run

from adfa.commands import compare, eval_depth, predict, train_night
from adfa.core.errors import UserError
from adfa.core.fileio import read_json
from adfa.core.runs import RunDir
from adfa.data import Traverse
from adfa.data.ground_truth import export_gt
from adfa.data.images import CROPS, crop_box
from adfa.evaluation.evaluate import crop_window
from adfa.evaluation.protocols import PROTOCOLS
from adfa.inference.predict import predict_batch, predict_traverse
from adfa.inference.predictor import load_predictor
from adfa.train_day.config import PROFILES
from adfa.training.sources import open_sources
from adfa.training.validation import HeldOutDepth, ValidationSpec
from vpr_night.describe import describe_frames
from vpr_night.extractors import Context, load_extractor
from vpr_night.frames import traverse_frames
from vpr_night.methods import method_conf

pytestmark = pytest.mark.usefixtures("one_thread")

SIZE = (48, 64)  # a full 4:3 frame at 1/20 of RobotCar's 960x1280
CENTRE = (slice(8, 40), slice(3, 61))  # the centre crop (rows 160:800, cols 64:1216 of 960x1280) of SIZE


def scored_in_crop(gt_path) -> int:
    """The pixels of a whole-frame GT file that the Monodepth2 protocol scores at 40 m inside the centre crop."""
    inside = np.load(gt_path)["depth"][:, CENTRE[0], CENTRE[1]]
    return int(((inside > 1e-3) & (inside < 40)).sum())


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """A 4:3 traverse with depth and its GT, a 2:1 one (already cropped: no crop applies) with its GT, and day
    models trained on the centre crop and on whole frames."""
    root = tmp_path_factory.mktemp("preprocessing")
    frames, stamps, _, _ = write_traverse(root / "frames", n=6, size=SIZE, scene_boxes=True)
    wide, _, _, _ = write_traverse(root / "wide", n=4, size=(24, 48), scene_boxes=True)
    for folder in (frames, wide):
        export_gt(Traverse(folder), root / f"{folder.name}.npz", progress=False)
    export_gt(Traverse(frames), root / "hood.npz", crop="hood", progress=False)
    return {"root": root, "frames": frames, "wide": wide, "stamps": stamps, "gt": root / "frames.npz",
            "wide_gt": root / "wide.npz", "hood_gt": root / "hood.npz",
            "centre_run": make_day_run(root / "day-centre", PROFILES["tiny"], crop="centre"),
            "whole_run": make_day_run(root / "day-whole", PROFILES["tiny"])}


def test_crops_are_defined_once_as_boxes_of_the_robotcar_frame_and_named_by_the_protocols():
    assert crop_box("centre", 960, 1280) == CROPS["centre"] == (160, 800, 64, 1216)
    assert PROTOCOLS["rnw"].raw_crop == "centre" and PROTOCOLS["adds"].raw_crop == "hood"
    assert crop_window((960, 1280), PROTOCOLS["adds"]) == (slice(160, 800), slice(0, 1280))
    assert crop_box("centre", *SIZE) == (8, 40, 3, 61)
    with pytest.raises(UserError, match=r"x\.png: 24x48 is not a full RobotCar frame .* crop 'centre' cannot apply"):
        crop_box("centre", 24, 48, "x.png")


def test_a_cropped_day_model_predicts_the_crop_of_each_frame(data):
    predictor = load_predictor(data["centre_run"])
    assert predictor.preprocessing.crop == "centre"
    traverse = Traverse(data["frames"])
    depths = predict_traverse(predictor, traverse, progress=False)
    cropped = [traverse.load_image(i, size=(64, 64), crop="centre") for i in range(len(traverse))]
    whole = [traverse.load_image(i, size=(64, 64)) for i in range(len(traverse))]
    assert np.allclose(depths, predict_batch(predictor, cropped))
    assert not np.allclose(depths, predict_batch(predictor, whole))


def test_predict_writes_depth_of_the_crop_and_records_the_preprocessing(data, tmp_path):
    out = tmp_path / "pred"
    predict.run(parse(predict, "--model", data["centre_run"], "--traverse", data["frames"], "--out", out))
    assert np.load(out / f"{data['stamps'][0]}.npy").shape == (32, 58)  # the crop at the frame's resolution
    assert read_json(out / "predict.json")["preprocessing"]["crop"] == "centre"
    images = tmp_path / "images"
    predict.run(parse(predict, "--model", data["centre_run"], "--images", data["frames"] / "stereo" / "left",
                      "--out", images))
    assert np.allclose(np.load(images / f"{data['stamps'][0]}.npy"), np.load(out / f"{data['stamps'][0]}.npy"))
    # eval-depth of that folder cuts the GT to the crop the folder records, as it does for the model
    scored = {}
    for name, source in (("folder", ("--pred-depths", out)), ("model", ("--model", data["centre_run"]))):
        eval_depth.run(parse(eval_depth, *source, "--traverse", data["frames"], "--gt-depths", data["gt"],
                             "--max-depth", 40, "--json", tmp_path / f"{name}.json"))
        scored[name] = read_json(tmp_path / f"{name}.json")["counts"]["per_cap"]["40"]["pixels"]
    assert scored["folder"] == scored["model"]


def test_eval_depth_scores_a_cropped_model_on_the_same_crop_of_the_gt(data, tmp_path):
    gt = np.load(data["gt"])["depth"]
    assert ((gt > 1e-3) & (gt < 40)).sum() > scored_in_crop(data["gt"])  # the crop leaves GT out
    eval_depth.run(parse(eval_depth, "--model", data["centre_run"], "--traverse", data["frames"], "--gt-depths",
                         data["gt"], "--max-depth", 40, "--json", tmp_path / "e.json"))
    counts = read_json(tmp_path / "e.json")["counts"]
    assert counts["per_cap"]["40"]["pixels"] == scored_in_crop(data["gt"])
    export_gt(Traverse(data["frames"]), tmp_path / "centre.npz", crop="centre", progress=False)  # GT of the crop
    eval_depth.run(parse(eval_depth, "--model", data["centre_run"], "--traverse", data["frames"], "--gt-depths",
                         tmp_path / "centre.npz", "--max-depth", 40, "--json", tmp_path / "c.json"))
    assert read_json(tmp_path / "c.json")["results"] == read_json(tmp_path / "e.json")["results"]


def test_compare_scores_its_rows_on_their_crop_and_refuses_rows_of_different_crops(data, tmp_path):
    test = ("--test", data["frames"], "--gt-depths", data["gt"], "--max-depth", 40, "--figure-frames", 2,
            "--failure-frames", 1)
    compare.run(parse(compare, "--md2-day", data["centre_run"], *test, "--out", tmp_path / "t"))
    eval_depth.run(parse(eval_depth, "--model", data["centre_run"], "--traverse", data["frames"], "--gt-depths",
                         data["gt"], "--max-depth", 40, "--json", tmp_path / "e.json"))
    row = read_json(tmp_path / "t" / "table1.json")["rows"][0]
    interval = row["results"]["40"].pop("abs_rel_ci95")  # compare's own: the frame-bootstrap interval
    assert interval[0] <= row["results"]["40"]["abs_rel"] <= interval[1]
    assert row["results"] == read_json(tmp_path / "e.json")["results"]
    assert row["counts"]["per_cap"]["40"]["pixels"] == scored_in_crop(data["gt"])
    with pytest.raises(UserError, match=r"the rows' runs see different crops \(.*day-centre: centre, .*day-whole: "
                                        r"none\)"):
        compare.run(parse(compare, "--md2-day", data["centre_run"], "--md2-night", data["whole_run"], *test,
                          "--out", tmp_path / "t2"))


def test_gt_or_protocol_the_models_crop_cannot_apply_to_is_refused(data):
    model = ("--model", data["centre_run"], "--max-depth", 40)
    with pytest.raises(UserError, match=r"hood\.npz: ground truth of the 'hood' crop, but .*day-centre predicts "
                                        r"the 'centre' crop; export the GT again with `adfa export-gt --crop centre`"):
        eval_depth.run(parse(eval_depth, *model, "--traverse", data["frames"], "--gt-depths", data["hood_gt"]))
    with pytest.raises(UserError, match=r"hood\.npz: .* predicts whole frames; .* without --crop"):
        eval_depth.run(parse(eval_depth, "--model", data["whole_run"], "--traverse", data["frames"],
                             "--gt-depths", data["hood_gt"]))
    with pytest.raises(UserError, match=r"wide\.npz .*: 24x48 is not a full RobotCar frame"):
        eval_depth.run(parse(eval_depth, *model, "--traverse", data["wide"], "--gt-depths", data["wide_gt"]))
    with pytest.raises(UserError, match=r"day-centre: sees the 'centre' crop, but the adds protocol scores the "
                                        r"'hood' crop"):
        eval_depth.run(parse(eval_depth, *model, "--traverse", data["frames"], "--gt-depths", data["gt"],
                             "--protocol", "adds"))


def test_night_training_reads_the_day_models_crop_and_records_it(data, tmp_path):
    sources = open_sources(data["centre_run"], str(data["frames"]), str(data["frames"]), "tiny")
    expected = Traverse(data["frames"]).load_image(0, size=(64, 64), crop="centre")
    assert sources.crop == "centre"
    assert torch.equal(sources.night_images[0]["color"], torch.from_numpy(expected).permute(2, 0, 1).float() / 255)
    with pytest.raises(UserError, match=r"wide \(read with the crop of --day-model .*day-centre\): 24x48 is not"):
        open_sources(data["centre_run"], str(data["frames"]), str(data["wide"]), "tiny")
    out = tmp_path / "adfa"
    train_night.run(parse(train_night, "--day-model", data["centre_run"], "--day", data["frames"], "--night",
                          data["frames"], "--profile", "tiny", "--steps", 1, "--out", out))
    assert RunDir(out).crop() == "centre" and load_predictor(out).preprocessing.crop == "centre"


def test_held_out_validation_scores_the_crop(data):
    spec = ValidationSpec(str(data["frames"]), str(data["gt"]), every=1)
    held_out = HeldOutDepth(spec, "tiny", (64, 64), "centre")
    assert held_out.gt.shape[1:] == (32, 58)
    assert np.array_equal(held_out.images[0], Traverse(data["frames"]).load_image(0, size=(64, 64), crop="centre"))
    predictor = load_predictor(data["centre_run"])
    metrics = held_out.score(predictor.encoder, predictor.decoder, predictor.disparity, predictor.depth_unit_m)
    whole = HeldOutDepth(spec, "tiny", (64, 64)).score(predictor.encoder, predictor.decoder, predictor.disparity,
                                                       predictor.depth_unit_m)
    assert metrics["val_abs_rel"] != whole["val_abs_rel"]


def test_ours_c5_describes_the_crop_its_encoders_were_trained_on(data, tmp_path):
    night_run = make_night_run(tmp_path / "night", data["centre_run"])
    extractor = load_extractor(method_conf("ours-c5"), Context(night_model=night_run, size=(32, 64)))
    assert extractor.crop == "centre"
    frames = traverse_frames(data["frames"], spacing_m=0.5)
    descriptors, _ = describe_frames(frames, extractor, "night", tmp_path / "query", (32, 64), 4, log=lambda _: None)
    cropped = torch.from_numpy(next(frames.batches((32, 64), len(frames), crop="centre")))
    assert np.allclose(descriptors, extractor(cropped, "night").numpy(), atol=1e-6)
    assert read_json(tmp_path / "query" / "descriptors.json")["parts"]["preprocessing"]["crop"] == "centre"
    with pytest.raises(UserError, match=r"ours-c5: F_d \(.*day-whole\) sees the crop none, F_n \(.*night\) the crop "
                                        "centre"):
        load_extractor(method_conf("ours-c5"), Context(night_model=night_run, day_model=data["whole_run"],
                                                       size=(32, 64)))
