"""Fig. 4's zoomed row: the window around cars and poles, and the frame it is taken from."""

import types

import numpy as np
import pytest

from adfa.data.layout import SEMANTIC
from adfa.evaluation.comparison import object_frame
from adfa.evaluation.figures import zoom_box, zoomed


def test_zoom_box_is_centred_on_the_mask_and_kept_inside_the_frame():
    mask = np.zeros((40, 80), bool)
    mask[18:22, 38:42] = True                      # centred at (20, 40)
    assert zoom_box(mask) == (10, 30, 20, 60)
    corner = np.zeros((40, 80), bool)
    corner[0, 79] = True                           # a window centred there would leave the frame
    top, bottom, left, right = zoom_box(corner, share=0.25)
    assert (top, bottom, left, right) == (0, 10, 60, 80)
    with pytest.raises(ValueError, match="no pixel"):
        zoom_box(np.zeros((4, 4), bool))


def test_zoomed_enlarges_the_window_to_the_frame_size():
    image = np.zeros((40, 80, 3), np.uint8)
    image[10:30, 20:60] = 200
    image[20, 40] = (1, 2, 3)
    out = zoomed(image, (10, 30, 20, 60))
    assert out.shape == image.shape
    assert (out == 200).all(axis=2).mean() > 0.99             # only the window's content
    assert (out[40:42, 80:82] == (1, 2, 3)).all()             # its pixel at (20, 40) now covers 2 x 2 at (40, 80)


class _Traverse:
    """The parts of an adfa.data.Traverse that object_frame reads: labels per frame, class names, timestamps."""

    def __init__(self, path, labels):
        (path / SEMANTIC).mkdir()
        self.path, self.labels = path, labels
        self.timestamps = np.arange(len(labels), dtype=np.int64) * 10
        self.info = {"semantic_classes": {"road": 0, "car": 5, "pole": 6, "traffic-sign": 7}}

    def index(self, stamps):
        return np.searchsorted(self.timestamps, stamps)

    def semantic(self, i, size=None, crop=None):
        return self.labels[i]


def test_object_frame_picks_the_frame_with_most_car_and_pole_pixels_that_have_ground_truth(tmp_path):
    labels = np.zeros((3, 8, 8), np.uint8)
    labels[0, :2] = 5             # 16 car pixels, but beyond the 40 m cap
    labels[1, 4:, :2] = 7         # 8 sign pixels (counted with poles)
    labels[2, 4:, 6:] = 6         # 8 pole pixels, half without ground truth
    depth = np.full((3, 8, 8), 10.0, np.float32)
    depth[0, :2] = 55.0
    depth[2, 6:, 6:] = 0.0
    traverse = _Traverse(tmp_path, labels)
    test = types.SimpleNamespace(traverse=traverse, gt=types.SimpleNamespace(
        depth=depth, timestamps=traverse.timestamps[[0, 1, 2]], crop=None))
    frame, mask = object_frame(test)
    assert frame == 1 and mask.sum() == 8 and mask[4:, :2].all()
    labels[:] = 0
    assert object_frame(test) is None                          # no car or pole anywhere
    test.traverse.info = {}
    assert object_frame(test) is None                          # no semantic labels
