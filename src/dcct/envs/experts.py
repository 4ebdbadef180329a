"""Scripted experts that solve the Fetch tasks from privileged state.

They make the demonstrations that go into the replay buffer. Each expert reads Fetch's state
vector and the goal (``info["robot_state"]`` and ``info["desired_goal"]`` of the pixel env, or
the raw Fetch observation dict) and returns an action in [-1, 1]^4. An action unit moves the
gripper 0.05 m, so ``(target - position) / 0.05`` is the exact step to a target.

Fetch's state vector (tasks with an object): gripper position [0:3], object position [3:6],
relative position [6:9], finger state [9:11], ... Reach has the gripper position at [0:3] only.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from dcct.envs.tasks import get_task, make_fetch_env

STEP = 0.05  # metres per action unit
OPEN, CLOSED = 1.0, -1.0


def _move(grip: np.ndarray, target: np.ndarray, gain: float = 1.0, max_speed: float = 1.0) -> np.ndarray:
    move: np.ndarray = np.clip(gain * (target - grip) / STEP, -max_speed, max_speed)
    return move


class Expert(abc.ABC):
    """A stateful scripted policy; call `reset` at the start of every episode."""

    def reset(self) -> None:
        """Forget the phase of the previous episode."""
        self.phase = "approach"

    @abc.abstractmethod
    def act(self, robot_state: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        """Return the action for this step."""


class ReachExpert(Expert):
    def act(self, robot_state: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        action = np.zeros(4, np.float32)
        action[:3] = _move(robot_state[:3], desired_goal, gain=0.8)
        return action


class PickAndPlaceExpert(Expert):
    """Approach above the block, descend, close the fingers, carry the block to the goal."""

    hover = 0.06  # metres above the block while approaching

    def act(self, robot_state: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        grip, block = robot_state[:3], robot_state[3:6]
        offset = block - grip
        action = np.zeros(4, np.float32)
        if self.phase in ("carry", "close") and np.linalg.norm(offset) > 0.04:
            self.phase = "approach"  # dropped it: start over
        if self.phase == "approach":
            action[:3] = _move(grip, block + [0, 0, self.hover])
            action[3] = OPEN
            if np.linalg.norm(offset[:2]) < 0.01:
                self.phase = "descend"
        elif self.phase == "descend":
            action[:3] = _move(grip, block)
            action[3] = OPEN
            if np.linalg.norm(offset[:2]) > 0.02:
                self.phase = "approach"
            elif abs(offset[2]) < 0.01:
                self.phase, self._closing = "close", 0
        elif self.phase == "close":
            action[:3] = _move(grip, block)
            action[3] = CLOSED
            self._closing += 1
            if self._closing >= 4:
                self.phase = "carry"
        else:  # carry
            action[:3] = _move(grip, desired_goal + (grip - block), gain=0.8)
            action[3] = CLOSED
        return action


class PushExpert(Expert):
    """Lift, come down behind the block, push it along the line to the goal.

    In FetchPush the fingers are blocked closed, so they act as a flat pusher. Sideways pushes
    knock the block off, so the expert re-approaches whenever it drifts off the line.
    """

    hover = 0.06  # metres above the block while moving behind it
    behind = 0.055  # metres from block centre to gripper centre while pushing
    tolerance = 0.012  # lateral drift that triggers a re-approach
    stop_distance = 0.02  # block-to-goal distance at which the expert stops pushing
    max_push_speed = 0.8  # action units while pushing; faster loses the block

    def reset(self) -> None:
        self.phase = "reposition"

    def act(self, robot_state: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        grip, block = robot_state[:3], robot_state[3:6]
        to_goal = desired_goal[:2] - block[:2]
        distance = float(np.linalg.norm(to_goal))
        action = np.zeros(4, np.float32)
        if distance < self.stop_distance:
            return action  # well inside the 0.05 m success radius: stop, the block rests there
        direction = to_goal / distance
        contact = np.append(block[:2] - direction * self.behind, block[2])
        drift = float(np.linalg.norm(contact[:2] - grip[:2]))

        if self.phase == "reposition":
            above = contact + [0, 0, self.hover]
            if grip[2] < above[2] - 0.02:
                action[:3] = _move(grip, np.append(grip[:2], above[2]))  # straight up before sideways
            else:
                action[:3] = _move(grip, above)
                if drift < 0.008:
                    self.phase = "descend"
        elif self.phase == "descend":
            action[:3] = _move(grip, contact)
            if drift > self.tolerance:
                self.phase = "reposition"
            elif abs(grip[2] - contact[2]) < 0.01:
                self.phase = "push"
        else:  # push: hold the contact point and move it towards the goal
            if drift > self.tolerance + 0.01:
                self.phase = "reposition"
            speed = min(self.max_push_speed, distance / STEP)
            action[:3] = np.clip(_move(grip, contact) + np.append(direction * speed, 0.0), -1, 1)
        return action


_EXPERTS: dict[str, type[Expert]] = {"reach": ReachExpert, "push": PushExpert, "pick_and_place": PickAndPlaceExpert}


def make_expert(task: str) -> Expert:
    expert = _EXPERTS[get_task(task).name]()
    expert.reset()
    return expert


@dataclass(frozen=True)
class ExpertEpisode:
    seed: int
    success: bool
    """`is_success` at the last step."""


def evaluate_expert(task: str, seeds: range | list[int]) -> list[ExpertEpisode]:
    """Run the expert on the state-only Fetch env (no rendering; same physics) for each seed."""
    env = make_fetch_env(task)
    expert = make_expert(task)
    results = []
    for seed in seeds:
        state, info = env.reset(seed=int(seed))
        expert.reset()
        truncated = False
        while not truncated:
            state, _, _, truncated, info = env.step(expert.act(state["observation"], state["desired_goal"]))
        results.append(ExpertEpisode(int(seed), bool(info["is_success"])))
    env.close()
    return results
