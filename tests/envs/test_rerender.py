"""Hindsight goals for pixels: a recorded episode rendered again with its goal marker moved."""

from __future__ import annotations

import numpy as np
import pytest

from dcct.envs import make_env
from dcct.envs.rerender import render_with_goal
from dcct.errors import DcctError

pytestmark = pytest.mark.slow

SIZE, STEPS = 32, 6
ACTIONS = np.random.default_rng(1).uniform(-1, 1, (STEPS, 4)).astype(np.float32)


def play(env, seed=4, expert_steps=8):
    """Frames an episode of STEPS random actions saw, from an expert state (so the object moves)."""
    obs, _ = env.reset(seed=seed, options={"expert_steps": expert_steps})
    seen = [obs]
    for action in ACTIONS:
        seen.append(env.step(action)[0])
    return {v: np.stack([o[v] for o in seen]) for v in seen[0]}


@pytest.mark.parametrize("task", ["push", "pick_and_place"])
def test_with_its_own_goal_the_episode_renders_again_exactly_as_it_was_seen(task):
    # Pick-and-Place does not run mj_forward after a step, so its frames show one-substep stale
    # kinematics: a render from a restored snapshot alone would differ.
    env = make_env(task, image_size=SIZE, record_episodes=True, max_episode_steps=STEPS)
    seen = play(env)
    again = render_with_goal(env.fetch, env._renderer.render, env._record, env.fetch.goal.copy(), 1)
    assert again.keys() == seen.keys()
    for view in seen:
        np.testing.assert_array_equal(again[view], seen[view])


def test_the_hindsight_episode_pursues_the_goal_it_reached_and_leaves_the_env_as_it_was():
    env = make_env("push", image_size=SIZE, record_episodes=True, max_episode_steps=STEPS + 2)
    twin = make_env("push", image_size=SIZE, max_episode_steps=STEPS + 2)
    seen, _ = play(env), play(twin)
    goal, reached = env.fetch.goal.copy(), env.mujoco_data.body("object0").xpos.copy()
    frames, actions, rewards = env.hindsight_episode()

    np.testing.assert_array_equal(actions, ACTIONS)
    assert rewards.shape == (STEPS,) and rewards[-1] == 0.0  # the last frame reached its own position
    achieved = np.stack(env._record.achieved[1:])
    expected = -(np.linalg.norm(achieved - achieved[-1], axis=-1) > 0.05).astype(np.float32)
    np.testing.assert_array_equal(rewards, expected)
    assert np.linalg.norm(reached - goal) > 0.05, "the scene must put the real goal elsewhere"
    # The marker moved: the eye-to-hand frames change, the physics behind them does not.
    assert all((frames["eye_to_hand"][t] != seen["eye_to_hand"][t]).any() for t in range(STEPS + 1))
    np.testing.assert_array_equal(env.fetch.goal, goal)
    after, twin_after = env.step(ACTIONS[0]), twin.step(ACTIONS[0])
    for view in after[0]:
        np.testing.assert_array_equal(after[0][view], twin_after[0][view])
    assert after[1:4] == twin_after[1:4]


def test_a_future_goal_relabels_the_episode_up_to_the_frame_that_reached_it():
    env = make_env("push", image_size=SIZE, record_episodes=True, max_episode_steps=STEPS + 2)
    play(env)
    k = 4
    goal = env._record.achieved[k]
    frames, actions, rewards = env.hindsight_episode(goal_step=k)
    whole = render_with_goal(env.fetch, env._renderer.render, env._record, goal, 1)
    for view in frames:
        np.testing.assert_array_equal(frames[view], whole[view][: k + 1])
    np.testing.assert_array_equal(actions, ACTIONS[:k])
    achieved = np.stack(env._record.achieved[1 : k + 1])
    expected = -(np.linalg.norm(achieved - goal, axis=-1) > 0.05).astype(np.float32)
    np.testing.assert_array_equal(rewards, expected)
    assert rewards[-1] == 0.0
    assert not np.array_equal(goal, env._record.achieved[-1]), "the object must move after frame k"
    for outside in (0, STEPS + 1):
        with pytest.raises(DcctError, match=f"goal_step {outside} is outside the episode's steps 1..{STEPS}"):
            env.hindsight_episode(goal_step=outside)


def test_a_resumed_episode_keeps_its_record():
    env = make_env("push", image_size=SIZE, record_episodes=True, max_episode_steps=STEPS + 2)
    env.reset(seed=4, options={"expert_steps": 8})
    for action in ACTIONS[:3]:
        env.step(action)
    resumed = make_env("push", image_size=SIZE, record_episodes=True, max_episode_steps=STEPS + 2)
    resumed.set_state(env.get_state())
    for action in ACTIONS[3:]:
        env.step(action)
        resumed.step(action)
    for a, b in zip(env.hindsight_episode(), resumed.hindsight_episode(), strict=True):
        if isinstance(a, dict):
            for view in a:
                np.testing.assert_array_equal(a[view], b[view])
        else:
            np.testing.assert_array_equal(a, b)


def test_relabelling_needs_a_recording_env_and_a_step():
    plain = make_env("reach", image_size=SIZE)
    plain.reset(seed=0)
    with pytest.raises(DcctError, match="record_episodes=True"):
        plain.hindsight_episode()
    recording = make_env("reach", image_size=SIZE, record_episodes=True)
    recording.reset(seed=0)
    with pytest.raises(DcctError, match="at least one step"):
        recording.hindsight_episode()


def test_an_env_in_its_own_thread_relabels_the_same_episode():
    from dcct.envs.threaded import ThreadedEnv

    def make():
        return make_env("push", image_size=SIZE, record_episodes=True, max_episode_steps=STEPS)

    here, threaded = make(), ThreadedEnv(make)
    play(here), play(threaded)
    for a, b in zip(here.hindsight_episode(), threaded.hindsight_episode(), strict=True):
        for x, y in zip(a.values(), b.values(), strict=True) if isinstance(a, dict) else [(a, b)]:
            np.testing.assert_array_equal(x, y)
    threaded.close()
