"""Time one env step returning all views, per task (median over many steps).

python benchmarks/env_step.py [--steps 500] [--image-size 100] [--out benchmarks/results/env_step.json]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import dcct.envs  # noqa: E402,F401
from _machine import write_results  # noqa: E402
from dcct.data.demos import library_versions  # noqa: E402
from dcct.envs import make_env  # noqa: E402


def time_steps(task: str, steps: int, image_size: int) -> dict[str, float]:
    env = make_env(task, image_size=image_size, seed=0)
    env.reset()
    for _ in range(20):  # warm-up
        env.step(env.action_space.sample())
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        _, _, _, truncated, _ = env.step(env.action_space.sample())
        times.append(time.perf_counter() - start)
        if truncated:
            env.reset()
    env.close()
    ms = np.array(times) * 1e3
    return {"median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)), "mean_ms": float(ms.mean())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--image-size", type=int, default=100)
    parser.add_argument("--out", default="benchmarks/results/env_step.json")
    args = parser.parse_args()
    results = {task: time_steps(task, args.steps, args.image_size) for task in dcct.envs.TASKS}
    print(f"env step with all three views at {args.image_size}px, {args.steps} steps per task")
    print(f"{'task':15s} {'median ms':>10s} {'p90 ms':>8s} {'mean ms':>8s}")
    for task, r in results.items():
        print(f"{task:15s} {r['median_ms']:10.2f} {r['p90_ms']:8.2f} {r['mean_ms']:8.2f}")
    report = {
        "image_size": args.image_size,
        "steps": args.steps,
        "results": results,
        "versions": library_versions(),
    }
    write_results(args.out, report)


if __name__ == "__main__":
    main()
