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


def test_copies_whose_goal_did_not_move_far_enough_are_left_out(demo_file, tmp_path):
    run = tmp_path / "run"
    flags = ("--hindsight-rerender", "true", "--hindsight-min-move", "1.0")  # 1 m: no 50-step episode goes so far
    assert main(tiny(demo_file, "--method", "ferm", "--steps", "100", *flags, "--out", str(run))) == 0
    assert online(run)["valid"].sum() == 2 * 50  # the two episodes as played, no copy


def valid_runs(valid: np.ndarray) -> tuple[list[int], list[int]]:
    """Lengths and last slots of the runs of valid slots, in ring order: one per stored episode (each
    episode's last frame starts no transition, so one invalid slot ends it)."""
    edges = np.diff(np.concatenate([[0], valid.astype(int), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [int(n) for n in stops - starts], [int(i) for i in stops - 1]


def test_future_goals_store_prefixes_that_end_at_the_goal_they_reached(demo_file, tmp_path):
    run = tmp_path / "run"
    flags = ("--hindsight-rerender", "true", "--hindsight-strategy", "future", "--hindsight-copies", "2")
    assert main(tiny(demo_file, "--method", "ferm", "--steps", "100", *flags, "--out", str(run))) == 0
    ring = online(run)
    # The goal frames come from the run's fifth seed stream (seed 0), two per 50-step episode.
    draws = np.random.default_rng(np.random.SeedSequence(0).spawn(5)[4])
    first, second = draws.integers(1, 51, size=2), draws.integers(1, 51, size=2)
    lengths, last = valid_runs(ring["valid"])
    assert lengths == [50, *first, 50, *second]  # each episode as played, then its two prefixes
    for copy in (1, 2, 4, 5):
        assert ring["reward"][last[copy]] == 0.0  # a prefix ends on the frame whose goal it took


@pytest.mark.parametrize("strategy", [(), ("--hindsight-strategy", "future", "--hindsight-copies", "2")])
def test_a_run_resumed_mid_episode_relabels_that_episode_as_the_uninterrupted_run(demo_file, tmp_path, strategy):
    # No curriculum, whose schedule depends on --steps, and evaluations at the same steps in both runs.
    flags = ("--method", "ferm", "--hindsight-rerender", "true", "--expert-reset-share", "0", "--eval-every", "25")
    flags += strategy
    assert main(tiny(demo_file, *flags, "--steps", "100", "--out", str(tmp_path / "straight"))) == 0
    assert main(tiny(demo_file, *flags, "--steps", "75", "--out", str(tmp_path / "stopped"))) == 0
    assert main(["train", "--resume", str(tmp_path / "stopped"), "--steps", "100", "--quiet"]) == 0
    straight, resumed = online(tmp_path / "straight"), online(tmp_path / "stopped")
    for name in straight:
        np.testing.assert_array_equal(straight[name], resumed[name])


def test_the_state_oracle_relabels_with_her_instead():
    with pytest.raises(DcctError, match="her-ratio"):
        preset("cpu", "push", "state-sac").with_overrides({"hindsight_rerender": True})


def test_hindsight_goals_are_checked():
    cpu = preset("cpu", "push", "dcct")
    with pytest.raises(DcctError, match="hindsight-strategy 'latest' is unknown; choose from final, future"):
        cpu.with_overrides({"hindsight_strategy": "latest"})
    with pytest.raises(DcctError, match="identical copies"):
        cpu.with_overrides({"hindsight_copies": 3})
    with pytest.raises(DcctError, match="hindsight-min-move must be in"):
        cpu.with_overrides({"hindsight_min_move": -0.1})
    with pytest.raises(DcctError, match="1..8"):
        cpu.with_overrides({"hindsight_strategy": "future", "hindsight_copies": 0})
