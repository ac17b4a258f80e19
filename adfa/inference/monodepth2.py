"""Monodepth2's published models (mono_640x192, stereo_640x192, mono+stereo_640x192, ...) as depth runs.

A model folder holds `encoder.pth` and `depth.pth` as Monodepth2's trainer saves them: the ResnetEncoder's
state_dict (a torchvision ResNet under `encoder.`, its unused `fc` included) plus the entries `height`,
`width` and `use_stereo`, and the DepthDecoder's (`decoder.<i>.conv.conv.*`, disparity heads
`decoder.10-13.conv.*`), which `adfa.nets.DepthDecoder` matches key for key. `import_monodepth2` writes them
into a "monodepth2" run that `adfa.inference.predictor.load_predictor` (predict, eval-depth, train-night --day-model,
vpr-night --day-model) loads.

Its predictor follows Monodepth2's test_simple.py: the image resized to the model's width x height with
PIL's LANCZOS filter, input in [0, 1], the encoder's own (x - 0.45) / 0.225, the scale-0 disparity resized
bilinearly to the image's size, disp_to_depth(0.1, 100), and depth x 5.4 (STEREO_SCALE_FACTOR) for
stereo-trained models, whose depth is then metric; mono models' depth has no scale (unit 1).
"""

from __future__ import annotations

import re
from pathlib import Path

import torch

from adfa.core.errors import UserError
from adfa.core.fileio import read_torch_file
from adfa.core.preprocessing import Preprocessing
from adfa.core.run_kinds import MONODEPTH2
from adfa.core.runs import RunDir
from adfa.inference.depth_predictor import DepthPredictor
from adfa.nets.depth_decoder import DepthDecoder
from adfa.nets.resnet import ARCHS, ResNetEncoder, unwrap_monodepth2_encoder

STEREO_SCALE_FACTOR = 5.4
META_KEYS = ("height", "width", "use_stereo")
MAX_SIDE = 8192  # the largest input side read from a model's metadata


def _tensors(path: Path, what: str) -> dict:
    state = read_torch_file(path, f"no {what} (a Monodepth2 model folder holds encoder.pth and depth.pth)",
                            "Monodepth2 weights file")
    if not isinstance(state, dict):
        raise UserError(f"{path}: not a Monodepth2 {what} (expected a dict of tensors)")
    return state


def encoder_depth(state: dict[str, torch.Tensor], path: Path) -> int:
    """The ResNet depth (18, 34, 50, 101) whose blocks the `encoder.layer*` keys hold."""
    blocks = [1 + max((int(m.group(1)) for k in state if (m := re.match(rf"layer{i}\.(\d+)\.", k))), default=-1)
              for i in range(1, 5)]
    bottleneck = any(k.endswith("conv3.weight") for k in state)
    for depth, (block, layers) in ARCHS.items():
        if tuple(blocks) == layers and (block.expansion == 4) == bottleneck:
            return depth
    raise UserError(f"{path}: the encoder's blocks per stage {blocks} match no ResNet ({', '.join(map(str, ARCHS))})")


def read_encoder(path: Path) -> tuple[dict[str, torch.Tensor], dict]:
    """(the ResNet's state_dict without the `encoder.` prefix and the classifier, {height, width, use_stereo})."""
    saved = _tensors(path, "encoder.pth")
    meta = read_meta(saved, path, "an encoder.pth as Monodepth2 saves it")
    if not any(str(k).startswith("encoder.") for k in saved):
        raise UserError(f"{path}: no encoder.* weights; not an encoder.pth as Monodepth2 saves it")
    return {k: v for k, v in unwrap_monodepth2_encoder(saved).items() if not k.startswith("fc.")}, meta


def read_meta(saved: dict, path: Path, what: str) -> dict:
    """{height, width, use_stereo} of an encoder.pth (or of the config of the run it was imported into, `what`),
    as Monodepth2 stores them: the input size as ints (multiples of 32, at most MAX_SIDE), use_stereo a bool
    (absent: False); a UserError names the file and the entry."""
    missing = [k for k in META_KEYS[:2] if k not in saved]
    if missing:
        raise UserError(f"{path}: no {' or '.join(missing)} entry; not {what}")
    meta = {"height": saved["height"], "width": saved["width"], "use_stereo": saved.get("use_stereo", False)}
    for name in META_KEYS[:2]:
        value = meta[name]
        if isinstance(value, bool) or not isinstance(value, int):  # a bool is an int to isinstance, not a size
            raise UserError(f"{path}: {name} entry {value!r} ({type(value).__name__}) is not an integer, as "
                            "Monodepth2 stores the input size")
        if not 32 <= value <= MAX_SIDE or value % 32:
            raise UserError(f"{path}: {name} entry {value} is not a multiple of 32 from 32 to {MAX_SIDE}")
    if not isinstance(meta["use_stereo"], bool):
        raise UserError(f"{path}: use_stereo entry {meta['use_stereo']!r} ({type(meta['use_stereo']).__name__}) "
                        "is not a boolean (True or False), as Monodepth2 stores it")
    return meta


def build_networks(state: dict, decoder_state: dict, path: Path, decoder_path: Path) -> tuple[ResNetEncoder,
                                                                                                   DepthDecoder]:
    encoder = ResNetEncoder(encoder_depth(state, path))
    decoder = DepthDecoder(encoder.num_ch_enc)
    for net, weights, source in ((encoder, state, path), (decoder, decoder_state, decoder_path)):
        try:
            net.load_state_dict(weights, strict=True)
        except RuntimeError as err:
            raise UserError(f"{source}: does not fit Monodepth2's {type(net).__name__}: {err}") from None
    return encoder, decoder


def import_monodepth2(folder: str | Path, out: str | Path) -> RunDir:
    """Write the model of a Monodepth2 folder as a "monodepth2" run in `out` (one checkpoint, step 0)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise UserError(f"{folder}: Monodepth2 model folder not found")
    state, meta = read_encoder(folder / "encoder.pth")
    decoder_state = _tensors(folder / "depth.pth", "depth.pth")
    encoder, decoder = build_networks(state, decoder_state, folder / "encoder.pth", folder / "depth.pth")
    config = {**meta, "encoder_layers": encoder.depth,
              "depth_unit_m": STEREO_SCALE_FACTOR if meta["use_stereo"] else 1.0}
    run = RunDir(out)
    run.start(MONODEPTH2, {"source": str(folder.resolve())}, config, 0, resume=None,
              preprocessing=Preprocessing((meta["height"], meta["width"]), resize="lanczos").to_dict(), profile="paper")
    run.save(0, {"day_encoder": encoder.state_dict(), "depth_decoder": decoder.state_dict()}, keep=1, meta=meta)
    return run


def load_monodepth2_run(run_dir, device: str | torch.device = "cpu"):
    """The DepthPredictor of an imported Monodepth2 run (test_simple.py's preprocessing)."""
    run = RunDir(run_dir)
    info = run.info()
    meta = read_meta(info["config"], run.info_path, "a monodepth2 run's config")
    unit = STEREO_SCALE_FACTOR if meta["use_stereo"] else 1.0
    if info["config"].get("depth_unit_m") != unit:
        raise UserError(f"{run.info_path}: depth_unit_m {info['config'].get('depth_unit_m')!r} disagrees with "
                        f"use_stereo {meta['use_stereo']} (an imported model's unit is {unit})")
    latest = run.require_checkpoint()
    state, _ = run.load(latest, device)
    encoder, decoder = build_networks(state["day_encoder"], state["depth_decoder"], latest, latest)
    preprocessing = Preprocessing.from_dict(info["preprocessing"])
    return DepthPredictor(encoder, decoder, preprocessing.size, "monodepth2", device, unit,
                          resize=preprocessing.resize)
