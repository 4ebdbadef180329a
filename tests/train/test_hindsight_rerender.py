"""`hindsight_rerender` in a run: each training episode is stored again, relabelled, also across a resume."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tiny_runs import record_demo_file, tiny

from dcct.cli import main
from dcct.errors import DcctError
from dcct.train.checkpoint import load_checkpoint
from dcct.train.config import preset

pytestmark = pytest.mark.slow

FRAMES = 51  # a 50-step episode


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory) -> Path:
    return record_demo_file(tmp_path_factory.mktemp("demos"))


def online(run: Path) -> dict[str, np.ndarray]:
    """The online ring of the run's last checkpoint: valid, reward and each view's frames."""
    arrays = load_checkpoint(run / "checkpoint.pt")["buffer"]["online"]
    frames = {f"frames/{view}": np.asarray(v) for view, v in arrays["frames"].items()}
    return {"valid": np.asarray(arrays["valid"]), "reward": np.asarray(arrays["reward"]), **frames}


def test_every_episode_is_stored_twice_and_the_copy_reaches_its_goal(demo_file, tmp_path):
    run = tmp_path / "run"
    assert (
        main(tiny(demo_file, "--method", "ferm", "--steps", "100", "--hindsight-rerender", "true", "--out", str(run)))
        == 0
    )
    ring = online(run)
    assert ring["valid"].sum() == 4 * 50  # two episodes, each stored as played and relabelled
    for copy in (1, 3):  # ring order: played, relabelled, played, relabelled
        last = copy * FRAMES + 49
        assert ring["valid"][last] and not ring["valid"][last + 1]
        assert ring["reward"][last] == 0.0  # the relabelled goal is where the episode ended


def test_a_run_resumed_mid_episode_relabels_that_episode_as_the_uninterrupted_run(demo_file, tmp_path):
    # No curriculum, whose schedule depends on --steps, and evaluations at the same steps in both runs.
    flags = ("--method", "ferm", "--hindsight-rerender", "true", "--expert-reset-share", "0", "--eval-every", "25")
    assert main(tiny(demo_file, *flags, "--steps", "100", "--out", str(tmp_path / "straight"))) == 0
    assert main(tiny(demo_file, *flags, "--steps", "75", "--out", str(tmp_path / "stopped"))) == 0
    assert main(["train", "--resume", str(tmp_path / "stopped"), "--steps", "100", "--quiet"]) == 0
    straight, resumed = online(tmp_path / "straight"), online(tmp_path / "stopped")
    for name in straight:
        np.testing.assert_array_equal(straight[name], resumed[name])


def test_the_state_oracle_relabels_with_her_instead():
    with pytest.raises(DcctError, match="her-ratio"):
        preset("cpu", "push", "state-sac").with_overrides({"hindsight_rerender": True})
