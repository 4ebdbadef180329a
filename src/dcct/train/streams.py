"""A run's random streams, each seeded from the run's seed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class RunStreams:
    """A run's independent random streams, each seeded from the run's seed. Spawned children do not
    depend on how many are spawned, so adding a stream leaves the others as they were."""

    explore: np.random.Generator
    """The uniform actions of the first `init_random_steps`."""
    curriculum: np.random.Generator
    """Which training episodes start from an expert state, and after how many expert steps."""
    replay: np.random.SeedSequence
    """The replay buffer's sampling (and its hindsight goals)."""
    augment: torch.Generator
    """The training augmentation (crops, shifts, random convolutions) and CURL's crops, on the device."""
    hindsight: np.random.Generator
    """The goal steps of re-rendered hindsight copies."""

    @classmethod
    def from_seed(cls, seed: int, device: torch.device) -> RunStreams:
        explore, curriculum, replay, augment, hindsight = np.random.SeedSequence(seed).spawn(5)
        return cls(
            explore=np.random.default_rng(explore),
            curriculum=np.random.default_rng(curriculum),
            replay=replay,
            augment=torch.Generator(device=device).manual_seed(int(augment.generate_state(1)[0])),
            hindsight=np.random.default_rng(hindsight),
        )
