"""The descriptor methods: named configurations (hloc's `confs`), each naming its extractor module and the
settings it changes from that extractor's `default_conf` (`vpr_night.extractors`).

| method      | network, weights                                   | descriptor                             |
|-------------|----------------------------------------------------|----------------------------------------|
| ours-c5     | F_d for day images, F_n for night (ADFA)           | layer4 flattened, 512 (H/32)(W/32), L2 |
| ours-c5-fn  | F_n for both                                       | same                                   |
| md2-c5      | F_d for both (Monodepth2, no adaptation)           | same                                   |
| nv          | VGG16 + NetVLAD (64) + WPCA, Patch-NetVLAD weights | 4096, L2                               |
| nv-c5       | the same VGG16, conv5_3 before ReLU                | 512 (H/16)(W/16), L2                   |
| obj-c5      | ResNet50, torchvision (ImageNet) weights           | layer4 flattened, 2048 (H/32)(W/32), L2|
| sem-c5      | RefineNet's ResNet101 encoder                      | layer4 flattened, 2048 (H/32)(W/32), L2|
| *-untrained | obj-c5 / sem-c5 at random init (a control)         | same                                   |
| ours-vlad   | ours-c5's encoders + a NetVLAD head trained on F_d | K 512 -> WPCA, <= 4096 (N - 1 if fewer |
|             | (K clusters, WPCA fitted on N training frames)     | frames), float32, L2                   |
| ours-gem    | ours-c5's encoders + a GeM head (learnt p and      | 512, float32, L2                       |
|             | whitening) trained on F_d                          |                                        |
| md2-vlad    | the ours-vlad head, F_d for both (a control)       | as ours-vlad                           |
| md2-gem     | the ours-gem head, F_d for both (a control)        | as ours-gem                            |

Images are resized to the profile's size (the same for every method) and given in [0, 1]; each network
applies its own input normalisation (Monodepth2's for the depth encoders, ImageNet's for the others).
Obj-C5 and Sem-C5 weights trained here for their own task come from `vpr-night train-baseline`, and so do the
heads (`--method ours-vlad|ours-gem --day-model RUN`, for `--weights ours-vlad=FILE` / `ours-gem=FILE`).
"""

from __future__ import annotations

from typing import Any

from adfa.core.errors import UserError

confs: dict[str, dict[str, Any]] = {
    "ours-c5": {"extractor": "encoder_c5", "label": "Ours-C5", "day": "day", "night": "night"},
    "ours-c5-fn": {"extractor": "encoder_c5", "label": "Ours-C5 (F_n both)", "day": "night", "night": "night"},
    "md2-c5": {"extractor": "encoder_c5", "label": "MD2-C5", "day": "day", "night": "day"},
    "nv": {"extractor": "netvlad", "label": "NV", "output": "wpca"},
    "nv-c5": {"extractor": "netvlad", "label": "NV-C5", "output": "conv5"},
    "obj-c5": {"extractor": "resnet_c5", "label": "Obj-C5", "depth": 50},
    "sem-c5": {"extractor": "resnet_c5", "label": "Sem-C5", "depth": 101},
    # controls: the same networks at their fixed random initialisation, whatever --weights holds
    "obj-c5-untrained": {"extractor": "resnet_c5", "label": "Obj-C5 (untrained)", "depth": 50, "untrained": True},
    "sem-c5-untrained": {"extractor": "resnet_c5", "label": "Sem-C5 (untrained)", "depth": 101, "untrained": True},
    # pooling heads trained on F_d's conv5 (vpr-night train-baseline), on ours-c5's encoders and on F_d alone
    "ours-vlad": {"extractor": "encoder_head", "label": "Ours-VLAD", "head": "vlad", "day": "day", "night": "night"},
    "ours-gem": {"extractor": "encoder_head", "label": "Ours-GeM", "head": "gem", "day": "day", "night": "night"},
    "md2-vlad": {"extractor": "encoder_head", "label": "MD2-VLAD", "head": "vlad", "day": "day", "night": "day"},
    "md2-gem": {"extractor": "encoder_head", "label": "MD2-GeM", "head": "gem", "day": "day", "night": "day"},
}
TRAINED_HEADS = ("ours-vlad", "ours-gem", "md2-vlad", "md2-gem")
# the heads `vpr-night train-baseline --method` trains, each the `--weights` name of its file (read by both methods
# of its head)
HEAD_TRAININGS = ("ours-vlad", "ours-gem")
DEFAULT_METHODS = ("ours-c5", "md2-c5", "nv", "nv-c5", "obj-c5", "sem-c5")


def method_conf(method: str) -> dict[str, Any]:
    """The conf of a named method, for `vpr_night.extractors.load_extractor` (or `vpr_night.api.describe`)."""
    if method not in confs:
        raise UserError(f"unknown method {method!r}; choose from {', '.join(confs)}")
    return {"method": method, **confs[method]}
