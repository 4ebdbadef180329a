"""Multi-view pixel observations for the Gymnasium-Robotics Fetch tasks."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np

from dcct.envs.cameras import CameraOptions, MultiViewRenderer, configure_cameras
from dcct.envs.fetch_physics import (
    expert_steps_option,
    fetch_info,
    physics_snapshot,
    reset_fetch,
    restore_physics,
    step_fetch,
)
from dcct.envs.goal_marker import set_goal_marker
from dcct.envs.mujoco_import import mujoco
from dcct.envs.multisample import FETCH_MULTISAMPLE
from dcct.envs.perturber import Perturber
from dcct.envs.rerender import EpisodeRecord, render_with_goal
from dcct.envs.saliency import make_saliency
from dcct.envs.tasks import EPISODE_STEPS, action_space, check_action_repeat, get_task, make_fetch_env
from dcct.errors import DcctError
from dcct.views import ALL_VIEWS, VIEW_CHANNELS, check_views

MIN_IMAGE_SIZE = 32
# MuJoCo's offscreen framebuffer in the Fetch models is 480x480; a larger renderer fails.
MAX_IMAGE_SIZE = 480


class FetchPixelsEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """A Fetch task seen from pixels.

    Observation: a dict of uint8 CHW images, one per requested view.
    Action: Box(-1, 1, (4,)): dx, dy, dz (times 0.05 m) and the gripper.
    Reward: sparse, -1 until the goal is within 0.05 m, then 0.
    Episodes last 50 steps and end by truncation only. With ``action_repeat`` k, each ``step`` holds
    its action for k Fetch steps and renders once (an episode is 50/k decisions; the reward and
    success are the last Fetch step's); ``info["is_success"]`` says whether the
    goal is reached at that step. ``info`` also carries the privileged state the scripted experts
    use: ``robot_state`` (Fetch's observation vector), ``achieved_goal`` and ``desired_goal``.
    ``perturbation``: visual robustness perturbation(s) drawn at every reset, e.g. ``"color-hard"``
    or ``"color-hard,camera-easy"`` (see `dcct.envs.perturb`); rendering only, physics untouched.

    ``reset(options={"expert_steps": k})`` starts the episode where the task's scripted expert is
    after k steps from the seeded initial state (physics only, nothing rendered): a reset
    distribution for training curricula. The episode then runs its full length from there.

    ``record_episodes``: keep each episode's physics, actions and achieved goals, so that
    `hindsight_episode` can render it again with the goal it finally achieved (HER for pixels).
    ``goal_marker``: how the goal is drawn, Fetch's own or `visible` (`dcct.envs.goal_marker`).
    ``multisample``: samples per pixel of the renderer's anti-aliasing (Fetch's 4; 0: off, cheaper,
    and a change to the pixels at edges).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        task: str,
        views: Sequence[str] = ALL_VIEWS,
        image_size: int = 100,
        seed: int | None = None,
        saliency: str = "spectral_residual",
        cameras: CameraOptions = CameraOptions(),
        max_episode_steps: int = EPISODE_STEPS,
        render_mode: str | None = None,
        perturbation: str | Sequence[str] | None = None,
        action_repeat: int = 1,
        record_episodes: bool = False,
        goal_marker: str = "fetch",
        multisample: int = FETCH_MULTISAMPLE,
    ):
        self.task = get_task(task)
        self.views = check_views(views)
        if not isinstance(image_size, int) or not MIN_IMAGE_SIZE <= image_size <= MAX_IMAGE_SIZE:
            raise DcctError(
                f"image size {image_size!r} is out of range; use an integer from {MIN_IMAGE_SIZE} to {MAX_IMAGE_SIZE}"
            )
        if max_episode_steps < 1:
            raise DcctError(f"max_episode_steps must be at least 1, got {max_episode_steps}")
        if render_mode not in (None, "rgb_array"):
            raise DcctError(f"render_mode {render_mode!r} is not supported; use 'rgb_array' or None")
        self.image_size = image_size
        self.render_mode = render_mode
        self.max_episode_steps = max_episode_steps
        self.action_repeat = check_action_repeat(action_repeat, max_episode_steps)
        self._first_seed = seed
        self._steps = 0

        fetch: Any = make_fetch_env(self.task.name).unwrapped  # Gymnasium-Robotics' MujocoFetchEnv, untyped
        self.fetch = fetch
        configure_cameras(self.fetch.model, cameras)
        set_goal_marker(self.fetch.model, goal_marker)
        self.goal_marker = goal_marker
        self._renderer = MultiViewRenderer(
            self.fetch.model, self.views, image_size, make_saliency(saliency), multisample=multisample
        )
        self.multisample = self._renderer.multisample
        self._perturber: Perturber | None = None
        if perturbation:
            self.set_perturbation(perturbation)

        self.observation_space = gym.spaces.Dict(
            {v: gym.spaces.Box(0, 255, (VIEW_CHANNELS[v], image_size, image_size), np.uint8) for v in self.views}
        )
        self.action_space = action_space()
        if seed is not None:
            self.action_space.seed(seed)
        self._last_obs: dict[str, np.ndarray] | None = None
        self._record = EpisodeRecord() if record_episodes else None

    @property
    def mujoco_model(self) -> mujoco.MjModel:
        return self.fetch.model

    @property
    def mujoco_data(self) -> mujoco.MjData:
        return self.fetch.data

    @property
    def perturbation(self) -> tuple[str, ...]:
        """The perturbations drawn at each reset (empty: the clean scene)."""
        return () if self._perturber is None else self._perturber.names

    def set_perturbation(self, perturbation: str | Sequence[str] | None) -> None:
        """Switch perturbations (None: clean) from the next reset on; the scene is restored at once."""
        if self._perturber is None:
            if not perturbation:
                return
            self._perturber = Perturber(self.fetch.model, self.fetch.data, [self._renderer])
        self._perturber.set(perturbation or ())

    def _observe(self) -> dict[str, np.ndarray]:
        self._last_obs = self._renderer.render(self.fetch.data)
        return self._last_obs

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if seed is None and self._first_seed is not None:
            seed, self._first_seed = self._first_seed, None
        super().reset(seed=seed)
        state = reset_fetch(self.fetch, self.task.name, seed, expert_steps_option(options))
        if self._perturber is not None and self._perturber.names:
            # Drawn from (name, reset seed) only; an unseeded reset takes a seed from this env's RNG.
            self._perturber.apply(seed if seed is not None else int(self.np_random.integers(2**31)))
        self._steps = 0
        if self._record is not None:
            self._record.start(self.fetch, state["achieved_goal"])
        is_success = self.fetch._is_success(state["achieved_goal"], state["desired_goal"])
        return self._observe(), fetch_info(state, is_success)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        state, reward, terminated, info = step_fetch(self.fetch, action, self.action_repeat)
        if self._record is not None:
            self._record.add(self.fetch, action, state["achieved_goal"])
        self._steps += self.action_repeat
        truncated = self._steps >= self.max_episode_steps
        return self._observe(), reward, terminated, truncated, info

    def get_state(self) -> dict[str, Any]:
        """Everything needed to continue this episode exactly: physics, goal, step count, last frames.

        Used by checkpoints, so that a run can stop and resume mid-episode.
        """
        return {
            "task": self.task.name,
            **physics_snapshot(self.fetch),
            "steps": self._steps,
            "perturbation": None if self._perturber is None else (self._perturber.names, self._perturber.seed),
            "last_obs": None if self._last_obs is None else {k: v.copy() for k, v in self._last_obs.items()},
            "record": None if self._record is None else self._record.to_state(),
        }

    def set_state(self, state: dict[str, Any]) -> dict[str, np.ndarray] | None:
        """Restore a `get_state` snapshot; returns the observation it held."""
        if state["task"] != self.task.name:
            raise DcctError(f"env state is for task {state['task']!r}, this env is {self.task.name!r}")
        restore_physics(self.fetch, state)
        names, seed = state.get("perturbation") or ((), None)
        if names:  # the snapshot's scene, drawn again from its seed
            self.set_perturbation(names)
            assert self._perturber is not None  # set_perturbation made it
            if seed is not None:
                self._perturber.apply(seed)
        elif self._perturber is not None:
            self._perturber.restore()
        self._steps = int(state["steps"])
        self._last_obs = cast("dict[str, np.ndarray] | None", state["last_obs"])
        if self._record is not None and state.get("record") is not None:
            self._record = EpisodeRecord.from_state(state["record"])
        return self._last_obs

    def hindsight_episode(self, goal_step: int | None = None) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """The episode since the last reset, relabelled with the goal that frame `goal_step` achieved
        and rendered again with the goal marker there, up to that frame: frames (view -> uint8
        (goal_step + 1, C, H, W), this env's views), actions (goal_step, 4) and Fetch's rewards for
        that goal (goal_step,). The default, the last frame, is HER's `final` strategy; an earlier
        frame gives every step before it a goal from its future (HER's `future`)."""
        if self._record is None:
            raise DcctError("this env does not record its episodes; build it with record_episodes=True")
        record = self._record
        if record.steps == 0:
            raise DcctError("no step since the last reset; an episode needs at least one step to relabel")
        goal_step = record.steps if goal_step is None else goal_step
        if not 1 <= goal_step <= record.steps:
            raise DcctError(f"goal_step {goal_step} is outside the episode's steps 1..{record.steps}")
        goal = record.achieved[goal_step]
        frames = render_with_goal(self.fetch, self._renderer.render, record, goal, self.action_repeat, goal_step)
        achieved = np.stack(record.achieved[1 : goal_step + 1])
        rewards = self.fetch.compute_reward(achieved, np.broadcast_to(goal, achieved.shape), None)
        return frames, np.stack(record.actions[:goal_step]), np.asarray(rewards, np.float32)

    @property
    def recorded_steps(self) -> int:
        """Steps recorded since the last reset (0 when this env does not record)."""
        return 0 if self._record is None else self._record.steps

    def achieved_moved(self, step: int) -> float:
        """How far (m) the achieved goal at recorded frame `step` is from the episode's first one: the
        block's travel on Push and Pick-and-Place, the gripper's on Reach."""
        if self._record is None:
            raise DcctError("this env does not record its episodes; build it with record_episodes=True")
        achieved = self._record.achieved
        return float(np.linalg.norm(achieved[step] - achieved[0]))

    # gymnasium types render's frame as an unbound TypeVar, which no concrete return type matches.
    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        from dcct.envs.pictures import views_side_by_side

        if self._last_obs is None:
            raise DcctError("call reset() before render()")
        return views_side_by_side(self._last_obs)

    def close(self) -> None:
        self._renderer.close()
        self.fetch.close()


def make_env(
    task: str,
    views: Sequence[str] = ALL_VIEWS,
    image_size: int = 100,
    seed: int | None = None,
    **options: Any,
) -> FetchPixelsEnv:
    """Build a pixel Fetch env. ``options`` go to `FetchPixelsEnv` (saliency, cameras, ...)."""
    return FetchPixelsEnv(task, views=views, image_size=image_size, seed=seed, **options)
