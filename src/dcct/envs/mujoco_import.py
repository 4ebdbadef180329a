"""`mujoco`, imported once the headless GL backend is chosen (`dcct.envs.gl`): MuJoCo reads
``MUJOCO_GL`` when it is first imported. dcct's env modules take it from here."""

from __future__ import annotations

from dcct.envs.gl import choose_gl_backend

choose_gl_backend()

import mujoco  # noqa: E402

__all__ = ["mujoco"]
