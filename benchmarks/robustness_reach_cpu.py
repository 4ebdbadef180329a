"""How well the cpu-preset Reach policies hold up under visual perturbations: dcct and ferm, 2 seeds.

    python benchmarks/robustness_reach_cpu.py [--methods dcct,ferm] [--seeds 0,1] [--episodes 20] [--report-only]

Evaluates the final policy of each Reach run that `benchmarks/learn_cpu.py` trained
(benchmarks/runs/reach-METHOD-cpu-sSEED) on the clean scene and under every perturbation, with the
same 20 fixed evaluation seeds for all (`dcct eval RUN --perturb all`), which writes each run's
robustness.json. Then writes docs/results/robustness_reach_cpu.md with the table and the machine.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe_machine  # noqa: E402
from dcct.experiments.robustness import (  # noqa: E402
    read_robustness,
    robustness_markdown,
    robustness_rows,
    wide_markdown,
)
from dcct.train.policy import evaluate_robustness  # noqa: E402

RUNS = Path("benchmarks/runs")
OUT = Path("docs/results/robustness_reach_cpu.md")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", default="dcct,ferm")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument(
        "--report-only", action="store_true", help="only rewrite the page from the robustness.json files"
    )
    args = parser.parse_args()
    methods, seeds = args.methods.split(","), [int(s) for s in args.seeds.split(",")]

    results: dict[str, list[dict]] = {}
    runs = []
    for method in methods:
        for seed in seeds:
            run = RUNS / f"reach-{method}-cpu-s{seed}"
            if not args.report_only:
                started = time.perf_counter()
                evaluate_robustness(run, "all", episodes=args.episodes, device="cpu")
                print(f"{run}: evaluated in {time.perf_counter() - started:.0f} s", flush=True)
            data = read_robustness(run)
            if data is None:
                print(f"{run}: no robustness.json, left out")
                continue
            results.setdefault(method, []).append(data)
            summary = run / "summary.json"
            finished = summary.exists() and json.loads(summary.read_text()).get("finished")
            runs.append(
                f"| {method} | {seed} | {data['step']} | {'finished' if finished else 'unfinished'} | "
                f"{100 * data['clean']['success_last']:.0f} |"
            )
    rows = robustness_rows(results)
    m = describe_machine()
    text = "\n".join(
        [
            "# Robustness of the cpu-preset Reach policies",
            "",
            f"Measured by `python benchmarks/robustness_reach_cpu.py` on {m['cpu']}, {m['cores']} cores, torch "
            f"{m.get('torch', '?')} on CPU, MuJoCo through Mesa EGL. Each policy is the final checkpoint of a "
            "`cpu` preset run on FetchReach (docs/results/cpu_reach.md); each condition runs the same "
            f"{args.episodes} fixed evaluation episodes (seeds 2e9 + i) with the mean action on the centre crop; "
            "success is `is_success` at the last step. The perturbations are in docs/robustness.md.",
            "",
            "## Success (%) by condition, mean over seeds",
            "",
            *wide_markdown(rows),
            "",
            "## With 95% bootstrap CIs over seeds, and the fraction of clean success kept",
            "",
            *robustness_markdown(rows),
            "",
            "## The policies",
            "",
            "| method | seed | checkpoint step | run | clean success (%) |",
            "|---|---|---|---|---|",
            *runs,
            "",
        ]
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
