"""The Fetch tasks seen through their privileged state vector: the `state-sac` oracle's env.

Nothing is rendered. The physics, resets (including the expert-state curriculum) and snapshots are
the pixel env's (`dcct.envs.fetch_physics`), so a seed gives the same episode in both envs.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np

from dcct.envs.fetch_physics import (
    expert_steps_option,
    fetch_info,
    physics_snapshot,
    reset_fetch,
    restore_physics,
    step_fetch,
)
from dcct.envs.tasks import (
    ACHIEVED_VIEW,
    EPISODE_STEPS,
    STATE_VIEW,
    action_space,
    check_action_repeat,
    get_task,
    make_fetch_env,
)
from dcct.errors import DcctError


def state_observation(state: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Fetch's observation dict -> {"state": observation ++ desired goal, "achieved_goal"}, float32."""
    return {
        STATE_VIEW: np.concatenate([state["observation"], state["desired_goal"]]).astype(np.float32),
        ACHIEVED_VIEW: np.asarray(state["achieved_goal"], dtype=np.float32).copy(),
    }


class FetchStateEnv:
    """A Fetch task on its state vector, with `FetchPixelsEnv`'s interface (reset options, info,
    get_state/set_state), so the training loop and the evaluation run it unchanged.

    The Fetch env is Gymnasium-Robotics' own, made with `gym.make`; episodes last its registered
    `max_episode_steps` (50), counted here because the expert-state reset steps the unwrapped env.
    ``action_repeat`` holds each action for that many Fetch steps, as in `FetchPixelsEnv`.
    """

    def __init__(self, task: str, action_repeat: int = 1):
        self.task = get_task(task)
        made = make_fetch_env(self.task.name)
        self.max_episode_steps = (
            int(made.spec.max_episode_steps) if made.spec and made.spec.max_episode_steps else EPISODE_STEPS
        )
        self.action_repeat = check_action_repeat(action_repeat, self.max_episode_steps)
        self.fetch: Any = made.unwrapped  # Gymnasium-Robotics' MujocoFetchEnv, untyped
        self.action_space = action_space()
        self._steps = 0
        self._last_obs: dict[str, np.ndarray] | None = None

    @property
    def distance_threshold(self) -> float:
        return float(self.fetch.distance_threshold)

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        """Fetch's own sparse reward, vectorised over leading dimensions."""
        reward: np.ndarray = self.fetch.compute_reward(achieved_goal, desired_goal, None)
        return reward

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        state = reset_fetch(self.fetch, self.task.name, seed, expert_steps_option(options))
        self._steps = 0
        self._last_obs = state_observation(state)
        return self._last_obs, fetch_info(state, self.fetch._is_success(state["achieved_goal"], state["desired_goal"]))

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        state, reward, terminated, info = step_fetch(self.fetch, action, self.action_repeat)
        self._steps += self.action_repeat
        truncated = self._steps >= self.max_episode_steps
        self._last_obs = state_observation(state)
        return self._last_obs, reward, terminated, truncated, info

    def get_state(self) -> dict[str, Any]:
        """Everything needed to continue this episode exactly (checkpoints resume mid-episode)."""
        return {
            "task": self.task.name,
            **physics_snapshot(self.fetch),
            "steps": self._steps,
            "last_obs": None if self._last_obs is None else {k: v.copy() for k, v in self._last_obs.items()},
        }

    def set_state(self, state: dict[str, Any]) -> dict[str, np.ndarray] | None:
        """Restore a `get_state` snapshot; returns the observation it held."""
        if state["task"] != self.task.name:
            raise DcctError(f"env state is for task {state['task']!r}, this env is {self.task.name!r}")
        restore_physics(self.fetch, state)
        self._steps = int(state["steps"])
        self._last_obs = cast("dict[str, np.ndarray] | None", state["last_obs"])
        return self._last_obs

    def close(self) -> None:
        self.fetch.close()
