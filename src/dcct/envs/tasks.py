"""The Fetch tasks dcct learns, and the Gymnasium-Robotics environments behind them."""

from __future__ import annotations

from dataclasses import dataclass

from dcct.errors import DcctError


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


def get_task(name: str) -> TaskSpec:
    try:
        return TASKS[name]
    except KeyError:
        raise DcctError(f"unknown task {name!r}; choose from " + ", ".join(TASKS)) from None
