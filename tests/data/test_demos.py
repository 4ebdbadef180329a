import json
import zipfile

import numpy as np
import pytest

from dcct.data.demos import Demos, load_demos, record_demos, save_demos
from dcct.envs import make_env
from dcct.errors import DcctError

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    demos = record_demos("reach", episodes=2, image_size=48, first_seed=5)
    path = save_demos(demos, tmp_path_factory.mktemp("demos") / "reach.npz")
    return demos, path


def test_round_trip_equals_what_was_recorded(recorded):
    demos, path = recorded
    loaded = load_demos(path, task="reach", views=demos.views, image_size=48)
    assert loaded.views == ("eye_in_hand", "eye_to_hand", "saliency")
    for v in demos.views:
        assert loaded.obs[v].dtype == np.uint8
        assert loaded.obs[v].shape == (2, 51, demos.obs[v].shape[2], 48, 48)
        np.testing.assert_array_equal(loaded.obs[v], demos.obs[v])
    for name in ("action", "reward", "success", "seed"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(demos, name))
    assert loaded.success[:, -1].all(), "only successful episodes are kept"
    assert loaded.meta["versions"]["mujoco"]


def test_demo_frames_are_exactly_what_the_env_gives(recorded):
    demos, _ = recorded
    env = make_env("reach", image_size=48)
    obs, _ = env.reset(seed=int(demos.seed[1]))
    for v in env.views:
        np.testing.assert_array_equal(obs[v], demos.obs[v][1, 0])
    for t in range(5):
        obs, reward, *_ = env.step(demos.action[1, t])
        assert reward == demos.reward[1, t]
        for v in env.views:
            np.testing.assert_array_equal(obs[v], demos.obs[v][1, t + 1])
    env.close()


def test_mismatched_expectations_are_refused(recorded):
    _, path = recorded
    with pytest.raises(DcctError, match=r"reach\.npz: holds task 'reach', expected 'push'"):
        load_demos(path, task="push")
    with pytest.raises(DcctError, match="holds views"):
        load_demos(path, views=("eye_in_hand", "eye_to_hand"))
    with pytest.raises(DcctError, match="holds 48px images, expected 100px"):
        load_demos(path, image_size=100)
    with pytest.raises(DcctError, match="rendered with the 'fetch' goal marker, expected 'visible'"):
        load_demos(path, goal_marker="visible")
    assert load_demos(path, goal_marker="fetch").meta["goal_marker"] == "fetch"


def test_truncated_file_is_refused(recorded, tmp_path):
    _, path = recorded
    broken = tmp_path / "truncated.npz"
    broken.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(DcctError, match=r"truncated\.npz: unreadable, truncated or corrupted"):
        load_demos(broken)


def test_tampered_contents_fail_the_checksum(recorded, tmp_path):
    demos, _ = recorded
    tampered = Demos(**{**demos.__dict__, "obs": dict(demos.obs)})
    good = save_demos(tampered, tmp_path / "good.npz")
    # Rewrite one member with changed data but the old metadata (a silent corruption).
    with np.load(good) as archive:
        contents = {k: archive[k] for k in archive.files}
    contents["action"] = contents["action"] + 0.5
    bad = tmp_path / "bad.npz"
    np.savez(bad, **contents)
    with pytest.raises(DcctError, match="checksum mismatch"):
        load_demos(bad)


def test_garbage_and_foreign_files_are_refused(tmp_path):
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip at all" * 10)
    with pytest.raises(DcctError, match="garbage.npz: unreadable"):
        load_demos(garbage)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.zeros(3))
    with pytest.raises(DcctError, match="has no metadata"):
        load_demos(foreign)
    future = tmp_path / "future.npz"
    np.savez(future, meta=np.frombuffer(json.dumps({"format": "dcct-demos", "version": 99}).encode(), np.uint8))
    with pytest.raises(DcctError, match="format version 99 is not supported"):
        load_demos(future)
    with pytest.raises(DcctError, match="missing.npz: not found"):
        load_demos(tmp_path / "missing.npz")
    assert zipfile.is_zipfile(foreign)


def test_save_is_atomic_and_leaves_no_temp_file(recorded, tmp_path):
    demos, _ = recorded
    path = save_demos(demos, tmp_path / "a.npz")
    assert path.exists() and not (tmp_path / "a.npz.tmp").exists()


def test_bad_episode_count():
    with pytest.raises(DcctError, match="--episodes must be at least 1"):
        record_demos("reach", episodes=0)
