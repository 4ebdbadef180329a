"""What each `dcct` subcommand does, given its parsed arguments (`dcct eval` and `dcct export`:
`dcct.policy_commands`); `dcct.cli` builds the parser.

Every command imports what it needs when it runs, so `dcct --help` stays fast.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dcct.errors import DcctError
from dcct.files import check_output_file
from dcct.registry import TASK_NAMES

if TYPE_CHECKING:
    from dcct.train.config import TrainConfig
    from dcct.train.run_store import RunStore


def cmd_demos(args: argparse.Namespace) -> None:
    from dcct.data.demos import record_demos, save_demos

    out = Path(args.out)
    if out.is_dir():
        raise DcctError(f"--out {out} is a directory; name a file such as {out / 'demos.npz'}")
    if out.exists() and not args.force:
        raise DcctError(f"{out} exists; pass --force to overwrite it or choose another --out")
    check_output_file(out)
    started = time.perf_counter()
    demos = record_demos(
        args.task,
        args.episodes,
        views=args.views,
        image_size=args.image_size,
        first_seed=args.seed,
        saliency=args.saliency,
        action_repeat=args.action_repeat,
        goal_marker=args.goal_marker,
        multisample=args.multisample,
    )
    save_demos(demos, out)
    print(
        f"recorded {demos.num_episodes} successful {args.task} demos ({demos.meta['attempts']} tried, "
        f"seeds {demos.seed.tolist()}) in {time.perf_counter() - started:.1f}s -> {out}"
    )


def cmd_render(args: argparse.Namespace) -> None:
    from dcct.envs.view_figure import render_perturbations_figure, render_views_figure

    if Path(args.out).is_dir():
        raise DcctError(f"--out {args.out} is a directory; name a file such as {Path(args.out) / 'views.png'}")
    check_output_file(args.out)

    if args.perturb is not None:
        out = render_perturbations_figure(args.task, args.out, args.perturb, seed=args.seed, image_size=args.image_size)
    else:
        out = render_views_figure(args.task, args.out, seed=args.seed, image_size=args.image_size)
    print(f"wrote {out}")


def cmd_experts(args: argparse.Namespace) -> None:
    from dcct.envs.experts import evaluate_expert

    if args.episodes < 1:
        raise DcctError(f"--episodes must be at least 1, got {args.episodes}")
    tasks = TASK_NAMES if args.task == "all" else (args.task,)
    for task in tasks:
        started = time.perf_counter()
        results = evaluate_expert(task, range(args.seed, args.seed + args.episodes))
        wins = sum(r.success for r in results)
        failed = [r.seed for r in results if not r.success]
        print(
            f"{task:15s} success {wins}/{len(results)} = {wins / len(results):.0%}  "
            f"({time.perf_counter() - started:.1f}s; failed seeds: {failed or 'none'})"
        )


#: Seconds per training step at the `paper` preset on a 2-core CPU (AMD EPYC, 2 threads), measured by
#: `dcct bench --preset paper` (docs/results/perf_cpu.md): what the slow-default note quotes.
PAPER_PRESET_CPU_STEP_S = {"dcct": 14.6, "ferm": 0.55}


def warn_if_paper_on_cpu(preset_name: str, on_cuda: bool, what: str) -> None:
    """One line on stderr when the GPU-sized `paper` preset is about to run on a CPU."""
    if preset_name != "paper" or on_cuda:
        return
    import sys

    dcct_s, ferm_s = PAPER_PRESET_CPU_STEP_S["dcct"], PAPER_PRESET_CPU_STEP_S["ferm"]
    print(
        f"note: {what} uses the paper preset, sized for a GPU; on a 2-core CPU a training step took {dcct_s} s "
        f"(dcct) and {ferm_s} s (ferm), docs/results/perf_cpu.md; pass --preset cpu for a run sized for a CPU",
        file=sys.stderr,
    )


def parse_overrides(extra: list[str]) -> dict[str, object]:
    """`--field-name value` pairs (dotted for nested sections: --sac.batch-size 64) -> typed overrides."""
    from dcct.train.config import all_fields, field_name
    from dcct.train.config_fields import parse_value

    fields = all_fields()
    out: dict[str, object] = {}
    i = 0
    while i < len(extra):
        token = extra[i]
        if not token.startswith("--"):
            raise DcctError(f"unexpected argument {token!r}; config fields are given as --field-name value")
        name, _, value = token[2:].partition("=")
        name = field_name(name)
        if name not in fields:
            raise DcctError(
                f"unknown option --{token[2:].split('=')[0]}; `dcct train --help-config` lists every config field"
            )
        if not value:
            if i + 1 >= len(extra):
                raise DcctError(f"--{token[2:]} needs a value")
            value = extra[i + 1]
            i += 1
        out[name] = parse_value(value, fields[name], name)
        i += 1
    return out


def parse_variants(texts: list[str]) -> dict[str, dict[str, object]]:
    """`--variant NAME='--field value ...'` options -> name -> typed overrides."""
    import shlex

    variants: dict[str, dict[str, object]] = {}
    for text in texts:
        name, sep, flags = text.partition("=")
        if not sep or not flags.strip():
            raise DcctError(f"--variant {text!r} names no overrides; write NAME='--field value ...'")
        if name in variants:
            raise DcctError(f"--variant {name} is given twice; give each variant its own name")
        variants[name] = parse_overrides(shlex.split(flags))
    return variants


def cmd_train(args: argparse.Namespace, extra: list[str]) -> None:
    from dcct.train.config_fields import describe_fields

    if args.help_config:
        print(describe_fields())
        return
    overrides = _train_overrides(args, extra)
    run_dir, config, summary = _resume_run(args, overrides) if args.resume else _start_run(args, overrides)
    print(
        f"{run_dir}: {run_outcome(summary, config.steps, config.eval_every)}; see {run_dir}/summary.json, eval.csv, "
        "train.csv, videos/, tb/"
    )


def _train_overrides(args: argparse.Namespace, extra: list[str]) -> dict[str, object]:
    """The config fields `dcct train` sets: its extra --field-name value pairs, then its own options."""
    overrides = parse_overrides(extra)
    for name in ("task", "method", "steps", "seed", "device"):
        if getattr(args, name) is not None:
            overrides[name] = getattr(args, name)
    if args.pretrain_iters is not None:
        overrides["curl.iterations"] = args.pretrain_iters
    return overrides


def _resume_run(args: argparse.Namespace, overrides: dict[str, object]) -> tuple[Path, TrainConfig, dict[str, Any]]:
    """`dcct train --resume RUN_DIR`: the run goes on from its last checkpoint (or its stored copy)."""
    from dcct.train.build import make_trainer
    from dcct.train.run_dir import check_resume_overrides, load_run_config
    from dcct.train.run_lock import run_lock
    from dcct.train.run_store import RunStore

    run_dir = Path(args.resume)
    if args.out and Path(args.out) != run_dir:
        raise DcctError("--out and --resume name different directories; give only --resume RUN_DIR")
    if args.config or args.preset:
        raise DcctError("--config and --preset cannot change a resumed run; give only --resume RUN_DIR")
    store = RunStore(args.storage, run_dir.resolve().name) if args.storage else None
    if store is not None:
        _bring_stored_run(run_dir, store)
    config = check_resume_overrides(load_run_config(run_dir), overrides)
    trainer = make_trainer(config, run_dir, quiet=args.quiet, store=store)
    with run_lock(run_dir):
        trainer.check_storage()
        summary = trainer.run(resume=True, stop_at=args.stop_at)
    return run_dir, config, summary


def _start_run(args: argparse.Namespace, overrides: dict[str, object]) -> tuple[Path, TrainConfig, dict[str, Any]]:
    """`dcct train` without --resume: a new run directory, refused (and removed) on bad input."""
    from dcct.train.build import make_trainer
    from dcct.train.config import load_config_file, resolve_config
    from dcct.train.run_dir import check_new_run_dir, default_run_dir, prepare_new_run
    from dcct.train.run_lock import run_lock
    from dcct.train.run_store import RunStore
    from dcct.train.storage import make_run_dir

    file_values = load_config_file(args.config) if args.config else {}
    config = resolve_config(args.preset, file_values, overrides)
    run_dir = Path(args.out) if args.out else default_run_dir(config)
    store = RunStore(args.storage, run_dir.resolve().name) if args.storage else None
    if store is not None and store.holds_run():
        raise DcctError(
            f"--storage already holds a run at {store.where}; continue it with `dcct train --resume {run_dir} "
            f"--storage {args.storage}`, or choose another --out"
        )
    trainer = make_trainer(config, run_dir, quiet=args.quiet, store=store)  # builds everything first
    warn_if_paper_on_cpu(config.preset, trainer.device.type == "cuda", "this run")
    check_new_run_dir(run_dir)
    created = not run_dir.exists()
    make_run_dir(run_dir)
    with run_lock(run_dir):
        try:
            trainer.check_storage()
            prepare_new_run(run_dir, config, trainer.device)  # checks again, now under the lock
        except DcctError:
            if created:  # leave nothing behind for input that was refused
                shutil.rmtree(run_dir, ignore_errors=True)
            raise
        summary = trainer.run(stop_at=args.stop_at)
    return run_dir, config, summary


def _bring_stored_run(run_dir: Path, store: RunStore) -> None:
    """Copy the stored run into `run_dir` when it is ahead of the local one (or there is none), under
    the run lock, so that no live run is written over."""
    from dcct.train.run_lock import run_lock
    from dcct.train.run_store import prepare_resume
    from dcct.train.storage import make_run_dir

    created = not run_dir.exists()
    make_run_dir(run_dir)
    try:
        with run_lock(run_dir):
            copied = prepare_resume(run_dir, store)
    except DcctError:
        if created:
            shutil.rmtree(run_dir, ignore_errors=True)
        raise
    if copied:
        print(copied, file=sys.stderr)
    elif created:
        shutil.rmtree(run_dir, ignore_errors=True)
        raise DcctError(
            f"neither {run_dir} nor its stored copy {store.where} holds a run; check the run's name and "
            "--storage, or start a new run with --out"
        )


def run_outcome(summary: dict[str, Any], steps: int, eval_every: int) -> str:
    """What a run's last line says: its steps, its final success (or that no evaluation ran) and its ms/step."""
    from dcct import metrics

    m = summary["metrics"]
    done = f"{summary['steps']} steps" if summary["finished"] else f"paused at {summary['steps']} of {steps} steps"
    if m:
        result = f"final success {m['final_success']:.2f} (last-step rate, mean of the last 3 evaluations)"
        ms_per_step = m["ms_per_step"]
    else:
        result = f"no evaluation ran (--eval-every {eval_every}), so it has no success rate"
        ms_per_step = metrics.ms_per_step(summary["timers"]["train_s"], max(summary["steps"], 1))
    return f"{done}, {result}, {ms_per_step:.1f} ms/step on {summary['device']}"


def cmd_sweep(args: argparse.Namespace, extra: list[str]) -> None:
    from dcct.experiments.grids import EXPERIMENTS
    from dcct.experiments.sweep import (
        Resources,
        SweepCellsFailed,
        SweepSpec,
        default_resources,
        plan,
        run_sweep,
    )
    from dcct.experiments.sweep_store import SweepStore
    from dcct.train.run_dir import run_status

    if args.list:
        for experiment in EXPERIMENTS.values():
            print(f"{experiment.name:22s} {experiment.description} (tasks: {', '.join(experiment.tasks)})")
        return
    if args.experiment is None:
        raise DcctError("name an experiment, e.g. `dcct sweep table1`; `dcct sweep --list` lists them")
    if args.seeds < 1:
        raise DcctError(f"--seeds must be at least 1, got {args.seeds}")
    spec = SweepSpec(
        args.experiment,
        preset=args.preset,
        seeds=tuple(range(args.seeds)),
        steps=args.steps,
        tasks=args.tasks,
        overrides=parse_overrides(extra),
    )
    out = Path(args.out) if args.out else Path("sweeps") / f"{args.experiment}-{args.preset}"
    if args.dry_run:
        store = SweepStore(args.storage) if args.storage else None
        for run in plan(spec, args.device):
            run_dir = out / "runs" / run.name
            status = run_status(run_dir) if store is None else store.cell_status(run.name, run_dir)
            print(f"{run.name:32s} {status:12s} {run.task} {run.label} seed {run.seed}")
        return
    resources = None
    if args.cpus_per_run is not None or args.gpus_per_run is not None:
        import torch

        base = default_resources(torch.cuda.is_available())
        resources = Resources(
            base.cpus_per_run if args.cpus_per_run is None else args.cpus_per_run,
            base.gpus_per_run if args.gpus_per_run is None else args.gpus_per_run,
        )
        if resources.cpus_per_run <= 0 or resources.gpus_per_run < 0:
            raise DcctError("--cpus-per-run must be > 0 and --gpus-per-run >= 0")
    import torch

    warn_if_paper_on_cpu(spec.preset, args.device != "cpu" and torch.cuda.is_available(), "this sweep")
    outcome = run_sweep(spec, out, device=args.device, address=args.address, resources=resources, storage=args.storage)
    if outcome.failed:
        failures = "; ".join(f"{name}: {r.error or f'status {r.status}'}" for name, r in outcome.failed.items())
        raise SweepCellsFailed(
            f"{len(outcome.failed)} of {len(outcome.ran)} runs failed ({failures}); the others finished; see "
            f"{out}/outcome.json and {out}/logs/, fix, and run the same command again",
            len(outcome.failed),
        )
    print(f"{out}: all runs finished; write the report with `dcct report {out}`")


def cmd_report(args: argparse.Namespace) -> None:
    from dcct.experiments.report import write_report

    path = write_report(Path(args.sweep_dir), Path(args.out) if args.out else None)
    print(f"wrote {path}")


def cmd_bench(args: argparse.Namespace, extra: list[str]) -> None:
    from dcct.bench import QUICK_OVERRIDES, BenchConfig, format_table, parse_methods, run_bench, write_results

    check_output_file(args.out)  # before the benchmark runs, not after
    overrides = {**(QUICK_OVERRIDES if args.quick else {}), **parse_overrides(extra)}
    repeats, warmup = (3, 1) if args.quick else (20, 5)
    bench = BenchConfig(
        preset=args.preset,
        task=args.task,
        methods=parse_methods(args.methods),
        device=args.device,
        repeats=repeats if args.repeats is None else args.repeats,
        warmup=warmup if args.warmup is None else args.warmup,
        overrides=overrides,
        strong=args.strong,
        variants=parse_variants(args.variant),
    )
    results = run_bench(bench)
    print(format_table(results))
    if args.out:
        write_results(results, Path(args.out))
        print(f"wrote {args.out}")


def cmd_floor(args: argparse.Namespace, extra: list[str]) -> None:
    import json

    from dcct.bench import QUICK_OVERRIDES, parse_methods, write_results
    from dcct.flops import format_floor, run_floor

    check_output_file(args.out)  # before the count runs, not after
    overrides = {**(QUICK_OVERRIDES if args.quick else {}), **parse_overrides(extra)}
    measured = None
    if args.bench:
        try:
            bench = json.loads(Path(args.bench).read_text())
            measured = {r["method"]: r["update_ms"] for r in bench["rows"]}
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise DcctError(
                f"--bench {args.bench} is not a `dcct bench --out` JSON file ({e}); write one with dcct bench --out"
            ) from None
        if bench.get("preset") != args.preset:
            raise DcctError(
                f"--bench {args.bench} was measured at preset {bench.get('preset')!r}, not {args.preset!r}; "
                "pass a bench file of the same preset"
            )
    methods = parse_methods(args.methods, "dcct floor")
    results = run_floor(args.preset, methods, args.device, args.task, args.count_batch, overrides)
    print(format_floor(results, measured))
    if args.out:
        write_results(results, Path(args.out))
        print(f"wrote {args.out}")
