"""How far a pixel run's own policy moves the block, and so which of pixel HER's copies
`--hindsight-min-move` would keep.

    python benchmarks/hindsight_moves.py RUN_DIR [--episodes 50] [--copies 4] [--min-move 0.05]

Loads the run's checkpoint and its training env (recording each episode's physics, as pixel HER
does), resets it at scene seeds 3.5e9 + i (neither test nor validation episodes, and no expert
resets: the curriculum's share has fallen to 0 by the second half of a run), and acts with the
policy's sampled actions, as in training. Each episode then draws `--copies` goal frames as HER's
`future` strategy does (uniform over 1..T). Reports the block's travel from its first position
(at the last frame and at its furthest) and the share of copies whose goal lies at least
`--min-move` metres from the start: the copies `--hindsight-min-move` keeps. On Reach the achieved
goal is the gripper, so the travel is the gripper's.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from _machine import portable_run, write_results
from dcct.errors import DcctError
from dcct.train.build import wiring_for
from dcct.train.policy import load_checkpoint_policy

SCENE_SEED_BASE = 3_500_000_000


@torch.no_grad()
def hindsight_moves(run: Path, episodes: int, copies: int, min_move: float, seed: int = 0) -> dict:
    saved = load_checkpoint_policy(run, "cpu")
    if not saved.wiring.renders or saved.config.privileged.critic:
        raise DcctError(f"{run} is not a pixel run; pixel HER re-renders only pixel runs' episodes")
    recording = saved.config.with_overrides({"hindsight.rerender": True, "overlap_env": False})
    env = wiring_for(recording).make_train_env()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    final, furthest, kept = [], [], []
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=SCENE_SEED_BASE + i)
            done = False
            while not done:
                obs, _, terminated, truncated, _ = env.step(saved.agent.act(obs, eval_mode=False))
                done = terminated or truncated
            steps = env.recorded_steps
            travel = np.array([env.achieved_moved(t) for t in range(1, steps + 1)])
            final.append(travel[-1])
            furthest.append(travel.max())
            goal_frames = rng.integers(1, steps + 1, copies)
            kept.extend(travel[goal_frames - 1] >= min_move)
    finally:
        env.close()
    final_a, furthest_a = np.array(final), np.array(furthest)
    return {
        "run": run.name,
        "task": saved.config.task,
        "method": saved.config.method,
        "step": int(saved.counters["step"]),
        "episodes": episodes,
        "scene_seed_base": SCENE_SEED_BASE,
        "copies_per_episode": copies,
        "min_move": min_move,
        "copies_kept_share": float(np.mean(kept)),
        "episodes_moved_past_min_share": float(np.mean(furthest_a >= min_move)),
        "travel_last_mean_m": float(final_a.mean()),
        "travel_furthest_mean_m": float(furthest_a.mean()),
        "travel_furthest_quantiles_m": {q: float(np.quantile(furthest_a, float(q))) for q in ("0.5", "0.9", "1.0")},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--copies", type=int, default=4, help="HER's future goals per episode")
    parser.add_argument("--min-move", type=float, default=0.05, help="metres, as --hindsight-min-move")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1 beside other runs)")
    parser.add_argument("--out", default=None, help="also write the results as JSON here")
    args = parser.parse_args()
    if args.episodes < 1 or args.copies < 1 or args.min_move < 0:
        raise SystemExit("--episodes and --copies must be at least 1 and --min-move 0 or more")
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    row = hindsight_moves(args.run, args.episodes, args.copies, args.min_move)
    print(
        f"{row['run']} at {row['step']} steps, {args.episodes} episodes: block travel "
        f"{row['travel_last_mean_m']:.3f} m at the end, {row['travel_furthest_mean_m']:.3f} m at its furthest (mean); "
        f"{row['episodes_moved_past_min_share']:.1%} of episodes move it {args.min_move} m or more; "
        f"--hindsight-min-move {args.min_move} keeps {row['copies_kept_share']:.1%} of the copies",
        flush=True,
    )
    if args.out:
        write_results(
            args.out,
            {
                "command": f"python benchmarks/hindsight_moves.py {portable_run(args.run)} --episodes {args.episodes} "
                f"--copies {args.copies} --min-move {args.min_move}",
                **row,
                "wall_s": time.perf_counter() - start,
            },
        )


if __name__ == "__main__":
    main()
