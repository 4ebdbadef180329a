"""A sweep directory's report: ``report.md`` with Table 1, learning curves, rliable aggregates and figures.

`write_report` reads the sweep (`dcct.experiments.records.load_sweep`), computes its statistics
(`dcct.experiments.statistics`), draws its figures (`dcct.experiments.figures`) and writes the
markdown, beside the paper's numbers (`dcct.paper`). Figures are named relative to the report, and
the sweep by its directory's name, so a report can be committed as written.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dcct.errors import DcctError
from dcct.experiments.figures import FigureInfo, aggregates_figure, curve_figure, experiment_title, iterations_figure
from dcct.experiments.records import Sweep, load_sweep
from dcct.experiments.statistics import (
    BOOTSTRAP_REPS,
    CONFIDENCE,
    CellStats,
    Interval,
    final_scores,
    improvement_intervals,
    iqm_intervals,
    iteration_points,
    table_cell,
)
from dcct.files import write_text_whole
from dcct.metrics import format_steps
from dcct.paper import PAPER_TABLE1
from dcct.registry import TASKS

REPORT_FILE = "report.md"


def _md(text: Any) -> str:
    return str(text).replace("|", "\\|")


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    lines = ["| " + " | ".join(map(_md, header)) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(_md, row)) + " |" for row in rows]
    return lines


def _pct(x: float) -> str:
    return f"{100 * x:.0f}"


def _steps_with_count(step: int | None, k: int, n: int) -> str:
    return format_steps(None) if step is None else f"{format_steps(step)} ({k}/{n})"


def _cell_text(cell: CellStats | None) -> str:
    if cell is None:
        return "no results yet"
    text = (
        f"{_steps_with_count(cell.steps_to_90, cell.reached_90, cell.n)} / "
        f"{_steps_with_count(cell.steps_to_convergence, cell.converged, cell.n)} / "
        f"{_pct(cell.final_success)} (n={cell.n})"
    )
    return text + ("*" if cell.unfinished else "")


def _image(fig: FigureInfo) -> list[str]:
    return [f"![{fig.title}]({fig.file})", "", f"*{fig.caption}*", ""]


def _header_lines(sweep: Sweep, now: dt.datetime) -> list[str]:
    steps = "the preset's own" if sweep.steps is None else f"{sweep.steps:,}"
    machines = "; ".join(f"`{d}`" for d in sweep.device_names) or "unknown"
    return [
        f"# {experiment_title(sweep.experiment)}: sweep report",
        "",
        # The directory's name, not its path: a committed report names no machine's directories.
        f"- Sweep: `{sweep.path.resolve().name}` (run directories under its `runs/`)",
        f"- Experiment: `{sweep.experiment}`, preset `{sweep.preset}`, steps per run: {steps}, "
        f"device: `{sweep.device}`",
        f"- Seeds: {', '.join(map(str, sweep.seeds)) or 'none'}",
        f"- Runs: {len(sweep.runs)} planned; {sweep.count('finished')} finished, "
        f"{sweep.count('unfinished')} unfinished, {sweep.count('missing')} missing",
        f"- Machine(s): {machines}",
        f"- Written: {now.strftime('%Y-%m-%d %H:%M %Z').strip()}",
        "",
        "Success means `is_success` at the last step of an evaluation episode (FERM counted any step; "
        "the any-step rate is reported beside it). Final success is the mean of the last 3 evaluations.",
        "",
    ]


def _our_table(sweep: Sweep) -> list[str]:
    tasks = sweep.tasks
    header = [
        "method",
        *(f"{TASKS[t]} 90% / conv / final" for t in tasks),
        "ms/step",
        "final, any step (" + " / ".join(TASKS[t] for t in tasks) + ")",
    ]
    rows = []
    for label in sweep.labels:
        cells = [table_cell(sweep.group(t, label)) for t in tasks]
        runs = [r for t in tasks for r in sweep.group(t, label)]
        ms = [r.evaluated_metrics.ms_per_step for r in runs]
        devices = {r.device_name for r in runs}
        ms_text = "–" if not ms else f"{np.mean(ms):.1f} (n={len(ms)})" + ("†" if len(devices) > 1 else "")
        any_text = " / ".join("–" if c is None else _pct(c.final_success_any) for c in cells)
        rows.append([label, *map(_cell_text, cells), ms_text, any_text])
    return [
        "### Ours",
        "",
        *_table(header, rows),
        "",
        "Each cell: steps to 90% / steps to convergence / final success (%). Steps are the median over the seeds "
        "that reached them, with how many did (k/n); – when none did, as in the paper. Final success is the mean "
        "over the n seeds. ms/step: training time per env step (evaluation excluded), mean over the label's runs on "
        "all tasks, on the machine(s) above. * includes unfinished runs (metrics of their curves so far). "
        "† runs on more than one machine.",
        "",
    ]


def _paper_table(sweep: Sweep) -> list[str]:
    present = [label for label in sweep.labels if label in PAPER_TABLE1]
    if not present:
        return ["No label of this sweep is one of the paper's Table 1 methods (ferm, svea-cnn, svea-vit, dcct).", ""]
    tasks = sweep.tasks
    rows = []
    for label in present:
        row = PAPER_TABLE1[label]
        cells = [
            " / ".join([format_steps(row.cells[t][0]), format_steps(row.cells[t][1]), f"{row.cells[t][2]:g}"])
            for t in tasks
        ]
        rows.append([f"{row.method} ({label})", *cells, f"{row.ms_per_step:g}"])
    header = ["method", *(f"{TASKS[t]} 90% / conv / final" for t in tasks), "ms/step"]
    return [
        "### The paper's Table 1",
        "",
        *_table(header, rows),
        "",
        "The paper's numbers, for the methods and tasks of this sweep; its ms/step is on the paper's hardware.",
        "",
    ]


def _aggregate_matrices(sweep: Sweep, tasks: Sequence[str]) -> tuple[dict[str, np.ndarray], list[str]]:
    """Each label's (num_seeds, num_tasks) final scores, and a note on every label left out."""
    matrices: dict[str, np.ndarray] = {}
    notes = []
    for label in sweep.labels:
        lacking = [TASKS[t] for t in tasks if not sweep.group(t, label)]
        if lacking:
            notes.append(f"{label}: left out, no results on {', '.join(lacking)}.")
            continue
        scores, seeds = final_scores(sweep, label, tasks)
        if seeds:
            matrices[label] = scores
        else:
            notes.append(f"{label}: left out, no seed has results on every task.")
    return matrices, notes


def _aggregate_lines(sweep: Sweep, out: Path) -> list[str]:
    lines = ["## Aggregates across tasks (rliable)", ""]
    tasks = sweep.tasks_with_results
    matrices, notes = _aggregate_matrices(sweep, tasks)
    if not matrices:
        return lines + [
            "Skipped: no label has a seed with results on every task with results ("
            + ", ".join(TASKS[t] for t in tasks)
            + "), so there is no score matrix to aggregate. "
            + " ".join(notes),
            "",
        ]
    iqm = iqm_intervals(matrices)
    lines += [
        f"Tasks: {', '.join(TASKS[t] for t in tasks)}. Score per run: final success (mean of the last 3 "
        "evaluations, last-step success; so far, for unfinished runs), over each label's seeds with results on every "
        f"task. CIs: {CONFIDENCE:.0%} stratified bootstrap over seeds (rliable, {BOOTSTRAP_REPS} reps).",
        "",
        *_table(
            ["label", "IQM final success (%)", "95% CI", "seeds"],
            [
                [k, f"{100 * v.point:.1f}", f"[{100 * v.low:.1f}, {100 * v.high:.1f}]", matrices[k].shape[0]]
                for k, v in iqm.items()
            ],
        ),
        "",
    ]
    lines += [f"- {n}" for n in notes] + ([""] if notes else [])
    poi: dict[str, Interval] = {}
    others = {k: v for k, v in matrices.items() if k != "dcct"}
    if "dcct" in matrices and others:
        poi = improvement_intervals(matrices["dcct"], others)
        lines += [
            *_table(
                ["comparison", "P(dcct > other)", "95% CI"],
                [[f"dcct > {k}", f"{v.point:.2f}", f"[{v.low:.2f}, {v.high:.2f}]"] for k, v in poi.items()],
            ),
            "",
        ]
    else:
        why = (
            "dcct is not among the labels aggregated"
            if "dcct" not in matrices
            else "there is no other label to compare dcct with"
        )
        lines += [f"No probability of improvement: {why}.", ""]
    seeds = min(m.shape[0] for m in matrices.values())
    return lines + _image(aggregates_figure(iqm, poi, out, seeds))


def _iteration_lines(sweep: Sweep, out: Path) -> list[str]:
    points = iteration_points(sweep)
    lines = ["## Fig. 6: pretraining iterations", ""]
    if not points:
        return lines + ["No run with results has `curl.iterations` in its config.json.", ""]
    rows = [
        [
            TASKS[p.task],
            p.iterations,
            _steps_with_count(p.steps_to_90, p.reached_90, p.n),
            f"{_pct(float(p.final_success.mean()))} (n={p.n})",
        ]
        for p in points
    ]
    return (
        lines
        + [*_table(["task", "CURL iterations", "steps to 90%", "final success (%)"], rows), ""]
        + _image(iterations_figure(points, out))
    )


def _runs_table(sweep: Sweep) -> list[str]:
    rows = []
    for r in sweep.runs:
        e = r.entry
        rows.append(
            [
                e.name,
                TASKS[e.task],
                e.label,
                e.seed,
                r.status,
                "–" if r.steps_done is None else f"{r.steps_done:,}",
                "–" if r.metrics is None else _pct(r.metrics.final_success),
                r.device_name or "–",
                r.versions.get("torch", "–"),
                r.versions.get("mujoco", "–"),
                r.versions.get("dcct_commit", "–"),
                "–" if r.wall_s is None else f"{r.wall_s / 60:.1f}",
            ]
        )
    header = [
        "run",
        "task",
        "label",
        "seed",
        "status",
        "steps done",
        "final success (%)",
        "device",
        "torch",
        "mujoco",
        "dcct commit",
        "wall (min)",
    ]
    return ["## Runs", "", *_table(header, rows), ""]


def _robustness_lines(sweep: Sweep) -> list[str]:
    """The robustness table, from the runs that `dcct eval --perturb` has evaluated (none: no section)."""
    from dcct.experiments.robustness import read_robustness, robustness_markdown, robustness_rows

    results: dict[str, list[dict[str, Any]]] = {}
    for r in sweep.runs:
        data = read_robustness(sweep.path / "runs" / r.name)
        if data is not None:
            name = r.entry.label if len(sweep.tasks) == 1 else f"{r.entry.label} ({TASKS[r.entry.task]})"
            results.setdefault(name, []).append(data)
    if not results:
        return []
    episodes = sorted({d["episodes"] for per_seed in results.values() for d in per_seed})
    return [
        "## Robustness",
        "",
        f"Success under visual perturbations (docs/robustness.md), from `dcct eval RUN --perturb ...` on each run's "
        f"final policy, {', '.join(map(str, episodes))} episodes per condition on the same fixed seeds. Kept: mean "
        "perturbed success over mean clean success. CIs: 95% percentile bootstrap over seeds.",
        "",
        *robustness_markdown(robustness_rows(results)),
        "",
    ]


def render_report(sweep: Sweep, out: Path, now: dt.datetime | None = None) -> str:
    """report.md's text; writes its PNGs into `out` (which must exist)."""
    lines = _header_lines(sweep, now or dt.datetime.now().astimezone())
    lines += ["## Table 1, in the paper's layout", "", *_our_table(sweep), *_paper_table(sweep)]
    figures = [f for t in sweep.tasks if (f := curve_figure(sweep, t, out)) is not None]
    curves_title = "Learning curves" if sweep.experiment == "table1" else experiment_title(sweep.experiment)
    lines += [f"## {curves_title}", ""] + [line for f in figures for line in _image(f)]
    lines += _aggregate_lines(sweep, out)
    if sweep.experiment == "ablation-pretrain":
        lines += _iteration_lines(sweep, out)
    lines += _robustness_lines(sweep)
    lines += _runs_table(sweep)
    return "\n".join(lines)


def write_report(sweep_dir: Path, out: Path | None = None) -> Path:
    """Write `out`/report.md and its PNGs (out defaults to `sweep_dir`/report); return report.md's path."""
    sweep = load_sweep(Path(sweep_dir))
    out = Path(sweep_dir) / "report" if out is None else Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DcctError(f"cannot create the report directory {out} ({exc}); pass another output directory") from None
    path = out / REPORT_FILE
    write_text_whole(path, render_report(sweep, out))
    return path
