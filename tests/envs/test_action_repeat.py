"""`action_repeat`: each decision holds its action for k Fetch steps, in both envs, demos and training."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from dcct.cli import main
from dcct.data.demos import load_demos, record_demos, record_state_demos, save_demos
from dcct.envs import make_env
from dcct.envs.fetch_state import FetchStateEnv
from dcct.errors import DcctError
from dcct.train.config import preset

pytestmark = pytest.mark.slow

ACTIONS = np.random.default_rng(0).uniform(-1, 1, (6, 4)).astype(np.float32)


def test_a_repeated_action_is_the_same_action_stepped_k_times_in_the_state_env():
    once, twice = FetchStateEnv("push"), FetchStateEnv("push", action_repeat=2)
    once.reset(seed=5)
    twice.reset(seed=5)
    for action in ACTIONS:
        for _ in range(2):
            expected = once.step(action)
        got = twice.step(action)
        np.testing.assert_array_equal(got[0]["state"], expected[0]["state"])
        assert got[1] == expected[1] and got[4]["is_success"] == expected[4]["is_success"]


def test_an_episode_lasts_fifty_env_steps_whatever_the_repeat():
    env = FetchStateEnv("reach", action_repeat=5)
    env.reset(seed=0)
    decisions, truncated = 0, False
    while not truncated:
        _, reward, _, truncated, _ = env.step(np.zeros(4, np.float32))
        decisions += 1
        assert reward in (-1.0, 0.0)  # the last Fetch step's reward, not a sum
    assert decisions == 10


def test_the_pixel_env_renders_once_per_decision_the_frame_after_its_last_step():
    once = make_env("reach", views=("eye_to_hand",), image_size=32, action_repeat=1)
    twice = make_env("reach", views=("eye_to_hand",), image_size=32, action_repeat=2)
    try:
        once.reset(seed=3)
        twice.reset(seed=3)
        for action in ACTIONS[:3]:
            once.step(action)
            expected, *_ = once.step(action)
            got, *_ = twice.step(action)
            np.testing.assert_array_equal(got["eye_to_hand"], expected["eye_to_hand"])
    finally:
        once.close()
        twice.close()


@pytest.mark.parametrize("repeat", [0, 3, True])
def test_a_repeat_that_does_not_divide_the_episode_is_refused(repeat):
    with pytest.raises(DcctError, match="action repeat"):
        FetchStateEnv("reach", action_repeat=repeat)


def test_the_config_refuses_step_counts_that_are_not_multiples_of_the_repeat():
    base = preset("cpu", "reach")
    assert base.with_overrides({"action_repeat": 2}).action_repeat == 2
    with pytest.raises(DcctError, match="--action-repeat 3 does not divide the 50-step episode"):
        base.with_overrides({"action_repeat": 3})
    with pytest.raises(DcctError, match="--eval-every 1001 is not a multiple of --action-repeat 2"):
        base.with_overrides({"action_repeat": 2, "eval_every": 1001})


def test_demos_hold_one_action_per_decision_and_a_file_says_its_repeat(tmp_path: Path):
    state = record_state_demos("reach", episodes=1, first_seed=7, action_repeat=2)
    assert state.action.shape == (1, 25, 4) and state.success[0, -1]
    pixels = record_demos("reach", episodes=1, views=("eye_to_hand",), image_size=32, first_seed=7, action_repeat=2)
    assert pixels.action.shape == (1, 25, 4)
    path = save_demos(pixels, tmp_path / "reach.npz")
    assert load_demos(path, action_repeat=2).meta["action_repeat"] == 2
    with pytest.raises(DcctError, match="recorded with action repeat 2, expected 1"):
        load_demos(path, action_repeat=1)


def test_a_run_counts_env_steps_and_updates_once_per_decision(tmp_path: Path):
    args = ["train", "--method", "state-sac", "--task", "reach", "--preset", "cpu", "--steps", "200"]
    args += ["--init-random-steps", "60", "--eval-every", "100", "--eval-episodes", "1", "--log-every", "20"]
    args += ["--sac.hidden-dim", "32", "--sac.batch-size", "16", "--demo-episodes", "1", "--quiet"]
    assert main([*args, "--action-repeat", "2", "--out", str(tmp_path / "run")]) == 0
    with open(tmp_path / "run" / "train.csv", newline="") as f:
        train = list(csv.DictReader(f))
    with open(tmp_path / "run" / "eval.csv", newline="") as f:
        evals = [int(r["step"]) for r in csv.DictReader(f)]
    assert [int(r["step"]) for r in train] == list(range(20, 201, 20)) and evals == [0, 100, 200]
    # 100 decisions; the first update comes with the decision that reaches step 60: 71 updates
    assert int(train[-1]["updates"]) == 71
