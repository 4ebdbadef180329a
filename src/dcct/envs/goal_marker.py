"""How the goal marker looks: Fetch's own, or one that the block cannot hide.

Fetch draws the goal as an opaque red sphere of 2 cm radius (site `target0`). When the goal is
the block's centre, as every relabelled goal of Push and Pick-and-Place is, the 2.5 cm block
hides it from every camera (docs/results/goal_marker). `visible` draws a 4 cm sphere at half
opacity instead: larger than the block, so it shows around it, and see-through, so the block still
shows inside it. It changes what the cameras see (not the physics, the goal or the reward), so a
run that uses it is labelled (`--goal-marker visible`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from dcct.errors import DcctError

if TYPE_CHECKING:  # a config checks the marker's name without MuJoCo (exported policies load without it)
    import mujoco

GOAL_SITE = "target0"


@dataclass(frozen=True)
class MarkerLook:
    radius: float
    """The sphere's radius, in metres."""
    alpha: float
    """Its opacity (1: opaque)."""


GOAL_MARKERS: dict[str, MarkerLook] = {"fetch": MarkerLook(0.02, 1.0), "visible": MarkerLook(0.04, 0.5)}


def check_goal_marker(kind: str) -> MarkerLook:
    if kind not in GOAL_MARKERS:
        raise DcctError(f"unknown goal marker {kind!r}; choose from " + ", ".join(GOAL_MARKERS))
    return GOAL_MARKERS[kind]


def set_goal_marker(model: mujoco.MjModel, kind: str) -> None:
    """Give the model's goal site the look `kind` names, in place (rendering only)."""
    import mujoco

    look = check_goal_marker(kind)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, GOAL_SITE)
    model.site_size[site] = look.radius
    model.site_rgba[site, 3] = look.alpha
