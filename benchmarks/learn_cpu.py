"""One method on one task and seed at the cpu recipe: its curve, steps and wall-clock to 90% success.

    python benchmarks/learn_cpu.py --task push --method dcct [--seed 0] [--threads 1] [--run-dir DIR]
                                   [--report-only] [--stop-at STEP] [--results-dir DIR] [FIELD overrides...]

Trains `dcct train --preset cpu` into benchmarks/runs/<task>-<method>-cpu-s<seed>/ (or --run-dir; a
finished run is not redone, an interrupted one is resumed), then writes what it measured to
docs/results/cpu_<task>/<method>_s<seed>.json beside a copy of the run's eval.csv
(<method>_s<seed>_eval.csv): steps and wall-clock to 90%, convergence, final success, ms/step, the
command, the machine and the commit. A finished run also gets its final evaluation: 100 episodes
on the test seeds, success at the last step and at any step (FERM's count). With --report-only it
reports a run as it stands, finished or not (the JSON says which). The JSON's command is the call
that started the run (kept in the run directory as learn_cpu_command.txt), whichever call reports
it. `state-sac` is PRIVILEGED: it reads Fetch's state vector, not pixels; a run with
`--privileged-critic true` is PRIVILEGED TRAINING and is named `<method>-asym`, one with
`--svea.strong KIND` (other than svea-*'s own conv) is named `<method>-aug`, IBRL adds `-ibrl` and
the visible goal marker `-marker` (--name overrides the name; the default run directory carries the
name).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe_machine  # noqa: E402
from dcct.commands import parse_overrides  # noqa: E402
from dcct.metrics import format_steps, summarize  # noqa: E402
from dcct.registry import TASK_NAMES  # noqa: E402
from dcct.train.config import config_from_dict, resolve_config  # noqa: E402
from dcct.train.run_logs import read_rows  # noqa: E402

RUNS = Path("benchmarks/runs")
RESULTS = Path("docs/results")


def train_command(
    out: Path, task: str, method: str, seed: int, threads: int, extra: list[str], stop_at: int | None = None
) -> list[str] | None:
    """The `dcct train` command that starts or resumes the run (pausing at `stop_at`); None when it has finished."""
    summary = out / "summary.json"
    if summary.exists() and json.loads(summary.read_text()).get("finished"):
        return None
    dcct = [sys.executable, "-m", "dcct.cli", "train", *(["--stop-at", str(stop_at)] if stop_at is not None else [])]
    if (out / "config.json").exists():
        return [*dcct, "--resume", str(out), "--threads", str(threads), "--quiet"]
    return [
        *dcct,
        "--preset",
        "cpu",
        "--method",
        method,
        "--task",
        task,
        "--seed",
        str(seed),
        "--threads",
        str(threads),
        "--out",
        str(out),
        "--quiet",
        *extra,
    ]


def portable_command(command: list[str], out: Path) -> str:
    """The command as it can be recorded: the interpreter as `python` and an absolute run
    directory as runs/<its name>, so that no machine's paths are committed."""
    shown = f"runs/{out.name}" if out.is_absolute() else str(out)
    return " ".join(["python", *(shown if arg == str(out) else arg for arg in command[1:])])


#: The learn_cpu command that started a run, kept in its run directory so that a later call
#: (a resume, or --report-only) records how to reproduce the run rather than how it was last called.
INVOCATION = "learn_cpu_command.txt"


def record_invocation(out: Path, argv: list[str]) -> None:
    """Keep this call's command line in `out` once the run exists there (its config.json) and no
    start is recorded yet: a resume keeps the start's, and a refused start records nothing."""
    if (out / "config.json").exists() and not (out / INVOCATION).exists():
        (out / INVOCATION).write_text(portable_command([sys.executable, *argv], out) + "\n")


def call_recording(command: list[str], out: Path, argv: list[str]) -> int:
    """Run `dcct train`, recording this call in `out` as soon as the run has started there: not
    before, because `dcct train` refuses a new run directory that holds anything."""
    with subprocess.Popen(command) as train:
        while train.poll() is None and not (out / "config.json").exists():
            time.sleep(0.2)
        record_invocation(out, argv)
        return train.wait()


def recorded_command(out: Path, command: list[str] | None, finished: bool) -> str:
    """The command that reproduces the run: its first learn_cpu call when recorded, else what this
    call ran; an unfinished run's says that rerunning it resumes."""
    if (out / INVOCATION).exists():
        shown = (out / INVOCATION).read_text().strip()
    elif command:
        shown = portable_command(command, out)
    else:
        return "(reported, not run, by this call; the run directory does not say how it was started)"
    return shown if finished else f"{shown} (unfinished; rerun to resume)"


def measure(out: Path, command: list[str] | None) -> dict:
    """What the run's eval.csv and summary.json say, ready for JSON."""
    rows = read_rows(out / "eval.csv")
    steps = [int(r["step"]) for r in rows]
    success = [float(r["success_last"]) for r in rows]
    wall = [float(r["wall_s"]) for r in rows]
    metrics = summarize(steps, success, float(rows[-1]["train_s"]), max(steps[-1], 1))
    at90 = next((i for i, s in enumerate(success) if s >= 0.9 - 1e-9), None)
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {}
    config = json.loads((out / "config.json").read_text())
    if config["method"] == "state-sac":
        privileged = "state-sac reads Fetch's state vector (observation + desired goal), not pixels"
    elif config_from_dict(config).privileged.critic:
        privileged = "PRIVILEGED TRAINING: the critic read Fetch's state; the deployed actor reads pixels only"
    else:
        privileged = None
    return {
        "privileged": privileged,
        "task": config["task"],
        "method": config["method"],
        "seed": config["seed"],
        "steps_to_90": metrics.steps_to_90,
        "wall_s_to_90": wall[at90] if at90 is not None else None,
        "steps_to_convergence": metrics.steps_to_convergence,
        "final_success": metrics.final_success,
        "ms_per_step": metrics.ms_per_step,
        "steps_run": steps[-1],
        "finished": bool(summary.get("finished")),
        "steps_planned": config["steps"],
        "wall_s": wall[-1],
        "command": recorded_command(out, command, bool(summary.get("finished"))),
        "device": config.get("device_name"),
        "machine": describe_machine(),
        "run_commit": summary.get("versions", {}).get("dcct_commit") or config.get("versions", {}).get("dcct_commit"),
    }


#: FERM's evaluation count.
FINAL_EPISODES = 100


def final_evaluation(out: Path, episodes: int) -> dict:
    """The finished policy on `episodes` of the run's own evaluation episodes, as `dcct eval` runs it:
    the test episodes (the reported seeds), or a probe's validation ones, which keeps a probe's
    final evaluation off the test episodes."""
    from dcct.train.policy import evaluate_saved_policy

    seed_base = int(json.loads((out / "config.json").read_text())["eval_seed_base"])
    result, _ = evaluate_saved_policy(out, episodes=episodes, seed_base=seed_base, device="cpu")
    return {
        "episodes": episodes,
        "seed_base": seed_base,
        "success_last": result.success_last,
        "success_any": result.success_any,
        "mean_return": result.mean_return,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", required=True, choices=TASK_NAMES)
    parser.add_argument("--method", required=True, help="dcct, dcct-2view, ferm, ..., or state-sac")
    parser.add_argument(
        "--run-dir", type=Path, help="the run directory (default benchmarks/runs/<task>-<method>-cpu-s<seed>)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads of the run (1 beside other runs)")
    parser.add_argument("--report-only", action="store_true", help="report an existing run, train nothing")
    parser.add_argument(
        "--stop-at", type=int, metavar="STEP", help="pause the run at this step (its --steps unchanged); rerun goes on"
    )
    parser.add_argument("--name", help="the results' name (default the method, <method>-asym with a privileged critic)")
    parser.add_argument(
        "--final-episodes", type=int, default=FINAL_EPISODES, help="episodes of a finished run's final evaluation"
    )
    parser.add_argument(
        "--results-dir",
        type=Path,
        help="where the results go (default docs/results/cpu_<task>; another recipe's own folder)",
    )
    args, extra = parser.parse_known_args()
    asked = {**parse_overrides(extra), "task": args.task, "method": args.method}
    label_name = args.name or resolve_config("cpu", None, asked).results_name
    out = args.run_dir or RUNS / f"{args.task}-{label_name}-cpu-s{args.seed}"
    command = (
        None
        if args.report_only
        else train_command(out, args.task, args.method, args.seed, args.threads, extra, args.stop_at)
    )
    if command is not None:
        print(" ".join(command), flush=True)
        RUNS.mkdir(parents=True, exist_ok=True)
        code = call_recording(command, out, sys.argv)
        if code != 0:
            raise SystemExit(f"dcct train exited with {code}; rerun this script to resume")
    if not (out / "eval.csv").exists():
        raise SystemExit(f"{out} has no eval.csv; run without --report-only first")
    result = measure(out, command)
    results = args.results_dir or RESULTS / f"cpu_{args.task}"
    results.mkdir(parents=True, exist_ok=True)
    if args.name is None:  # a resumed or reported run is named by what it was built with
        label_name = config_from_dict(json.loads((out / "config.json").read_text())).results_name
    name = f"{label_name}_s{args.seed}"
    if result["finished"] and args.final_episodes > 0:
        torch.set_num_threads(args.threads)  # a thread per core, beside another run, is several times slower
        result["final_eval"] = final_evaluation(out, args.final_episodes)
    shutil.copyfile(out / "eval.csv", results / f"{name}_eval.csv")
    (results / f"{name}.json").write_text(json.dumps(result, indent=2) + "\n")
    wall90 = "never" if result["wall_s_to_90"] is None else f"{result['wall_s_to_90'] / 60:.1f} min"
    label = " (PRIVILEGED)" if result["privileged"] else ""
    state = (
        "finished" if result["finished"] else f"unfinished, {result['steps_run']} of {result['steps_planned']} steps"
    )
    print(
        f"{args.method}{label} on {args.task}, seed {args.seed}: 90% at {format_steps(result['steps_to_90'])} "
        f"steps ({wall90}), final success {result['final_success']:.2f}, {result['ms_per_step']:.1f} ms/step, "
        f"{state}, {result['wall_s'] / 60:.1f} min -> {results}/{name}.json"
    )


if __name__ == "__main__":
    main()
