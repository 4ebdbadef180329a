import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from dcct.envs import TASKS, make_env
from dcct.errors import DcctError

pytestmark = pytest.mark.slow

VALID_VIEW_SETS = [
    ("eye_in_hand",),
    ("eye_to_hand",),
    ("eye_in_hand", "eye_to_hand"),
    ("eye_to_hand", "saliency"),
    ("eye_in_hand", "eye_to_hand", "saliency"),
]
CHANNELS = {"eye_in_hand": 3, "eye_to_hand": 3, "saliency": 1}


@pytest.fixture(scope="module")
def push_env():
    env = make_env("push", image_size=100)
    yield env
    env.close()


@pytest.mark.parametrize("views", VALID_VIEW_SETS)
def test_observation_shapes_and_dtypes(views):
    env = make_env("reach", views=views, image_size=48, seed=0)
    obs, info = env.reset()
    assert set(obs) == set(views)
    for v in views:
        assert obs[v].shape == (CHANNELS[v], 48, 48)
        assert obs[v].dtype == np.uint8
        assert env.observation_space[v].contains(obs[v])
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert set(obs) == set(views) and reward in (-1.0, 0.0) and not terminated and not truncated
    assert isinstance(info["is_success"], bool)
    env.close()


def test_episode_is_50_steps_ended_by_truncation():
    env = make_env("reach", views=("eye_to_hand",), image_size=32, seed=1)
    env.reset()
    flags = [env.step(np.zeros(4, np.float32))[2:4] for _ in range(50)]
    assert all(not term for term, _ in flags)
    assert [trunc for _, trunc in flags] == [False] * 49 + [True]
    env.close()


def test_passes_gymnasium_env_checker():
    env = gym.make(TASKS["reach"].pixels_id, image_size=48).unwrapped
    check_env(env, skip_render_check=True)
    env.close()


def test_gymnasium_make_for_every_task():
    for spec in TASKS.values():
        env = gym.make(spec.pixels_id, views=("eye_to_hand",), image_size=32)
        obs, _ = env.reset(seed=0)
        assert obs["eye_to_hand"].shape == (3, 32, 32)
        env.close()


def test_goal_marker_is_drawn_where_the_goal_is(push_env, project_point):
    centroids = []
    for seed in (0, 1, 2):
        obs, info = push_env.reset(seed=seed)
        img = obs["eye_to_hand"].astype(int)
        red = (img[0] > 150) & (img[1] < 80) & (img[2] < 80)
        assert red.sum() >= 5, "goal marker not visible"
        rows, cols = np.nonzero(red)
        col, row = project_point(push_env, "external_camera_0", info["desired_goal"])
        assert abs(cols.mean() - col) < 2.5 and abs(rows.mean() - row) < 2.5
        centroids.append((cols.mean(), rows.mean()))
    # The marker moved between resets (the _render_callback pitfall is handled).
    assert np.linalg.norm(np.subtract(centroids[0], centroids[1])) > 5
    assert np.linalg.norm(np.subtract(centroids[1], centroids[2])) > 5


def test_saliency_is_high_on_goal_block_and_gripper(push_env, project_point):
    for seed in (0, 3):
        obs, info = push_env.reset(seed=seed)
        sal = obs["saliency"][0].astype(float)
        assert sal.std() > 10, "saliency map is flat"
        table = obs["eye_to_hand"].min(axis=0) > 200  # plain white table
        table_level = sal[table].mean()
        points = {"goal": info["desired_goal"], "block": info["robot_state"][3:6], "gripper": info["robot_state"][:3]}
        for name, point in points.items():
            col, row = (int(round(x)) for x in project_point(push_env, "external_camera_0", point))
            local = sal[row - 2 : row + 3, col - 2 : col + 3].mean()
            assert local > 2.5 * table_level, (
                f"saliency on the {name} ({local:.0f}) is not above the table ({table_level:.0f})"
            )


def test_eye_in_hand_sees_the_block_when_above_it(project_point):
    env = make_env("pick_and_place", views=("eye_in_hand",), image_size=64, seed=0)
    obs, info = env.reset()
    for _ in range(15):  # move above the block
        grip, block = info["robot_state"][:3], info["robot_state"][3:6]
        action = np.append(np.clip((block + [0, 0, 0.08] - grip) / 0.05, -1, 1), 1.0).astype(np.float32)
        obs, *_, info = env.step(action)
    img = obs["eye_in_hand"].astype(int)
    dark = img.max(axis=0) < 100  # the black block and fingers
    assert 0.02 < dark.mean() < 0.6
    col, row = (int(round(x)) for x in project_point(env, "gripper_camera_rgb", info["robot_state"][3:6]))
    assert 8 <= col < 56 and 8 <= row < 56, "block projects outside the eye-in-hand view"
    assert dark[row - 3 : row + 4, col - 3 : col + 4].mean() > 0.8, "block not drawn where it projects"
    env.close()


def test_cameras_do_not_change_physics():
    """The pixel env's state trajectory equals the plain Fetch env's for the same seed and actions."""
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (20, 4)).astype(np.float32)
    pixel_env = make_env("push", views=("eye_in_hand", "eye_to_hand"), image_size=32)
    _, info = pixel_env.reset(seed=7)
    plain = gym.make("FetchPush-v4")
    state, _ = plain.reset(seed=7)
    np.testing.assert_array_equal(info["robot_state"], state["observation"])
    for a in actions:
        _, reward, _, _, info = pixel_env.step(a)
        state, plain_reward, *_ = plain.step(a)
        np.testing.assert_array_equal(info["robot_state"], state["observation"])
        assert reward == plain_reward
    pixel_env.close()
    plain.close()


def test_same_seed_same_frames():
    a = make_env("reach", image_size=32)
    b = make_env("reach", image_size=32)
    obs_a, _ = a.reset(seed=3)
    obs_b, _ = b.reset(seed=3)
    for v in obs_a:
        np.testing.assert_array_equal(obs_a[v], obs_b[v])
    a.close()
    b.close()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(task="stack"), "unknown task 'stack'"),
        (dict(task="reach", views=("eye_in_hand", "depth")), "unknown view 'depth'"),
        (dict(task="reach", views=("saliency",)), "needs the eye_to_hand view"),
        (dict(task="reach", views=()), "no views requested"),
        (dict(task="reach", image_size=16), "image size 16 is out of range"),
        (dict(task="reach", image_size=1000), "image size 1000 is out of range"),
        (dict(task="reach", saliency="magic"), "unknown saliency method 'magic'"),
    ],
)
def test_bad_input_gives_clear_error(kwargs, message):
    with pytest.raises(DcctError, match=message):
        make_env(**kwargs)


@pytest.mark.parametrize("task", ["push", "pick_and_place"])
def test_state_snapshot_continues_the_episode_exactly(task):
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (20, 4)).astype(np.float32)
    env = make_env(task, views=("eye_in_hand", "eye_to_hand"), image_size=32)
    env.reset(seed=11)
    for a in actions[:10]:
        env.step(a)
    snapshot = env.get_state()
    first = [env.step(a) for a in actions[10:]]
    other = make_env(task, views=("eye_in_hand", "eye_to_hand"), image_size=32)
    other.reset(seed=99)  # a different episode, then restored
    restored_obs = other.set_state(snapshot)
    assert restored_obs is not None
    for a, (obs, reward, _, truncated, info) in zip(actions[10:], first, strict=False):
        obs2, reward2, _, truncated2, info2 = other.step(a)
        np.testing.assert_array_equal(info["robot_state"], info2["robot_state"])
        np.testing.assert_array_equal(obs["eye_to_hand"], obs2["eye_to_hand"])
        assert (reward, truncated) == (reward2, truncated2)
    env.close()
    other.close()


@pytest.mark.parametrize("task", ["push", "pick_and_place"])
def test_expert_reset_starts_where_the_expert_is_after_k_steps(task):
    from dcct.envs.experts import make_expert

    k = 15
    env = make_env(task, views=("eye_to_hand",), image_size=32)
    _, info = env.reset(seed=7)
    expert = make_expert(task)
    for _ in range(k):
        _, _, _, _, info = env.step(expert.act(info["robot_state"], info["desired_goal"]))
    obs, started = env.reset(seed=7, options={"expert_steps": k})
    np.testing.assert_allclose(started["robot_state"], info["robot_state"], atol=1e-6)
    np.testing.assert_array_equal(started["desired_goal"], info["desired_goal"])
    _, plain = env.reset(seed=7)
    assert np.linalg.norm(plain["robot_state"][:3] - started["robot_state"][:3]) > 0.02, "the expert did not move"
    for _ in range(env.max_episode_steps - 1):  # the episode then runs its full length
        assert not env.step(np.zeros(4, np.float32))[3]
    assert env.step(np.zeros(4, np.float32))[3]
    with pytest.raises(DcctError, match="expert_steps"):
        env.reset(seed=7, options={"expert_steps": -1})
    env.close()


def test_an_env_never_closed_exits_without_a_traceback(tmp_path):
    """A library that made a weakref.finalize before EGL existed (Stable-Baselines3 does) runs its exit
    hooks after EGL's terminate; the renderer must be closed before that, by its own exit hook."""
    import subprocess
    import sys

    script = tmp_path / "never_closed.py"
    script.write_text(
        "import weakref\n"
        "class Early: pass\n"
        "early = Early()\n"
        "weakref.finalize(early, lambda: None)\n"
        "import dcct.envs, gymnasium as gym\n"
        "env = gym.make('dcct/FetchReachPixels-v0', image_size=48)\n"
        "env.reset(seed=0)\n"
        "env.step(env.action_space.sample())\n"
        "print('stepped')\n"
    )
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and done.stdout.strip() == "stepped", done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr
