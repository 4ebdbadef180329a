"""What `dcct eval` and `dcct export` do with a saved policy, given their parsed arguments (`dcct.cli`
builds the parser).

Every command imports what it needs when it runs, so `dcct --help` stays fast.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from dcct.errors import DcctError


def check_episode_seeds(first: int, episodes: int) -> None:
    """Refuse evaluation episodes whose reset seeds (first, first + 1, ...) would pass 2**32 - 1."""
    from dcct.limits import SEED_LIMIT

    if episodes >= 1 and first + episodes > SEED_LIMIT:
        raise DcctError(
            f"--seed {first} with --episodes {episodes} runs past the last seed {SEED_LIMIT - 1}; "
            f"pass --seed {SEED_LIMIT - episodes} or lower"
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
    check_episode_seeds(seed_base, args.episodes)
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
    check_episode_seeds(EVAL_SEED_BASE if args.seed is None else args.seed, args.episodes)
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
