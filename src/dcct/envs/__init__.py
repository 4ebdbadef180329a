"""Pixel Fetch environments with eye-in-hand, eye-to-hand and saliency views.

Importing this package registers ``dcct/FetchReachPixels-v0``, ``dcct/FetchPushPixels-v0`` and
``dcct/FetchPickAndPlacePixels-v0`` with Gymnasium.
"""

from dcct.envs.gl import select_gl_backend

select_gl_backend()  # before anything imports mujoco

try:  # Gymnasium-Robotics prints a notice about its Adroit envs on import; dcct uses none of them.
    import farama_notifications

    farama_notifications.notifications.pop("gymnasium_robotics", None)
except ImportError:  # pragma: no cover
    pass

import gymnasium as gym  # noqa: E402

from dcct.envs.cameras import CameraOptions  # noqa: E402
from dcct.envs.fetch_pixels import FetchPixelsEnv, make_env  # noqa: E402
from dcct.envs.tasks import TASKS, get_task  # noqa: E402

for _spec in TASKS.values():
    if _spec.pixels_id not in gym.registry:
        gym.register(_spec.pixels_id, entry_point="dcct.envs.fetch_pixels:FetchPixelsEnv", kwargs={"task": _spec.name})

__all__ = ["CameraOptions", "FetchPixelsEnv", "TASKS", "get_task", "make_env"]
