"""Camera placement and multi-view rendering for the Fetch scenes.

Views (see ``dcct.views``):
- ``eye_in_hand``: ``gripper_camera_rgb``, moved back along its viewing axis so that the fingers
  and the block are in view (at the stock pose it sees only white table).
- ``eye_to_hand``: ``external_camera_0``, fixed, facing the robot across the table.
- ``saliency``: the saliency map of that same eye-to-hand frame.
"""

from __future__ import annotations

import atexit
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dcct.envs.gl import rendering_error, require_gl_backend
from dcct.envs.mujoco_import import mujoco
from dcct.envs.multisample import FETCH_MULTISAMPLE, check_multisample
from dcct.envs.saliency import SaliencyFn, to_uint8_map

CAMERA_OF_VIEW = {"eye_in_hand": "gripper_camera_rgb", "eye_to_hand": "external_camera_0"}


@dataclass(frozen=True)
class CameraOptions:
    """How the two RGB cameras are placed."""

    eye_in_hand_backoff: float = 0.15
    """Metres the gripper camera moves back along its viewing axis (0.1-0.2 shows fingers and block)."""
    eye_in_hand_fovy: float = 50.0
    """Vertical field of view of the gripper camera, degrees (the model's default is 50)."""
    hide_mocap: bool = True
    """Make the translucent mocap helper geoms invisible; they are rendering-only artefacts."""


def configure_cameras(model: mujoco.MjModel, options: CameraOptions) -> None:
    """Apply `options` to the model in place. Rendering only: no physics quantity changes."""
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA_OF_VIEW["eye_in_hand"])
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.cam_quat[cam])
    # A MuJoCo camera looks along its local -z, so "back" is +z in the camera frame.
    model.cam_pos[cam] = model.cam_pos[cam] + rot.reshape(3, 3) @ np.array([0.0, 0.0, options.eye_in_hand_backoff])
    model.cam_fovy[cam] = options.eye_in_hand_fovy
    if options.hide_mocap:
        mocap_bodies = np.flatnonzero(model.body_mocapid >= 0)
        for geom in np.flatnonzero(np.isin(model.geom_bodyid, mocap_bodies)):
            model.geom_rgba[geom, 3] = 0.0


def _close_quietly(renderer: mujoco.Renderer) -> None:
    try:
        renderer.close()
    except Exception:  # EGL already terminated: nothing is left to free
        # Drop the dead context, or mujoco's __del__ methods try again at teardown and print tracebacks.
        gl = getattr(renderer, "_gl_context", None)
        if gl is not None and hasattr(gl, "_context"):
            gl._context = None
        renderer._gl_context = None


_LIVE: weakref.WeakSet[MultiViewRenderer] = weakref.WeakSet()
_exit_hook_registered = False


def _close_live_renderers() -> None:
    for renderer in list(_LIVE):
        renderer.close()


def _register_exit_hook() -> None:
    """Close every renderer the user never closed at exit, before EGL terminates.

    mujoco registers ``eglTerminate`` with atexit when it makes its first GL context; atexit runs
    last-registered first, so a hook registered after that context exists runs before it.
    (A `weakref.finalize` is not enough: its own atexit hook may predate EGL's and run after it.)
    """
    global _exit_hook_registered
    if not _exit_hook_registered:
        atexit.register(_close_live_renderers)
        _exit_hook_registered = True


def _offscreen_renderer(model: mujoco.MjModel, image_size: int, multisample: int) -> mujoco.Renderer:
    """A renderer whose offscreen framebuffer is `image_size` square with `multisample` samples.

    The Fetch models declare a 480x480 framebuffer; one of the image's own size gives the same
    pixels (a test compares them byte for byte) in the same time within noise (docs/performance.md).
    MuJoCo reads both sizes and the sample count when it makes the context, so they are set for
    that moment and the model's own values put back afterwards.
    """
    size = (model.vis.global_.offwidth, model.vis.global_.offheight, model.vis.quality.offsamples)
    model.vis.global_.offwidth = model.vis.global_.offheight = image_size
    model.vis.quality.offsamples = multisample
    try:
        return mujoco.Renderer(model, image_size, image_size)
    finally:
        model.vis.global_.offwidth, model.vis.global_.offheight, model.vis.quality.offsamples = size


class MultiViewRenderer:
    """Renders the requested views of one MuJoCo scene as a dict of uint8 CHW arrays.

    multisample: samples per pixel of MuJoCo's offscreen anti-aliasing (Fetch's 4; 0 turns it off,
        which changes the pixels at edges and renders in about 40% of the time on a software renderer).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        views: tuple[str, ...],
        image_size: int,
        saliency: SaliencyFn,
        multisample: int = FETCH_MULTISAMPLE,
    ):
        self.views = views
        self._saliency = saliency
        self.multisample = check_multisample(multisample)
        self.scene_hook: Callable[[mujoco.MjvScene], None] | None = None
        """Called after each `update_scene`, before drawing: may add geoms or lights (see envs.perturb)."""
        require_gl_backend()
        try:
            self._renderer = _offscreen_renderer(model, image_size, self.multisample)
        except Exception as exc:  # mujoco raises plain Exceptions for GL failures
            raise rendering_error(exc) from exc
        # Free the GL context at interpreter exit too, while EGL is still loaded; otherwise
        # mujoco's __del__ runs after EGL teardown and prints a spurious EGLError.
        self._finalizer = weakref.finalize(self, _close_quietly, self._renderer)
        _LIVE.add(self)
        _register_exit_hook()

    def _rgb(self, data: mujoco.MjData, camera: str) -> np.ndarray:
        self._renderer.update_scene(data, camera=camera)
        if self.scene_hook is not None:
            self.scene_hook(self._renderer.scene)
        frame: np.ndarray = self._renderer.render()  # HxWx3 uint8, a fresh array each call
        return frame

    def render(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        if "eye_in_hand" in self.views:
            out["eye_in_hand"] = self._rgb(data, CAMERA_OF_VIEW["eye_in_hand"]).transpose(2, 0, 1).copy()
        if "eye_to_hand" in self.views:
            frame = self._rgb(data, CAMERA_OF_VIEW["eye_to_hand"])
            out["eye_to_hand"] = frame.transpose(2, 0, 1).copy()
            if "saliency" in self.views:
                # Saliency of the full frame, before any crop (the crop is cut later, aligned).
                out["saliency"] = to_uint8_map(self._saliency(frame))
        return out

    def upload_texture(self, model: mujoco.MjModel, texture: int) -> None:
        """Send `model.tex_data` of one texture to this renderer's GL context again, after a change."""
        gl = self._renderer._gl_context
        if gl is not None:
            gl.make_current()
        mujoco.mjr_uploadTexture(model, self._renderer._mjr_context, texture)

    def close(self) -> None:
        self._finalizer()
