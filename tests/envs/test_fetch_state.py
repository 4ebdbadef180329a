"""The state env: its vector layout, and the same physics as Gymnasium's env and the pixel env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from dcct.envs import make_env
from dcct.envs.experts import make_expert
from dcct.envs.fetch_state import FetchStateEnv
from dcct.envs.tasks import ACHIEVED_VIEW, STATE_VIEW, get_task, state_dim, state_shapes
from dcct.errors import DcctError

pytestmark = pytest.mark.slow

TASKS = ("reach", "push", "pick_and_place")


@pytest.mark.parametrize("task", TASKS)
def test_state_is_the_observation_then_the_desired_goal(task):
    env = FetchStateEnv(task)
    obs, info = env.reset(seed=5)
    obs, *_, info = env.step(np.array([0.3, -0.2, 0.1, 1.0], np.float32))
    assert set(obs) == set(state_shapes(task)) == {STATE_VIEW, ACHIEVED_VIEW}
    assert obs[STATE_VIEW].dtype == np.float32 and obs[STATE_VIEW].shape == (state_dim(task),)
    np.testing.assert_allclose(obs[STATE_VIEW], np.concatenate([info["robot_state"], info["desired_goal"]]), rtol=1e-6)
    np.testing.assert_allclose(obs[ACHIEVED_VIEW], info["achieved_goal"], rtol=1e-6)
    assert state_dim(task) == {"reach": 13, "push": 28, "pick_and_place": 28}[task]
    env.close()


def test_matches_gymnasiums_own_env_and_its_50_step_time_limit():
    ours, theirs = FetchStateEnv("push"), gym.make(get_task("push").fetch_id)
    obs, _ = ours.reset(seed=11)
    ref, _ = theirs.reset(seed=11)
    rng = np.random.default_rng(0)
    for step in range(1, 51):
        action = rng.uniform(-1, 1, 4).astype(np.float32)
        obs, reward, _, truncated, info = ours.step(action)
        ref, ref_reward, _, ref_truncated, ref_info = theirs.step(action)
        np.testing.assert_allclose(obs[STATE_VIEW][:-3], ref["observation"], rtol=1e-5, atol=1e-7)
        np.testing.assert_array_equal(obs[STATE_VIEW][-3:], ref["desired_goal"].astype(np.float32))
        assert reward == ref_reward and info["is_success"] == bool(ref_info["is_success"])
        assert truncated == ref_truncated == (step == 50)
    ours.close()
    theirs.close()


def test_same_seed_and_actions_give_the_pixel_envs_trajectory_including_expert_resets():
    pixels = make_env("pick_and_place", views=("eye_to_hand",), image_size=32)
    state = FetchStateEnv("pick_and_place")
    for options in (None, {"expert_steps": 7}):
        _, p_info = pixels.reset(seed=3, options=options)
        _, s_info = state.reset(seed=3, options=options)
        expert = make_expert("pick_and_place")
        for _ in range(6):
            action = expert.act(s_info["robot_state"], s_info["desired_goal"])
            *_, p_info = pixels.step(action)
            *_, s_info = state.step(action)
            np.testing.assert_array_equal(p_info["robot_state"], s_info["robot_state"])
    pixels.close()
    state.close()


def test_get_and_set_state_resume_an_episode_exactly():
    env = FetchStateEnv("push")
    env.reset(seed=2, options={"expert_steps": 4})
    rng = np.random.default_rng(1)
    for _ in range(10):
        env.step(rng.uniform(-1, 1, 4).astype(np.float32))
    snapshot = env.get_state()
    actions = rng.uniform(-1, 1, (5, 4)).astype(np.float32)
    first = [env.step(a)[0][STATE_VIEW] for a in actions]
    restored = FetchStateEnv("push")
    restored.reset(seed=99)
    assert np.array_equal(restored.set_state(snapshot)[STATE_VIEW], snapshot["last_obs"][STATE_VIEW])
    second = [restored.step(a)[0][STATE_VIEW] for a in actions]
    np.testing.assert_array_equal(np.stack(first), np.stack(second))
    with pytest.raises(DcctError, match="task"):
        FetchStateEnv("reach").set_state(snapshot)
