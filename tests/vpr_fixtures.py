"""Generated place-recognition fixtures (imported by the place-recognition tests).

A straight street with a landmark pattern that changes every few metres: day and night passes see the
same pattern, night darker and noisier, so a descriptor that matches by content finds the right place."""

import numpy as np

from adfa.data.layout import TraverseWriter
from vpr_night.frames import Frames

STREET_SEED = 7


def street_image(position_m: float, size, night: bool = False, seed: int = STREET_SEED) -> np.ndarray:
    h, w = size
    rng = np.random.default_rng(seed)
    palette = rng.integers(0, 256, size=(200, 3))
    cols = np.arange(w) / w * 8.0 + position_m / 2.0          # the view slides with the position
    stripe = palette[np.floor(cols).astype(int) % len(palette)]
    image = np.repeat(stripe[None], h, axis=0).astype(np.float64)
    image[: h // 3] = 200                                      # sky
    if night:
        noise = np.random.default_rng(int(position_m * 100)).normal(0, 8, image.shape)
        image = image * 0.35 + noise
    return np.clip(image, 0, 255).astype(np.uint8)


def synthetic_frames(n: int, spacing_m: float = 2.0, night: bool = False, offset_m: float = 0.0,
                     name: str = "street") -> Frames:
    along = offset_m + spacing_m * np.arange(n)
    positions = np.stack([5_735_000 + along, np.full(n, 620_000.0)], axis=1)
    stamps = 1_418_000_000_000_000 + np.arange(n, dtype=np.int64) * 100_000

    def load(i, size, crop=None):
        assert crop is None, "memory frames are whole frames"
        return street_image(along[i], size, night)

    return Frames(name, f"memory:{name}", stamps, positions, load=load,
                  digest=lambda: f"{name}-{n}-{spacing_m}-{night}-{offset_m}")


def write_traverse(folder, n: int, spacing_m: float = 2.0, night: bool = False, offset_m: float = 0.0,
                   size=(48, 64), gps: bool = True):
    """A RobotCar-layout traverse of the street: stereo.timestamps, stereo/left/<ts>.png, gps/ins.csv (heading
    north, 100 m up)."""
    frames = synthetic_frames(n, spacing_m, night, offset_m)
    writer = TraverseWriter(folder)
    for i, t in enumerate(frames.timestamps):
        writer.write_image(t, frames.load(i, size))
    writer.write_timestamps(frames.timestamps)
    if gps:
        stamps = np.concatenate([[frames.timestamps[0] - 50_000], frames.timestamps, [frames.timestamps[-1] + 50_000]])
        north = np.interp(stamps, frames.timestamps, frames.positions[:, 0], left=frames.positions[0, 0] - 0.5,
                          right=frames.positions[-1, 0] + 0.5)
        ned = np.stack([north, np.full(len(stamps), frames.positions[0, 1]), np.full(len(stamps), -100.0)], axis=1)
        writer.write_ins(stamps, ned, np.zeros((len(stamps), 3)))
    return frames


def write_street(root, day: int = 20, night: int = 8):
    """`root`/day (every 2 m) and `root`/night (darker, every 4 m, 1 m off the day frames): the street's two
    passes as traverses."""
    write_traverse(root / "day", day, spacing_m=2.0)
    write_traverse(root / "night", night, spacing_m=4.0, night=True, offset_m=1.0)
    return root


def write_index_folder(folder):
    """An index folder of 12 random 16-d references (flat, frames.csv included) as `vpr-night index` leaves
    it: (folder, descriptors, their meta)."""
    from vpr_night.index_folder import build_method_index
    from vpr_night.index_spec import IndexParams
    from vpr_night.store import compute_cached

    descriptors = np.random.default_rng(0).normal(size=(12, 16)).astype(np.float32)
    meta = {"key": "k", "method": "obj-c5", "label": "Obj-C5", "weights": "w", "dim": 16, "count": 12,
            "traverse": "day", "parts": {"model": {}, "preprocessing": {}}}
    compute_cached(folder, {"model": {}}, 12, lambda start: iter([descriptors[start:]]), {}, log=lambda _: None)
    (folder / "frames.csv").write_text("timestamp,northing,easting\n"
                                       + "".join(f"{t},{t}.0,0.0\n" for t in range(12)))
    build_method_index(folder, descriptors, meta, IndexParams())
    return folder, descriptors, meta
