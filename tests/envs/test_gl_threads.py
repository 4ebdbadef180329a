"""dcct renders with Mesa's llvmpipe in the calling thread unless the user says otherwise, and that
choice changes no pixel."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow  # renders

RENDER_HASH = """
import hashlib, os
import numpy as np
from dcct.envs import make_env
print(os.environ.get("LP_NUM_THREADS"))
env = make_env("push", image_size=64, seed=5)
obs, _ = env.reset(seed=5)
digest = hashlib.sha256()
for step in range(5):
    obs, *_ = env.step(np.full(4, 0.3 * (-1) ** step, dtype=np.float32))
    for key in sorted(obs):
        if obs[key].dtype == np.uint8:
            digest.update(obs[key].tobytes())
env.close()
print(digest.hexdigest())
"""


def _run(lp_threads: str | None) -> list[str]:
    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    if lp_threads is not None:
        env["LP_NUM_THREADS"] = lp_threads
    done = subprocess.run([sys.executable, "-c", RENDER_HASH], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def test_llvmpipe_threads_default_to_none_and_leave_the_frames_unchanged() -> None:
    default_threads, default_frames = _run(None)
    user_threads, user_frames = _run("2")
    assert default_threads == "0"  # dcct's default
    assert user_threads == "2"  # the user's value wins
    assert default_frames == user_frames
