"""`dcct train --method state-sac`: the privileged-state oracle, end to end at tiny sizes."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from dcct.agents.factory import make_agent
from dcct.agents.sac_config import SACConfig
from dcct.agents.state_sac import StateSACAgent, make_state_agent
from dcct.cli import main
from dcct.data.demos import record_demos, record_state_demos
from dcct.errors import DcctError
from dcct.methods import ORACLES
from dcct.models.factory import make_encoder
from dcct.train.build import make_trainer
from dcct.train.config import preset
from dcct.train.run_dir import EVAL_FIELDS
from dcct.train.seeds import DEMO_SEED_BASE
from dcct.train.wiring import StateWiring

pytestmark = pytest.mark.slow

TINY = [
    "--method",
    "state-sac",
    "--preset",
    "cpu",
    "--init-random-steps",
    "60",
    "--eval-every",
    "100",
    "--eval-episodes",
    "2",
    "--log-every",
    "20",
    "--checkpoint-every",
    "100",
    "--sac.hidden-dim",
    "32",
    "--sac.batch-size",
    "16",
    "--demo-episodes",
    "2",
    "--quiet",
]


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_state_demos_are_the_pixel_demos_episodes_and_succeed():
    state = record_state_demos("reach", episodes=2, first_seed=DEMO_SEED_BASE)
    pixels = record_demos("reach", episodes=2, views=("eye_to_hand",), image_size=32, first_seed=DEMO_SEED_BASE)
    np.testing.assert_array_equal(state.seed, pixels.seed)
    np.testing.assert_array_equal(state.action, pixels.action)
    assert state.success[:, -1].all() and state.reward[:, -1].max() == 0.0
    assert state.obs["state"].shape == (2, 51, 13) and state.obs["state"].dtype == np.float32


def test_the_agent_is_sac_on_an_identity_encoder():
    agent = make_state_agent("push", sac_config=SACConfig(hidden_dim=32, bc_weight=0.4))
    assert isinstance(agent, StateSACAgent) and agent.critic.encoder.feature_dim == 28
    assert list(agent.critic.encoder.parameters()) == [] and agent.curl is None
    obs = {"state": torch.randn(8, 28), "achieved_goal": torch.randn(8, 3)}
    assert agent.augment(obs)["state"] is obs["state"]
    with pytest.raises(DcctError, match="pixel methods only"):
        make_agent(ORACLES["state-sac"], 64, 56, 4, actor_own_head=False)
    with pytest.raises(DcctError, match="pixel methods only"):
        make_encoder(ORACLES["state-sac"], 56)


def test_a_short_run_writes_the_pixel_runs_files_and_learns_from_demos(tmp_path):
    out = tmp_path / "run"
    assert main(["train", "--task", "push", *TINY, "--steps", "200", "--out", str(out)]) == 0
    evals = rows(out / "eval.csv")
    assert tuple(evals[0]) == EVAL_FIELDS and [int(r["step"]) for r in evals] == [0, 100, 200]
    train = rows(out / "train.csv")
    assert float(train[-1]["critic_loss"]) >= 0 and float(train[-1]["bc_accepted"]) >= 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "state-sac" and summary["finished"] and "steps_to_90" in summary["metrics"]
    config = json.loads((out / "config.json").read_text())
    assert config["her"]["ratio"] == 0.8 and config["method"] == "state-sac"
    assert not (out / "videos").exists() and not (out / "demos.npz").exists()


def test_stop_and_resume_continue_exactly(tmp_path, monkeypatch):
    config = preset("cpu", "reach", "state-sac").with_overrides(
        {
            "steps": 240,
            "init_random_steps": 60,
            "eval_every": 80,
            "eval_episodes": 1,
            "log_every": 20,
            "checkpoint_every": 1000,
            "sac.hidden_dim": 32,
            "sac.batch_size": 16,
            "demo_episodes": 2,
            "expert_reset_share": 0.5,
        }
    )
    reference = tmp_path / "reference"
    reference.mkdir()
    make_trainer(config, reference, quiet=True).run()

    stopped = tmp_path / "stopped"
    stopped.mkdir()
    trainer = make_trainer(config, stopped, quiet=True)
    assert isinstance(trainer.parts.wiring, StateWiring)
    step_once = trainer.step_once

    def step_then_maybe_stop(env):
        step_once(env)
        trainer.stop.flag = trainer.step == 130  # mid-episode, between checkpoints

    monkeypatch.setattr(trainer, "step_once", step_then_maybe_stop)
    with pytest.raises(KeyboardInterrupt):
        trainer.run()
    make_trainer(config, stopped, quiet=True).run(resume=True)

    losses = ("step", "updates", "critic_loss", "actor_loss", "alpha", "q1", "target_q", "batch_reward", "bc_loss")
    assert [[r[k] for k in losses] for r in rows(stopped / "train.csv")] == [
        [r[k] for k in losses] for r in rows(reference / "train.csv")
    ]
    evals = ("step", "success_last", "success_any", "mean_return")
    assert [[r[k] for k in evals] for r in rows(stopped / "eval.csv")] == [
        [r[k] for k in evals] for r in rows(reference / "eval.csv")
    ]


@pytest.mark.parametrize(
    "args, message",
    [
        (["bench", "--methods", "state-sac", "--quick"], "dcct bench works on pixel methods only"),
        (["floor", "--methods", "ferm,state-sac"], "dcct floor works on pixel methods only"),
        (["train", "--method", "ferm", "--her-ratio", "0.8"], "--her-ratio relabels vector goals"),
        (["train", "--method", "state-sac", "--demos", "x.npz"], "records its own state demos"),
    ],
)
def test_pixel_only_tools_refuse_state_sac_in_one_line(args, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("error: ") and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir()), "nothing is written for bad input"


def test_eval_of_a_state_run_and_its_refusals(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--task", "reach", *TINY, "--steps", "0", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["eval", str(out), "--episodes", "2"]) == 0
    assert "over 2 episodes" in capsys.readouterr().out
    for extra, message in ((["--video"], "renders nothing"), (["--perturb", "all"], "pixel methods only")):
        assert main(["eval", str(out), "--episodes", "1", *extra]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1


def test_eval_seed_base_picks_the_episodes_evaluation_resets_with(tmp_path, monkeypatch):
    import dcct.train.loop as loop

    seen: list[int] = []
    real = loop.evaluate

    def spy(*args, **kwargs):
        seen.append(kwargs["seed_base"])
        return real(*args, **kwargs)

    monkeypatch.setattr(loop, "evaluate", spy)
    args = ["train", "--task", "reach", *TINY, "--steps", "100", "--eval-episodes", "1"]
    assert main([*args, "--out", str(tmp_path / "test")]) == 0
    assert main([*args, "--eval-seed-base", "2500000000", "--out", str(tmp_path / "validation")]) == 0
    assert seen == [2_000_000_000] * 2 + [2_500_000_000] * 2
    from dcct.train.config import TrainConfig
    from dcct.train.evaluate import EVAL_SEED_BASE

    assert TrainConfig().eval_seed_base == EVAL_SEED_BASE  # dcct eval's default episodes are training's


def test_updates_per_step_multiplies_the_updates_of_each_updating_step(tmp_path):
    args = ["train", "--task", "reach", *TINY, "--steps", "100", "--eval-every", "0"]
    assert main([*args, "--out", str(tmp_path / "one")]) == 0
    assert main([*args, "--updates-per-step", "3", "--out", str(tmp_path / "three")]) == 0
    one, three = (int(rows(tmp_path / name / "train.csv")[-1]["updates"]) for name in ("one", "three"))
    # the first update comes with the 60th step: 41 updating steps in 100
    assert one == 41 and three == 3 * 41
