"""Where the milliseconds of an all-in training step go, in a real `dcct train` run.

    python benchmarks/step_profile.py [--steps 4000] [--out FILE.json] [FIELD overrides ...]
    python benchmarks/step_profile.py --compare BEFORE.json AFTER.json

It builds the run exactly as `dcct train` does (the privileged-critic Push recipe of
docs/decisions.md unless overrides say otherwise), wraps the functions that do the work with
stopwatches (rendering per camera, saliency, physics, acting, replay, augmentation, the state
critic and state actor, the pixel actor's forward, backward and optimizer step, logging,
checkpoints and evaluation) and runs the Trainer's own loop. Each function's time is exclusive:
what it spent outside the other wrapped functions it called, so the rows add up to the loop's
time, and "other" is what no stopwatch covered.

It prints, per training step that updates, each row's milliseconds, and then a whole 100K-step
run's wall-clock as these parts make it up: the steps, the evaluations on their schedule, the
checkpoints (whose cost grows with the replay buffer, so it is scaled by the slots it holds) and
CURL's pretraining (scaled to the run's iterations). The steps are counted from the first one that
updates, and every step of the projected run is costed as one of those (the 1000 random steps
before them are cheaper, so the projection is a little high). Run it alone on the machine with
--threads 1 for a timing bar.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe_machine  # noqa: E402
from dcct.commands import parse_overrides  # noqa: E402
from dcct.train.config import resolve_config  # noqa: E402

#: The privileged-critic recipe the Push and Pick-and-Place runs use (docs/decisions.md).
RECIPE = {
    "task": "push",
    "method": "dcct",
    "privileged_critic": True,
    "her_ratio": 0.8,
    "sac.discount": 0.95,
    "sac.alpha_lr": 0.0,
    "sac.init_temperature": 0.05,
    "sac.hidden_dim": 256,
    "threads": 1,
}


#: The label of the Trainer's step function; its own time is the loop's bookkeeping.
STEP = "step"


def part_name(path: tuple[str, ...]) -> str:
    """A call path as the table shows it: inside a step, without the step itself."""
    if path == (STEP,):
        return "the step's own bookkeeping"
    return " > ".join(path[1:] if path[0] == STEP else path)


class Stopwatch:
    """Exclusive wall-clock per call path: a wrapped call's time less that of the wrapped calls inside it."""

    def __init__(self) -> None:
        self.seconds: dict[tuple[str, ...], float] = defaultdict(float)
        self.calls: dict[tuple[str, ...], int] = defaultdict(int)
        self._stack: list[list[Any]] = []  # [label, seconds of wrapped children]

    def timed(self, fn: Callable[..., Any], label: str | Callable[..., str]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            name = label(*args, **kwargs) if callable(label) else label
            self._stack.append([name, 0.0])
            started = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent = time.perf_counter() - started
                _, inner = self._stack.pop()
                path = (*(frame[0] for frame in self._stack), name)
                self.seconds[path] += spent - inner
                self.calls[path] += 1
                if self._stack:
                    self._stack[-1][1] += spent

        return wrapper

    def wrap(self, owner: Any, attr: str, label: str | Callable[..., str]) -> None:
        setattr(owner, attr, self.timed(getattr(owner, attr), label))

    def clear(self) -> None:
        self.seconds.clear()
        self.calls.clear()


def instrument(watch: Stopwatch, trainer: Any) -> None:
    """Stopwatches on the functions a training step and an evaluation spend their time in."""
    import dcct.agents.asym_sac as asym_sac
    import dcct.envs.fetch_pixels as fetch_pixels
    import dcct.train.loop as loop
    from dcct.envs.cameras import CAMERA_OF_VIEW, MultiViewRenderer

    view_of_camera = {camera: view for view, camera in CAMERA_OF_VIEW.items()}
    watch.wrap(MultiViewRenderer, "_rgb", lambda self, data, camera: f"render {view_of_camera[camera]}")
    watch.wrap(fetch_pixels, "step_fetch", "physics")
    watch.wrap(fetch_pixels, "reset_fetch", "env reset")
    watch.wrap(loop, "evaluate", "evaluation")
    watch.wrap(torch.autograd, "backward", "backward")
    agent = trainer.agent
    for env_maker in ("make_train_env", "make_eval_env"):
        make = getattr(trainer.parts, env_maker)

        def made(make: Callable[[], Any] = make) -> Any:
            env = make()
            renderer = getattr(getattr(env, "env", env), "_renderer", None)  # under WithPrivilegedState too
            if renderer is not None:
                watch.wrap(renderer, "_saliency", "saliency")
            return env

        object.__setattr__(trainer.parts, env_maker, made)
    watch.wrap(agent, "act", "act")
    watch.wrap(asym_sac, "encode", "pixel encoder forward")
    watch.wrap(trainer.buffer, "sample", "replay sample")
    watch.wrap(trainer.buffer, "add", "replay store")
    watch.wrap(trainer, "_update", "update (loop)")
    if hasattr(agent, "oracle"):
        watch.wrap(agent.oracle, "update", "state critic update")
        watch.wrap(agent.oracle, "_update_actor_and_alpha", "state actor and alpha")
        watch.wrap(agent, "_augment", "augmentation")
        watch.wrap(agent, "_update_pixel_actor", "pixel actor update")
        watch.wrap(agent.actor_optimizer, "step", "optimizer step")
    step_once = trainer.step_once
    timed_step = watch.timed(step_once, STEP)

    def step(env: Any) -> None:
        # Count from the first step that updates: the random steps before it are 1% of a run.
        if trainer.step == trainer.config.init_random_steps:
            watch.clear()
        timed_step(env)

    trainer.step_once = step
    watch.wrap(trainer, "_log_train", "logging")
    watch.wrap(trainer, "_check_state", "state check")
    watch.wrap(trainer, "save", "checkpoint")


def compare(before: dict[str, Any], after: dict[str, Any]) -> str:
    """Two `--out` JSON files side by side, as the Markdown table docs/performance.md shows."""
    parts = list(dict.fromkeys([r["part"] for r in before["rows"]] + [r["part"] for r in after["rows"]]))

    def ms(result: dict[str, Any], part: str) -> str:
        row = next((r for r in result["rows"] if r["part"] == part), None)
        return "–" if row is None else f"{row['ms_per_step']:.2f}"

    lines = ["| part | before (ms per step) | after (ms per step) |", "|---|---|---|"]
    lines += [f"| {part} | {ms(before, part)} | {ms(after, part)} |" for part in parts]
    lines.append(f"| **all of a step** | **{before['step_ms']:.1f}** | **{after['step_ms']:.1f}** |")
    lines += ["", "| per evaluation (s) | before | after |", "|---|---|---|"]
    eval_parts = list(dict.fromkeys(p["part"] for r in (before, after) for p in r["evaluation_parts"]))
    for part in eval_parts:
        cells = [
            next((f"{p['ms_per_eval'] / 1000:.2f}" for p in r["evaluation_parts"] if p["part"] == part), "–")
            for r in (before, after)
        ]
        lines.append(f"| {part} | {cells[0]} | {cells[1]} |")
    lines.append(f"| **one evaluation** | **{before['evaluation_s']:.2f}** | **{after['evaluation_s']:.2f}** |")
    n = before["projection_run_steps"]
    lines += ["", f"| a {n // 1000}K-step run (s) | before | after | ratio |", "|---|---|---|---|"]
    for key in ("steps_s", "evaluations_s", "checkpoints_s", "pretraining_s", "total_s"):
        b, a = before["projection"][key], after["projection"][key]
        lines.append(f"| {key.removesuffix('_s')} | {b:.0f} | {a:.0f} | {b / a:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=4000, help="env steps to run (the first 1000 are random)")
    parser.add_argument("--run-steps", type=int, default=100_000, help="the run length the projection is for")
    parser.add_argument(
        "--run-pretrain-iters", type=int, default=1000, help="CURL iterations of the run the projection is for"
    )
    parser.add_argument("--out", help="write the table as JSON here too")
    parser.add_argument(
        "--compare", nargs=2, metavar=("BEFORE.json", "AFTER.json"), help="print two --out files side by side"
    )
    args, rest = parser.parse_known_args(argv)
    if args.compare:
        before, after = (json.loads(Path(f).read_text()) for f in args.compare)
        print(compare(before, after))
        return {}
    overrides = {**RECIPE, **parse_overrides(rest)}
    from dcct.train.build import make_trainer

    config = resolve_config("cpu", None, {**overrides, "steps": args.steps})
    watch = Stopwatch()
    with tempfile.TemporaryDirectory(prefix="dcct-profile-") as tmp:
        trainer = make_trainer(config, Path(tmp) / "run", quiet=True)
        instrument(watch, trainer)
        started = time.perf_counter()
        trainer.run()
        wall = time.perf_counter() - started
        buffer_bytes = trainer.buffer.bytes_per_slot * (trainer.buffer.num_online + trainer.buffer.num_demos)
    return report(watch, config, args, wall, trainer, buffer_bytes, overrides)


def report(
    watch: Stopwatch,
    config: Any,
    args: argparse.Namespace,
    wall: float,
    trainer: Any,
    buffer_bytes: int,
    overrides: dict,
) -> dict[str, Any]:
    updating = args.steps - config.init_random_steps
    evals = watch.calls[("evaluation",)]
    saves = watch.calls[("checkpoint",)]
    rows: list[dict[str, Any]] = []
    per_step_total = 0.0
    for path, seconds in sorted(watch.seconds.items(), key=lambda kv: -kv[1]):
        if path[0] in ("evaluation", "checkpoint"):
            continue
        ms = 1000 * seconds / updating
        per_step_total += ms
        rows.append({"part": part_name(path), "ms_per_step": ms, "calls": watch.calls[path]})
    eval_parts = [
        {"part": " > ".join(path[1:]) or "evaluation (own)", "ms_per_eval": 1000 * s / max(evals, 1)}
        for path, s in sorted(watch.seconds.items(), key=lambda kv: -kv[1])
        if path[0] == "evaluation"
    ]
    eval_s = sum(s for p, s in watch.seconds.items() if p[0] == "evaluation") / max(evals, 1)
    save_s = sum(s for p, s in watch.seconds.items() if p[0] == "checkpoint") / max(saves, 1)
    pretrain_s = trainer.timers["pretrain_s"]
    n = args.run_steps
    # A checkpoint's cost grows with the frames it holds: scale the measured one by the slots that
    # each checkpoint of the whole run holds (every episode adds one frame past its steps).
    now = trainer.buffer.num_online + trainer.buffer.num_demos
    held = [
        min(config.replay_capacity, step + step // 50) + trainer.buffer.num_demos
        for step in range(config.checkpoint_every, n + 1, config.checkpoint_every)
    ]
    projection = {
        "steps_s": n * per_step_total / 1000,
        "evaluations_s": (n // config.eval_every + 1) * eval_s if config.eval_every else 0.0,
        "checkpoints_s": save_s * sum(held) / max(now, 1),
        "pretraining_s": pretrain_s * args.run_pretrain_iters / max(config.curl.iterations, 1),
    }
    projection["total_s"] = sum(projection.values())
    result = {
        "overrides": overrides,
        "steps": args.steps,
        "updating_steps": updating,
        "wall_s": wall,
        "rows": rows,
        "step_ms": per_step_total,
        "evaluation_s": eval_s,
        "evaluation_parts": eval_parts,
        "checkpoint_s": save_s,
        "buffer_bytes": buffer_bytes,
        "pretraining_s": pretrain_s,
        "projection_run_steps": n,
        "projection": projection,
        "machine": describe_machine(),
        "threads": torch.get_num_threads(),
    }
    print("| part | ms per updating step | calls |\n|---|---|---|")
    for row in rows:
        print(f"| {row['part']} | {row['ms_per_step']:.2f} | {row['calls']} |")
    print(f"| **all of a step** | **{per_step_total:.2f}** | |")
    print(f"\nevaluation: {eval_s:.2f} s each ({config.eval_episodes} episodes)")
    for part in eval_parts:
        print(f"  {part['part']}: {part['ms_per_eval']:.0f} ms")
    print(
        f"checkpoint: {save_s:.2f} s each at {buffer_bytes / 2**20:.0f} MiB of replay; pretraining {pretrain_s:.1f} s"
    )
    print(f"projected {n}-step run: " + ", ".join(f"{k} {v:.0f}" for k, v in projection.items()))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
