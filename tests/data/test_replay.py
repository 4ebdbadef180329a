from __future__ import annotations

import numpy as np
import pytest
import torch

from dcct.data.frames import observation_shapes
from dcct.data.replay import ReplayBuffer
from dcct.errors import DcctError
from dcct.views import ALL_VIEWS

SIZE, ACTION_DIM, EPISODE = 16, 4, 50
SHAPES = observation_shapes(ALL_VIEWS, SIZE)
OBS_BYTES = sum(int(np.prod(s)) for s in SHAPES.values())
DEMO_MARK = 255  # episode ids of online episodes stay below this


def frame(episode: int, t: int) -> dict[str, np.ndarray]:
    """A frame that names itself: pixel (0, 0, 0) is the episode id, (0, 0, 1) the step, in every view."""
    rng = np.random.default_rng(1000 * episode + t)
    obs = {v: rng.integers(0, 256, s, dtype=np.uint8) for v, s in SHAPES.items()}
    for x in obs.values():
        x[0, 0, 0], x[0, 0, 1] = episode, t
    return obs


def action_of(episode: int, t: int) -> np.ndarray:
    return np.array([episode, t, 0.5, -0.5], dtype=np.float32) / 1000


def add_episode(buffer: ReplayBuffer, episode: int, steps: int = EPISODE, terminated: bool = False) -> None:
    for t in range(steps):
        last = t == steps - 1
        buffer.add(
            frame(episode, t),
            action_of(episode, t),
            -float(t),
            frame(episode, t + 1),
            terminated=terminated and last,
            truncated=last and not terminated,
        )


def add_demo(buffer: ReplayBuffer, demo: int, steps: int = 10) -> None:
    frames = [frame(DEMO_MARK, 100 * demo + t) for t in range(steps + 1)]
    buffer.add_demo_episode(
        frames, np.stack([action_of(DEMO_MARK, 100 * demo + t) for t in range(steps)]), np.zeros(steps)
    )


def ids(obs: dict[str, torch.Tensor]) -> tuple[np.ndarray, np.ndarray]:
    x = obs["eye_to_hand"].numpy()
    return x[:, 0, 0, 0].astype(int), x[:, 0, 0, 1].astype(int)


def test_memory_per_transition_is_at_most_1_1_observations():
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=1020)
    for episode in range(25):  # 25 * 51 frames: the ring wraps
        add_episode(buffer, episode)
    frame_bytes = sum(t.nelement() * t.element_size() for t in buffer._online.frames.values())
    assert frame_bytes == 1020 * OBS_BYTES, "next_obs must not be stored as a second copy"
    assert buffer.num_online >= 1000
    assert buffer.nbytes / buffer.num_online <= 1.1 * OBS_BYTES


def test_next_obs_is_the_following_frame_and_episodes_do_not_mix():
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=400, seed=0)
    for episode in range(12):  # 612 frames into 400 slots
        add_episode(buffer, episode)
    batch = buffer.sample(512)
    episode, t = ids(batch.obs)
    next_episode, next_t = ids(batch.next_obs)
    np.testing.assert_array_equal(next_episode, episode)
    np.testing.assert_array_equal(next_t, t + 1)
    np.testing.assert_allclose(
        batch.action.numpy(), np.stack([action_of(e, s) for e, s in zip(episode, t, strict=True)])
    )
    np.testing.assert_array_equal(batch.reward.numpy()[:, 0], -t)
    assert (t == EPISODE - 1).any(), "the last transition of an episode should be sampled"
    for view in SHAPES:  # whole frames, not only the id pixels
        i = int(np.argmax(t == EPISODE - 1))
        np.testing.assert_array_equal(batch.next_obs[view][i].numpy(), frame(episode[i], EPISODE)[view])
    assert episode.min() >= 12 - 400 // 51 - 1, "evicted episodes must not be sampled"
    assert batch.obs["saliency"].dtype == torch.uint8 and batch.not_done.shape == (512, 1)


def test_terminal_step_stops_bootstrapping():
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=100, seed=0)
    add_episode(buffer, 1, steps=5, terminated=True)
    batch = buffer.sample(256)
    _, t = ids(batch.obs)
    np.testing.assert_array_equal(batch.not_done.numpy()[:, 0], (t != 4).astype(np.float32))


def test_demos_survive_the_ring_wrapping_many_times():
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=60, demo_fraction=1.0, seed=0)
    for demo in range(2):
        add_demo(buffer, demo)
    for episode in range(12):  # 612 frames: the 60-slot ring wraps 10 times
        add_episode(buffer, episode)
    assert buffer.num_demos == 20
    batch = buffer.sample(200)
    episode, t = ids(batch.obs)
    assert (episode == DEMO_MARK).all() and batch.is_demo.all()
    for i in range(5):
        np.testing.assert_array_equal(batch.obs["eye_in_hand"][i].numpy(), frame(DEMO_MARK, int(t[i]))["eye_in_hand"])
        np.testing.assert_array_equal(
            batch.next_obs["saliency"][i].numpy(), frame(DEMO_MARK, int(t[i]) + 1)["saliency"]
        )
    assert set(t % 100) == set(range(10)), "every demo step, and none past its end"


def test_demo_fraction_is_honoured():
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=300, demo_fraction=0.25, seed=0)
    add_demo(buffer, 0)
    for episode in range(3):
        add_episode(buffer, episode)
    batch = buffer.sample(64)
    episode, _ = ids(batch.obs)
    assert int(batch.is_demo.sum()) == 16
    np.testing.assert_array_equal(episode == DEMO_MARK, batch.is_demo.numpy())


def test_default_sampling_is_uniform_over_all_transitions():
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=300, seed=0)
    add_demo(buffer, 0)  # 10 demo transitions
    add_episode(buffer, 0, steps=30)  # 30 online
    share = np.mean([buffer.sample(100).is_demo.float().mean().item() for _ in range(40)])
    assert share == pytest.approx(10 / 40, abs=0.03)


def test_capacity_beyond_memory_raises_before_allocating():
    with pytest.raises(DcctError, match="replay-capacity"):
        ReplayBuffer(observation_shapes(ALL_VIEWS, 100), ACTION_DIM, capacity=10**9)


def test_add_refuses_an_obs_that_does_not_continue_the_episode():
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=100)
    buffer.add(frame(0, 0), action_of(0, 0), -1.0, frame(0, 1), terminated=False, truncated=False)
    with pytest.raises(DcctError, match="previous next_obs"):
        buffer.add(frame(5, 0), action_of(5, 0), -1.0, frame(5, 1), terminated=False, truncated=False)
    with pytest.raises(DcctError, match="uint8"):
        buffer.add(
            {v: x.astype(np.float32) for v, x in frame(0, 1).items()}, action_of(0, 1), 0.0, frame(0, 2), False, False
        )


def whole_episode(episode: int, steps: int) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """The frames, actions and rewards that `add_episode(buffer, episode, steps)` adds step by step."""
    frames = [frame(episode, t) for t in range(steps + 1)]
    observations = {v: np.stack([f[v] for f in frames]) for v in SHAPES}
    return observations, np.stack([action_of(episode, t) for t in range(steps)]), -np.arange(steps, dtype=np.float32)


def test_a_whole_episode_is_stored_as_its_steps_one_by_one_even_across_the_ring_end():
    by_step, whole = (ReplayBuffer(SHAPES, ACTION_DIM, capacity=120, seed=5, nstep=3) for _ in range(2))
    for buffer in (by_step, whole):
        add_demo(buffer, 0)
        add_episode(buffer, 1)
    for episode, steps in ((2, 30), (3, EPISODE)):  # 51 + 31 + 51 frames: the last one wraps the ring
        add_episode(by_step, episode, steps)
        whole.add_episode(*whole_episode(episode, steps))
    assert whole.num_online == by_step.num_online
    first, second = by_step.sample(64), whole.sample(64)
    for view in SHAPES:
        assert torch.equal(first.obs[view], second.obs[view])
        assert torch.equal(first.next_obs[view], second.next_obs[view])
    for name in ("action", "reward", "discount", "not_done", "is_demo"):
        assert torch.equal(getattr(first, name), getattr(second, name)), name


def test_a_whole_episode_waits_for_the_open_one_and_must_fit_the_ring():
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=40)
    buffer.add(frame(0, 0), action_of(0, 0), -1.0, frame(0, 1), terminated=False, truncated=False)
    with pytest.raises(DcctError, match="open episode"):
        buffer.add_episode(*whole_episode(1, 5))
    buffer.add(frame(0, 1), action_of(0, 1), -1.0, frame(0, 2), terminated=False, truncated=True)
    with pytest.raises(DcctError, match="replay-capacity"):
        buffer.add_episode(*whole_episode(1, 40))
    buffer.add_episode(*whole_episode(1, 5))
    assert buffer.num_online == 7


def test_sampling_an_empty_buffer_raises():
    with pytest.raises(DcctError, match="empty"):
        ReplayBuffer(SHAPES, ACTION_DIM, capacity=10).sample(4)


def test_state_dict_round_trip_resumes_identically():
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=80, seed=3)
    add_demo(buffer, 0)
    for episode in range(2):
        add_episode(buffer, episode)
    buffer.add(frame(7, 0), action_of(7, 0), 0.0, frame(7, 1), terminated=False, truncated=False)  # left open

    restored = ReplayBuffer(SHAPES, ACTION_DIM, capacity=80)
    restored.load_state_dict(buffer.state_dict())
    for b in (buffer, restored):
        b.add(frame(7, 1), action_of(7, 1), 0.0, frame(7, 2), terminated=False, truncated=True)
    first, second = buffer.sample(32), restored.sample(32)
    for view in SHAPES:
        assert torch.equal(first.obs[view], second.obs[view]) and torch.equal(
            first.next_obs[view], second.next_obs[view]
        )
    assert torch.equal(first.action, second.action) and len(buffer) == len(restored)
    with pytest.raises(DcctError, match="capacity"):
        ReplayBuffer(SHAPES, ACTION_DIM, capacity=81).load_state_dict(buffer.state_dict())


def test_add_demos_takes_a_demo_file_and_only_the_buffer_views():
    from dcct.data.demos import Demos

    episodes, steps = 3, 5
    obs = {
        v: np.stack([np.stack([frame(DEMO_MARK, 10 * e + t)[v] for t in range(steps + 1)]) for e in range(episodes)])
        for v in SHAPES
    }
    demos = Demos(
        "reach",
        ALL_VIEWS,
        SIZE,
        obs,
        np.zeros((episodes, steps, ACTION_DIM), np.float32),
        np.zeros((episodes, steps), np.float32),
        np.ones((episodes, steps), bool),
        np.arange(episodes),
        {},
    )
    two_views = {v: SHAPES[v] for v in ("eye_in_hand", "eye_to_hand")}
    buffer = ReplayBuffer(two_views, ACTION_DIM, capacity=10, seed=0)
    buffer.add_demos(demos)
    assert buffer.num_demos == episodes * steps
    batch = buffer.sample(64)
    _, t = ids(batch.obs)
    _, next_t = ids(batch.next_obs)
    np.testing.assert_array_equal(next_t, t + 1)
    assert set(batch.obs) == set(two_views) and set(t % 10) == set(range(steps))


def expected_nstep(t: np.ndarray, steps: int, n: int, gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reward sum, bootstrap factor and bootstrap frame of a step-t transition in a truncated episode
    of `steps` steps whose rewards are -t, written out term by term."""
    rewards, factors, ends = [], [], []
    for start in t:
        m = min(n, steps - start)
        rewards.append(sum(gamma**k * -(start + k) for k in range(m)))
        factors.append(gamma**m)
        ends.append(start + m)
    return np.array(rewards), np.array(factors), np.array(ends)


@pytest.mark.parametrize("n", [1, 3])
def test_nstep_sums_rewards_and_stops_at_the_episode_end(n):
    gamma = 0.9
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=300, seed=0, nstep=n, discount=gamma)
    for episode in range(7):  # 357 frames into 300 slots: the ring wraps
        add_episode(buffer, episode, steps=EPISODE)
    add_demo(buffer, 0, steps=10)
    batch = buffer.sample(1024)
    episode, t = ids(batch.obs)
    next_episode, next_t = ids(batch.next_obs)
    demo = episode == DEMO_MARK
    online_reward, online_factor, online_end = expected_nstep(t[~demo], EPISODE, n, gamma)
    np.testing.assert_allclose(batch.reward.numpy()[~demo, 0], online_reward, rtol=1e-5)
    np.testing.assert_allclose(batch.discount.numpy()[~demo, 0], online_factor, rtol=1e-5)
    np.testing.assert_array_equal(next_t[~demo], online_end)
    np.testing.assert_array_equal(next_episode, episode)
    if n > 1:
        assert (t[~demo] > EPISODE - n).any(), "transitions cut short by the episode end should be sampled"
    _, demo_factor, demo_end = expected_nstep(t[demo], 10, n, gamma)
    np.testing.assert_allclose(batch.discount.numpy()[demo, 0], demo_factor, rtol=1e-5)
    np.testing.assert_array_equal(next_t[demo], demo_end)


def test_nstep_does_not_run_into_the_open_episode_or_past_a_terminal_step():
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=100, seed=0, nstep=3, discount=0.5)
    add_episode(buffer, 1, steps=4, terminated=True)
    for t in range(2):  # an open episode: its newest frame starts no transition yet
        buffer.add(frame(2, t), action_of(2, t), -float(t), frame(2, t + 1), terminated=False, truncated=False)
    batch = buffer.sample(512)
    episode, t = ids(batch.obs)
    _, next_t = ids(batch.next_obs)
    first = episode == 1
    np.testing.assert_array_equal(next_t[first], np.minimum(t[first] + 3, 4))
    np.testing.assert_array_equal(
        batch.discount.numpy()[first & (t >= 1), 0], 0.0
    )  # the chain reaches the terminal step
    np.testing.assert_array_equal(batch.not_done.numpy()[first & (t >= 1), 0], 0.0)
    open_ = episode == 2
    np.testing.assert_array_equal(next_t[open_], 2)
    np.testing.assert_allclose(batch.discount.numpy()[open_, 0], np.where(t[open_] == 0, 0.25, 0.5))


def test_nstep_must_be_positive():
    with pytest.raises(DcctError, match="n-step"):
        ReplayBuffer(SHAPES, ACTION_DIM, capacity=10, nstep=0)


def test_demos_only_batches_hold_demo_transitions_only():
    buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=200, seed=0)
    add_demo(buffer, 0)
    add_episode(buffer, 1)
    batch = buffer.sample(64, demos_only=True)
    assert batch.is_demo.all() and (ids(batch.obs)[0] == DEMO_MARK).all()
    empty = ReplayBuffer(SHAPES, ACTION_DIM, capacity=200, seed=0)
    add_episode(empty, 1)
    with pytest.raises(DcctError, match="no demonstrations"):
        empty.sample(8, demos_only=True)


def test_next_views_skip_the_frames_nothing_reads_and_leave_the_rest_as_they_were():
    """A privileged critic reads no next pixel frame: its batches gather only the views named, and
    every other entry, the draws included, is what a buffer of every view hands out."""

    def filled(next_views):
        buffer = ReplayBuffer(SHAPES, ACTION_DIM, capacity=400, seed=7, demo_fraction=0.5, next_views=next_views)
        for episode in range(5):
            add_episode(buffer, episode)
        add_demo(buffer, 0)
        return buffer

    every, some = filled(None), filled(("eye_to_hand",))
    for _ in range(3):
        a, b = every.sample(16), some.sample(16)
        assert set(b.next_obs) == {"eye_to_hand"} and set(a.next_obs) == set(SHAPES)
        assert torch.equal(a.next_obs["eye_to_hand"], b.next_obs["eye_to_hand"])
        for view in SHAPES:
            assert torch.equal(a.obs[view], b.obs[view])
        assert torch.equal(a.action, b.action) and torch.equal(a.reward, b.reward)
    with pytest.raises(DcctError, match="next_views"):
        ReplayBuffer(SHAPES, ACTION_DIM, capacity=400, next_views=("state",))
