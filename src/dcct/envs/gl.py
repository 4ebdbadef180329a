"""Choose a headless OpenGL backend for MuJoCo before mujoco is imported.

MuJoCo and PyOpenGL read ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` once, when mujoco is first imported,
so dcct's env modules take mujoco from `dcct.envs.mujoco_import`, which chooses first. A user's
explicit ``MUJOCO_GL`` always wins. Otherwise we use EGL (GPU driver, or Mesa's software renderer
on CPU-only machines) and fall back to OSMesa. When neither loads, physics still runs (the state
env, the experts) and the error comes when a renderer is made (`require_gl_backend`).

Mesa's software renderer (llvmpipe) rasterises in the calling thread here unless the user sets
``LP_NUM_THREADS``: at dcct's 64 px frames its worker threads cost more than they save (an env step
took 22 ms with them and 14 ms without, alone on a 2-core machine; docs/performance.md), and the
frames are the same to the byte. GPU drivers ignore the variable.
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
NO_BACKEND = f"no headless OpenGL library found for MuJoCo rendering; {INSTALL_HINT}"

_none_loads = False
"""Set when dcct looked for a backend before importing mujoco and none loaded."""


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


def choose_gl_backend() -> str:
    """Set MUJOCO_GL (and PYOPENGL_PLATFORM) to a backend that loads, if the user has not, and return
    the backend; "" when none loads or mujoco was imported before a choice. Never raises."""
    global _none_loads
    os.environ.setdefault("LP_NUM_THREADS", "0")  # read when Mesa makes its first context, after this
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not chosen:
        if "mujoco" in sys.modules or _none_loads:
            return ""  # too late to choose, or already known that nothing loads
        chosen = next((backend for backend in ("egl", "osmesa") if _loadable(backend)), "")
        if not chosen:
            _none_loads = True
            return ""
        os.environ["MUJOCO_GL"] = chosen
    if chosen in _LIBS:
        os.environ.setdefault("PYOPENGL_PLATFORM", chosen)
    return chosen


def require_gl_backend() -> str:
    """The backend a new renderer will use; a one-line `DcctError` when none loads."""
    chosen = choose_gl_backend()
    if not chosen and _none_loads:
        raise DcctError(NO_BACKEND)
    return chosen or "default"


def rendering_error(exc: BaseException) -> DcctError:
    """Turn a failure to create a MuJoCo renderer into a one-line actionable error."""
    backend = os.environ.get("MUJOCO_GL")
    if not backend:
        return DcctError(
            "MuJoCo was imported with MUJOCO_GL unset before dcct could choose a headless backend, so it has "
            "no headless OpenGL; set MUJOCO_GL=egl (or osmesa) in the environment"
        )
    first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return DcctError(f"MuJoCo could not render offscreen with MUJOCO_GL={backend} ({first_line}); {INSTALL_HINT}")
