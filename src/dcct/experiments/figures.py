"""The project's figures, rendered with Agg: the report's learning curves, the rliable aggregates and
Fig. 6's pretraining-iterations plot, and the per-seed curves of the committed results.

Every figure follows the same rules: one colour per method (`method_colour`), PRIVILEGED in the
legend of a privileged-state run (`legend_label`), a do-nothing line where success is plotted and one
is known, and an interval band only over `MIN_SEEDS_FOR_INTERVAL` seeds or more (fewer: the range).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from dcct.experiments.records import Sweep
from dcct.experiments.statistics import (
    BOOTSTRAP_REPS,
    CONFIDENCE,
    Interval,
    IterationPoint,
    aligned_success,
    curve_band,
)
from dcct.methods import ORACLES
from dcct.registry import TASKS

#: One colour per method, the same in every figure.
METHOD_COLOURS: dict[str, str] = {
    "dcct": "tab:blue",
    "dcct-2view": "tab:cyan",
    "dcct-aug": "navy",
    "dcct-2view-aug": "teal",
    "ferm": "tab:orange",
    "svea-cnn": "tab:green",
    "svea-vit": "tab:olive",
    "patch16": "tab:purple",
    "patch8": "tab:pink",
    "cnn-only": "tab:brown",
    "state-sac": "tab:red",
}
#: Labels that are no method (an ablation's "100 iters") take these, in the order the sweep lists them.
_EXTRA_COLOURS = ("#1b9e77", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666")
DO_NOTHING_COLOUR = "black"
DO_NOTHING_LABEL = "doing nothing (zero actions)"
#: Fewer seeds than this get their range (min to max) drawn, not a confidence interval.
MIN_SEEDS_FOR_INTERVAL = 3


def method_colour(name: str, labels: Sequence[str] = ()) -> str:
    """The colour of a method, the same in every figure; a label that is no method takes the extra
    colour of its place among the other such `labels` (a sweep's labels, so the same in its figures)."""
    if name in METHOD_COLOURS:
        return METHOD_COLOURS[name]
    extras = [label for label in dict.fromkeys(labels) if label not in METHOD_COLOURS]
    return _EXTRA_COLOURS[(extras.index(name) if name in extras else len(extras)) % len(_EXTRA_COLOURS)]


#: How results name a run of the privileged-critic variant: `<method>-asym`, then the labels of any
#: options on it (`dcct-asym-allrows-aux-marker`; `benchmarks/learn_cpu.py`'s `results_label`).
ASYM_PART = "asym"


def is_privileged_critic(method: str) -> bool:
    """A run trained against a privileged critic: `asym` is one of its name's dash-separated parts."""
    return ASYM_PART in method.split("-")[1:]


def is_privileged(method: str) -> bool:
    """A privileged-state oracle, a labelled variant of one (``state-sac-tuned``), or a run trained
    with a privileged critic (``<method>-asym...``)."""
    return any(method == o or method.startswith(f"{o}-") for o in ORACLES) or is_privileged_critic(method)


def legend_label(method: str, text: str | None = None) -> str:
    """`text` (default: the method's name), with PRIVILEGED after it for a privileged-state method, or
    PRIVILEGED TRAINING for a privileged-critic run (whose policy reads pixels only)."""
    text = method if text is None else text
    if is_privileged_critic(method):
        return f"{text} (PRIVILEGED TRAINING)"
    return f"{text} (PRIVILEGED)" if is_privileged(method) else text


def seed_band(scores: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, str]:
    """The per-step mean of `scores` (num_seeds, num_steps), its band (2, num_steps) and the band's name.

    3 seeds or more: the 95% stratified bootstrap CI of the mean. 2 seeds: the range (min to max),
    named so. 1 seed: no band.
    """
    n = scores.shape[0]
    if n >= MIN_SEEDS_FOR_INTERVAL:
        mean, ci = curve_band(scores)
        return mean, ci, f"{CONFIDENCE:.0%} CI"
    mean = scores.mean(axis=0)
    if n == 1:
        return mean, None, ""
    return mean, np.stack([scores.min(axis=0), scores.max(axis=0)]), f"range of {n} seeds"


def draw_do_nothing(ax: Any, success: float | None, scale: float = 1.0) -> None:
    """The do-nothing success as a dashed horizontal line, labelled, when it is known."""
    if success is not None:
        ax.axhline(scale * success, color=DO_NOTHING_COLOUR, ls="--", lw=1, label=f"{DO_NOTHING_LABEL}: {success:.2f}")


#: Figure titles, after the paper, of each experiment `dcct sweep` runs.
EXPERIMENT_TITLES: dict[str, str] = {
    "table1": "Table 1: methods compared",
    "ablation-patching": "Fig. 4: patching (patch16, patch8, conv tokenizer)",
    "ablation-transformer": "Fig. 5: Transformer versus CNN-only",
    "ablation-pretrain": "Fig. 6: pretraining iterations",
    "ablation-saliency": "Fig. 7: saliency on and off",
}


def experiment_title(experiment: str) -> str:
    return EXPERIMENT_TITLES.get(experiment, experiment)


def _save(fig: Figure, path: Path) -> None:
    FigureCanvasAgg(fig)  # render with Agg, without touching pyplot's global backend
    fig.tight_layout()
    fig.savefig(path, dpi=110)


@dataclass(frozen=True)
class FigureInfo:
    """A PNG written beside report.md."""

    file: str
    """Its file name, relative to report.md."""
    title: str
    """Its title (also the alt text)."""
    caption: str
    """One line saying what it shows and what the band or bars are."""


def curve_figure(sweep: Sweep, task: str, out: Path, do_nothing: float | None = None) -> FigureInfo | None:
    """Success (last step) against env steps on `task`, one line per label; None without results.

    `do_nothing`: the success of zero actions on the evaluation episodes, drawn as a line when given.
    """
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot()
    single: list[str] = []
    ranged: list[str] = []
    drawn = 0
    for label in sweep.labels:
        runs = sweep.group(task, label)
        if not runs:
            continue
        steps, scores = aligned_success(runs)
        if steps.size == 0:
            continue
        method = runs[0].entry.method
        colour = method_colour(label, sweep.labels)
        mean, band, band_name = seed_band(scores)
        text = f"{label} (n={len(runs)}" + (f"; band: {band_name})" if band is not None else ")")
        ax.plot(
            steps,
            100 * mean,
            color=colour,
            marker="." if steps.size < 30 else None,
            label=legend_label(method, text),
        )
        if band is None:
            single.append(label)
        else:
            ax.fill_between(steps, 100 * band[0], 100 * band[1], color=colour, alpha=0.2, linewidth=0)
            if len(runs) < MIN_SEEDS_FOR_INTERVAL:
                ranged.append(label)
        drawn += 1
    if not drawn:
        return None
    draw_do_nothing(ax, do_nothing, scale=100)
    name = TASKS[task]
    title = (
        f"{name}: learning curves" if sweep.experiment == "table1" else f"{experiment_title(sweep.experiment)}, {name}"
    )
    ax.set(title=title, xlabel="env steps", ylabel="success rate, last step (%)", ylim=(-3, 103))
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    file = f"curves_{task}.png"
    _save(fig, out / file)
    caption = (
        f"{title}. Lines: mean success rate (`is_success` at the episode's last step) over seeds, on the eval steps "
        f"the seeds share; bands, with {MIN_SEEDS_FOR_INTERVAL} seeds or more: {CONFIDENCE:.0%} stratified "
        f"bootstrap CIs of that mean (rliable, {BOOTSTRAP_REPS} reps)."
    )
    if ranged:
        caption += " Fewer seeds, so the band is their range (min to max), not a CI: " + ", ".join(ranged) + "."
    if single:
        caption += " Single seed, so a line without a band: " + ", ".join(single) + "."
    if do_nothing is not None:
        caption += f" Dashed: doing nothing (zero actions) on the same episodes, {do_nothing:.2f}."
    return FigureInfo(file, title, caption)


def _interval_panel(
    ax: Any, intervals: Mapping[str, Interval], title: str, xlabel: str, xlim: tuple[float, float]
) -> None:
    names = list(intervals)
    points = np.array([intervals[k].point for k in names])
    errors = np.array(
        [
            [intervals[k].point - intervals[k].low for k in names],
            [intervals[k].high - intervals[k].point for k in names],
        ]
    )
    ax.errorbar(points, np.arange(len(names)), xerr=np.clip(errors, 0, None), fmt="o", capsize=4)
    ax.set_yticks(np.arange(len(names)), names)
    ax.set(title=title, xlabel=xlabel, xlim=xlim, ylim=(len(names) - 0.5, -0.5))
    ax.grid(axis="x", alpha=0.3)


def aggregates_figure(
    iqm: Mapping[str, Interval], poi: Mapping[str, Interval], out: Path, seeds: int | None = None
) -> FigureInfo:
    """The IQM and probability-of-improvement panels; `seeds`, the fewest seeds of any label: under
    `MIN_SEEDS_FOR_INTERVAL` the points are drawn without their intervals."""
    bars = seeds is None or seeds >= MIN_SEEDS_FOR_INTERVAL
    if not bars:
        iqm = {k: Interval(v.point, v.point, v.point) for k, v in iqm.items()}
        poi = {k: Interval(v.point, v.point, v.point) for k, v in poi.items()}
    panels = 1 + bool(poi)
    fig = Figure(figsize=(4.2 * panels, 0.5 * max(len(iqm), len(poi)) + 1.8))
    _interval_panel(
        fig.add_subplot(1, panels, 1),
        {legend_label(k): Interval(100 * v.point, 100 * v.low, 100 * v.high) for k, v in iqm.items()},
        "IQM of final success",
        "final success (%)",
        (-3, 103),
    )
    if poi:
        _interval_panel(
            fig.add_subplot(1, panels, 2),
            {f"dcct > {legend_label(k)}": v for k, v in poi.items()},
            "Probability of improvement",
            "P(dcct > other)",
            (-0.03, 1.03),
        )
    file = "aggregates.png"
    _save(fig, out / file)
    caption = (
        f"Aggregates across tasks: points are estimates, bars {CONFIDENCE:.0%} stratified bootstrap CIs "
        f"(rliable, {BOOTSTRAP_REPS} reps) over seeds."
        if bars
        else f"Aggregates across tasks: points are estimates; with {seeds} seeds (fewer than "
        f"{MIN_SEEDS_FOR_INTERVAL}) no interval is drawn (the CIs are in the table)."
    )
    return FigureInfo(file, "Aggregates across tasks", caption)


def iterations_figure(points: Sequence[IterationPoint], out: Path) -> FigureInfo:
    fig = Figure(figsize=(9.6, 3.8))
    ax90, axfin = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for task in dict.fromkeys(p.task for p in points):
        mine = [p for p in points if p.task == task]
        its = np.array([p.iterations for p in mine])
        reached = np.array([p.steps_to_90 is not None for p in mine])
        line = ax90.plot(
            its[reached], [p.steps_to_90 for p in mine if p.steps_to_90 is not None], "o-", label=TASKS[task]
        )[0]
        if (~reached).any():
            ax90.plot(
                its[~reached],
                [p.max_steps for p in mine if p.steps_to_90 is None],
                "x",
                color=line.get_color(),
                markersize=9,
                label=f"{TASKS[task]}: no seed reached 90% (at its last step)",
            )
        means = np.array([p.final_success.mean() for p in mine])
        axfin.plot(its, 100 * means, "o-", color=line.get_color(), label=f"{TASKS[task]} (mean)")
        seeds_x = np.concatenate([np.full(p.final_success.size, p.iterations) for p in mine])
        axfin.scatter(
            seeds_x, 100 * np.concatenate([p.final_success for p in mine]), color=line.get_color(), alpha=0.35, s=14
        )
    ticks = sorted({p.iterations for p in points})
    for ax in (ax90, axfin):
        ax.set_xscale("symlog", linthresh=100)  # 0 iterations sits on the linear part
        ax.set_xticks(ticks, [str(t) for t in ticks])
        ax.minorticks_off()
        ax.set_xlabel("CURL pretraining iterations")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    ax90.set(title="Steps to 90% success", ylabel="env steps (median over seeds that reached it)")
    axfin.set(title="Final success", ylabel="final success, last step (%)", ylim=(-3, 103))
    file = "pretrain_iterations.png"
    _save(fig, out / file)
    caption = (
        "Fig. 6, pretraining iterations: left, the median steps to 90% over the seeds that reached it "
        "(x: no seed did, drawn at its last step); right, final success (mean of the last 3 evaluations), "
        "the line the mean over seeds and dots the seeds, no CI band."
    )
    return FigureInfo(file, "Fig. 6: steps to 90% and final success against pretraining iterations", caption)


@dataclass(frozen=True)
class SeedCurve:
    """One run's evaluation curve, as a committed eval.csv holds it."""

    method: str
    seed: int
    steps: np.ndarray
    success: np.ndarray
    """success_last at each step, in [0, 1]."""
    finished: bool = True


def seed_curves_figure(
    curves: Sequence[SeedCurve], path: Path, title: str, do_nothing: float | None = None, bar: float | None = 0.9
) -> Figure:
    """Success against env steps, one line per method (the mean over its seeds on the steps they
    share) with `seed_band`'s band, the do-nothing line and a grey line at `bar`."""
    fig = Figure(figsize=(7.0, 4.0))
    ax = fig.add_subplot()
    methods = list(dict.fromkeys(c.method for c in curves))
    for method in methods:
        mine = [c for c in curves if c.method == method]
        common = mine[0].steps
        for c in mine[1:]:
            common = np.intersect1d(common, c.steps)
        scores = np.stack([c.success[np.searchsorted(c.steps, common)] for c in mine])
        mean, band, band_name = seed_band(scores)
        seeds = ", ".join(f"s{c.seed}" + ("" if c.finished else " unfinished") for c in mine)
        text = f"{method} ({seeds}" + (f"; mean, band: {band_name})" if band is not None else ")")
        colour = method_colour(method, methods)
        ax.plot(common, mean, color=colour, label=legend_label(method, text))
        if band is not None:
            ax.fill_between(common, band[0], band[1], color=colour, alpha=0.2, linewidth=0)
    draw_do_nothing(ax, do_nothing)
    if bar is not None:
        ax.axhline(bar, color="grey", lw=0.5)
    ax.set(xlabel="env steps", ylabel="success (last step, 20 episodes)", ylim=(-0.02, 1.02), title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)
    return fig


def final_success_chart(
    measured: Mapping[str, Mapping[str, Sequence[float]]],
    do_nothing: Mapping[str, float],
    paper: Mapping[str, Mapping[str, float]],
    path: Path,
    title: str,
) -> Figure:
    """Final success per task: a bar per measured method (the mean, each seed a dot), the paper's
    numbers hatched in the same method's colour, and doing nothing as a dashed segment over the group.

    `measured`: task -> method -> each seed's final success; `paper`: task -> method -> final success;
    both in [0, 1]. Tasks are drawn in `measured`'s order.
    """
    tasks = list(measured)
    bars = [("measured", m) for m in dict.fromkeys(m for t in tasks for m in measured[t])]
    bars += [("paper", m) for m in dict.fromkeys(m for t in tasks for m in paper.get(t, {}))]
    width = 0.8 / len(bars)
    methods = [method for _, method in bars]
    fig = Figure(figsize=(1.2 + 2.4 * len(tasks), 5.0))
    ax = fig.add_subplot()
    labelled: set[tuple[str, str]] = set()
    for x, task in enumerate(tasks):
        for i, (kind, method) in enumerate(bars):
            left = x - 0.4 + i * width
            values = measured[task].get(method) if kind == "measured" else None
            if kind == "paper" and method in paper.get(task, {}):
                values = [paper[task][method]]
            if not values:
                if kind == "measured":
                    ax.text(left + width / 2, 0.02, "not run", rotation=90, ha="center", va="bottom", fontsize=7)
                continue
            _success_bar(ax, left, width, (kind, method), values, methods, labelled)
        if task in do_nothing:
            ax.hlines(
                do_nothing[task],
                x - 0.45,
                x + 0.45,
                colors=DO_NOTHING_COLOUR,
                linestyles="--",
                lw=1,
                label=DO_NOTHING_LABEL if x == 0 else "_nolegend_",
            )
    ax.set_xticks(range(len(tasks)), [TASKS.get(t, t) for t in tasks])
    ax.set(ylabel="final success (last step)", ylim=(0, 1.05), title=title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3, frameon=False)
    _save(fig, path)
    return fig


def _success_bar(
    ax: Any,
    left: float,
    width: float,
    bar: tuple[str, str],
    values: Sequence[float],
    methods: Sequence[str],
    labelled: set[tuple[str, str]],
) -> None:
    """One bar of `final_success_chart`, `bar` = (kind, method): a measured method's mean with each seed
    a dot, or the paper's number hatched; its legend entry only the first time (`labelled`)."""
    kind, method = bar
    text = legend_label(method, f"{method}, measured" if kind == "measured" else f"{method}, paper's Table 1")
    ax.bar(
        left + width / 2,
        float(np.mean(values)),
        width * 0.9,
        color=method_colour(method, methods),
        alpha=1.0 if kind == "measured" else 0.45,
        hatch=None if kind == "measured" else "//",
        edgecolor="white" if kind == "measured" else method_colour(method, methods),
        label=text if (kind, method) not in labelled else None,
    )
    labelled.add((kind, method))
    if kind == "measured" and len(values) > 1:
        ax.scatter([left + width / 2] * len(values), values, color="black", s=10, zorder=3)


def heatmap_figure(
    values: Mapping[str, Mapping[str, float]], path: Path, title: str, colorbar: str = "success (%)"
) -> Figure:
    """A method x condition heat map, each cell written out; `values`: row label -> column -> value."""
    rows = list(values)
    cols = list(dict.fromkeys(c for r in rows for c in values[r]))
    grid = np.array([[values[r].get(c, np.nan) for c in cols] for r in rows], dtype=float)
    fig = Figure(figsize=(1.2 + 1.0 * len(cols), 0.6 + 0.55 * len(rows) + 0.9))
    ax = fig.add_subplot()
    image = ax.imshow(grid, cmap="viridis", vmin=0, vmax=100, aspect="auto")
    for (i, j), v in np.ndenumerate(grid):
        if not np.isnan(v):
            ax.text(j, i, f"{v:.0f}", ha="center", va="center", color="white" if v < 60 else "black", fontsize=9)
    ax.set_xticks(range(len(cols)), cols, rotation=30, ha="right")
    ax.set_yticks(range(len(rows)), [legend_label(r) for r in rows])
    ax.set_title(title, fontsize=10)
    fig.colorbar(image, ax=ax, label=colorbar)
    _save(fig, path)
    return fig
