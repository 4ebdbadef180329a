"""Choose a headless OpenGL backend for MuJoCo before mujoco is imported.

MuJoCo and PyOpenGL read ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` once, at import time, so the
choice must be made first. A user's explicit ``MUJOCO_GL`` always wins. Otherwise we use EGL
(GPU driver, or Mesa's software renderer on CPU-only machines) and fall back to OSMesa.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

from dcct.errors import DcctError

_LIBS = {"egl": ("EGL", "libEGL.so.1"), "osmesa": ("OSMesa", "libOSMesa.so.8")}
INSTALL_HINT = (
    "install EGL (Debian/Ubuntu: apt-get install libegl1 libgl1) or OSMesa (apt-get install libosmesa6), "
    "or set MUJOCO_GL to a backend that works here"
)


def _loadable(backend: str) -> bool:
    name, soname = _LIBS[backend]
    for candidate in (ctypes.util.find_library(name), soname):
        if not candidate:
            continue
        try:
            ctypes.CDLL(candidate)
            return True
        except OSError:
            continue
    return False


def select_gl_backend() -> str:
    """Set MUJOCO_GL (and PYOPENGL_PLATFORM) if the user has not, and return the backend."""
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not chosen:
        if "mujoco" in sys.modules:
            # Too late to choose; mujoco picked its default already.
            return "default"
        for backend in ("egl", "osmesa"):
            if _loadable(backend):
                chosen = backend
                break
        else:
            raise DcctError(f"no headless OpenGL library found for MuJoCo rendering; {INSTALL_HINT}")
        os.environ["MUJOCO_GL"] = chosen
    if chosen in _LIBS:
        os.environ.setdefault("PYOPENGL_PLATFORM", chosen)
    return chosen


def rendering_error(exc: BaseException) -> DcctError:
    """Turn a failure to create a MuJoCo renderer into a one-line actionable error."""
    backend = os.environ.get("MUJOCO_GL")
    if not backend:
        return DcctError(
            "MuJoCo was imported before dcct.envs with MUJOCO_GL unset, so it has no headless OpenGL; "
            "set MUJOCO_GL=egl in the environment, or import dcct.envs before mujoco"
        )
    first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return DcctError(f"MuJoCo could not render offscreen with MUJOCO_GL={backend} ({first_line}); {INSTALL_HINT}")
