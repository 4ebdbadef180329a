"""Two or more cpu-recipe methods on one task, side by side, with bootstrap intervals.

    python benchmarks/compare_cpu.py --task push --methods dcct-asym,dcct-2view-asym [--seeds 0,1] [--out STEM]

Reads docs/results/cpu_<task>/<method>_s<seed>.json and _eval.csv (what benchmarks/learn_cpu.py
wrote) and writes STEM.md, STEM.json and STEM.png (default docs/results/cpu_<task>/compare_<a>_vs_<b>):
each method's success over its seeds with a 95% hierarchical bootstrap interval (seeds, then
episodes), and each later method minus the first. Two measures: the final success (the last three
evaluations, 20 episodes each) and the 100-episode final evaluation, at the last step and at any
step. A difference whose interval excludes 0 is called a gain or a loss; otherwise, not resolved.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dcct.experiments.figures import SeedCurve, legend_label, seed_curves_figure
from dcct.experiments.statistics import Interval, draws_interval, success_draws
from dcct.registry import TASK_NAMES
from dcct.train.config import preset
from dcct.train.run_logs import read_rows

RESULTS = Path("docs/results")
LAST_EVALS = 3
"""The final success is the mean of this many last evaluations (docs/metrics.md)."""

MEASURES = {
    "final": "final success (last 3 evaluations)",
    "final_eval_last": "final evaluation (json `final_eval`), last step",
    "final_eval_any": "final evaluation (json `final_eval`), any step",
}


@dataclass(frozen=True)
class SeedRun:
    method: str
    seed: int
    finished: bool
    steps_run: int
    curve: SeedCurve
    rates: dict[str, tuple[float, int]]
    """measure -> (success rate, episodes it is over); a measure the run lacks is absent."""


def load_run(folder: Path, method: str, seed: int) -> SeedRun:
    stem = folder / f"{method}_s{seed}"
    json_path, csv_path = stem.with_suffix(".json"), Path(f"{stem}_eval.csv")
    for path in (json_path, csv_path):
        if not path.is_file():
            raise SystemExit(f"error: {path} is missing; run benchmarks/learn_cpu.py for {method} seed {seed} first")
    record = json.loads(json_path.read_text())
    rows = read_rows(csv_path)
    steps = np.array([int(r["step"]) for r in rows])
    success = np.array([float(r["success_last"]) for r in rows])
    last = rows[-LAST_EVALS:]
    episodes = record.get("eval_episodes", preset("cpu", record["task"]).eval_episodes)
    rates = {"final": (float(np.mean([float(r["success_last"]) for r in last])), episodes * len(last))}
    final_eval = record.get("final_eval")
    if final_eval:
        rates["final_eval_last"] = (float(final_eval["success_last"]), int(final_eval["episodes"]))
        rates["final_eval_any"] = (float(final_eval["success_any"]), int(final_eval["episodes"]))
    finished = bool(record.get("finished", True))
    return SeedRun(
        method, seed, finished, int(record["steps_run"]), SeedCurve(method, seed, steps, success, finished), rates
    )


@dataclass(frozen=True)
class Comparison:
    measure: str
    method: str
    seeds: list[int]
    success: Interval | None
    """The mean over seeds with its interval; None where a seed lacks the measure."""
    minus_first: Interval | None
    """This method's mean minus the first method's, with its interval (None for the first)."""


def compare(runs: dict[str, list[SeedRun]]) -> list[Comparison]:
    methods = list(runs)
    out = []
    for measure in MEASURES:
        draws: dict[str, np.ndarray] = {}
        points: dict[str, float] = {}
        for method in methods:
            seeds = runs[method]
            if all(measure in r.rates for r in seeds) and len({r.rates[measure][1] for r in seeds}) == 1:
                rates = [r.rates[measure][0] for r in seeds]
                draws[method] = success_draws(rates, seeds[0].rates[measure][1], seed=len(draws))
                points[method] = float(np.mean(rates))
        first = methods[0]
        for method in methods:
            have = method in draws
            diff = None
            if have and method != first and first in draws:
                diff = draws_interval(points[method] - points[first], draws[method] - draws[first])
            out.append(
                Comparison(
                    measure,
                    method,
                    [r.seed for r in runs[method]],
                    draws_interval(points[method], draws[method]) if have else None,
                    diff,
                )
            )
    return out


def verdict(diff: Interval | None) -> str:
    if diff is None:
        return "–"
    if diff.low > 0:
        return "gain"
    if diff.high < 0:
        return "loss"
    return "not resolved"


def fmt(x: Interval | None, signed: bool = False) -> str:
    if x is None:
        return "–"
    sign = "+" if signed else ""
    return f"{x.point:{sign}.2f} [{x.low:{sign}.2f}, {x.high:{sign}.2f}]"


def page(task: str, runs: dict[str, list[SeedRun]], rows: list[Comparison], png: str) -> str:
    first = next(iter(runs))
    lines = [
        f"# {' against '.join(runs)} on {task}",
        "",
        "Written by `python benchmarks/compare_cpu.py "
        f"--task {task} --methods {','.join(runs)} --seeds {','.join(str(r.seed) for r in runs[first])}`, "
        "from the runs' committed json and eval.csv. Each interval is a 95% hierarchical percentile "
        "bootstrap (2,000 draws: the seeds resampled, then the episodes within each); with two seeds it is "
        "coarse. A difference is a gain or a loss only where its interval excludes 0.",
        "",
        "| run | steps run |",
        "|---|---|",
    ]
    for method, seeds in runs.items():
        for r in seeds:
            done = f"{r.steps_run:,}" + ("" if r.finished else " (unfinished)")
            lines.append(f"| {legend_label(method, f'{method} s{r.seed}')} | {done} |")
    lines += ["", f"| measure | method | success: mean over seeds [95% CI] | minus {first} [95% CI] | verdict |"]
    lines.append("|---|---|---|---|---|")
    for c in rows:
        minus = "" if c.method == first else fmt(c.minus_first, signed=True)
        said = "" if c.method == first else verdict(c.minus_first)
        lines.append(f"| {MEASURES[c.measure]} | {legend_label(c.method)} | {fmt(c.success)} | {minus} | {said} |")
    lines += ["", f"![curves]({png})", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", required=True, choices=TASK_NAMES)
    parser.add_argument("--methods", required=True, help="comma-separated result names; the first is the baseline")
    parser.add_argument("--seeds", default="0,1", help="comma-separated seeds (default 0,1)")
    parser.add_argument("--results-dir", type=Path, help="the results folder (default docs/results/cpu_<task>)")
    parser.add_argument("--out", type=Path, help="the output stem (default RESULTS_DIR/compare_<a>_vs_<b>)")
    args = parser.parse_args()
    methods = [m for m in args.methods.split(",") if m]
    if len(methods) < 2:
        raise SystemExit(f"error: --methods {args.methods!r} names fewer than two methods; give at least two")
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s]
    except ValueError:
        raise SystemExit(f"error: --seeds {args.seeds!r} is not a comma-separated list of integers") from None
    folder = args.results_dir or RESULTS / f"cpu_{args.task}"
    runs = {m: [load_run(folder, m, s) for s in seeds] for m in methods}
    rows = compare(runs)
    stem = args.out or folder / f"compare_{'_vs_'.join(methods)}"
    stem.parent.mkdir(parents=True, exist_ok=True)
    png = stem.with_name(stem.name + ".png")
    seed_curves_figure(
        [r.curve for seeds_ in runs.values() for r in seeds_], png, f"{args.task}: {' vs '.join(methods)}"
    )
    stem.with_name(stem.name + ".md").write_text(page(args.task, runs, rows, png.name))
    stem.with_name(stem.name + ".json").write_text(json.dumps([asdict(c) for c in rows], indent=2) + "\n")
    print(f"wrote {stem}.md, .json and .png")


if __name__ == "__main__":
    main()
