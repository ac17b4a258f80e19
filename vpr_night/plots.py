"""Pictures: the recall-versus-radius curve (the paper's Fig. 5) and the match grid (its Fig. 7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adfa.core.fileio import save_figure
from vpr_night.recall import POSITIVE_RADIUS_M

LEGEND_WIDTH = 90   # characters per legend line: a 7-inch figure at font size 8, shown ~800 px wide
COLOURS = 10        # matplotlib's default cycle (C0-C9); past it each line changes its style, not only its colour
LINE_STYLES = ("-", "--", "-.", ":")


def recall_figure(curves: dict[str, tuple[np.ndarray, np.ndarray, str, np.ndarray | None]],
                  title: str = "Day-night place recognition", chance: tuple[np.ndarray, np.ndarray, str] | None = None):
    """The figure of `plot_recall_curves`: the legend below the axes, its labels wrapped, and the figure as tall
    as the legend needs (constrained layout reserves its room), so nothing covers a curve or leaves the canvas.
    Every line differs from every other in its colour or its style, however many methods there are."""
    import textwrap

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = {name: textwrap.fill(f"{name}: {weights}", LEGEND_WIDTH, subsequent_indent="  ")
              for name, (_, _, weights, _) in curves.items()}
    lines = sum(label.count("\n") + 1 for label in labels.values()) + (chance is not None)
    fig, ax = plt.subplots(figsize=(7, 3.8 + 0.17 * lines), layout="constrained")
    for i, (name, (radii, recall, _, band)) in enumerate(curves.items()):
        (line,) = ax.plot(radii, 100 * recall, lw=2, label=labels[name], color=f"C{i % COLOURS}",
                          ls=LINE_STYLES[i // COLOURS % len(LINE_STYLES)])
        if band is not None:
            ax.fill_between(radii, 100 * band[0], 100 * band[1], color=line.get_color(), alpha=0.12, lw=0)
    if chance is not None:
        radii, recall, source = chance
        ax.plot(radii, 100 * recall, color="grey", ls="--", lw=1.5, label=f"random retrieval ({source})")
    ax.axvline(POSITIVE_RADIUS_M, color="grey", ls=":", lw=1)
    ax.set(xlabel="localisation radius (m)", ylabel="recall (%)", title=title, ylim=(0, 100),
           xlim=(0, max(c[0][-1] for c in curves.values())))
    ax.grid(alpha=0.3)
    fig.legend(loc="outside lower left", fontsize=8, frameon=False)
    return fig


def plot_recall_curves(curves: dict[str, tuple[np.ndarray, np.ndarray, str, np.ndarray | None]],
                       path: str | Path, title: str = "Day-night place recognition",
                       chance: tuple[np.ndarray, np.ndarray, str] | None = None) -> Path:
    """One line per method: `curves[name] = (radii_m, recall in [0, 1], weights source, band)`, `band` the
    (2, radii) interval shaded around the line or None; `chance = (radii_m, recall, reference traverse)`
    draws random retrieval as a dashed grey line. The legend, below the axes, says what each method's weights are."""
    return save_figure(recall_figure(curves, title, chance), path, dpi=120)


def match_grid(queries, results: dict, n: int, size: tuple[int, int], path: str | Path) -> Path:
    """Columns: `n` queries spread over the traverse. Rows: the query, its ground-truth reference (nearest by
    GPS) and each method's top-1 match, framed green within 25 m of the query, red beyond.
    `results[method] = (index info, reference frames table, top-1 reference index per query)`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from adfa.core.errors import UserError
    from vpr_night.describe import labelled
    from vpr_night.frames import reference_images

    picks = np.linspace(0, len(queries) - 1, min(n, len(queries))).round().astype(int)
    first_info, first_refs, _ = next(iter(results.values()))
    if not all(labelled(refs) for _, refs, _ in results.values()):
        raise UserError("--save-matches draws each query's ground truth, and the index's references have no "
                        "positions (built with --no-labels); --save-preds N draws the matches")
    ref_pos = first_refs[["northing", "easting"]].to_numpy()
    loaders = {}

    def ref_image(info, refs, i):
        if info["traverse"] not in loaders:
            loaders[info["traverse"]] = reference_images(info["traverse"], refs)
        return loaders[info["traverse"]](i, size)

    rows = ["query", "ground truth"] + list(results)
    fig, axes = plt.subplots(len(rows), len(picks), figsize=(2.2 * len(picks), 1.4 * len(rows)), squeeze=False)
    for col, q in enumerate(picks):
        gt = int(np.argmin(np.linalg.norm(ref_pos - queries.positions[q], axis=1)))
        cells = [(queries.load(q, size), None), (ref_image(first_info, first_refs, gt), None)]
        for info, refs, top1 in results.values():
            r = int(top1[q])
            error = float(np.linalg.norm(refs[["northing", "easting"]].to_numpy()[r] - queries.positions[q]))
            cells.append((ref_image(info, refs, r), error))
        for row, (image, error) in enumerate(cells):
            ax = axes[row, col]
            ax.imshow(image)
            ax.set_xticks([])
            ax.set_yticks([])
            if error is not None:
                colour = "limegreen" if error <= POSITIVE_RADIUS_M else "red"
                for spine in ax.spines.values():
                    spine.set(color=colour, linewidth=4)
                ax.set_title(f"{error:.0f} m", fontsize=7, color=colour)
            if col == 0:
                ax.set_ylabel(rows[row], fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
