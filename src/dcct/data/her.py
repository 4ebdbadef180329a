"""Hindsight experience replay (Andrychowicz et al. 2017), "future" strategy, for vector goals.

A relabelled transition keeps its observation and action but pursues another goal: the goal its own
episode achieved at a later frame, drawn uniformly from the frames after it up to the episode's last
(stable-baselines3's `HerReplayBuffer`). The goal slice of the observation is replaced, and every
reward summed into the n-step return is recomputed from the frame's achieved goal with Fetch's rule.
Only `dcct train --method state-sac` uses it: pixel methods see their goal in pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

if TYPE_CHECKING:
    from dcct.data.frames import FrameStore
    from dcct.data.nstep import RewardAt


@dataclass(frozen=True)
class HindsightGoals:
    """Where the goals live in the stored observations, and how a goal turns into a reward."""

    ratio: float
    """Share of the online transitions of a batch that get a future goal (SB3's n_sampled_goal k
    gives k / (k + 1): 0.8 for k = 4)."""
    state_view: str
    """Observation entry whose last `goal_dim` columns are the desired goal."""
    achieved_view: str
    """Observation entry holding the goal each frame achieves."""
    goal_dim: int
    threshold: float
    """Success radius: reward 0 within it, -1 outside (Fetch's `compute_reward`)."""


def sparse_reward(achieved: np.ndarray, goal: np.ndarray, threshold: float) -> np.ndarray:
    """Fetch's reward -(||achieved - goal|| > threshold), vectorised over rows, float32."""
    distance = np.linalg.norm(np.asarray(achieved) - np.asarray(goal), axis=-1)
    reward: np.ndarray = -(np.asarray(distance) > threshold).astype(np.float32)
    return reward


def future_frames(rng: np.random.Generator, index: np.ndarray, last_frame: np.ndarray) -> np.ndarray:
    """For transitions leaving frames `index`, a frame drawn uniformly from index + 1 .. last_frame
    (their episode's last frame, unwrapped: last_frame > index). Callers wrap it into their ring."""
    future: np.ndarray = index + 1 + np.floor(rng.random(len(index)) * (last_frame - index)).astype(np.int64)
    return future


def hindsight_goals(
    rng: np.random.Generator, store: FrameStore, online_idx: np.ndarray, her: HindsightGoals | None
) -> tuple[np.ndarray, np.ndarray, RewardAt] | None:
    """For the online rows (slots `online_idx` of the ring `store`) drawn for relabelling: (their
    positions among the online rows, their new goals, the `reward_at` that scores every row's
    transitions against its goal). None when nothing is relabelled (`her` None: the buffer relabels none)."""
    if her is None or her.ratio == 0 or len(online_idx) == 0:
        return None
    rows = np.flatnonzero(rng.random(len(online_idx)) < her.ratio)
    future = future_frames(rng, online_idx[rows], store.episode_last_frame(online_idx[rows])) % store.slots
    achieved = store.frames[her.achieved_view]
    goals = achieved[torch.from_numpy(future).to(achieved.device)].cpu().numpy()

    def reward_at(slots: np.ndarray) -> np.ndarray:
        reward = store.reward[slots].copy()
        reached = achieved[torch.from_numpy(store.next_slot(slots[rows])).to(achieved.device)].cpu().numpy()
        reward[rows] = sparse_reward(reached, goals, her.threshold)
        return np.asarray(reward)

    return rows, goals, reward_at
