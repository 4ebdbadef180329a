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

    def _with_state(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {**obs, **state_observation(self.env.fetch._get_obs())}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        return self._with_state(obs), info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._with_state(obs), reward, terminated, truncated, info

    def get_state(self) -> dict[str, Any]:
        return self.env.get_state()

    def set_state(self, state: dict[str, Any]) -> dict[str, np.ndarray] | None:
        obs = self.env.set_state(state)
        return None if obs is None else self._with_state(obs)

    def close(self) -> None:
        self.env.close()
