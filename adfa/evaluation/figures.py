"""The paper's depth figures: the qualitative comparison (Fig. 4: night input, Monodepth2-day depth, CycleGAN
image, CycleGAN depth, ADFA depth, ground truth) and the failure cases (Fig. 6: the worst night frames by Abs Rel
with their error maps). Depths are drawn as magma disparity (`adfa.inference.predict.colorize_depth`), GT holes
black."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from adfa.core.fileio import save_figure

ERROR_CMAP = "inferno"
ERROR_MAX = 1.0  # error maps show Abs Rel from 0 to this (and above, saturated)


def depth_rgb(depth: np.ndarray) -> np.ndarray:
    """H x W x 3 uint8 magma disparity of a depth map; pixels without depth (0 or non-finite) black."""
    from adfa.inference.predict import colorize_depth

    rgb = colorize_depth(depth)
    rgb[~(np.isfinite(depth) & (depth > 0))] = 0
    return rgb


def abs_rel_map(gt: np.ndarray, pred: np.ndarray, ratio: float, cap: float) -> np.ndarray:
    """Per-pixel |gt - s pred| / gt with the frame's median-scaling ratio s, the scaled prediction clipped to
    (1e-3, cap) and GT in (0, cap]; NaN where there is no GT."""
    from adfa.inference.resize import resize_depth

    scaled = np.clip(resize_depth(pred, gt.shape) * ratio, 1e-3, cap)
    valid = np.isfinite(gt) & (gt > 0) & (gt <= cap)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(valid, np.abs(gt - scaled) / gt, np.nan).astype(np.float32)


def image_grid(cells: Sequence[Sequence[np.ndarray]], col_titles: Sequence[str], row_titles: Sequence[str],
               path: str | Path, title: str = "") -> Path:
    """A grid PNG: cells[r][c] is an RGB uint8 image or a float error map (drawn in `ERROR_CMAP`, 0..ERROR_MAX,
    with a colour bar)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_rows, n_cols = len(cells), len(col_titles)
    h, w = cells[0][0].shape[:2]
    cell_h = 1.6
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(n_cols * cell_h * w / h, n_rows * (cell_h + 0.3)),
                             squeeze=False)
    for r, row in enumerate(cells):
        if len(row) != n_cols:
            raise ValueError(f"row {r} has {len(row)} cells for {n_cols} columns")
        for c, cell in enumerate(row):
            ax = axes[r][c]
            if cell.ndim == 2:
                cmap = matplotlib.colormaps[ERROR_CMAP].with_extremes(bad="0.6")  # no GT: grey
                shown = ax.imshow(np.ma.masked_invalid(cell), cmap=cmap, vmin=0, vmax=ERROR_MAX)
                fig.colorbar(shown, ax=ax, fraction=0.03, pad=0.02)
            else:
                ax.imshow(cell)
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(col_titles[c], fontsize=9)
            if c == 0:
                ax.set_ylabel(row_titles[r], fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def spread_indices(n: int, count: int) -> list[int]:
    """`count` frame indices spread evenly over n frames (all of them when n <= count)."""
    return sorted({int(round(x)) for x in np.linspace(0, n - 1, min(count, n))})


ZOOM = 0.5  # the zoomed row's window, as a share of the frame's height and width


def zoom_box(mask: np.ndarray, share: float = ZOOM) -> tuple[int, int, int, int]:
    """(top, bottom, left, right) of a window of `share` of the frame's height and width, centred on the
    pixels of `mask` (H x W bool, at least one set) and moved inside the frame."""
    h, w = mask.shape
    rows, cols = np.nonzero(mask)
    if not len(rows):
        raise ValueError("zoom_box: the mask selects no pixel")
    bh, bw = max(1, round(h * share)), max(1, round(w * share))
    top = int(np.clip(round(rows.mean() - bh / 2), 0, h - bh))
    left = int(np.clip(round(cols.mean() - bw / 2), 0, w - bw))
    return top, top + bh, left, left + bw


def zoomed(image: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """The RGB `image` cut to `box` and enlarged back to its own size (nearest pixels: depth edges stay sharp)."""
    import cv2

    top, bottom, left, right = box
    return cv2.resize(image[top:bottom, left:right], image.shape[1::-1], interpolation=cv2.INTER_NEAREST)


def qualitative_figure(images: Sequence[np.ndarray], columns: dict[str, Sequence[np.ndarray]],
                       gt: Sequence[np.ndarray], row_titles: Sequence[str], path: str | Path,
                       zoom: tuple[int, int, int, int] | None = None) -> Path:
    """Fig. 4: the night inputs, then one column per entry of `columns` (depth maps, or RGB images such as
    CycleGAN's translations), then the ground truth. With `zoom` (a `zoom_box`), the last row is drawn cut to
    that window and enlarged, each depth coloured over its whole frame first (the same colours as unzoomed)."""
    def cell(x: np.ndarray) -> np.ndarray:
        return x if x.ndim == 3 else depth_rgb(x)

    cells = [[images[r], *(cell(col[r]) for col in columns.values()), depth_rgb(gt[r])] for r in range(len(images))]
    if zoom is not None:
        cells[-1] = [zoomed(c, zoom) for c in cells[-1]]
    return image_grid(cells, ["night input", *columns, "ground truth"], row_titles, path,
                      "Qualitative comparison on night-test (cf. paper Fig. 4)")


def failure_figure(images: Sequence[np.ndarray], preds: Sequence[np.ndarray], gt: Sequence[np.ndarray],
                   errors: Sequence[np.ndarray], row_titles: Sequence[str], path: str | Path, method: str) -> Path:
    """The worst frames: input, prediction, ground truth and the Abs Rel error map of each."""
    cells = [[images[r], depth_rgb(preds[r]), depth_rgb(gt[r]), errors[r]] for r in range(len(images))]
    return image_grid(cells, ["night input", method, "ground truth", f"Abs Rel (0-{ERROR_MAX:g})"], row_titles,
                      path, f"{method}: the worst night frames by Abs Rel (cf. paper Fig. 6)")
