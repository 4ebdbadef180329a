"""What doing nothing scores: zero actions on the evaluation episodes of each task.

    python benchmarks/do_nothing.py [--episodes 20] [--seed-base 2000000000] [--out docs/results/do_nothing.json]

Runs the 20 test episodes every `dcct train` evaluation runs (seeds EVAL_SEED_BASE + i) on the
state env, which resets to the same episode as the pixel env, with the action held at zero. Its
success is the floor a learning curve must rise above: the README's status table and the success
plots draw it. `--seed-base 2500000000` scores the validation episodes the probes evaluate on.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _machine import write_results
from dcct.envs.fetch_state import FetchStateEnv
from dcct.registry import TABLE1_TASKS
from dcct.train.evaluate import EVAL_SEED_BASE, evaluate


class DoNothing:
    def act(self, obs, eval_mode: bool = True) -> np.ndarray:
        return np.zeros(4, dtype=np.float32)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed-base", type=int, default=EVAL_SEED_BASE, help="the first episode's seed")
    parser.add_argument("--out", default="docs/results/do_nothing.json")
    args = parser.parse_args()
    tasks = {}
    start = time.perf_counter()
    for task in TABLE1_TASKS:
        result = evaluate(DoNothing(), FetchStateEnv(task), args.episodes, seed_base=args.seed_base)
        tasks[task] = {"success_last": result.success_last, "success_any": result.success_any}
        print(f"{task}: success {result.success_last:.2f} (any step {result.success_any:.2f})")
    write_results(
        args.out,
        {
            "command": f"python benchmarks/do_nothing.py --episodes {args.episodes} --seed-base {args.seed_base}",
            "episodes": args.episodes,
            "seed_base": args.seed_base,
            "tasks": tasks,
            "wall_s": time.perf_counter() - start,
        },
    )


if __name__ == "__main__":
    main()
