"""ThreadedEnv: the env in its own thread gives exactly the plain env's results, and misuse is refused."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from dcct.envs import make_env
from dcct.envs.threaded import ThreadedEnv
from dcct.errors import DcctError

pytestmark = pytest.mark.slow


def test_threaded_env_matches_the_plain_env_and_runs_in_another_thread():
    plain = make_env("reach", image_size=32)
    threaded = ThreadedEnv(lambda: make_env("reach", image_size=32))
    try:
        assert threaded.image_size == 32  # attributes are forwarded
        a, _ = plain.reset(seed=7)
        b, _ = threaded.reset(seed=7)
        rng = np.random.default_rng(0)
        for i in range(6):
            action = rng.uniform(-1, 1, 4).astype(np.float32)
            a, ra, *_ = plain.step(action)
            if i % 2:
                b, rb, *_ = threaded.step(action)
            else:
                threaded.step_async(action)
                b, rb, *_ = threaded.step_wait()
            assert ra == rb and a.keys() == b.keys()
            for view in a:
                np.testing.assert_array_equal(a[view], b[view])
        owner = threaded._pool.submit(threading.get_ident).result()
        assert owner != threading.get_ident()
    finally:
        plain.close()
        threaded.close()


def test_threaded_env_refuses_calls_while_a_step_is_pending():
    env = ThreadedEnv(lambda: make_env("reach", image_size=32))
    try:
        env.reset(seed=0)
        with pytest.raises(DcctError, match="step_wait"):
            env.step_wait()
        env.step_async(np.zeros(4, np.float32))
        with pytest.raises(DcctError, match="still stepping"):
            env.reset(seed=1)
        with pytest.raises(DcctError, match="twice"):
            env.step_async(np.zeros(4, np.float32))
        env.step_wait()
    finally:
        env.close()
