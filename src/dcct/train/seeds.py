"""The seeds of a run: torch's, numpy's and Python's streams, and the reset seed of every episode.

Training, evaluation and demo episodes draw from disjoint seed ranges, so no run trains on the
episodes it is scored on.
"""

from __future__ import annotations

import random

import numpy as np
import torch

#: Demos are recorded from seeds DEMO_SEED_BASE, DEMO_SEED_BASE + 1, ... (the same for every run).
DEMO_SEED_BASE = 3_000_000_000


def train_episode_seed(run_seed: int, episode: int) -> int:
    """Reset seed of training episode `episode` of a run: disjoint from eval and demo seeds."""
    return 1_000_000 * (run_seed + 1) + episode


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
