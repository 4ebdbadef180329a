"""PRIVILEGED TRAINING: a pixel env whose observations also carry Fetch's state vector.

For a critic that reads the simulator's state while the actor reads the pixels (the `-asym`
variant): each observation holds the env's views and the oracle's entries, ``state`` (observation ++
desired goal) and ``achieved_goal`` (`dcct.envs.fetch_state.state_observation`). Evaluation and
deployment never use it; they run the plain pixel env.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dcct.envs.fetch_pixels import FetchPixelsEnv
from dcct.envs.fetch_state import state_observation


class WithPrivilegedState:
    """`env`'s interface, with the state entries added to every observation it returns."""

    def __init__(self, env: FetchPixelsEnv):
        self.env = env
        self.action_space = env.action_space
        self._last_state: dict[str, np.ndarray] | None = None

    def _with_state(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        self._last_state = state_observation(self.env.fetch._get_obs())
        return {**obs, **self._last_state}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        return self._with_state(obs), info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._with_state(obs), reward, terminated, truncated, info

    def get_state(self) -> dict[str, Any]:
        last = None if self._last_state is None else {k: v.copy() for k, v in self._last_state.items()}
        return {**self.env.get_state(), "last_state": last}

    def set_state(self, state: dict[str, Any]) -> dict[str, np.ndarray] | None:
        """Restore a `get_state` snapshot; returns the observation it held.

        The state entries are the ones saved, not read again: after a restore, Fetch's site poses
        come from a fresh forward pass, while the saved ones were one substep stale (Pick-and-Place's
        gripper position differs), and the replay checks that an episode goes on from its last frame."""
        obs = self.env.set_state(state)
        self._last_state = state.get("last_state")
        if obs is None:
            return None
        if self._last_state is None:  # a snapshot from before the state entries were saved
            return self._with_state(obs)
        return {**obs, **self._last_state}

    def close(self) -> None:
        self.env.close()
