"""Hindsight relabelling in the replay buffer: future goals of the same episode, Fetch's rewards."""

from __future__ import annotations

import numpy as np
import pytest

from dcct.data.her import HindsightGoals, future_frames, sparse_reward
from dcct.data.replay import ReplayBuffer
from dcct.envs.tasks import ACHIEVED_VIEW, GOAL_DIM, STATE_VIEW, SUCCESS_THRESHOLD, state_shapes
from dcct.errors import DcctError

GAMMA = 0.9


def state_env(task: str):
    """Fetch's state env, imported here: the pure tests of this file run without MuJoCo."""
    from dcct.envs.fetch_state import FetchStateEnv

    return FetchStateEnv(task)


def her(ratio: float) -> HindsightGoals:
    return HindsightGoals(ratio, STATE_VIEW, ACHIEVED_VIEW, GOAL_DIM, SUCCESS_THRESHOLD)


@pytest.mark.slow
def test_sparse_reward_is_fetchs_compute_reward():
    env = state_env("push")
    rng = np.random.default_rng(0)
    achieved = rng.uniform(1.2, 1.4, (500, 3))
    goal = achieved + rng.normal(0, 0.05, (500, 3))  # half near the 0.05 m radius
    np.testing.assert_array_equal(sparse_reward(achieved, goal, SUCCESS_THRESHOLD), env.compute_reward(achieved, goal))
    assert env.distance_threshold == SUCCESS_THRESHOLD


def test_future_frames_stay_after_the_frame_and_inside_the_episode():
    rng = np.random.default_rng(0)
    index = np.array([0, 10, 48, 49] * 500)
    last = np.array([50, 50, 50, 50] * 500)
    future = future_frames(rng, index, last)
    assert np.all(future > index) and np.all(future <= last)
    assert set(future[index == 48]) == {49, 50} and set(future[index == 49]) == {50}


@pytest.fixture(scope="module")
def episodes() -> list[dict[str, np.ndarray]]:
    """Three 50-step Reach episodes of random actions (the achieved goal is the gripper, so it moves)."""
    env = state_env("reach")
    rng = np.random.default_rng(0)
    out = []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        frames, actions, rewards = [obs], [], []
        truncated = False
        while not truncated:
            action = rng.uniform(-1, 1, 4).astype(np.float32)
            obs, reward, _, truncated, _ = env.step(action)
            frames.append(obs), actions.append(action), rewards.append(reward)
        out.append({"frames": frames, "actions": np.stack(actions), "rewards": np.array(rewards, np.float32)})
    env.close()
    return out


def filled(episodes, ratio: float, nstep: int, capacity: int = 120, demo_fraction: float | None = None) -> ReplayBuffer:
    buffer = ReplayBuffer(
        state_shapes("reach"),
        4,
        capacity,
        demo_fraction=demo_fraction,
        seed=0,
        nstep=nstep,
        discount=GAMMA,
        obs_dtype=np.float32,
        hindsight=her(ratio),
    )
    for ep in episodes:  # 153 frames into 120 slots: the ring wraps and cuts the first episode
        for t in range(50):
            buffer.add(ep["frames"][t], ep["actions"][t], ep["rewards"][t], ep["frames"][t + 1], False, t == 49)
    return buffer


def locate(episodes, action: np.ndarray) -> tuple[int, int]:
    """(episode, step) of a transition, by its random action (every episode starts from one pose)."""
    for e, ep in enumerate(episodes):
        hits = np.flatnonzero(np.all(ep["actions"] == action, axis=1))
        if len(hits):
            return e, int(hits[0])
    raise AssertionError("transition not found")


@pytest.mark.slow
@pytest.mark.parametrize("nstep", [1, 3])
def test_relabelled_goals_are_future_achieved_goals_and_rewards_are_recomputed(episodes, nstep):
    buffer = filled(episodes, ratio=1.0, nstep=nstep)
    env = state_env("reach")
    batch = buffer.sample(256)
    obs, next_obs = batch.obs[STATE_VIEW].numpy(), batch.next_obs[STATE_VIEW].numpy()
    assert batch.own_goal_obs is not None
    own = batch.own_goal_obs[STATE_VIEW].numpy()
    np.testing.assert_array_equal(obs[:, -3:], next_obs[:, -3:])  # o and o' pursue the same goal
    for row in range(len(obs)):
        e, t = locate(episodes, batch.action[row].numpy())
        frames = episodes[e]["frames"]
        goal = obs[row, -3:]
        futures = np.stack([f[ACHIEVED_VIEW] for f in frames[t + 1 :]])
        assert np.any(np.all(futures == goal, axis=1)), "goal is not achieved later in the same episode"
        m = min(nstep, 50 - t)
        achieved = np.stack([frames[t + k + 1][ACHIEVED_VIEW] for k in range(m)])
        expected = (GAMMA ** np.arange(m) * env.compute_reward(achieved, np.broadcast_to(goal, achieved.shape))).sum()
        assert batch.reward[row, 0].item() == pytest.approx(expected, abs=1e-5)
        assert batch.discount[row, 0].item() == pytest.approx(GAMMA**m)
        np.testing.assert_array_equal(next_obs[row, :-3], frames[t + m][STATE_VIEW][:-3])
        # The row as stored, at its own episode's goal: what a privileged critic's pixel actor is asked about.
        np.testing.assert_array_equal(own[row], frames[t][STATE_VIEW])


@pytest.mark.slow
def test_ratio_zero_samples_as_without_hindsight_and_demo_rows_keep_their_goal(episodes):
    plain = ReplayBuffer(state_shapes("reach"), 4, 120, seed=0, nstep=3, discount=GAMMA, obs_dtype=np.float32)
    off = filled(episodes, ratio=0.0, nstep=3)
    for ep in episodes:
        for t in range(50):
            plain.add(ep["frames"][t], ep["actions"][t], ep["rewards"][t], ep["frames"][t + 1], False, t == 49)
    a, b = plain.sample(64), off.sample(64)
    assert all(np.array_equal(x, y) for x, y in ((a.obs[STATE_VIEW], b.obs[STATE_VIEW]), (a.reward, b.reward)))

    buffer = filled(episodes[1:], ratio=1.0, nstep=1, capacity=500, demo_fraction=0.5)
    demo = episodes[0]
    frames = {k: np.stack([f[k] for f in demo["frames"]]) for k in state_shapes("reach")}
    buffer.add_demo_episode(frames, demo["actions"], demo["rewards"])
    batch = buffer.sample(64)
    rows = batch.is_demo.numpy()
    np.testing.assert_array_equal(
        batch.obs[STATE_VIEW].numpy()[rows, -3:], np.broadcast_to(frames[STATE_VIEW][0, -3:], (rows.sum(), 3))
    )
    for row in np.flatnonzero(rows):
        _, t = locate(episodes[:1], batch.action[row].numpy())
        assert batch.reward[row, 0].item() == demo["rewards"][t]


def test_hindsight_needs_float_state_observations():
    with pytest.raises(DcctError, match="hindsight"):
        ReplayBuffer({STATE_VIEW: (13,)}, 4, 100, obs_dtype=np.float32, hindsight=her(0.8))
    with pytest.raises(DcctError, match="hindsight"):
        ReplayBuffer(state_shapes("reach"), 4, 100, hindsight=her(0.8))  # uint8
