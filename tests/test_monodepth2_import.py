"""Monodepth2's published model format: weights this test writes in Monodepth2's key layout, imported and
predicted the way its test_simple.py predicts, then used by predict, train-night's sources, md2-c5 and
--pretrained."""

import json
import re

import cv2
import numpy as np
import pytest
import torch
import torch.nn.functional as F
from PIL import Image

from adfa.cli import main as adfa_main
from adfa.core.errors import UserError

pytestmark = pytest.mark.usefixtures("one_thread")
HEIGHT, WIDTH = 64, 128
ENC_CH = (64, 64, 128, 256, 512)
DEC_CH = (16, 32, 64, 128, 256)


def _bn(state, prefix, channels, gen):
    state[f"{prefix}.weight"] = 1 + 0.1 * torch.randn(channels, generator=gen)
    state[f"{prefix}.bias"] = 0.1 * torch.randn(channels, generator=gen)
    state[f"{prefix}.running_mean"] = 0.1 * torch.randn(channels, generator=gen)
    state[f"{prefix}.running_var"] = 0.5 + torch.rand(channels, generator=gen)
    state[f"{prefix}.num_batches_tracked"] = torch.tensor(100)


def _conv(state, key, out_ch, in_ch, k, gen, bias=False, gain=2.0):
    state[f"{key}.weight"] = torch.randn(out_ch, in_ch, k, k, generator=gen) * (gain / (in_ch * k * k)) ** 0.5
    if bias:
        state[f"{key}.bias"] = 0.1 * torch.randn(out_ch, generator=gen)


def monodepth2_files(folder, use_stereo):
    """encoder.pth and depth.pth as Monodepth2's trainer saves a ResNet-18 model: torchvision's resnet18 keys
    (fc included) under `encoder.` with height, width, use_stereo; the decoder's ModuleList `decoder.0-13`."""
    gen = torch.Generator().manual_seed(3)
    enc = {}
    _conv(enc, "conv1", 64, 3, 7, gen)
    _bn(enc, "bn1", 64, gen)
    in_ch = 64
    for layer, width in enumerate((64, 128, 256, 512), start=1):
        for block in range(2):
            p = f"layer{layer}.{block}"
            _conv(enc, f"{p}.conv1", width, in_ch, 3, gen)
            _bn(enc, f"{p}.bn1", width, gen)
            _conv(enc, f"{p}.conv2", width, width, 3, gen)
            _bn(enc, f"{p}.bn2", width, gen)
            if block == 0 and layer > 1:
                _conv(enc, f"{p}.downsample.0", width, in_ch, 1, gen)
                _bn(enc, f"{p}.downsample.1", width, gen)
            in_ch = width
    enc["fc.weight"], enc["fc.bias"] = torch.randn(1000, 512, generator=gen), torch.zeros(1000)
    saved = {f"encoder.{k}": v for k, v in enc.items()} | {"height": HEIGHT, "width": WIDTH, "use_stereo": use_stereo}
    dec, index = {}, 0
    for i in range(4, -1, -1):
        _conv(dec, f"decoder.{index}.conv.conv", DEC_CH[i], ENC_CH[-1] if i == 4 else DEC_CH[i + 1], 3, gen, True, 1.0)
        _conv(dec, f"decoder.{index + 1}.conv.conv", DEC_CH[i], DEC_CH[i] + (ENC_CH[i - 1] if i else 0), 3, gen, True,
              1.0)
        index += 2
    for s in range(4):
        _conv(dec, f"decoder.{10 + s}.conv", 1, DEC_CH[s], 3, gen, True, 0.5)
    folder.mkdir(parents=True)
    torch.save(saved, folder / "encoder.pth")
    torch.save(dec, folder / "depth.pth")
    return enc, dec


def reference_depth(enc, dec, path, use_stereo):
    """Monodepth2's test_simple.py, written out: LANCZOS resize, [0, 1], (x - 0.45) / 0.225, ResNet-18 + decoder,
    scale-0 disparity resized bilinearly to the input size, disp_to_depth(0.1, 100), x5.4 for stereo."""
    image = Image.open(path).convert("RGB")
    w0, h0 = image.size
    x = torch.from_numpy(np.array(image.resize((WIDTH, HEIGHT), Image.LANCZOS))).permute(2, 0, 1)[None] / 255.0
    x = (x - 0.45) / 0.225

    def bn(t, p):
        return F.batch_norm(t, enc[f"{p}.running_mean"], enc[f"{p}.running_var"], enc[f"{p}.weight"],
                            enc[f"{p}.bias"], eps=1e-5)

    feats = [F.relu(bn(F.conv2d(x, enc["conv1.weight"], stride=2, padding=3), "bn1"))]
    t = F.max_pool2d(feats[0], 3, 2, 1)
    for layer in range(1, 5):
        for block in range(2):
            p, stride = f"layer{layer}.{block}", 2 if layer > 1 and block == 0 else 1
            out = F.relu(bn(F.conv2d(t, enc[f"{p}.conv1.weight"], stride=stride, padding=1), f"{p}.bn1"))
            out = bn(F.conv2d(out, enc[f"{p}.conv2.weight"], padding=1), f"{p}.bn2")
            skip = bn(F.conv2d(t, enc[f"{p}.downsample.0.weight"], stride=2), f"{p}.downsample.1") \
                if f"{p}.downsample.0.weight" in enc else t
            t = F.relu(out + skip)
        feats.append(t)

    def conv(t, key):
        return F.conv2d(F.pad(t, (1, 1, 1, 1), mode="reflect"), dec[f"{key}.weight"], dec[f"{key}.bias"])

    t, index = feats[-1], 0
    for i in range(4, -1, -1):
        t = F.interpolate(F.elu(conv(t, f"decoder.{index}.conv.conv")), scale_factor=2, mode="nearest")
        if i:
            t = torch.cat([t, feats[i - 1]], 1)
        t = F.elu(conv(t, f"decoder.{index + 1}.conv.conv"))
        index += 2
    disp = torch.sigmoid(conv(t, "decoder.10.conv"))
    disp = F.interpolate(disp, (h0, w0), mode="bilinear", align_corners=False)
    depth = 1 / (1 / 100 + (1 / 0.1 - 1 / 100) * disp)
    return (depth * (5.4 if use_stereo else 1.0))[0, 0].numpy()


@pytest.mark.parametrize("use_stereo", [True, False])
def test_imported_model_predicts_what_monodepth2_predicts(tmp_path, use_stereo):
    enc, dec = monodepth2_files(tmp_path / "mono_640x192", use_stereo)
    assert adfa_main(["import-monodepth2", "--folder", str(tmp_path / "mono_640x192"), "--out",
                      str(tmp_path / "run")]) == 0
    images = tmp_path / "images"
    images.mkdir()
    rng = np.random.default_rng(0)
    street = cv2.resize(rng.integers(0, 256, (12, 20, 3), dtype=np.uint8), (150, 90), interpolation=cv2.INTER_CUBIC)
    cv2.imwrite(str(images / "frame.png"), street)
    assert adfa_main(["predict", "--model", str(tmp_path / "run"), "--images", str(images),
                      "--out", str(tmp_path / "out")]) == 0
    ours = np.load(tmp_path / "out" / "frame.npy")
    expected = reference_depth(enc, dec, images / "frame.png", use_stereo)
    assert ours.shape == expected.shape == (90, 150)
    assert expected.std() / expected.mean() > 0.05          # the random weights give a depth map, not a constant
    np.testing.assert_allclose(ours, expected, rtol=2e-4)
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["preprocessing"] == {"crop": None, "size": [HEIGHT, WIDTH], "resize": "lanczos",
                                     "normalisation": "monodepth2"}
    assert info["config"]["depth_unit_m"] == (5.4 if use_stereo else 1.0)


def test_an_imported_model_serves_as_day_model_and_pretrained_encoder(tmp_path):
    from depth_fixtures import write_day_night
    from vpr_fixtures import write_traverse

    from adfa.nets.resnet import ResNetEncoder, load_torchvision_weights
    from adfa.training.sources import open_sources
    from vpr_night.cli import main as vpr_main

    enc, _ = monodepth2_files(tmp_path / "md2", use_stereo=False)
    assert adfa_main(["import-monodepth2", "--folder", str(tmp_path / "md2"), "--out", str(tmp_path / "run")]) == 0
    day, night = write_day_night(tmp_path / "town")
    sources = open_sources(tmp_path / "run", str(day.path), str(night.path), "tiny")
    assert sources.day_predictor.input_size == (HEIGHT, WIDTH)
    assert torch.equal(sources.day_predictor.encoder.layer4[1].conv2.weight, enc["layer4.1.conv2.weight"])
    write_traverse(tmp_path / "day", 6)
    assert vpr_main(["index", "--traverse", str(tmp_path / "day"), "--method", "md2-c5", "--day-model",
                     str(tmp_path / "run"), "--profile", "tiny", "--workdir", str(tmp_path / "vpr")]) == 0
    # --pretrained: the encoder of encoder.pth, for one image and (conv1 repeated) for the pose pair
    pose = ResNetEncoder(18, num_input_images=2)
    load_torchvision_weights(pose, tmp_path / "md2" / "encoder.pth")
    assert torch.allclose(pose.conv1.weight, torch.cat([enc["conv1.weight"]] * 2, 1) / 2)


def test_files_of_another_format_are_refused(tmp_path, capsys):
    monodepth2_files(tmp_path / "md2", use_stereo=False)
    torch.save({"conv1.weight": torch.zeros(1)}, tmp_path / "md2" / "encoder.pth")
    assert adfa_main(["import-monodepth2", "--folder", str(tmp_path / "md2"), "--out", str(tmp_path / "r")]) == 2
    assert "encoder.pth: no height or width entry; not an encoder.pth as Monodepth2 saves it" in capsys.readouterr().err
    (tmp_path / "md2" / "encoder.pth").unlink()
    with pytest.raises(UserError, match="encoder.pth: no encoder.pth"):
        from adfa.inference.monodepth2 import import_monodepth2

        import_monodepth2(tmp_path / "md2", tmp_path / "r")


def test_importing_into_a_run_names_no_flag_the_command_lacks(tmp_path, capsys):
    monodepth2_files(tmp_path / "md2", use_stereo=False)
    argv = ["import-monodepth2", "--folder", str(tmp_path / "md2"), "--out", str(tmp_path / "run")]
    assert adfa_main(argv) == 0
    before = (tmp_path / "run" / "run.json").read_bytes()
    capsys.readouterr()
    assert adfa_main(argv) == 2
    err = capsys.readouterr().err
    assert "run: already holds a run; choose another --out" in err and "--resume" not in err
    assert (tmp_path / "run" / "run.json").read_bytes() == before


@pytest.mark.parametrize(("entry", "value", "message"), [
    ("use_stereo", "False", r"use_stereo entry 'False' \(str\) is not a boolean"),
    ("use_stereo", 1, r"use_stereo entry 1 \(int\) is not a boolean"),
    ("height", "64", r"height entry '64' \(str\) is not an integer"),
    ("width", 128.0, r"width entry 128.0 \(float\) is not an integer"),
    ("height", True, r"height entry True \(bool\) is not an integer"),
    ("height", 2**70, f"height entry {2**70} is not a multiple of 32 from 32 to 8192"),
    ("width", -128, "width entry -128 is not a multiple of 32"),
])
def test_metadata_of_another_type_or_range_is_named(tmp_path, capsys, entry, value, message):
    monodepth2_files(tmp_path / "md2", use_stereo=False)
    saved = torch.load(tmp_path / "md2" / "encoder.pth", weights_only=True)
    torch.save({**saved, entry: value}, tmp_path / "md2" / "encoder.pth")
    assert adfa_main(["import-monodepth2", "--folder", str(tmp_path / "md2"), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert re.search(f"encoder.pth: {message}", err) and err.count("\n") == 1
    assert not (tmp_path / "r").exists()


def test_an_imported_runs_edited_metadata_is_named_on_load(tmp_path):
    from adfa.inference.predictor import load_predictor

    monodepth2_files(tmp_path / "md2", use_stereo=True)
    assert adfa_main(["import-monodepth2", "--folder", str(tmp_path / "md2"), "--out", str(tmp_path / "run")]) == 0
    info_path = tmp_path / "run" / "run.json"
    info = json.loads(info_path.read_text())
    for edit, message in (({"depth_unit_m": "5.4"}, "depth_unit_m '5.4' disagrees with use_stereo True"),
                          ({"depth_unit_m": 0.54}, "depth_unit_m 0.54 disagrees"),
                          ({"use_stereo": "yes"}, r"use_stereo entry 'yes' \(str\) is not a boolean"),
                          ({"height": "64"}, r"height entry '64' \(str\) is not an integer")):
        info_path.write_text(json.dumps({**info, "config": {**info["config"], **edit}}))
        with pytest.raises(UserError, match=f"run.json: {message}"):
            load_predictor(tmp_path / "run")
