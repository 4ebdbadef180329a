"""Tables and curves of the cpu-recipe runs of one task, from what benchmarks/learn_cpu.py wrote.

    python benchmarks/report_cpu.py --task push [--results-dir DIR]

Reads docs/results/cpu_<task>/<method>_s<seed>.json and <method>_s<seed>_eval.csv, and writes
docs/results/cpu_<task>/curves.png and the measured part of results.md between its markers (the
prose around them is written by hand). Unfinished runs are drawn and listed as such.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from dcct.experiments.figures import SeedCurve, legend_label, seed_curves_figure
from dcct.metrics import format_steps
from dcct.registry import TASK_NAMES
from dcct.train.run_logs import read_rows

RESULTS = Path("docs/results")
BEGIN, END = "<!-- measured: begin (benchmarks/report_cpu.py) -->", "<!-- measured: end -->"


def table(records: list[dict]) -> str:
    lines = [
        "| run | steps run | steps to 90% | wall-clock to 90% | final success | ms/step | wall-clock | run commit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in records:
        name = legend_label(r["name"], f"{r['name']} s{r['seed']}")
        steps = f"{r['steps_run']:,}" + ("" if r["finished"] else f" of {r['steps_planned']:,} (unfinished)")
        wall90 = "–" if r["wall_s_to_90"] is None else f"{r['wall_s_to_90'] / 60:.0f} min"
        lines.append(
            f"| {name} | {steps} | {format_steps(r['steps_to_90'])} | {wall90} | {r['final_success']:.2f} | "
            f"{r['ms_per_step']:.0f} | {r['wall_s'] / 60:.0f} min | {r.get('run_commit') or '?'} |"
        )
    return "\n".join(lines)


def do_nothing_success(task: str) -> float | None:
    """What zero actions score on the evaluation episodes (benchmarks/do_nothing.py), if measured."""
    path = RESULTS / "do_nothing.json"
    return json.loads(path.read_text())["tasks"][task]["success_last"] if path.is_file() else None


def plot(records: list[dict], folder: Path, title: str, do_nothing: float | None = None) -> Path:
    curves = []
    for r in records:
        rows = read_rows(folder / f"{r['name']}_s{r['seed']}_eval.csv")
        curves.append(
            SeedCurve(
                r["name"],
                r["seed"],
                np.array([int(x["step"]) for x in rows]),
                np.array([float(x["success_last"]) for x in rows]),
                r["finished"],
            )
        )
    seed_curves_figure(curves, folder / "curves.png", title, do_nothing)
    return folder / "curves.png"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", required=True, choices=TASK_NAMES)
    parser.add_argument("--results-dir", type=Path, help="the results folder (default docs/results/cpu_<task>)")
    parser.add_argument("--title", default="cpu recipe", help="the recipe's name in the plot title")
    args = parser.parse_args()
    folder = args.results_dir or RESULTS / f"cpu_{args.task}"
    # A run's name is its file's: the method, or a labelled variant of it (state-sac-tuned, dcct-asym).
    records = [
        {**json.loads(p.read_text()), "name": p.stem.rsplit("_s", 1)[0]} for p in sorted(folder.glob("*_s[0-9]*.json"))
    ]
    if not records:
        raise SystemExit(f"error: no run results in {folder}; run benchmarks/learn_cpu.py first")
    plot(records, folder, f"{args.task}, {args.title}", do_nothing_success(args.task))
    measured = f"{BEGIN}\n{table(records)}\n\n![curves](curves.png)\n{END}"
    page = folder / "results.md"
    text = page.read_text() if page.exists() else f"# {args.task} at the cpu recipe\n\n{BEGIN}\n{END}\n"
    if BEGIN not in text or END not in text:
        raise SystemExit(f"error: {page} lacks the markers {BEGIN} ... {END}; put them back where the table goes")
    head, rest = text.split(BEGIN, 1)
    page.write_text(head + measured + rest.split(END, 1)[1])
    print(f"wrote {page} and {folder / 'curves.png'} ({len(records)} runs)")


if __name__ == "__main__":
    main()
