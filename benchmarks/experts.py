"""Scripted-expert success over many seeds, and the time to record 10 demos per task.

python benchmarks/experts.py [--episodes 100] [--out benchmarks/results/experts.json]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import dcct.envs  # noqa: E402,F401
from _machine import write_results  # noqa: E402
from dcct.data.demos import library_versions, record_demos, save_demos  # noqa: E402
from dcct.envs.experts import evaluate_expert  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100, help="seeds 0..N-1 per task")
    parser.add_argument("--demos", type=int, default=10, help="demos to record per task, timed")
    parser.add_argument("--out", default="benchmarks/results/experts.json")
    args = parser.parse_args()
    results = {}
    for task in dcct.envs.TASKS:
        episodes = evaluate_expert(task, range(args.episodes))
        started = time.perf_counter()
        demos = record_demos(task, args.demos)
        with tempfile.TemporaryDirectory() as tmp:
            save_demos(demos, Path(tmp) / "demos.npz")
        record_s = time.perf_counter() - started
        results[task] = {
            "success_rate": sum(e.success for e in episodes) / len(episodes),
            "failed_seeds": [e.seed for e in episodes if not e.success],
            "record_demos_s": record_s,
            "demo_attempts": demos.meta["attempts"],
        }
    print(
        f"scripted experts, success at the last step over seeds 0..{args.episodes - 1}; "
        f"time to record and save {args.demos} demos (all views, 100px)"
    )
    for task, r in results.items():
        print(
            f"{task:15s} success {r['success_rate']:.0%}  failed seeds {r['failed_seeds'] or 'none'}  "
            f"record {r['record_demos_s']:.1f}s ({r['demo_attempts']} episodes tried)"
        )
    report = {
        "episodes": args.episodes,
        "results": results,
        "versions": library_versions(),
    }
    write_results(args.out, report)


if __name__ == "__main__":
    main()
