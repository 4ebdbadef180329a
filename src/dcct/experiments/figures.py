"""The report's figures: learning curves with bootstrap bands, the rliable aggregates, and Fig. 6's
pretraining-iterations plot. Each is a PNG written beside report.md, rendered with Agg."""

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
from dcct.registry import TASKS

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


def curve_figure(sweep: Sweep, task: str, out: Path) -> FigureInfo | None:
    """Success (last step) against env steps on `task`, one line per label; None without results."""
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot()
    single: list[str] = []
    drawn = 0
    for label in sweep.labels:
        runs = sweep.group(task, label)
        if not runs:
            continue
        steps, scores = aligned_success(runs)
        if steps.size == 0:
            continue
        mean, ci = curve_band(scores)
        line = ax.plot(steps, 100 * mean, marker="." if steps.size < 30 else None, label=f"{label} (n={len(runs)})")[0]
        if ci is None:
            single.append(label)
        else:
            ax.fill_between(steps, 100 * ci[0], 100 * ci[1], color=line.get_color(), alpha=0.2, linewidth=0)
        drawn += 1
    if not drawn:
        return None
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
        f"the seeds share; bands: {CONFIDENCE:.0%} stratified bootstrap CIs of that mean "
        f"(rliable, {BOOTSTRAP_REPS} reps)."
    )
    if single:
        caption += " Single seed, so a line without a band: " + ", ".join(single) + "."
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


def aggregates_figure(iqm: Mapping[str, Interval], poi: Mapping[str, Interval], out: Path) -> FigureInfo:
    panels = 1 + bool(poi)
    fig = Figure(figsize=(4.2 * panels, 0.5 * max(len(iqm), len(poi)) + 1.8))
    _interval_panel(
        fig.add_subplot(1, panels, 1),
        {k: Interval(100 * v.point, 100 * v.low, 100 * v.high) for k, v in iqm.items()},
        "IQM of final success",
        "final success (%)",
        (-3, 103),
    )
    if poi:
        _interval_panel(
            fig.add_subplot(1, panels, 2),
            {f"dcct > {k}": v for k, v in poi.items()},
            "Probability of improvement",
            "P(dcct > other)",
            (-0.03, 1.03),
        )
    file = "aggregates.png"
    _save(fig, out / file)
    caption = (
        f"Aggregates across tasks: points are estimates, bars {CONFIDENCE:.0%} stratified bootstrap CIs "
        f"(rliable, {BOOTSTRAP_REPS} reps) over seeds."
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
