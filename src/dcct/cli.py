"""The `dcct` command."""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from dcct import __version__
from dcct.errors import DcctError

TASK_NAMES = ("reach", "push", "pick_and_place")


def _views(text: str) -> tuple[str, ...]:
    from dcct.views import check_views

    try:
        return check_views([v.strip() for v in text.split(",") if v.strip()])
    except DcctError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def cmd_demos(args: argparse.Namespace) -> None:
    from dcct.data.demos import record_demos, save_demos

    out = Path(args.out)
    if out.is_dir():
        raise DcctError(f"--out {out} is a directory; name a file such as {out / 'demos.npz'}")
    if out.exists() and not args.force:
        raise DcctError(f"{out} exists; pass --force to overwrite it or choose another --out")
    started = time.perf_counter()
    demos = record_demos(
        args.task,
        args.episodes,
        views=args.views,
        image_size=args.image_size,
        first_seed=args.seed,
        saliency=args.saliency,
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


def _overrides(extra: list[str]) -> dict[str, object]:
    """`--field-name value` pairs (dotted for nested sections: --sac.batch-size 64) -> typed overrides."""
    from dcct.train.config import all_fields, current_name, parse_value

    fields = all_fields()
    out: dict[str, object] = {}
    i = 0
    while i < len(extra):
        token = extra[i]
        if not token.startswith("--"):
            raise DcctError(f"unexpected argument {token!r}; config fields are given as --field-name value")
        name, _, value = token[2:].partition("=")
        name = current_name(name.replace("-", "_"))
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


def cmd_train(args: argparse.Namespace, extra: list[str]) -> None:
    from dcct.train.config import config_from_dict, describe_fields, load_config_file, preset
    from dcct.train.run_dir import (
        check_new_run_dir,
        check_resume_overrides,
        default_run_dir,
        load_run_config,
        prepare_new_run,
    )
    from dcct.train.run_lock import run_lock
    from dcct.train.storage import make_run_dir
    from dcct.train.trainers import make_trainer

    if args.help_config:
        print(describe_fields())
        return
    overrides = _overrides(extra)
    for name in ("task", "method", "steps", "seed", "device"):
        if getattr(args, name) is not None:
            overrides[name] = getattr(args, name)
    if args.pretrain_iters is not None:
        overrides["curl.iterations"] = args.pretrain_iters

    if args.resume:
        run_dir = Path(args.resume)
        if args.out and Path(args.out) != run_dir:
            raise DcctError("--out and --resume name different directories; give only --resume RUN_DIR")
        if args.config or args.preset:
            raise DcctError("--config and --preset cannot change a resumed run; give only --resume RUN_DIR")
        config = check_resume_overrides(load_run_config(run_dir), overrides)
        trainer = make_trainer(config, run_dir, quiet=args.quiet)
        with run_lock(run_dir):
            trainer.check_storage()
            summary = trainer.run(resume=True)
    else:
        file_values = load_config_file(args.config) if args.config else {}
        name = args.preset or file_values.get("preset", "paper")
        task = overrides.get("task", file_values.get("task", "reach"))
        method = overrides.get("method", file_values.get("method", "dcct"))
        config = preset(str(name), str(task), str(method))
        if file_values:
            config = config_from_dict({**config.to_dict(), **file_values, "preset": name})
        config = config.with_overrides(overrides)
        run_dir = Path(args.out) if args.out else default_run_dir(config)
        trainer = make_trainer(config, run_dir, quiet=args.quiet)  # builds everything before touching disk
        trainer.load_demo_file()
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
            summary = trainer.run()
    m = summary["metrics"]
    print(
        f"{run_dir}: {summary['steps']} steps, final success {m.get('final_success', float('nan')):.2f} "
        f"(last-step rate, mean of the last 3 evaluations), {m.get('ms_per_step', float('nan')):.1f} ms/step on "
        f"{summary['device']}; see {run_dir}/summary.json, eval.csv, train.csv, videos/, tb/"
    )


def cmd_eval(args: argparse.Namespace) -> None:
    from dcct.policy_file import evaluate_policy_file
    from dcct.policy_format import is_policy_file
    from dcct.train.evaluate import EVAL_SEED_BASE
    from dcct.train.policy import evaluate_saved_policy

    if args.perturb is not None:
        _eval_robustness(args)
        return
    seed_base = EVAL_SEED_BASE if args.seed is None else args.seed
    if is_policy_file(args.target):
        result, where = evaluate_policy_file(Path(args.target), args.episodes, seed_base, args.video, args.device)
    else:
        result, where = evaluate_saved_policy(
            args.target, episodes=args.episodes, seed_base=seed_base, video=args.video, device=args.device
        )
    print(
        f"{where}: success {result.success_last:.2f} at the last step, {result.success_any:.2f} at any step, "
        f"mean return {result.mean_return:.1f}, over {result.episodes} episodes"
    )


def cmd_export(args: argparse.Namespace) -> None:
    from dcct.policy_file import export_policy

    target = Path(args.run_dir)
    out = Path(args.out) if args.out else (target if target.is_dir() else target.parent) / "policy.safetensors"
    started = time.perf_counter()
    meta = export_policy(target, out)
    print(
        f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB in {time.perf_counter() - started:.1f}s): {meta['method']} "
        f"on {meta['task']}, step {meta['step']}, views {', '.join(meta['views'])}, {meta['image_size']} px "
        f"cropped to {meta['crop_size']}; load it with dcct.load_policy({str(out)!r}) or `dcct eval {out}`"
    )


def _eval_robustness(args: argparse.Namespace) -> None:
    from dcct.envs.perturb import parse_perturbations
    from dcct.train.evaluate import EVAL_SEED_BASE
    from dcct.train.policy import evaluate_robustness, robustness_path

    if args.video:
        raise DcctError("--video and --perturb cannot be combined; run `dcct eval --video` without --perturb")
    if Path(args.target).suffix in (".safetensors", ".onnx"):
        raise DcctError("--perturb evaluates a checkpoint; pass the run directory instead of an exported policy")
    names = parse_perturbations(args.perturb)  # a bad name fails before the checkpoint is loaded
    report = evaluate_robustness(
        args.target,
        names,
        episodes=args.episodes,
        seed_base=EVAL_SEED_BASE if args.seed is None else args.seed,
        device=args.device,
    )
    print(
        f"{report['checkpoint']} ({report['method']} on {report['task']}, step {report['step']}), "
        f"{report['episodes']} episodes from seed {report['seed_base']}:"
    )
    print(f"{'perturbation':14s} {'success(last)':>13s} {'success(any)':>12s} {'kept':>6s}")
    clean = report["clean"]
    rows = [("clean", clean, 1.0 if clean["success_last"] > 0 else None)]
    rows += [(name, rates, rates["kept"]) for name, rates in report["perturbations"].items()]
    for name, rates, kept in rows:
        kept_text = "n/a" if kept is None else f"{kept:.2f}"
        print(f"{name:14s} {rates['success_last']:13.2f} {rates['success_any']:12.2f} {kept_text:>6s}")
    print(f"wrote {robustness_path(args.target)}")


def _task_list(text: str) -> tuple[str, ...]:
    tasks = tuple(t.strip() for t in text.split(",") if t.strip())
    unknown = [t for t in tasks if t not in TASK_NAMES]
    if unknown or not tasks:
        raise argparse.ArgumentTypeError(
            f"unknown task {unknown[0] if unknown else text!r}; choose from " + ", ".join(TASK_NAMES)
        )
    return tasks


def cmd_sweep(args: argparse.Namespace, extra: list[str]) -> None:
    from dcct.experiments.grids import EXPERIMENTS
    from dcct.experiments.sweep import Resources, SweepSpec, default_resources, plan, run_status, run_sweep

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
        overrides=_overrides(extra),
    )
    out = Path(args.out) if args.out else Path("sweeps") / f"{args.experiment}-{args.preset}"
    if args.dry_run:
        for run in plan(spec, args.device):
            print(f"{run.name:32s} {run_status(out / 'runs' / run.name):12s} {run.task} {run.label} seed {run.seed}")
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
    outcome = run_sweep(spec, out, device=args.device, address=args.address, resources=resources)
    if outcome.failed:
        names = ", ".join(outcome.failed)
        raise DcctError(
            f"{len(outcome.failed)} run(s) failed: {names}; see {out}/logs/, fix, and run the same command again"
        )
    print(f"{out}: all runs finished; write the report with `dcct report {out}`")


def cmd_report(args: argparse.Namespace) -> None:
    from dcct.experiments.report import write_report

    path = write_report(Path(args.sweep_dir), Path(args.out) if args.out else None)
    print(f"wrote {path}")


def cmd_bench(args: argparse.Namespace, extra: list[str]) -> None:
    from dcct.bench import QUICK_OVERRIDES, BenchConfig, format_table, parse_methods, run_bench, write_results

    overrides = {**(QUICK_OVERRIDES if args.quick else {}), **_overrides(extra)}
    repeats, warmup = (3, 1) if args.quick else (20, 5)
    bench = BenchConfig(
        preset=args.preset,
        task=args.task,
        methods=parse_methods(args.methods),
        device=args.device,
        repeats=repeats if args.repeats is None else args.repeats,
        warmup=warmup if args.warmup is None else args.warmup,
        overrides=overrides,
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

    overrides = {**(QUICK_OVERRIDES if args.quick else {}), **_overrides(extra)}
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


class _Parser(argparse.ArgumentParser):
    """Bad arguments give one line, ``error: ...``, and exit status 2, like every other bad input."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {message} (see `{self.prog} --help`)\n")


def _per_method_arguments(p: argparse.ArgumentParser, preset: str, verb: str) -> None:
    """The options `dcct bench` and `dcct floor` share: which preset, task, methods and device."""
    p.add_argument("--preset", choices=("paper", "cpu"), default=preset)
    p.add_argument("--task", choices=TASK_NAMES, default="reach")
    p.add_argument(
        "--methods", default=None, help=f"comma-separated (default: all pixel methods); ferm is always {verb}"
    )
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")


def _quick_and_out_arguments(p: argparse.ArgumentParser, quick_help: str) -> None:
    p.add_argument("--quick", action="store_true", help=quick_help)
    p.add_argument("--out", default=None, help="also write the results as JSON to this file")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="dcct",
        description="Robust RL for robotic manipulation from pixels: lite ViT encoders, saliency maps, "
        "SAC, CURL and SVEA on the Fetch tasks.",
    )
    parser.add_argument("--version", action="version", version=f"dcct {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("demos", help="record successful scripted-expert demonstrations to a file")
    p.add_argument("--task", required=True, choices=TASK_NAMES)
    p.add_argument("--episodes", type=int, default=10, help="successful episodes to keep (default 10)")
    p.add_argument("--out", required=True, help="output .npz file")
    p.add_argument(
        "--views", type=_views, default=None, help="comma-separated views (default: eye_in_hand,eye_to_hand,saliency)"
    )
    p.add_argument("--image-size", type=int, default=100, help="rendered image size in pixels (default 100)")
    p.add_argument("--seed", type=int, default=0, help="first reset seed to try (default 0)")
    p.add_argument("--saliency", default="spectral_residual", help="spectral_residual | fine_grained | none")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(func=cmd_demos)

    p = sub.add_parser("render", help="write a PNG with every view side by side, to check the cameras")
    p.add_argument("--task", required=True, choices=TASK_NAMES)
    p.add_argument("--out", required=True, help="output .png file")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--image-size", type=int, default=100)
    p.add_argument(
        "--perturb",
        metavar="NAMES",
        default=None,
        help="instead, one row per visual perturbation (comma-separated, or all), clean first; see docs/robustness.md",
    )
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("experts", help="measure the scripted experts' success rate (last step) over many seeds")
    p.add_argument("--task", default="all", choices=(*TASK_NAMES, "all"))
    p.add_argument("--episodes", type=int, default=100, help="seeds to run per task (default 100)")
    p.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    p.set_defaults(func=cmd_experts)

    p = sub.add_parser(
        "train",
        help="train and evaluate a policy (demos, CURL pretraining, SAC/SVEA)",
        description="Train a policy. Any config field can be set as --field-name value "
        "(nested: --sac.batch-size 64); --help-config lists them all with their defaults.",
    )
    p.add_argument("--task", choices=TASK_NAMES, default=None, help="default reach")
    p.add_argument(
        "--method",
        default=None,
        help="dcct, dcct-2view, ferm, svea-cnn, svea-vit, patch16, patch8, "
        "cnn-only, or state-sac (the privileged-state oracle)",
    )
    p.add_argument("--preset", choices=("paper", "cpu"), default=None, help="paper (faithful, GPU) or cpu (2-core CPU)")
    p.add_argument("--steps", type=int, default=None, help="online env steps")
    p.add_argument("--pretrain-iters", type=int, default=None, help="CURL pretraining iterations")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default=None)
    p.add_argument("--out", default=None, help="run directory (default runs/TASK-METHOD-PRESET-sSEED)")
    p.add_argument("--resume", metavar="RUN_DIR", default=None, help="continue a run from its last checkpoint")
    p.add_argument("--config", default=None, help="a JSON config file (e.g. a run's config.json)")
    p.add_argument("--quiet", action="store_true", help="plain log lines instead of a live progress bar")
    p.add_argument("--help-config", action="store_true", help="list every config field and exit")
    p.set_defaults(func=cmd_train, takes_extra=True)

    p = sub.add_parser(
        "sweep",
        help="run a named experiment's grid (every cell x seed) through Ray; resumable",
        description="Run one of the paper's experiments: every grid cell and seed is a `dcct train` run in "
        "SWEEP_DIR/runs/. Finished runs are skipped and interrupted ones resumed, so repeat the command after a "
        "crash. Extra --field-name value pairs override the config of every run.",
    )
    p.add_argument(
        "experiment",
        nargs="?",
        help="table1, ablation-patching, ablation-transformer, ablation-pretrain, "
        "ablation-saliency (--list describes them)",
    )
    p.add_argument("--seeds", type=int, default=5, help="seeds per cell, 0..N-1 (default 5)")
    p.add_argument("--preset", choices=("paper", "cpu"), default="paper", help="training preset (default paper)")
    p.add_argument("--steps", type=int, default=None, help="online env steps per run (default: the preset's)")
    p.add_argument("--tasks", type=_task_list, default=None, help="comma-separated subset of the experiment's tasks")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    p.add_argument("--out", default=None, help="sweep directory (default sweeps/EXPERIMENT-PRESET)")
    p.add_argument(
        "--address",
        default=None,
        help="join this Ray cluster (e.g. auto, or HEAD_IP:6379) instead of starting a local instance",
    )
    p.add_argument(
        "--cpus-per-run", type=float, default=None, help="CPUs Ray reserves per run (default 1; 2 with a GPU)"
    )
    p.add_argument(
        "--gpus-per-run", type=float, default=None, help="GPUs per run, fractions allowed (default 0; 0.25 with a GPU)"
    )
    p.add_argument("--dry-run", action="store_true", help="list the runs and their status, train nothing")
    p.add_argument("--list", action="store_true", help="list the experiments and exit")
    p.set_defaults(func=cmd_sweep, takes_extra=True)

    p = sub.add_parser("report", help="write report.md and figures (Table 1, curves, rliable aggregates) for a sweep")
    p.add_argument("sweep_dir", metavar="SWEEP_DIR")
    p.add_argument("--out", default=None, help="output folder (default SWEEP_DIR/report)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser(
        "bench",
        help="time env step, update, training step and CURL iteration of each method, with ratios to ferm",
        description="Medians after a warm-up, in this one process; CUDA timings are synchronised. Extra "
        "--field-name value pairs override the preset (e.g. --sac.batch-size 256).",
    )
    _per_method_arguments(p, preset="cpu", verb="timed")
    p.add_argument("--repeats", type=int, default=None, help="timed repetitions per measurement (default 20)")
    p.add_argument("--warmup", type=int, default=None, help="untimed repetitions first (default 5)")
    _quick_and_out_arguments(p, "tiny sizes and 3 repeats: a smoke test of the benchmark")
    p.set_defaults(func=cmd_bench, takes_extra=True)

    p = sub.add_parser(
        "floor",
        help="FLOPs of one update per method and the floor they set on this device (FLOPs / matmul peak)",
        description="Counts matmul, conv and attention FLOPs of real updates (torch's FlopCounterMode) at a small "
        "batch, scaled to the preset's batch, and measures the device's matmul peak. Extra --field-name value pairs "
        "override the preset.",
    )
    _per_method_arguments(p, preset="paper", verb="counted")
    p.add_argument("--count-batch", type=int, default=8, help="batch the count runs at (the FLOPs are linear in it)")
    p.add_argument("--bench", default=None, help="a `dcct bench --out` JSON of the same preset: adds measured/floor")
    _quick_and_out_arguments(p, "the tiny sizes of `dcct bench --quick`")
    p.set_defaults(func=cmd_floor, takes_extra=True)

    p = sub.add_parser(
        "export",
        help="write a run's deployable policy (encoder, actor, views, sizes, action bounds) to one file",
        description="Write the policy of a run directory or checkpoint as .safetensors (default: weights and JSON "
        "metadata, nothing executable) or .onnx (needs the onnx extra). Load it with dcct.load_policy(FILE) or "
        "evaluate it with `dcct eval FILE`.",
    )
    p.add_argument("run_dir", metavar="RUN_DIR_OR_CHECKPOINT")
    p.add_argument("--out", default=None, help="output .safetensors or .onnx file (default RUN_DIR/policy.safetensors)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("eval", help="evaluate a saved policy (a run directory, a checkpoint or an exported policy)")
    p.add_argument("target", metavar="RUN_DIR_OR_CHECKPOINT_OR_POLICY")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument(
        "--seed", type=int, default=None, help="first evaluation seed (default: the training-time eval seeds)"
    )
    p.add_argument("--video", action="store_true", help="also write an MP4 of the first episode next to the checkpoint")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    p.add_argument(
        "--perturb",
        metavar="NAMES",
        default=None,
        help="also evaluate under these visual perturbations (comma-separated, or all: color-easy, "
        "color-hard, lighting, camera-easy, camera-hard, distractors, texture) on the same seeds; prints a "
        "table and writes robustness.json next to the checkpoint",
    )
    p.set_defaults(func=cmd_eval)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "takes_extra", False):
        parser.error("unrecognized arguments: " + " ".join(extra))
    try:
        if getattr(args, "takes_extra", False):
            args.func(args, extra)
        else:
            args.func(args)
    except DcctError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
