"""Proof that the `cpu` preset learns FetchReach from pixels: dcct and ferm, curve and wall-clock.

    python benchmarks/learn_reach_cpu.py [--methods dcct,ferm] [--seeds 0,1] [--report-only] [--parallel]

Each method trains with `dcct train --preset cpu --task reach` into benchmarks/runs/ (one method
after the other, so each has the whole machine). A finished run is not redone; an interrupted one
is resumed. Then it writes docs/results/cpu_reach.md and docs/results/cpu_reach.png with the
measured curves, steps and wall-clock to 90% success, and the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import matplotlib  # noqa: E402

from _machine import describe_machine  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from dcct.metrics import format_steps, summarize  # noqa: E402
from dcct.train.run_logs import read_rows  # noqa: E402

RUNS = Path("benchmarks/runs")
RESULTS = Path("docs/results")


def run_dir(method: str, seed: int) -> Path:
    return RUNS / f"reach-{method}-cpu-s{seed}"


def train_command(method: str, seed: int) -> list[str] | None:
    """The `dcct train` command that starts or resumes this run; None when it has finished."""
    out = run_dir(method, seed)
    summary = out / "summary.json"
    if summary.exists() and json.loads(summary.read_text()).get("finished"):
        print(f"{out}: finished already")
        return None
    dcct = [sys.executable, "-m", "dcct.cli", "train"]
    if (out / "config.json").exists():
        cmd = [*dcct, "--resume", str(out), "--quiet"]
    else:
        cmd = [*dcct, "--preset", "cpu", "--task", "reach", "--method", method, "--seed", str(seed), "--out", str(out), "--quiet"]
    return cmd


def train_all(methods: list[str], seeds: list[int], parallel: bool) -> None:
    """One after the other (each with the whole machine), or side by side with one core each."""
    RUNS.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    if parallel:  # one thread each for torch and for Mesa's llvmpipe, or they fight over the cores
        env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", LP_NUM_THREADS="1")
    procs = []
    for seed in seeds:
        for method in methods:
            cmd = train_command(method, seed)
            if cmd is None:
                continue
            print(" ".join(cmd), flush=True)
            log = open(RUNS / f"reach-{method}-cpu-s{seed}.log", "a")
            proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=log)
            if parallel:
                procs.append(proc)
            elif proc.wait() != 0:
                raise SystemExit(f"{method} failed; see {log.name}")
    for proc in procs:
        proc.wait()


def report(methods: list[str], seeds: list[int]) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6.5, 4))
    lines = []
    colors = {m: f"C{i}" for i, m in enumerate(methods)}
    styles = ["-", "--", ":", "-."]
    for method in methods:
        for k, seed in enumerate(seeds):
            out = run_dir(method, seed)
            if not (out / "eval.csv").exists():
                lines.append(f"| {method} | {seed} | not run | | | | | | | | |")
                continue
            rows = read_rows(out / "eval.csv")
            steps = [int(r["step"]) for r in rows]
            success = [float(r["success_last"]) for r in rows]
            wall = [float(r["wall_s"]) for r in rows]
            summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {}
            finished = bool(summary.get("finished"))
            device = json.loads((out / "config.json").read_text()).get("device_name", "?")
            # eval.csv alone is enough, so a run still going (or interrupted) can be reported too.
            metrics = summarize(steps, success, float(rows[-1]["train_s"]), max(steps[-1], 1))
            at90 = next((i for i, s in enumerate(success) if s >= 0.9 - 1e-9), None)
            wall90 = f"{wall[at90] / 60:.1f} min" if at90 is not None else "–"
            ax.plot([s / 1000 for s in steps], success, marker="o", ms=3, color=colors[method],
                    ls=styles[k % len(styles)], label=f"{method} seed {seed}")
            status = f"{steps[-1]}" + ("" if finished else " (unfinished)")
            lines.append(
                f"| {method} | {seed} | {format_steps(metrics.steps_to_90)} | {wall90} | "
                f"{format_steps(metrics.steps_to_convergence)} | {metrics.final_success:.2f} | {metrics.ms_per_step:.0f} | "
                f"{status} | {wall[0] / 60:.1f} min | {wall[-1] / 60:.1f} min | {device} |"
            )
            shutil.copyfile(out / "eval.csv", RESULTS / f"cpu_reach_{method}_s{seed}_eval.csv")
    ax.axhline(0.9, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("env steps (thousands)")
    ax.set_ylabel("success rate (last step, 20 episodes)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("FetchReach from pixels, cpu preset")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(RESULTS / "cpu_reach.png", dpi=110)
    m = describe_machine()
    text = f"""# FetchReach from pixels on a 2-core CPU (`cpu` preset)

Measured by `python benchmarks/learn_reach_cpu.py --seeds {",".join(map(str, seeds))}` on {m['cpu']},
{m['cores']} cores, torch {m.get('torch', '?')} on CPU, MuJoCo rendering through Mesa EGL. One run per
method and seed; evaluation every 1000 steps over 20 fixed episodes with the mean action on the
centre crop. Success is `is_success` at the last step. Wall-clock counts everything from the
start of the run (recording demos, CURL pretraining, training, evaluations, checkpoints). The
target: 90% within 60 minutes, and no more than 120. The device column gives the threads each
run had.

| method | seed | steps to 90% | wall-clock to 90% | steps to convergence | final success (last 3 evals) | ms/step (training) | steps run | demos + pretraining | wall-clock | device |
|---|---|---|---|---|---|---|---|---|---|---|
{chr(10).join(lines)}

![curves](cpu_reach.png)

Raw curves: the `cpu_reach_METHOD_sSEED_eval.csv` files beside this page.
"""
    (RESULTS / "cpu_reach.md").write_text(text)
    print(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", default="dcct,ferm")
    parser.add_argument("--seeds", default="0,1", help="comma-separated seeds (default 0,1)")
    parser.add_argument("--report-only", action="store_true")
    parser.add_argument("--parallel", action="store_true", help="run the methods side by side, one core each")
    args = parser.parse_args()
    methods = args.methods.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    if not args.report_only:
        train_all(methods, seeds, args.parallel)
    report(methods, seeds)


if __name__ == "__main__":
    main()
