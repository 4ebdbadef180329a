"""`goal_marker="visible"` shows the goal where the block hides Fetch's own, and changes nothing but
the picture."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from dcct.envs import make_env
from dcct.errors import DcctError

pytestmark = pytest.mark.slow


def marker_pixels_at_the_block(marker: str) -> int:
    """Pixels of the eye-to-hand view that the marker changes, with the goal at the block's centre."""
    env = make_env("push", views=("eye_to_hand",), image_size=64, goal_marker=marker)
    env.reset(seed=2_000_000_000)
    fetch, model = env.fetch, env.fetch.model
    fetch.goal = fetch._utils.get_site_xpos(model, fetch.data, "object0").copy()
    fetch._render_callback()
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "target0")
    shown = env._renderer.render(fetch.data)["eye_to_hand"]
    alpha = model.site_rgba[site, 3]
    model.site_rgba[site, 3] = 0.0
    hidden = env._renderer.render(fetch.data)["eye_to_hand"]
    model.site_rgba[site, 3] = alpha
    env.close()
    return int(np.any(shown != hidden, axis=0).sum())


def test_the_visible_marker_shows_where_the_block_hides_fetchs():
    assert marker_pixels_at_the_block("fetch") == 0
    assert marker_pixels_at_the_block("visible") >= 10


def test_the_marker_changes_no_physics_goal_or_reward():
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (15, 4)).astype(np.float32)
    runs = []
    for marker in ("fetch", "visible"):
        env = make_env("push", views=("eye_to_hand",), image_size=32, goal_marker=marker)
        _, info = env.reset(seed=4)
        steps = [env.step(a) for a in actions]
        runs.append((info["desired_goal"], [(s[1], s[4]["achieved_goal"].tolist()) for s in steps]))
        env.close()
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]


def test_an_unknown_marker_is_refused_by_name():
    with pytest.raises(DcctError, match="unknown goal marker 'big'"):
        make_env("reach", views=("eye_to_hand",), image_size=32, goal_marker="big")
