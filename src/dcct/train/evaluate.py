"""Evaluation episodes: the deterministic (mean) action on the centre crop, on fixed seeds."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dcct.agents.protocol import Agent
from dcct.train.wiring import RunEnv

#: Evaluation episodes use seeds EVAL_SEED_BASE + i, the same for every run, method and seed,
#: and disjoint from training episodes and demos (see docs/training.md, "Seeds").
EVAL_SEED_BASE = 2_000_000_000


@dataclass
class EvalResult:
    success_last: float
    """Fraction of episodes with `is_success` at the last step (the headline rate)."""
    success_any: float
    """Fraction of episodes with `is_success` at any step (FERM's definition)."""
    mean_return: float
    episodes: int
    frames: list[dict[str, np.ndarray]] = field(default_factory=list, repr=False)
    """Observations of the first episode, when asked for (for the video)."""
    successes: tuple[bool, ...] = ()
    """`is_success` at the last step of each episode, in seed order (for paired bootstrap intervals)."""


def evaluate(
    agent: Agent,
    env: RunEnv,
    episodes: int,
    record_first: bool = False,
    seed_base: int = EVAL_SEED_BASE,
) -> EvalResult:
    last, anywhere, returns = [], [], []
    frames: list[dict[str, np.ndarray]] = []
    for i in range(episodes):
        obs, info = env.reset(seed=seed_base + i)
        if record_first and i == 0:
            frames.append(obs)
        total, hit, done = 0.0, False, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.act(obs, eval_mode=True))
            if record_first and i == 0:
                frames.append(obs)
            total += reward
            hit = hit or info["is_success"]
            done = terminated or truncated
        last.append(info["is_success"])
        anywhere.append(hit)
        returns.append(total)
    rates = float(np.mean(last)), float(np.mean(anywhere)), float(np.mean(returns))
    return EvalResult(*rates, episodes, frames, tuple(map(bool, last)))
