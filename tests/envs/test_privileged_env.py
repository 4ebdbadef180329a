"""The privileged env (pixels plus Fetch's state) resumes an episode with the very observation it
last returned, so the replay's within-episode check holds across a checkpoint."""

import numpy as np
import pytest

from dcct.envs import make_env
from dcct.envs.privileged import WithPrivilegedState

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("task", ["push", "pick_and_place"])
def test_a_snapshot_restores_the_last_observation_exactly(task):
    rng = np.random.default_rng(3)
    env = WithPrivilegedState(make_env(task, views=("eye_to_hand",), image_size=32))
    env.reset(seed=5)
    for action in rng.uniform(-1, 1, (12, 4)).astype(np.float32):
        last, *_ = env.step(action)
    other = WithPrivilegedState(make_env(task, views=("eye_to_hand",), image_size=32))
    other.reset(seed=77)
    restored = other.set_state(env.get_state())
    assert restored is not None and set(restored) == set(last)
    for key, value in last.items():
        np.testing.assert_array_equal(restored[key], value, err_msg=key)
    action = np.full(4, 0.3, np.float32)
    np.testing.assert_array_equal(env.step(action)[0]["state"], other.step(action)[0]["state"])
    env.close()
    other.close()
