"""Fault suite, bad values blamed on the right thing: invalid predictions are not missing ground truth, negative
GT is counted, an image of another size or PNG format is an error naming it, and --skip-bad is suggested only where
it exists."""

import cv2
import numpy as np
import pytest
from data_fixtures import write_traverse

from adfa.cli import main as adfa_main
from adfa.core.errors import UserError
from adfa.data import Traverse
from adfa.data.bad_input import skip_summary
from adfa.evaluation.evaluate import evaluate_depths
from adfa.evaluation.protocols import get_protocol
from vpr_night.cli import main as vpr_main

GT = np.array([[[2, 4, 8, 16, 30, 0, -5]]], dtype=np.float32)
PRED = np.array([[[1, 2, 6, 10, 20, 3, 3]]], dtype=np.float32)


def test_all_nan_predictions_are_blamed_on_the_predictions():
    with pytest.raises(UserError, match="run: no frame has enough valid predicted depth under the 40 m cap"):
        evaluate_depths(GT, np.full_like(PRED, np.nan), get_protocol("monodepth2"), (40,), what="run")
    with pytest.raises(UserError, match="no frame has valid ground truth"):
        evaluate_depths(np.zeros_like(GT), PRED, get_protocol("monodepth2"), (40,))


def test_frames_skipped_for_their_predictions_are_counted_apart_from_missing_gt():
    gt, pred = np.concatenate([GT, GT, np.zeros_like(GT)]), np.concatenate([PRED, -PRED, PRED])
    counts = evaluate_depths(gt, pred, get_protocol("monodepth2"), (40,)).to_dict()["counts"]
    assert counts["per_cap"]["40"]["skipped_bad_predictions"] == 1 and counts["per_cap"]["40"]["skipped_no_gt"] == 1


def test_negative_ground_truth_is_counted_as_invalid():
    evaluation = evaluate_depths(GT, PRED, get_protocol("monodepth2"), (40,))
    assert evaluation.gt_negative_pixels == 1 and evaluation.to_dict()["counts"]["gt_negative_pixels"] == 1


@pytest.fixture
def half_negated(tmp_path):
    """A GT file of 3 frames whose left halves were negated, and positive predictions of the same frames."""
    rng = np.random.default_rng(3)
    gt = rng.uniform(1, 50, (3, 8, 16)).astype(np.float32)
    gt[:, :, :8] *= -1
    np.savez(tmp_path / "gt.npz", depth=gt, timestamps=np.arange(100, 103))
    np.save(tmp_path / "pred.npy", np.abs(gt))
    return tmp_path / "gt.npz", tmp_path / "pred.npy"


def test_eval_depth_names_negative_ground_truth_and_counts_it(half_negated, capsys):
    gt, pred = half_negated
    adfa_main(["eval-depth", "--gt-depths", str(gt), "--pred-depths", str(pred), "--max-depth", "40"])
    captured = capsys.readouterr()
    assert f"warning: {gt}: 192 negative and 0 non-finite ground-truth depth pixels" in captured.err
    assert "GT 0 non-finite and 192 negative" in captured.out


def test_eval_depth_strict_refuses_negative_ground_truth(half_negated, capsys):
    gt, pred = half_negated
    assert adfa_main(["eval-depth", "--gt-depths", str(gt), "--pred-depths", str(pred), "--strict"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith(f"{gt}: 192 negative and 0 non-finite ground-truth depth pixels (--strict refuses "
                            "invalid ground truth; 0 marks a pixel without GT)") and "Traceback" not in "".join(err)


def test_strict_refuses_non_positive_predictions_naming_the_frame(tmp_path):
    gt = np.abs(GT)
    pred = PRED.copy()
    pred[0, 0, 1] = -2.0
    with pytest.raises(UserError, match=r"run: frame 7: 1 non-finite or non-positive predicted depths"):
        evaluate_depths(gt, pred, get_protocol("monodepth2"), (40,), np.array([7]), what="run", strict=True)
    evaluation = evaluate_depths(gt, pred, get_protocol("monodepth2"), (40,), np.array([7]))
    assert evaluation.pred_invalid_pixels == 1


@pytest.fixture
def odd_sized(tmp_path):
    """A traverse (24x32, declared in traverse.json) whose third image is 30x40."""
    folder, stamps, *_ = write_traverse(tmp_path / "t", n=5, size=(24, 32), scene_boxes=True)
    odd = folder / "stereo" / "left" / f"{stamps[2]}.png"
    cv2.imwrite(str(odd), np.zeros((30, 40, 3), dtype=np.uint8))
    return folder, stamps, odd


def test_an_image_of_another_size_is_an_error_naming_it(odd_sized):
    folder, stamps, odd = odd_sized
    with pytest.raises(UserError, match=f"{odd}: 30x40 image; the traverse's images are 24x32"):
        Traverse(folder)
    skipping = Traverse(folder, skip_bad=True)
    assert stamps[2] not in skipping.timestamps and skipping.skipped[0][0] == stamps[2]
    assert skip_summary([skipping.problems]) == "skipped 1 frame: 1 of another size"


@pytest.mark.parametrize(("bayer", "odd", "message", "kind"), [
    (False, lambda bgr: bgr[:, :, 0], r"a single-channel \(raw Bayer\) PNG; the traverse's images are colour",
     "of another channel count"),
    (True, lambda raw: cv2.merge([raw] * 3), r"a colour PNG; the traverse's images are single-channel",
     "of another channel count"),
    (False, lambda bgr: bgr.astype(np.uint16) * 257, "16-bit PNG; expected 8-bit", "of another bit depth"),
    (False, lambda bgr: cv2.merge([*cv2.split(bgr), np.full(bgr.shape[:2], 255, np.uint8)]), None, None),  # RGBA
])
def test_a_frame_of_another_png_format_is_an_error_naming_it(tmp_path, bayer, odd, message, kind):
    """A grey frame among colour ones would be demosaiced as raw Bayer, a 16-bit one cut to 8 bits: both are
    found on opening; an alpha channel is dropped."""
    folder, stamps, *_ = write_traverse(tmp_path / "t", n=4, bayer=bayer)
    path = folder / "stereo" / "left" / f"{stamps[1]}.png"
    before = Traverse(folder).load_image(1)
    cv2.imwrite(str(path), odd(cv2.imread(str(path), cv2.IMREAD_UNCHANGED)))
    if message is None:
        assert np.array_equal(Traverse(folder).load_image(1), before)
        return
    with pytest.raises(UserError, match=f"{path}: {message}"):
        Traverse(folder)
    skipping = Traverse(folder, skip_bad=True)
    assert list(skipping.timestamps) == [stamps[0], *stamps[2:]]
    assert skip_summary([skipping.problems]) == f"skipped 1 frame: 1 {kind}"


@pytest.mark.parametrize(("content", "message"), [
    ("[]", "not a JSON object"),
    ('{"size": [0, -5]}', r"size must be two positive integers \(H, W\), got \[0, -5\]"),
    ('{"size": "24x32"}', "size must be two positive integers"),
    ('{"K": "x"}', "K must be a 3x3 matrix of finite numbers, got 'x'"),
    ('{"K": [[1, 0, 0], [0, 1, 0], [0, 0, NaN]]}', "K must be a 3x3 matrix of finite numbers"),
])
def test_a_malformed_traverse_json_is_named_on_opening(tmp_path, content, message):
    folder, *_ = write_traverse(tmp_path / "t", n=2)
    (folder / "traverse.json").write_text(content)
    with pytest.raises(UserError, match=f"traverse.json: {message}"):
        Traverse(folder)


def test_an_image_of_another_size_is_resized_only_when_asked(odd_sized):
    folder, stamps, odd = odd_sized
    resizing = Traverse(folder, resize_odd_frames=True)
    assert len(resizing) == 5 and resizing.image_size == (24, 32)
    assert resizing.load_image(2).shape == (24, 32, 3) and resizing.load_image(1).shape == (24, 32, 3)
    assert resizing.load_image(2, size=(12, 16)).shape == (12, 16, 3)


def test_export_gt_checks_every_images_size_and_reports_what_it_skipped(odd_sized, tmp_path, capsys):
    folder, stamps, odd = odd_sized
    out = tmp_path / "gt.npz"
    assert adfa_main(["export-gt", "--traverse", str(folder), "--out", str(out)]) == 2
    assert f"{odd}: 30x40 image" in capsys.readouterr().err and not out.exists()
    assert adfa_main(["export-gt", "--traverse", str(folder), "--out", str(out), "--skip-bad"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("skipped 1 frame: 1 of another size")
    assert len(np.load(out)["timestamps"]) == 4
    assert adfa_main(["export-gt", "--traverse", str(folder), "--out", str(out), "--resize-odd-frames"]) == 0
    assert len(np.load(out)["timestamps"]) == 5


def test_skip_bad_is_suggested_only_where_the_command_has_it(tmp_path):
    folder, stamps, *_ = write_traverse(tmp_path / "t", n=4)
    (folder / "stereo" / "left" / f"{stamps[1]}.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    with pytest.raises(UserError, match="truncated PNG") as without_flag:
        Traverse(folder)
    assert "--skip-bad" not in str(without_flag.value)
    with pytest.raises(UserError, match="pass --skip-bad"):
        Traverse(folder, skip_bad=False)


@pytest.mark.parametrize(("main", "command"), [
    (adfa_main, "export-gt"), (adfa_main, "predict"), (adfa_main, "eval-depth"), (adfa_main, "train-day"),
    (adfa_main, "train-night"), (adfa_main, "ablate-stages"), (vpr_main, "index"), (vpr_main, "query"),
    (vpr_main, "export-vpr-folder"), (vpr_main, "train-baseline"), (adfa_main, "train-cyclegan"),
])
def test_every_command_reading_traverses_has_the_frame_flags(main, command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--skip-bad" in text and "--resize-odd-frames" in text
