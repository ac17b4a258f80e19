"""End to end on rendered night towns: reader, depth export, and issue 3's check of the simulated laser GT."""

import numpy as np

from adfa.data import Traverse, read_split
from adfa.town.gt_check import check_traverse, report


def test_town_traverse_reads(tiny_town):
    trav = Traverse(tiny_town / "night-test")
    assert trav.skipped == [] and len(trav) == 24
    assert trav.load_image(0).shape == (64, 128, 3)
    assert np.allclose(trav.intrinsics(), trav.info["K"])
    # INS (about 1 m of GPS bias) and VO agree on the motion between frames to centimetres.
    ins, vo = trav.poses("ins"), trav.poses("vo")
    step_ins = np.linalg.norm(np.diff(ins[:, :3, 3], axis=0), axis=1)
    step_vo = np.linalg.norm(np.diff(vo[:, :3, 3], axis=0), axis=1)
    assert np.allclose(step_ins, step_vo, atol=0.03) and step_vo.max() > 0.3
    split = read_split(tiny_town / "splits" / "night-test.txt")
    assert set(split) <= set(trav.timestamps)


def test_depth_export_of_the_town_split(tiny_town, tmp_path):
    from adfa.data.ground_truth import export_gt

    trav = Traverse(tiny_town / "night-test")
    split = read_split(tiny_town / "splits" / "night-test.txt")
    export_gt(trav, tmp_path / "gt.npz", stamps=split, progress=False)
    data = np.load(tmp_path / "gt.npz", allow_pickle=False)
    assert data["depth"].shape == (len(split), 64, 128) and list(data["timestamps"]) == list(split)
    assert np.array_equal(data["depth"][0], trav.depth(int(trav.index([split[0]])[0])))


def test_laser_gt_meets_the_issue_criterion_at_the_demo_size(night_train_128, tmp_path):
    """Issue 3 section 3 on a static scene at 128x256: with the visibility filter >= 95% of covered pixels lie
    within 2% of the rendered depth, with VO and with INS poses, and the GT covers a plausible share of the
    image; the SDK's method (kept as the default) falls short, by the hidden points the filter removes."""
    res = check_traverse(night_train_128, "night-train", tmp_path, method_names=("sdk", "visibility"))
    assert res["frames"] >= 10 and res["static_share"] > 0.95
    for poses in ("vo", "ins"):
        sdk, filtered = res["sdk", poses], res["visibility", poses]
        print(f"{poses}: SDK {sdk['within_2pct']:.3f} coverage {sdk['coverage']:.3f}; "
              f"filtered {filtered['within_2pct']:.3f} coverage {filtered['coverage']:.3f}")
        assert filtered["within_2pct"] >= 0.95 and filtered["within_5pct"] >= 0.96
        assert 0.15 <= filtered["coverage"] <= 0.6 and filtered["coverage"] >= 0.8 * sdk["coverage"]
        assert sdk["within_2pct"] < filtered["within_2pct"] - 0.03
        assert filtered["classes"]["road"][1] >= 0.95 and filtered["classes"]["building"][1] >= 0.95
    # The GPS bias of the INS cancels over the window: both pose sources give the same agreement.
    assert abs(res["visibility", "vo"]["within_2pct"] - res["visibility", "ins"]["within_2pct"]) < 0.01
    text = report(night_train_128, ["night-train"], {"night-train": res}, 1.5, 15.0)
    assert "| night-train |" in text and "**" in text  # the filtered rows meet the target


def test_make_town_lidar_flag_calls_add_lidar(tiny_town, monkeypatch):
    import adfa.town.lidar
    from adfa.cli import main

    calls = []
    monkeypatch.setattr(adfa.town.lidar, "add_lidar", lambda out, progress=True: calls.append(out))
    assert main(["make-town", "--profile", "tiny", "--out", str(tiny_town), "--lidar"]) == 0
    assert calls == [tiny_town]
