"""The robustness figures: clean success kept per perturbation and method, and one episode's frames
under each condition. Rendered with Agg, in the colours of `dcct.experiments.figures`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from dcct.experiments.figures import legend_label, method_colour
from dcct.experiments.robustness import RobustnessRow


def retention_chart(rows: Sequence[RobustnessRow], path: Path, bar: float | None = 0.8) -> Figure:
    """Grouped bars: for each perturbation, each method's clean success kept (%) with its 95% CI;
    a dashed line at `bar` (a fraction). A method without clean success gets no bar there; one trained
    with privileged state is named so in the legend.
    The y axis reaches past the highest interval, and the legend sits above the axes, so that
    neither hides a bar. Returns the figure it saved to `path`."""
    labels = list(dict.fromkeys(r.label for r in rows))
    conditions = [c for c in dict.fromkeys(r.perturbation for r in rows) if c != "clean"]
    cell = {(r.label, r.perturbation): r.kept for r in rows}
    fig = Figure(figsize=(max(6.0, 1.3 * len(conditions) + 2), 3.6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    width = 0.8 / max(len(labels), 1)
    x = np.arange(len(conditions))
    for i, label in enumerate(labels):
        kept = [cell.get((label, c)) for c in conditions]
        points = np.array([np.nan if k is None else 100 * k[0] for k in kept])
        low = np.array([0.0 if k is None else 100 * (k[0] - k[1]) for k in kept])
        high = np.array([0.0 if k is None else 100 * (k[2] - k[0]) for k in kept])
        ax.bar(
            x + (i - (len(labels) - 1) / 2) * width,
            points,
            width,
            yerr=[low, high],
            capsize=2,
            color=method_colour(label, labels),
            label=legend_label(label),
        )
    if bar is not None:
        ax.axhline(100 * bar, color="black", linestyle="--", linewidth=1, label=f"{100 * bar:.0f}% kept")
    ax.set_xticks(x, conditions, rotation=20)
    ax.set_ylabel("clean success kept (%)")
    highest = max((100 * r.kept[2] for r in rows if r.kept is not None), default=100.0)
    ax.set_ylim(0, max(120.0, 10 * np.ceil(highest / 10) + 10))
    ax.legend(fontsize=7, ncol=min(7, len(labels) + 1), loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig


def episode_frames_figure(
    frames: Mapping[str, Sequence[Mapping[str, np.ndarray]]], view: str, path: Path, columns: int = 6
) -> None:
    """One row per condition: `columns` frames of `view` (uint8 CHW) evenly spaced through its episode."""
    fig = Figure(figsize=(1.3 * columns + 1.2, 1.3 * len(frames)))
    FigureCanvasAgg(fig)
    for row, (condition, episode) in enumerate(frames.items()):
        steps = np.linspace(0, len(episode) - 1, columns).round().astype(int)
        for col, step in enumerate(steps):
            ax = fig.add_subplot(len(frames), columns, row * columns + col + 1)
            image = episode[step][view]
            ax.imshow(image[0] if image.shape[0] == 1 else image.transpose(1, 2, 0), cmap="gray")
            ax.set_xticks([])
            ax.set_yticks([])
            if col == 0:
                ax.set_ylabel(condition, fontsize=7)
            if row == 0:
                ax.set_title(f"step {step}", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
