"""Suite-wide setup."""

import os

# Rendering is headless; choose the backend before any test module imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")

import dcct.envs  # noqa: E402,F401
