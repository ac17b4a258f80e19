"""Training-curve PNGs from a run's log records (one panel per group of logged keys)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from adfa.core.fileio import save_figure


def plot_curves(records: Sequence[dict], panels: dict[str, Sequence[str]], path: str | Path, title: str,
                hlines: dict[str, float] | None = None) -> Path:
    """One panel per `panels` entry (title -> keys), each key plotted against `step`; `hlines` marks a level
    in the named panels (e.g. chance accuracy 0.5). Returns the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.5), squeeze=False)
    for ax, (panel, keys) in zip(axes[0], panels.items(), strict=True):
        for key in keys:
            points = [(r["step"], r[key]) for r in records if key in r and "step" in r]
            if points:
                ax.plot(*zip(*points, strict=True), label=key)
        if hlines and panel in hlines:
            ax.axhline(hlines[panel], color="grey", linestyle="--", linewidth=1)
        ax.set_title(panel)
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
