"""How much of its clean success each cpu-preset policy keeps under every visual perturbation.

    python benchmarks/robustness_reach_cpu.py [--train] [--methods dcct,dcct-aug,...] [--seeds 0,1]
                                              [--episodes 50] [--strong conv,overlay] [--report-only]
                                              [--task reach] [--runs TEMPLATE] [--out DIR]

Reach by default; `--task push --methods dcct-asym --seeds 0 --runs 'DIR/{task}_{label}_s{seed}'`
measures another task's runs the same way (into docs/results/robustness_<task>/).
For each method and seed: with --train, trains the policy first if it is missing or unfinished
(`benchmarks/learn_cpu.py` into benchmarks/runs/<task>-<method>-cpu-s<seed>, results under
docs/results/robustness_<task>/training/); a `<method>-aug` label is the method with `--svea.strong
STRONG`. Then evaluates the final policy on the clean scene and under each perturbation, on the same
fixed test episodes (`dcct eval RUN --perturb all --episodes N`), and keeps a copy of the run's
robustness.json in docs/results/robustness_reach/. From those copies it writes retention.csv
(method,seed,condition,episodes,success), retention.png, frames.png (one episode of the first
method's seed-0 policy under each condition) and README.md. --report-only rebuilds the page from
the committed copies alone.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe_machine  # noqa: E402
from dcct.envs.perturb import PERTURBATIONS  # noqa: E402
from dcct.experiments.figures import is_privileged_critic, legend_label  # noqa: E402
from dcct.experiments.robustness import (  # noqa: E402
    RobustnessRow,
    kept_difference,
    retention_records,
    robustness_markdown,
    robustness_rows,
    wide_markdown,
)
from dcct.experiments.robustness_figures import episode_frames_figure, retention_chart  # noqa: E402
from dcct.train.policy import ROBUSTNESS_FILE, evaluate_robustness  # noqa: E402

RUNS = "benchmarks/runs/{task}-{label}-cpu-s{seed}"
OUT = Path("docs/results/robustness_reach")
TASK = "reach"
METHODS = "dcct,dcct-aug,dcct-2view,dcct-2view-aug,svea-cnn,ferm"
#: The bars of the issue that asked for this measurement, for the verdict lines.
KEPT_BAR, CLEAN_BAR = 0.80, 0.85
TASK_TITLES = {"reach": "Reach", "push": "Push", "pick_and_place": "Pick-and-Place"}


def base_method(label: str) -> str:
    return label.removesuffix("-aug")


def run_dir(label: str, seed: int) -> Path:
    return Path(RUNS.format(task=TASK, label=label, seed=seed))


def finished(run: Path) -> bool:
    summary = run / "summary.json"
    return summary.exists() and bool(json.loads(summary.read_text()).get("finished"))


def train(label: str, seed: int, strong: str) -> None:
    extra = ["--svea.strong", strong] if label.endswith("-aug") else []
    command = [
        sys.executable,
        str(Path(__file__).parent / "learn_cpu.py"),
        *("--task", TASK, "--method", base_method(label), "--seed", str(seed), "--name", label),
        *("--run-dir", str(run_dir(label, seed)), "--results-dir", str(OUT / "training"), *extra),
    ]
    print(" ".join(command), flush=True)
    if subprocess.call(command) != 0:
        raise SystemExit(f"training {label} seed {seed} failed; rerun to resume it")


def evaluate(label: str, seed: int, episodes: int) -> float | None:
    """Evaluate the run unless its copy already holds this many episodes at its last step; seconds taken."""
    run, copy = run_dir(label, seed), OUT / f"{label}_s{seed}_robustness.json"
    if not (run / "config.json").exists():
        return None
    if copy.exists():
        saved = json.loads(copy.read_text())
        summary = run / "summary.json"
        steps = json.loads(summary.read_text()).get("steps") if summary.exists() else None
        if saved["episodes"] == episodes and saved["step"] == steps:
            return None
    started = time.perf_counter()
    evaluate_robustness(run, "all", episodes=episodes, device="cpu")
    OUT.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(run / ROBUSTNESS_FILE, copy)
    return time.perf_counter() - started


def load(labels: list[str], seeds: list[int]) -> dict[str, dict[int, dict[str, Any]]]:
    results: dict[str, dict[int, dict[str, Any]]] = {}
    for label in labels:
        for seed in seeds:
            copy = OUT / f"{label}_s{seed}_robustness.json"
            if copy.exists():
                results.setdefault(label, {})[seed] = json.loads(copy.read_text())
    return results


def write_csv(records: list[dict[str, Any]]) -> None:
    with open(OUT / "retention.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["method", "seed", "condition", "episodes", "success"])
        writer.writeheader()
        writer.writerows(records)


def frames_of(label: str, seed: int) -> dict[str, list[dict[str, Any]]]:
    """The first test episode of a policy on the clean scene and under each perturbation."""
    from dcct.train.evaluate import evaluate as run_episodes
    from dcct.train.policy import load_checkpoint_policy

    saved = load_checkpoint_policy(run_dir(label, seed), "cpu")
    env: Any = saved.wiring.make_eval_env()
    frames = {"clean": run_episodes(saved.agent, env, 1, record_first=True).frames}
    for name in PERTURBATIONS:
        env.set_perturbation(name)
        frames[name] = run_episodes(saved.agent, env, 1, record_first=True).frames
    env.close()
    return frames


def pct(value: tuple[float, float, float] | None) -> str:
    return "–" if value is None else f"{100 * value[0]:+.0f} [{100 * value[1]:+.0f}, {100 * value[2]:+.0f}]"


def saliency_lines(results: dict[str, dict[int, dict[str, Any]]]) -> list[str]:
    """The third view's effect on the clean success kept, per perturbation, with and without augmentation."""
    candidates = (("dcct", "dcct-2view"), ("dcct-aug", "dcct-2view-aug"))
    pairs = [(a, b) for a, b in candidates if a in results and b in results]
    if not pairs:
        return ["Not measured yet: it needs dcct and dcct-2view (or their -aug runs)."]
    lines = ["| perturbation | " + " | ".join(f"{a} − {b} (points kept)" for a, b in pairs) + " |"]
    lines.append("|---" * (len(pairs) + 1) + "|")
    for name in PERTURBATIONS:
        cells = [pct(kept_difference(list(results[a].values()), list(results[b].values()), name)) for a, b in pairs]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def verdict_lines(rows: list[RobustnessRow], results: dict[str, dict[int, dict[str, Any]]]) -> list[str]:
    """dcct-aug against the issue's bars: each miss with its shortfall, and against svea-cnn with an interval."""
    cell = {(r.label, r.perturbation): r for r in rows}
    aug = [r for r in rows if r.label == "dcct-aug" and r.perturbation != "clean"]
    if not aug:
        return ["dcct-aug is not measured yet."]
    clean = cell[("dcct-aug", "clean")].success[0]
    short = [r for r in aug if r.kept is None or r.kept[0] < KEPT_BAR]
    lines = [
        f"- Clean success {100 * clean:.0f}% (bar {100 * CLEAN_BAR:.0f}%): "
        + ("met." if clean >= CLEAN_BAR else f"missed by {100 * (CLEAN_BAR - clean):.0f} points."),
        f"- Clean success kept under every perturbation (bar {100 * KEPT_BAR:.0f}%): "
        + (
            "met."
            if not short
            else "missed under "
            + ", ".join(
                f"{r.perturbation} ({'no clean success' if r.kept is None else f'{100 * r.kept[0]:.0f}%'})"
                for r in short
            )
            + "."
        ),
    ]
    if "svea-cnn" not in results:
        return [*lines, "- Against svea-cnn under color-hard and texture: svea-cnn is not measured yet."]
    for name in ("color-hard", "texture"):
        mine, theirs = cell.get(("dcct-aug", name)), cell.get(("svea-cnn", name))
        if mine and theirs and mine.kept and theirs.kept:
            gap = kept_difference(list(results["dcct-aug"].values()), list(results["svea-cnn"].values()), name)
            ahead = mine.kept[0] > theirs.kept[0]
            lines.append(
                f"- {name}: dcct-aug keeps {100 * mine.kept[0]:.0f}%, svea-cnn {100 * theirs.kept[0]:.0f}% "
                f"(difference {pct(gap)} points): {'ahead' if ahead else 'not ahead'}."
            )
    return lines


def page(results: dict[str, dict[int, dict[str, Any]]], rows: list[RobustnessRow], strong: str) -> str:
    m = describe_machine()
    policies = [
        f"| {legend_label(label)} | {seed} | {data['step']} | {data['episodes']} | "
        f"{100 * data['clean']['success_last']:.0f} |"
        for label, by_seed in results.items()
        for seed, data in sorted(by_seed.items())
    ]
    return "\n".join(
        [
            f"# Robustness on {TASK_TITLES.get(TASK, TASK)}: clean success kept under each visual perturbation",
            "",
            f"Rebuilt by `python benchmarks/robustness_reach_cpu.py --task {TASK} --report-only` from the "
            "robustness.json copies in this folder; `--train` trains and evaluates what is missing. Last written on "
            f"{m['cpu']}, {m['cores']} cores, torch {m.get('torch', '?')} on CPU, MuJoCo through Mesa EGL. Each "
            f"policy is the final checkpoint of a `cpu` preset {TASK} run; every condition runs the same test "
            "episodes (seeds 2e9 + i) with the mean action on the centre crop; success is `is_success` at the "
            "last step. `-aug` is the method with SVEA's strong augmentation in its critic loss "
            f"(`--svea.strong {strong}`, docs/decisions.md); svea-cnn has its own (conv). The perturbations are "
            "in docs/robustness.md. Intervals: 95% hierarchical bootstrap (seeds, then episodes within a seed, "
            "paired between the clean and the perturbed run of the same episodes).",
            "",
            *(
                [
                    "**PRIVILEGED TRAINING**: the `-asym` policies were trained against a critic that read Fetch's "
                    "state (docs/privileged_critic.md); they act, and were evaluated here, from pixels alone.",
                    "",
                ]
                if any(is_privileged_critic(label) for label in results)
                else []
            ),
            *(
                [
                    "**Visible goal marker**: the `-marker` policies were trained and evaluated, in every condition, "
                    "with `--goal-marker visible` (a 4 cm half-opaque goal sphere, an environment change; "
                    "docs/decisions.md), so their rows are not comparable one for one with the others.",
                    "",
                ]
                if any("marker" in label.split("-") for label in results)
                else []
            ),
            "![clean success kept](retention.png)",
            "",
            "## Success (%) by condition, mean over seeds",
            "",
            *wide_markdown(rows),
            "",
            "## dcct-aug against its bars",
            "",
            *verdict_lines(rows, results),
            "",
            "## Does the saliency view help or hurt?",
            "",
            "Clean success kept with the three views minus with two (percentage points, 95% CI); above 0: "
            "the saliency view helps.",
            "",
            *saliency_lines(results),
            "",
            "## With intervals, and the share of clean success kept",
            "",
            *robustness_markdown(rows),
            "",
            "## One episode under each condition",
            "",
            "![frames](frames.png)",
            "",
            "## The policies",
            "",
            "| method | seed | checkpoint step | episodes per condition | clean success (%) |",
            "|---|---|---|---|---|",
            *policies,
            "",
            *(
                ["Training curves, commands and wall-clock of each policy: `training/`."]
                if (OUT / "training").is_dir()
                else [
                    f"The policies are learning-curve runs: their curves, commands and wall-clock are in "
                    f"`../cpu_{TASK}/`, and the `run` field of each copy names its run directory."
                ]
            ),
            "",
        ]
    )


def main() -> None:
    global OUT, RUNS, TASK  # where the runs are and where every file this script writes goes
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", default=METHODS)
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--strong", default="conv,overlay", help="the strong augmentation of the -aug runs")
    parser.add_argument("--train", action="store_true", help="train the missing or unfinished policies first")
    parser.add_argument("--report-only", action="store_true", help="only rebuild the page from the committed copies")
    parser.add_argument("--frames-of", default="dcct-aug", help="whose seed-0 episode frames.png shows")
    parser.add_argument("--task", default=TASK, help="the task of the runs (default reach)")
    parser.add_argument("--runs", default=RUNS, help=f"the run directories, a template (default {RUNS})")
    parser.add_argument("--out", type=Path, default=None, help="where the page and its files go")
    parser.add_argument("--threads", type=int, default=1, help="torch threads of the evaluations (1 beside other runs)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)  # a thread per core, beside another run, is several times slower
    TASK, RUNS = args.task, args.runs
    OUT = args.out or Path(f"docs/results/robustness_{TASK}")
    labels, seeds = args.methods.split(","), [int(s) for s in args.seeds.split(",")]
    if not args.report_only:
        for label in labels:
            for seed in seeds:
                if args.train and not finished(run_dir(label, seed)):
                    train(label, seed, args.strong)
                seconds = evaluate(label, seed, args.episodes)
                if seconds is not None:
                    print(f"{label} seed {seed}: evaluated in {seconds / 60:.1f} min", flush=True)
    results = load(labels, seeds)
    if not results:
        raise SystemExit(f"no robustness.json copies in {OUT}; run with --train first")
    OUT.mkdir(parents=True, exist_ok=True)
    rows = robustness_rows({label: list(by_seed.values()) for label, by_seed in results.items()})
    write_csv(retention_records(results))
    retention_chart(rows, OUT / "retention.png", KEPT_BAR)
    shown = args.frames_of if args.frames_of in results else next(iter(results))
    if not args.report_only and run_dir(shown, min(results[shown])).exists():
        episode_frames_figure(frames_of(shown, min(results[shown])), "eye_to_hand", OUT / "frames.png")
    (OUT / "README.md").write_text(page(results, rows, args.strong))
    print(f"wrote {OUT}/README.md, retention.csv and the figures")


if __name__ == "__main__":
    main()
