"""A curriculum of demo-like start states: some early training episodes start where the scripted
expert is after a few steps (`dcct.envs.experts`; the expert reads privileged state only to place
the scene)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dcct.errors import DcctError
from dcct.train.levers.base import HookInputs, Lever, LoopHooks, RunFacts, flag


@dataclass(frozen=True)
class ExpertResetConfig:
    """Expert-state resets of training episodes; half of the early episodes in the cpu preset, none in the paper's."""

    share: float = 0.0
    """Share of training episodes, at step 0, that start where the scripted expert is after a random
    1 to `max_steps` steps from the episode's own reset. Falls linearly to 0 at `until` of the run.
    0: every episode starts from the task's reset (the paper). Evaluation always uses the task's reset."""
    until: float = 0.5
    """Fraction of `steps` after which no training episode starts from an expert state."""
    max_steps: int = 25
    """Most expert steps taken before such an episode starts (uniform from 1)."""


class ExpertResetSchedule(LoopHooks):
    """Which training episodes start from an expert state, and after how many expert steps."""

    def __init__(self, section: ExpertResetConfig, steps: int, rng: np.random.Generator):
        self.section, self.steps, self.rng = section, steps, rng

    def share(self, step: int) -> float:
        """Share of training episodes starting at env step `step` that start from an expert state."""
        end = self.section.until * self.steps
        if self.section.share == 0 or step >= end:
            return 0.0
        return self.section.share * (1.0 - step / end)

    def reset_options(self, step: int) -> dict[str, Any] | None:
        share = self.share(step)
        if share > 0 and self.rng.random() < share:
            return {"expert_steps": int(self.rng.integers(1, self.section.max_steps + 1))}
        return None


class ExpertResets(Lever[ExpertResetConfig]):
    field = "expert_reset"
    flat_flags = True

    def check(self, section: ExpertResetConfig, run: RunFacts) -> None:
        for name in ("share", "until"):
            if not 0 <= getattr(section, name) <= 1:
                raise DcctError(f"{flag('expert_reset_' + name)} must be in [0, 1], got {getattr(section, name)}")
        steps = section.max_steps
        if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
            raise DcctError(f"{flag('expert_reset_max_steps')} must be a positive integer, got {steps!r}")

    def hooks(self, section: ExpertResetConfig, inputs: HookInputs) -> LoopHooks | None:
        return ExpertResetSchedule(section, inputs.steps, inputs.streams.curriculum) if section.share else None
