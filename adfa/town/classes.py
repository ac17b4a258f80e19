"""Semantic classes of the night town (ids 0..K-1; 255 is reserved for "nothing") and their preview colours."""

from __future__ import annotations

SEMANTIC_CLASSES: dict[str, int] = {
    "sky": 0,
    "road": 1,
    "sidewalk": 2,
    "lane-marking": 3,
    "building": 4,
    "window": 5,
    "vegetation": 6,
    "pole": 7,
    "traffic-sign": 8,
    "street-lamp": 9,
    "car": 10,
}
NO_CLASS = 255

# Cityscapes-like colours (sRGB 0-255) for previews.
CLASS_COLOURS: dict[str, tuple[int, int, int]] = {
    "sky": (70, 130, 180),
    "road": (128, 64, 128),
    "sidewalk": (244, 35, 232),
    "lane-marking": (255, 255, 255),
    "building": (70, 70, 70),
    "window": (0, 200, 255),
    "vegetation": (107, 142, 35),
    "pole": (153, 153, 153),
    "traffic-sign": (220, 220, 0),
    "street-lamp": (250, 170, 30),
    "car": (0, 0, 142),
}


def class_palette():
    """(256, 3) uint8 lookup table from class id to preview colour (black for unknown ids)."""
    import numpy as np

    lut = np.zeros((256, 3), np.uint8)
    for name, cid in SEMANTIC_CLASSES.items():
        lut[cid] = CLASS_COLOURS[name]
    return lut
