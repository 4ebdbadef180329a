"""What a trained critic's encoder can see: linear probes of its features for the scene's positions.

A pixel critic on Push or Pick-and-Place can only rate an action if its features say where the
gripper, the object and the goal marker are. This script renders fresh scenes (reset seeds from
3,500,000,000 on, so neither the evaluation nor the validation episodes), encodes them with the
critic's encoder of each saved run (a privileged-critic run's: its pixel actor's encoder), and fits
a ridge regression from the features to Fetch's privileged positions. It reports the held-out R²
and the error in cm of each position (split by episode, so frames of one episode never sit on both
sides), beside the same encoder freshly initialised, which is what the features alone give without
any learning.

The scenes come from the task's scripted expert with Gaussian action noise (and every third
episode from uniform random actions), so that the object moves in many of them.

    python benchmarks/probe_features.py runs/cpu12/push-dcct-s0 runs/probes/dcct_v_push_hr --out probe.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from dcct.agents.asym_sac import AsymmetricSACAgent
from dcct.agents.protocol import Agent
from dcct.data.augment import center_crop
from dcct.envs import make_env
from dcct.envs.experts import make_expert
from dcct.envs.tasks import action_dim
from dcct.experiments.probes import ridge_probe
from dcct.train.build import build_policy
from dcct.train.config import TrainConfig
from dcct.train.policy import load_checkpoint_policy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import describe_machine  # noqa: E402

SCENE_SEED_BASE = 3_500_000_000


def positions(info: dict, task: str) -> dict[str, np.ndarray]:
    """The positions a critic needs, from the step info's privileged state."""
    robot = info["robot_state"]
    out = {"gripper": robot[0:3], "goal": info["desired_goal"]}
    if task != "reach":
        out["object"] = info["achieved_goal"]
        out["object - goal"] = info["achieved_goal"] - info["desired_goal"]
        out["object - gripper"] = info["achieved_goal"] - robot[0:3]
    return out


def collect(
    config: TrainConfig, episodes: int, noise: float, every: int
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Frames (view -> uint8 (N, C, H, W)) and positions (name -> (N, 3)): every `every`-th step of
    each episode, from its reset on. The goal changes only between episodes, so many short samples
    of many episodes fit it better than every frame of a few."""
    env = make_env(config.task, views=config.views, image_size=config.image_size, saliency=config.saliency)
    rng = np.random.default_rng(0)
    frames: dict[str, list[np.ndarray]] = {v: [] for v in config.views}
    targets: dict[str, list[np.ndarray]] = {}
    try:
        for episode in range(episodes):
            obs, info = env.reset(seed=SCENE_SEED_BASE + episode)
            expert = make_expert(config.task)
            random_episode = episode % 3 == 2
            done, t = False, 0
            while True:
                if t % every == 0:
                    for view in config.views:
                        frames[view].append(obs[view])
                    for name, value in positions(info, config.task).items():
                        targets.setdefault(name, []).append(np.asarray(value, np.float64))
                if done:
                    break
                if random_episode:
                    action = rng.uniform(-1.0, 1.0, action_dim())
                else:
                    action = expert.act(info["robot_state"], info["desired_goal"])
                    action = action + rng.normal(0.0, noise, action_dim())
                obs, _, terminated, truncated, info = env.step(np.clip(action, -1.0, 1.0).astype(np.float32))
                done, t = terminated or truncated, t + 1
    finally:
        env.close()
    return {v: np.stack(f) for v, f in frames.items()}, {k: np.stack(t) for k, t in targets.items()}


@torch.no_grad()
def features(agent: Agent, frames: dict[str, np.ndarray], trunk: bool, batch: int = 256) -> np.ndarray:
    """The critic encoder's output (or its trunk's) for each frame, at the centre crop the policy acts on;
    for a privileged-critic run, whose critic reads state, the pixel actor's encoder."""
    encoder = (agent.encoder if isinstance(agent, AsymmetricSACAgent) else agent.critic.encoder).eval()
    out = []
    n = len(next(iter(frames.values())))
    for start in range(0, n, batch):
        obs = {v: torch.from_numpy(f[start : start + batch]) for v, f in frames.items()}
        obs = center_crop(obs, agent.crop_size)
        out.append((encoder.trunk(obs) if trunk else encoder(obs)).float().numpy())
    return np.concatenate(out).astype(np.float64)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run directories (or checkpoints) of pixel methods")
    parser.add_argument("--episodes", type=int, default=150, help="scenes per task")
    parser.add_argument("--every", type=int, default=5, help="keep every n-th frame of an episode (from its reset)")
    parser.add_argument("--noise", type=float, default=0.3, help="std of the Gaussian noise on the expert's actions")
    parser.add_argument("--out", type=Path, help="write the results as JSON here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    results = []
    scenes: dict[tuple, tuple] = {}
    for run in args.runs:
        saved = load_checkpoint_policy(run, "cpu")
        agent, config, counters = saved.agent, saved.config, saved.counters
        key = (config.task, config.views, config.image_size, config.saliency)
        if key not in scenes:
            scenes[key] = collect(config, args.episodes, args.noise, args.every)
        frames, targets = scenes[key]
        n = len(next(iter(targets.values())))
        per_episode = n // args.episodes
        split = int(0.7 * args.episodes) * per_episode
        train, test = np.arange(split), np.arange(split, n)
        torch.manual_seed(0)
        fresh, _ = build_policy(config, "cpu")
        row = {"run": str(run), "task": config.task, "method": config.method, "step": int(counters["step"])}
        for label, model, trunk in (
            ("trained", agent, False),
            ("trained trunk", agent, True),
            ("fresh", fresh, False),
            ("fresh trunk", fresh, True),
        ):
            x = features(model, frames, trunk)
            row[label] = ridge_probe(x, targets, train, test, per_episode)
        results.append(row)
        print(json.dumps(row), flush=True)
    names = list(results[0]["trained"])
    print("\n| run | step | features | " + " | ".join(f"{name} R² (RMSE cm)" for name in names) + " |")
    print("|---|---|---|" + "---|" * len(names))
    for row in results:
        for label in ("trained", "trained trunk", "fresh", "fresh trunk"):
            cells = " | ".join(
                f"{row[label][name]['r2']:.2f} ({row[label][name]['rmse_cm']:.1f})" if name in row[label] else "–"
                for name in names
            )
            print(f"| {row['run']} | {row['step']} | {label} | {cells} |")
    if args.out:
        args.out.write_text(
            json.dumps({"machine": describe_machine(), "episodes": args.episodes, "results": results}, indent=2) + "\n"
        )


if __name__ == "__main__":
    main()
