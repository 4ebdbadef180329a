"""Pixel Fetch environments with eye-in-hand, eye-to-hand and saliency views.

Importing this package registers ``dcct/FetchReachPixels-v0``, ``dcct/FetchPushPixels-v0`` and
``dcct/FetchPickAndPlacePixels-v0`` with Gymnasium; it needs neither MuJoCo nor
OpenGL, so `dcct.envs.tasks` stays cheap for the code that only needs the tasks' specs. MuJoCo is
imported when an env class is first used (`make_env`, `FetchPixelsEnv`, `CameraOptions`), after the
headless GL backend is chosen (`dcct.envs.gl`); a machine without one can step physics, and gets a
one-line error only when it asks for a renderer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

try:  # Gymnasium-Robotics prints a notice about its Adroit envs on import; dcct uses none of them.
    import farama_notifications

    farama_notifications.notifications.pop("gymnasium_robotics", None)
except ImportError:  # pragma: no cover
    pass

import gymnasium as gym

from dcct.envs.tasks import TASKS, get_task

if TYPE_CHECKING:
    from dcct.envs.cameras import CameraOptions
    from dcct.envs.fetch_pixels import FetchPixelsEnv, make_env

for _spec in TASKS.values():
    if _spec.pixels_id not in gym.registry:  # by name: gym imports the module at gym.make
        gym.register(_spec.pixels_id, entry_point="dcct.envs.fetch_pixels:FetchPixelsEnv", kwargs={"task": _spec.name})

_LAZY = {
    "CameraOptions": "dcct.envs.cameras",
    "FetchPixelsEnv": "dcct.envs.fetch_pixels",
    "make_env": "dcct.envs.fetch_pixels",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["CameraOptions", "FetchPixelsEnv", "TASKS", "get_task", "make_env"]
