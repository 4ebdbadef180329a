"""PRIVILEGED TRAINING: both halves of a privileged-critic run, on the same episodes.

    python benchmarks/asym_halves.py RUN_DIR [RUN_DIR ...] [--episodes 50] [--seed-base 2500000000] [--out FILE]

A `--privileged-critic` run trains two policies: the pixel actor it deploys, and the oracle's
state actor inside its critic, which the Bellman targets use and which never acts in training.
This evaluates each from the run's checkpoint on the same episodes (the validation episodes by
default, so nothing here looks at the test episodes): the state actor on the state env, the pixel
actor on the pixel env, which resets to the same scene for a seed. A state actor well above its
pixel actor says that the critic knows more than the pixel actor learns from it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from _machine import write_results
from dcct.agents.asym_sac import AsymmetricSACAgent
from dcct.envs.fetch_state import FetchStateEnv
from dcct.errors import DcctError
from dcct.train.evaluate import evaluate
from dcct.train.policy import load_checkpoint_policy

VALIDATION_SEED_BASE = 2_500_000_000


def halves(run: Path, episodes: int, seed_base: int) -> dict:
    saved = load_checkpoint_policy(run, "cpu")
    agent = saved.agent
    if not isinstance(agent, AsymmetricSACAgent):
        raise DcctError(f"{run} is not a --privileged-critic run; pass the run directory of one")
    pixel_env = saved.wiring.make_eval_env()
    try:
        pixel = evaluate(agent, pixel_env, episodes, seed_base=seed_base)
    finally:
        pixel_env.close()
    state = evaluate(
        agent.oracle, FetchStateEnv(saved.config.task, saved.config.action_repeat), episodes, seed_base=seed_base
    )
    return {
        "run": run.name,
        "task": saved.config.task,
        "method": saved.config.method,
        "step": int(saved.counters["step"]),
        "pixel_actor": {"success_last": pixel.success_last, "success_any": pixel.success_any},
        "state_actor": {"success_last": state.success_last, "success_any": state.success_any},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed-base", type=int, default=VALIDATION_SEED_BASE)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1 beside other runs)")
    parser.add_argument("--out", default=None, help="also write the results as JSON here")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    rows = []
    for run in args.runs:
        row = halves(run, args.episodes, args.seed_base)
        rows.append(row)
        print(
            f"{row['run']} at {row['step']} steps: pixel actor {row['pixel_actor']['success_last']:.2f}, "
            f"state actor {row['state_actor']['success_last']:.2f} (last step, {args.episodes} episodes)",
            flush=True,
        )
    if args.out:
        names = " ".join(f"runs/{run.name}" for run in args.runs)
        write_results(
            args.out,
            {
                "command": f"python benchmarks/asym_halves.py {names} --episodes {args.episodes} "
                f"--seed-base {args.seed_base}",
                "privileged": "PRIVILEGED TRAINING: the state actor reads Fetch's state; the pixel actor, pixels only",
                "episodes": args.episodes,
                "seed_base": args.seed_base,
                "runs": rows,
                "wall_s": time.perf_counter() - start,
            },
        )


if __name__ == "__main__":
    main()
