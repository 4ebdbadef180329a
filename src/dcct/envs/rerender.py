"""Hindsight goals for pixel observations: an episode re-rendered with its goal marker moved.

HER (Andrychowicz et al. 2017) relabels a failed episode with a goal it did reach. A pixel agent sees
its goal only as the marker in the image, so relabelling its transitions means drawing the marker
somewhere else. In simulation that is exact: the episode's physics is recorded frame by frame, and
each frame is rendered again from that physics with the marker at the new goal. The agent still
sees only pixels. The simulator does the relabelling, as it places the expert-reset curriculum's
start states, so this exists only in simulation, not on a robot.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dcct.envs.fetch_physics import physics_snapshot, restore_physics, step_fetch


@dataclass
class EpisodeRecord:
    """What an episode's frames can be rendered again from: one physics snapshot and achieved goal per
    frame (T + 1 of them after T steps) and the T actions."""

    physics: list[dict[str, np.ndarray]] = field(default_factory=list)
    achieved: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)

    def start(self, fetch: Any, achieved: np.ndarray) -> None:
        """Forget the last episode; record the first frame of a new one."""
        self.physics, self.achieved, self.actions = [physics_snapshot(fetch)], [achieved.copy()], []

    def add(self, fetch: Any, action: np.ndarray, achieved: np.ndarray) -> None:
        """Record one step: its action and the frame it led to."""
        self.actions.append(np.asarray(action, np.float32).copy())
        self.physics.append(physics_snapshot(fetch))
        self.achieved.append(achieved.copy())

    @property
    def steps(self) -> int:
        return len(self.actions)

    def to_state(self) -> dict[str, Any]:
        return {"physics": self.physics, "achieved": self.achieved, "actions": self.actions}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> EpisodeRecord:
        return cls(list(state["physics"]), list(state["achieved"]), list(state["actions"]))


def render_with_goal(
    fetch: Any,
    render: Callable[[Any], dict[str, np.ndarray]],
    record: EpisodeRecord,
    goal: np.ndarray,
    repeat: int,
    steps: int | None = None,
) -> dict[str, np.ndarray]:
    """The recorded frames 0..`steps` (default: all T + 1) rendered again with the goal marker at
    `goal`: view -> uint8 (steps + 1, C, H, W).

    Frame t is stepped again from frame t-1's physics with action t-1 (held `repeat` Fetch steps)
    rather than rendered from its own snapshot: a snapshot restores the state but not the one-substep
    stale kinematics that a frame right after a step is drawn from. So with the episode's own goal
    the frames come out identical to the ones it saw. The goal moves no body, so the physics is the
    episode's. The env's physics and goal are restored afterwards.
    """
    steps = record.steps if steps is None else steps
    current = physics_snapshot(fetch)
    try:
        restore_physics(fetch, {**record.physics[0], "goal": goal})  # places the marker at `goal`
        frames = [render(fetch.data)]
        for snapshot, action in zip(record.physics[:steps], record.actions[:steps], strict=True):
            restore_physics(fetch, {**snapshot, "goal": goal})
            step_fetch(fetch, action, repeat)
            frames.append(render(fetch.data))
    finally:
        restore_physics(fetch, current)
    return {view: np.stack([f[view] for f in frames]) for view in frames[0]}
