"""The Fetch tasks dcct learns, the Gymnasium-Robotics environments behind them, and their interface
(action space, state vector), without MuJoCo."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from dcct.errors import DcctError
from dcct.registry import TASK_NAMES


@dataclass(frozen=True)
class TaskSpec:
    name: str
    fetch_id: str
    """Gymnasium-Robotics id. v4, because v3 misplaces the robot on MuJoCo 3."""
    has_object: bool
    pixels_id: str
    """The id dcct registers for ``gymnasium.make`` (after ``import dcct.envs``)."""


TASKS: dict[str, TaskSpec] = {
    "reach": TaskSpec("reach", "FetchReach-v4", False, "dcct/FetchReachPixels-v0"),
    "push": TaskSpec("push", "FetchPush-v4", True, "dcct/FetchPushPixels-v0"),
    "pick_and_place": TaskSpec("pick_and_place", "FetchPickAndPlace-v4", True, "dcct/FetchPickAndPlacePixels-v0"),
}
assert set(TASKS) == set(TASK_NAMES), "a TaskSpec for every task name in dcct.registry"


def get_task(name: str) -> TaskSpec:
    try:
        return TASKS[name]
    except KeyError:
        raise DcctError(f"unknown task {name!r}; choose from " + ", ".join(TASKS)) from None


def make_fetch_env(task: str) -> gym.Env[Any, Any]:
    """Gymnasium-Robotics' own Fetch env for `task`, with its registered 50-step TimeLimit.

    Fetch's ids exist only once Gymnasium-Robotics is registered; doing it here, where every caller
    makes the env, means no caller depends on what else has been imported before.
    """
    from dcct.envs.gl import choose_gl_backend

    choose_gl_backend()  # gymnasium_robotics imports mujoco, which reads MUJOCO_GL then
    import gymnasium_robotics  # here, not at module level, to keep this module cheap

    gym.register_envs(gymnasium_robotics)
    return gym.make(get_task(task).fetch_id)


#: Fetch's episode length in steps (its registered `max_episode_steps`).
EPISODE_STEPS = 50
#: Observation key of the state vector: Fetch's `observation` followed by its `desired_goal`.
STATE_VIEW = "state"
#: Observation key of the achieved goal (gripper position in Reach, object position otherwise), for HER.
ACHIEVED_VIEW = "achieved_goal"
GOAL_DIM = 3
#: Success radius of every Fetch task (gymnasium-robotics' `distance_threshold`).
SUCCESS_THRESHOLD = 0.05


def action_space() -> gym.spaces.Box:
    """The action space of every dcct Fetch env: dx, dy, dz (times 0.05 m) and the gripper, in [-1, 1]."""
    return gym.spaces.Box(-1.0, 1.0, (4,), np.float32)


def action_dim() -> int:
    """Length of an action, from `action_space`: what agents and replay buffers are built for."""
    (dim,) = action_space().shape
    return int(dim)


def robot_state_dim(task: str) -> int:
    """Length of Fetch's `observation` vector: gripper pos, vel and fingers (10), plus the object's
    pos, relative pos, rotation, linear and angular velocity (15) in tasks with one."""
    return 25 if get_task(task).has_object else 10


def state_dim(task: str) -> int:
    """Length of the `state` observation: the robot state, then the desired goal."""
    return robot_state_dim(task) + GOAL_DIM


def state_shapes(task: str) -> dict[str, tuple[int, ...]]:
    """Shape of each observation entry, as the replay buffer stores them."""
    return {STATE_VIEW: (state_dim(task),), ACHIEVED_VIEW: (GOAL_DIM,)}


def check_action_repeat(action_repeat: int, episode_steps: int = EPISODE_STEPS, name: str = "action repeat") -> int:
    """`action_repeat`, checked: a positive integer that divides the episode's length. `name` is what
    the error calls it (the config passes its flag)."""
    if isinstance(action_repeat, bool) or not isinstance(action_repeat, int) or action_repeat < 1:
        raise DcctError(f"{name} must be a positive integer, got {action_repeat!r}")
    if episode_steps % action_repeat:
        raise DcctError(
            f"{name} {action_repeat} does not divide the {episode_steps}-step episode; use a divisor such as 1, 2 or 5"
        )
    return action_repeat
