"""HER on vector goals (`dcct.data.her`): the state oracle's, and a privileged critic's."""

from __future__ import annotations

from dataclasses import dataclass

from dcct.errors import DcctError
from dcct.train.levers.base import Lever, RunFacts, flag


@dataclass(frozen=True)
class HERConfig:
    """Hindsight relabelling of vector goals; off in the paper preset, 0.8 for the oracle in the cpu one."""

    ratio: float = 0.0
    """state-sac and `privileged.critic` only: share of each batch's online transitions relabelled
    with a goal their episode achieved later (HER's "future" strategy; 0.8 is SB3/Zoo's
    n_sampled_goal 4), rewards recomputed with Fetch's 0.05 m rule. 0: off. A pixel method alone
    cannot use it: its goal is in pixels."""


class HindsightGoalRelabelling(Lever[HERConfig]):
    field = "her"
    flat_flags = True

    def check(self, section: HERConfig, run: RunFacts) -> None:
        if not 0 <= section.ratio <= 1:
            raise DcctError(f"{flag('her_ratio')} must be in [0, 1], got {section.ratio}")
        if section.ratio > 0 and not run.privileged_critic and not run.observes_state:
            raise DcctError(
                f"{flag('her_ratio')} relabels vector goals; method {run.method.name} sees its goal only in "
                f"pixels, so it needs {flag('her_ratio')} 0 (state-sac, or {flag('privileged_critic')} true, "
                "may use it)"
            )
