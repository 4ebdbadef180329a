"""What the pixel and the state Fetch envs share: the expert-state reset and exact physics snapshots.

Both envs drive the unwrapped Gymnasium-Robotics Fetch env the same way, so a seed and a sequence
of actions give the same trajectory in either (tests/envs/test_fetch_state.py checks it).
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np

from dcct.envs.experts import make_expert
from dcct.envs.mujoco_import import mujoco
from dcct.errors import DcctError


def expert_steps_option(options: dict[str, Any] | None) -> int:
    """The `expert_steps` reset option (0 when absent), checked."""
    steps = int((options or {}).get("expert_steps", 0))
    if steps < 0:
        raise DcctError(f"expert_steps must be >= 0, got {steps}")
    return steps


def fetch_info(state: dict[str, np.ndarray], is_success: float) -> dict[str, Any]:
    """The step info both envs return: success and the privileged state the scripted experts read."""
    return {
        "is_success": bool(is_success),
        "robot_state": state["observation"].copy(),
        "achieved_goal": state["achieved_goal"].copy(),
        "desired_goal": state["desired_goal"].copy(),
    }


def reset_fetch(fetch: Any, task: str, seed: int | None, expert_steps: int = 0) -> dict[str, np.ndarray]:
    """Reset the unwrapped Fetch env from `seed`, then let the task's scripted expert act for
    `expert_steps` steps (physics only); returns Fetch's observation dict where that leaves it."""
    state, _ = fetch.reset(seed=seed)
    if expert_steps:
        expert = make_expert(task)
        for _ in range(expert_steps):
            state, *_ = fetch.step(expert.act(state["observation"], state["desired_goal"]))
    # The goal marker moves only in _render_callback, which only env.render() calls; it also runs
    # mj_forward, which both envs do so that their next steps start from the same derived state.
    fetch._render_callback()
    return cast("dict[str, np.ndarray]", state)


def step_fetch(
    fetch: Any, action: np.ndarray, repeat: int = 1
) -> tuple[dict[str, np.ndarray], float, bool, dict[str, Any]]:
    """A checked 4-vector action held for `repeat` Fetch steps: (state, reward, terminated, info).

    The reward and success are those of the last of the steps, so a decision's reward stays Fetch's
    -1/0 whatever the repeat (HER's relabelled rewards and the [-1/(1-gamma), 0] target clip rely on it).
    """
    action = np.asarray(action, dtype=np.float32)
    if action.shape != (4,):
        raise DcctError(f"action must have shape (4,), got {action.shape}")
    terminated = False
    for _ in range(repeat):
        state, reward, done, _, step_info = fetch.step(action)
        terminated = terminated or bool(done)
    return state, float(reward), terminated, fetch_info(state, step_info["is_success"])


def physics_snapshot(fetch: Any) -> dict[str, np.ndarray]:
    """Everything Fetch's next step reads: the integration state, the goal, and the body poses."""
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    physics = np.empty(mujoco.mj_stateSize(fetch.model, spec))
    mujoco.mj_getState(fetch.model, fetch.data, physics, spec)
    return {
        "physics": physics,
        # Derived, but Fetch's next step reads them (mocap_set_action re-anchors the mocap at
        # the welded body's pose), and after mj_step they are one substep stale.
        "xpos": fetch.data.xpos.copy(),
        "xquat": fetch.data.xquat.copy(),
        "goal": np.array(fetch.goal, copy=True),
    }


def restore_physics(fetch: Any, snapshot: dict[str, Any]) -> None:
    """Restore a `physics_snapshot`."""
    mujoco.mj_setState(fetch.model, fetch.data, snapshot["physics"], mujoco.mjtState.mjSTATE_INTEGRATION)
    fetch.goal = np.array(snapshot["goal"], copy=True)
    fetch._render_callback()  # moves the goal marker and runs mj_forward
    fetch.data.xpos[:] = snapshot["xpos"]
    fetch.data.xquat[:] = snapshot["xquat"]
