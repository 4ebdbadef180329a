"""The `dcct` command."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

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
    if out.exists() and not args.force:
        raise DcctError(f"{out} exists; pass --force to overwrite it or choose another --out")
    started = time.perf_counter()
    demos = record_demos(args.task, args.episodes, views=args.views, image_size=args.image_size,
                         first_seed=args.seed, saliency=args.saliency)
    save_demos(demos, out)
    print(f"recorded {demos.num_episodes} successful {args.task} demos ({demos.meta['attempts']} tried, "
          f"seeds {demos.seed.tolist()}) in {time.perf_counter() - started:.1f}s -> {out}")


def cmd_render(args: argparse.Namespace) -> None:
    from dcct.envs.view_figure import render_views_figure

    out = render_views_figure(args.task, args.out, seed=args.seed, image_size=args.image_size)
    print(f"wrote {out}")


def cmd_experts(args: argparse.Namespace) -> None:
    from dcct.envs.experts import evaluate_expert

    tasks = TASK_NAMES if args.task == "all" else (args.task,)
    for task in tasks:
        started = time.perf_counter()
        results = evaluate_expert(task, range(args.seed, args.seed + args.episodes))
        wins = sum(r.success for r in results)
        failed = [r.seed for r in results if not r.success]
        print(f"{task:15s} success {wins}/{len(results)} = {wins / len(results):.0%}  "
              f"({time.perf_counter() - started:.1f}s; failed seeds: {failed or 'none'})")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    p.add_argument("--views", type=_views, default=None,
                   help="comma-separated views (default: eye_in_hand,eye_to_hand,saliency)")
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
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("experts", help="measure the scripted experts' success rate (last step) over many seeds")
    p.add_argument("--task", default="all", choices=(*TASK_NAMES, "all"))
    p.add_argument("--episodes", type=int, default=100, help="seeds to run per task (default 100)")
    p.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    p.set_defaults(func=cmd_experts)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except DcctError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
