"""The renderer's offscreen framebuffer and its anti-aliasing (`dcct.envs.cameras`, `multisample`)."""

from __future__ import annotations

import numpy as np
import pytest

from dcct.envs import make_env
from dcct.envs.mujoco_import import mujoco
from dcct.errors import DcctError

pytestmark = pytest.mark.slow


def _steps(env, n=5):
    env.reset(seed=3)
    frames = []
    for t in range(n):
        obs, *_ = env.step(np.array([0.4, -0.3, 0.2 * (t % 2), 0.0], np.float32))
        frames.append(obs)
    return frames


def test_a_framebuffer_of_the_images_size_renders_the_same_pixels_as_fetchs_480():
    env = make_env("push", views=("eye_in_hand", "eye_to_hand"), image_size=64, seed=0)
    try:
        model = env.mujoco_model
        assert (model.vis.global_.offwidth, model.vis.quality.offsamples) == (480, 4), "the model keeps its own"
        ours = _steps(env)
        # The stock renderer, on the model's 480x480 framebuffer, at the same scenes.
        stock = mujoco.Renderer(model, 64, 64)
        try:
            env.reset(seed=3)
            for t, frame in enumerate(ours):
                env.step(np.array([0.4, -0.3, 0.2 * (t % 2), 0.0], np.float32))
                for view, camera in (("eye_in_hand", "gripper_camera_rgb"), ("eye_to_hand", "external_camera_0")):
                    stock.update_scene(env.mujoco_data, camera=camera)
                    assert np.array_equal(stock.render().transpose(2, 0, 1), frame[view]), (t, view)
        finally:
            stock.close()
    finally:
        env.close()


def test_multisample_off_changes_edges_only_and_is_kept_apart():
    on = make_env("push", views=("eye_to_hand",), image_size=64, seed=0)
    off = make_env("push", views=("eye_to_hand",), image_size=64, seed=0, multisample=0)
    try:
        assert (on.multisample, off.multisample) == (4, 0)
        a, b = _steps(on, 2)[-1]["eye_to_hand"], _steps(off, 2)[-1]["eye_to_hand"]
        diff = np.abs(a.astype(int) - b.astype(int))
        assert diff.max() > 0, "without anti-aliasing the edges must differ"
        assert diff.mean() < 10, "but the scene is the same scene"
    finally:
        on.close()
        off.close()
    with pytest.raises(DcctError, match="multisample"):
        make_env("push", views=("eye_to_hand",), image_size=64, multisample=-1)
