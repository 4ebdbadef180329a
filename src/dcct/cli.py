"""The `dcct` command."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

from dcct import __version__
from dcct.commands import (
    cmd_bench,
    cmd_demos,
    cmd_experts,
    cmd_floor,
    cmd_render,
    cmd_report,
    cmd_sweep,
    cmd_train,
)
from dcct.errors import DcctError
from dcct.policy_commands import cmd_eval, cmd_export
from dcct.registry import DEVICES, PRESETS, TASK_NAMES


def _views(text: str) -> tuple[str, ...]:
    from dcct.views import check_views

    try:
        return check_views([v.strip() for v in text.split(",") if v.strip()])
    except DcctError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _whole_number(text: str) -> int:
    try:
        return int(text.replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None


def _seed(text: str) -> int:
    from dcct.limits import SEED_LIMIT

    value = _whole_number(text)
    if not 0 <= value < SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"a seed is a whole number in 0..{SEED_LIMIT - 1}, got {value}")
    return value


def _positive_step(text: str) -> int:
    value = _whole_number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"a step is a whole number above 0, got {value}")
    return value


def _task_list(text: str) -> tuple[str, ...]:
    tasks = tuple(t.strip() for t in text.split(",") if t.strip())
    unknown = [t for t in tasks if t not in TASK_NAMES]
    if unknown or not tasks:
        raise argparse.ArgumentTypeError(
            f"unknown task {unknown[0] if unknown else text!r}; choose from " + ", ".join(TASK_NAMES)
        )
    return tasks


class _Parser(argparse.ArgumentParser):
    """Bad arguments give one line, ``error: ...``, and exit status 2, like every other bad input."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {message} (see `{self.prog} --help`)\n")


def _per_method_arguments(p: argparse.ArgumentParser, preset: str, verb: str) -> None:
    """The options `dcct bench` and `dcct floor` share: which preset, task, methods and device."""
    p.add_argument("--preset", choices=PRESETS, default=preset)
    p.add_argument("--task", choices=TASK_NAMES, default="reach")
    p.add_argument(
        "--methods", default=None, help=f"comma-separated (default: all pixel methods); ferm is always {verb}"
    )
    p.add_argument("--device", choices=DEVICES, default="auto")


def _quick_and_out_arguments(p: argparse.ArgumentParser, quick_help: str) -> None:
    p.add_argument("--quick", action="store_true", help=quick_help)
    p.add_argument("--out", default=None, help="also write the results as JSON to this file")


def _add_demos(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser("demos", help="record successful scripted-expert demonstrations to a file")
    p.add_argument("--task", required=True, choices=TASK_NAMES)
    p.add_argument("--episodes", type=int, default=10, help="successful episodes to keep (default 10)")
    p.add_argument("--out", required=True, help="output .npz file")
    p.add_argument(
        "--views", type=_views, default=None, help="comma-separated views (default: eye_in_hand,eye_to_hand,saliency)"
    )
    p.add_argument("--image-size", type=int, default=100, help="rendered image size in pixels (default 100)")
    p.add_argument("--seed", type=_seed, default=0, help="first reset seed to try (default 0)")
    p.add_argument("--saliency", default="spectral_residual", help="spectral_residual | fine_grained | none")
    p.add_argument("--goal-marker", default="fetch", help="fetch | visible (dcct.envs.goal_marker)")
    p.add_argument(
        "--multisample", type=int, default=4, help="anti-aliasing samples per pixel, 0 off (default 4, Fetch's)"
    )
    p.add_argument(
        "--action-repeat", type=int, default=1, help="Fetch steps each expert action is held for (default 1)"
    )
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(func=cmd_demos)


def _add_render(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser("render", help="write a PNG with every view side by side, to check the cameras")
    p.add_argument("--task", required=True, choices=TASK_NAMES)
    p.add_argument("--out", required=True, help="output .png file")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--image-size", type=int, default=100)
    p.add_argument(
        "--perturb",
        metavar="NAMES",
        default=None,
        help="instead, one row per visual perturbation (comma-separated, or all), clean first; see docs/robustness.md",
    )
    p.set_defaults(func=cmd_render)


def _add_experts(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser("experts", help="measure the scripted experts' success rate (last step) over many seeds")
    p.add_argument("--task", default="all", choices=(*TASK_NAMES, "all"))
    p.add_argument("--episodes", type=int, default=100, help="seeds to run per task (default 100)")
    p.add_argument("--seed", type=_seed, default=0, help="first seed (default 0)")
    p.set_defaults(func=cmd_experts)


def _add_train(sub: argparse._SubParsersAction[_Parser]) -> None:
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
    p.add_argument("--preset", choices=PRESETS, default=None, help="paper (faithful, GPU) or cpu (2-core CPU)")
    p.add_argument("--steps", type=int, default=None, help="online env steps")
    p.add_argument("--pretrain-iters", type=int, default=None, help="CURL pretraining iterations")
    p.add_argument("--seed", type=_seed, default=None)
    p.add_argument("--device", choices=DEVICES, default=None)
    p.add_argument("--out", default=None, help="run directory (default runs/TASK-METHOD-PRESET-sSEED)")
    p.add_argument("--resume", metavar="RUN_DIR", default=None, help="continue a run from its last checkpoint")
    p.add_argument(
        "--storage",
        metavar="URI",
        default=None,
        help="keep a copy of the run directory in URI/NAME (a local path or an fsspec URL such as s3://bucket/dcct), "
        "updated at every checkpoint; --resume with the same URI goes on from it on a machine without the run",
    )
    p.add_argument(
        "--stop-at",
        type=_positive_step,
        metavar="STEP",
        default=None,
        help="pause at this env step with a checkpoint, the run's --steps unchanged; --resume goes on",
    )
    p.add_argument("--config", default=None, help="a JSON config file (e.g. a run's config.json)")
    p.add_argument("--quiet", action="store_true", help="plain log lines instead of a live progress bar")
    p.add_argument("--help-config", action="store_true", help="list every config field and exit")
    p.set_defaults(func=cmd_train, takes_extra=True)


def _add_sweep(sub: argparse._SubParsersAction[_Parser]) -> None:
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
    p.add_argument("--preset", choices=PRESETS, default="paper", help="training preset (default paper)")
    p.add_argument("--steps", type=int, default=None, help="online env steps per run (default: the preset's)")
    p.add_argument("--tasks", type=_task_list, default=None, help="comma-separated subset of the experiment's tasks")
    p.add_argument("--device", choices=DEVICES, default="auto")
    p.add_argument("--out", default=None, help="sweep directory (default sweeps/EXPERIMENT-PRESET)")
    p.add_argument(
        "--storage",
        metavar="URI",
        default=None,
        help="keep the sweep and every run in URI (a local path or an fsspec URL), each run updated at every "
        "checkpoint; the same command on another machine goes on from there",
    )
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


def _add_report(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser("report", help="write report.md and figures (Table 1, curves, rliable aggregates) for a sweep")
    p.add_argument("sweep_dir", metavar="SWEEP_DIR")
    p.add_argument("--out", default=None, help="output folder (default SWEEP_DIR/report)")
    p.set_defaults(func=cmd_report)


def _add_bench(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "bench",
        help="time env step, update, training step and CURL iteration of each method, with ratios to ferm",
        description="Medians after a warm-up, in this one process; CUDA timings are synchronised. Extra "
        "--field-name value pairs override the preset (e.g. --sac.batch-size 256).",
    )
    _per_method_arguments(p, preset="cpu", verb="timed")
    p.add_argument("--repeats", type=int, default=None, help="timed repetitions per measurement (default 20)")
    p.add_argument("--warmup", type=int, default=None, help="untimed repetitions first (default 5)")
    p.add_argument(
        "--strong", default=None, help="also time each method with this strong augmentation (conv, overlay or a mix)"
    )
    p.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="NAME='--FIELD VALUE ...'",
        help="also time each method with these further overrides, as rows <method>-NAME (repeatable)",
    )
    _quick_and_out_arguments(p, "tiny sizes and 3 repeats: a smoke test of the benchmark")
    p.set_defaults(func=cmd_bench, takes_extra=True)


def _add_floor(sub: argparse._SubParsersAction[_Parser]) -> None:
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


def _add_export(sub: argparse._SubParsersAction[_Parser]) -> None:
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


def _add_eval(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser("eval", help="evaluate a saved policy (a run directory, a checkpoint or an exported policy)")
    p.add_argument("target", metavar="RUN_DIR_OR_CHECKPOINT_OR_POLICY")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument(
        "--seed", type=_seed, default=None, help="first evaluation seed (default: the training-time eval seeds)"
    )
    p.add_argument("--video", action="store_true", help="also write an MP4 of the first episode next to the checkpoint")
    p.add_argument("--device", choices=DEVICES, default="auto")
    p.add_argument(
        "--perturb",
        metavar="NAMES",
        default=None,
        help="also evaluate under these visual perturbations (comma-separated, or all: color-easy, "
        "color-hard, lighting, camera-easy, camera-hard, distractors, texture) on the same seeds; prints a "
        "table and writes robustness.json next to the checkpoint",
    )
    p.set_defaults(func=cmd_eval)


def build_parser() -> argparse.ArgumentParser:
    """The `dcct` parser: one `_add_<command>` above for each subcommand, in the order `--help` lists them."""
    parser = _Parser(
        prog="dcct",
        description="Robust RL for robotic manipulation from pixels: lite ViT encoders, saliency maps, "
        "SAC, CURL and SVEA on the Fetch tasks.",
    )
    parser.add_argument("--version", action="version", version=f"dcct {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_demos(sub)
    _add_render(sub)
    _add_experts(sub)
    _add_train(sub)
    _add_sweep(sub)
    _add_report(sub)
    _add_bench(sub)
    _add_floor(sub)
    _add_export(sub)
    _add_eval(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from dcct.experiments.sweep_cells import die_with_parent_if_asked

    die_with_parent_if_asked()  # a sweep's run dies with the Ray worker that started it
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
    except OSError as exc:  # a write the command did not wrap itself: still one line, and the same status
        from dcct.files import storage_error

        error = storage_error(exc)
        print(f"error: {error}", file=sys.stderr)
        return error.exit_status
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
