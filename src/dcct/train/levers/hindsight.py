"""HER for pixels, by re-rendering: each training episode stored again with goals it reached, its
frames drawn anew with the goal marker there (`dcct.envs.rerender`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dcct.data.replay import ReplayBuffer
from dcct.errors import DcctError
from dcct.train.levers.base import HookInputs, Lever, LoopHooks, RunFacts, flag

#: The goals `rerender` relabels with (HER's strategies that fit whole-episode copies).
STRATEGIES = ("final", "future")


@dataclass(frozen=True)
class HindsightConfig:
    """Relabelled copies of the training episodes for pixel methods; off in both presets."""

    rerender: bool = False
    """Store each training episode a second time, relabelled with the goal its last frame achieved
    (HER's `final` strategy): its frames are rendered again with the goal marker there, and its
    rewards recomputed with Fetch's 0.05 m rule. The simulator redraws the marker
    (`dcct.envs.rerender`), so this exists only in simulation; the agent still sees only pixels and
    the encoder still learns through the critic. Costs one render per env step and twice the replay
    slots. False: off (the paper). `strategy` and `copies` choose the goals."""
    strategy: str = "final"
    """Which goals `rerender` relabels with. `final`: one copy of the whole episode, with the goal of
    its last frame. `future` (HER's default): `copies` copies, each the episode up to a frame t drawn
    uniformly from 1..T and relabelled with the goal achieved at t, so that every stored step's goal
    is one it reached later. A copy renders t frames, T/2 on average."""
    copies: int = 1
    """How many relabelled copies of each episode `strategy` `future` stores, 1 to 8 (HER uses 4
    goals per transition; each copy costs T/2 renders). `final` stores one."""
    min_move: float = 0.0
    """Store a relabelled copy only when its goal (the achieved goal at its last frame) lies at least
    this many metres from the episode's first achieved goal; 0.05 keeps only the copies in which the
    block moved past Fetch's success threshold. 0: every copy (HER)."""


class _StoreRelabelled(LoopHooks):
    def __init__(self, section: HindsightConfig, rng: np.random.Generator):
        self.section, self.rng = section, rng

    def episode_ended(self, env: Any, buffer: ReplayBuffer) -> None:
        """Store the episode again, relabelled with goals it reached, the copies whose goal lies
        under `min_move` from the episode's start left out."""
        section = self.section
        if section.strategy == "final":
            goal_steps = [env.recorded_steps]
        else:
            goal_steps = [int(t) for t in self.rng.integers(1, env.recorded_steps + 1, section.copies)]
        for goal_step in goal_steps:
            if env.achieved_moved(goal_step) >= section.min_move:
                buffer.add_episode(*env.hindsight_episode(goal_step))

    def extra_frames(self, episodes: int, per_episode: int) -> int:
        """The copies' frames: whole episodes, or prefixes of T/2 steps on average."""
        section = self.section
        copy_steps = per_episode if section.strategy == "final" else section.copies * per_episode // 2
        return episodes * (copy_steps + 1)


class HindsightRerendering(Lever[HindsightConfig]):
    field = "hindsight"
    flat_flags = True

    def check(self, section: HindsightConfig, run: RunFacts) -> None:
        if section.strategy not in STRATEGIES:
            raise DcctError(
                f"{flag('hindsight_strategy')} {section.strategy!r} is unknown; choose from " + ", ".join(STRATEGIES)
            )
        if not 0 <= section.min_move <= 1:
            raise DcctError(f"{flag('hindsight_min_move')} must be in [0, 1] metres, got {section.min_move}")
        if not 1 <= section.copies <= 8:
            raise DcctError(f"{flag('hindsight_copies')} must be in 1..8, got {section.copies}")
        if section.strategy == "final" and section.copies != 1:
            raise DcctError(
                f"{flag('hindsight_copies')} {section.copies} would store identical copies: the `final` "
                f"goal is one goal; use {flag('hindsight_strategy')} future for several"
            )
        if not section.rerender:
            return
        if run.privileged_critic:
            raise DcctError(f"{flag('hindsight_rerender')} is not built for {flag('privileged_critic')}; leave it off")
        if run.observes_state:
            raise DcctError(
                f"{flag('hindsight_rerender')} redraws a goal marker in pixels; method {run.method.name} relabels "
                f"its vector goals with {flag('her_ratio')}, so leave it false"
            )

    def label(self, section: HindsightConfig, run: RunFacts) -> str:
        if not section.rerender:
            return ""
        return ("-her-future" if section.strategy == "future" else "-her") + ("-move" if section.min_move else "")

    def hooks(self, section: HindsightConfig, inputs: HookInputs) -> LoopHooks | None:
        return _StoreRelabelled(section, inputs.streams.hindsight) if section.rerender else None
