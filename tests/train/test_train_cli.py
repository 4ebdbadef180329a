"""End-to-end tests of `dcct train` and `dcct eval` at tiny sizes."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from tiny_runs import cli, record_demo_file, rows, tiny

from dcct.cli import main
from dcct.methods import METHODS
from dcct.train.checkpoint import load_checkpoint

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory) -> Path:
    return record_demo_file(tmp_path_factory.mktemp("demos"))


@pytest.mark.parametrize("method", list(METHODS))
def test_smoke_run_of_every_method(method, demo_file, tmp_path):
    out = tmp_path / method
    assert main(tiny(demo_file, "--method", method, "--steps", "200", "--out", str(out))) == 0
    evals = rows(out / "eval.csv")
    assert [int(r["step"]) for r in evals] == [0, 100, 200]
    train = rows(out / "train.csv")
    assert [int(r["step"]) for r in train] == list(range(20, 201, 20))
    assert float(train[-1]["critic_loss"]) >= 0 and int(train[-1]["updates"]) == 141
    summary = json.loads((out / "summary.json").read_text())
    assert summary["finished"] and summary["method"] == method
    assert set(summary["metrics"]) >= {"steps_to_90", "steps_to_convergence", "final_success", "ms_per_step"}
    config = json.loads((out / "config.json").read_text())
    assert config["versions"]["mujoco"] and config["device_name"]
    assert (out / "checkpoint.pt").exists() and list((out / "tb").iterdir())
    pretrained = (out / "pretrain.csv").exists()
    assert pretrained == METHODS[method].pretrain


LOSSES = ("step", "updates", "critic_loss", "actor_loss", "alpha", "q1", "target_q")
EVALS = ("step", "success_last", "success_any", "mean_return")


@pytest.fixture(scope="module")
def ferm_reference(demo_file, tmp_path_factory) -> tuple[list[str], Path]:
    """A 300-step ferm run left alone: the arguments that made it and its directory."""
    args = tiny(demo_file, "--method", "ferm", "--steps", "300")
    reference = tmp_path_factory.mktemp("reference") / "run"
    assert main([*args, "--out", str(reference)]) == 0
    return args, reference


def assert_same_run(run: Path, reference: Path) -> None:
    """`run` logged the same losses and evaluations as `reference`, row by row, with no gap or duplicate."""
    ref_rows, res_rows = rows(reference / "train.csv"), rows(run / "train.csv")
    assert [int(r["step"]) for r in res_rows] == list(range(20, 301, 20)), "gap or duplicate rows after resume"
    assert [[r[k] for k in LOSSES] for r in res_rows] == [[r[k] for k in LOSSES] for r in ref_rows]
    assert [[r[k] for k in EVALS] for r in rows(run / "eval.csv")] == [
        [r[k] for k in EVALS] for r in rows(reference / "eval.csv")
    ]


def test_same_seed_same_losses_and_resume_after_kill_is_exact(ferm_reference, tmp_path):
    args, reference = ferm_reference

    killed = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "dcct.cli", *args, "--out", str(killed)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 300
    while time.time() < deadline:  # kill -9 between the step-200 checkpoint and the end
        if (killed / "eval.csv").exists() and any(r["step"] == "200" for r in rows(killed / "eval.csv")):
            break
        time.sleep(0.05)
    time.sleep(0.3)
    proc.kill()
    proc.wait()
    assert main(["train", "--resume", str(killed), "--quiet"]) == 0
    assert_same_run(killed, reference)


def test_stop_at_pauses_with_a_checkpoint_and_the_resumed_run_is_the_uninterrupted_one(
    ferm_reference, tmp_path, capsys
):
    args, reference = ferm_reference
    paused = tmp_path / "paused"
    assert main([*args, "--out", str(paused), "--stop-at", "150"]) == 0
    assert "paused at 150 of 300 steps" in capsys.readouterr().out
    assert not json.loads((paused / "summary.json").read_text())["finished"]
    assert [int(r["step"]) for r in rows(paused / "eval.csv")] == [0, 100]
    assert load_checkpoint(paused / "checkpoint.pt")["counters"]["step"] == 150
    assert main(["train", "--resume", str(paused), "--quiet", "--stop-at", "150"]) == 0  # already there: a no-op
    assert len(rows(paused / "train.csv")) == 150 // 20
    assert main(["train", "--resume", str(paused), "--quiet"]) == 0
    assert json.loads((paused / "summary.json").read_text())["finished"]
    assert_same_run(paused, reference)


def test_ctrl_c_saves_and_resume_finishes(demo_file, tmp_path):
    out = tmp_path / "interrupted"
    proc = subprocess.Popen(
        [sys.executable, "-m", "dcct.cli", *tiny(demo_file, "--method", "ferm", "--steps", "400"), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 300
    while time.time() < deadline and not (out / "train.csv").exists() or len(rows(out / "train.csv")) < 6:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert "checkpoint saved" in err and "Traceback" not in err
    assert main(["train", "--resume", str(out), "--quiet"]) == 0
    assert [int(r["step"]) for r in rows(out / "eval.csv")] == [0, 100, 200, 300, 400]


def test_eval_command_on_a_run_and_a_checkpoint(demo_file, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(tiny(demo_file, "--method", "ferm", "--steps", "100", "--out", str(out))) == 0
    capsys.readouterr()
    assert main(["eval", str(out), "--episodes", "2", "--video"]) == 0
    printed = capsys.readouterr().out
    assert "success" in printed and "over 2 episodes" in printed
    assert list((out / "videos").glob("eval_cli_*.mp4"))
    assert main(["eval", str(out / "checkpoint.pt"), "--episodes", "1"]) == 0


@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "--task", "stack"], "invalid choice: 'stack'"),
        (["train", "--method", "resnet"], "unknown method 'resnet'"),
        (["train", "--preset", "cpu", "--crop-size", "80"], "--crop-size 80 is larger than --image-size 64"),
        (["train", "--steps", "-5"], "--steps must be a non-negative integer, got -5"),
        (["train", "--sac.batch-size", "many"], "--sac.batch-size: 'many' is not a valid int"),
        (["train", "--no-such-field", "3"], "unknown option --no-such-field"),
        (["eval", "nowhere"], "no checkpoint found"),
    ],
)
def test_bad_input_is_one_clear_line(args, message, tmp_path):
    result = cli(*args, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "runs").exists(), "nothing is written for bad input"


def test_existing_run_and_bad_checkpoints_are_refused_without_loss(demo_file, tmp_path):
    out = tmp_path / "run"
    assert main(tiny(demo_file, "--method", "ferm", "--steps", "100", "--out", str(out))) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}

    again = cli(*tiny(demo_file, "--method", "ferm", "--steps", "100", "--out", str(out)))
    assert again.returncode == 2 and f"pass --resume {out}" in again.stderr

    other = cli("train", "--resume", str(out), "--method", "dcct")
    assert other.returncode == 2 and "a resumed run keeps its config" in other.stderr

    config = json.loads((out / "config.json").read_text())
    (out / "config.json").write_text(json.dumps({**config, "eval_episodes": 7}))
    mismatch = cli("train", "--resume", str(out), "--steps", "200")
    assert mismatch.returncode == 2 and "was made with another config" in mismatch.stderr
    (out / "config.json").write_bytes(before["config.json"])

    (out / "checkpoint.prev.pt").unlink()  # with no previous checkpoint to fall back to
    (out / "checkpoint.pt").write_bytes(before["checkpoint.pt"][:1000])
    corrupted = cli("train", "--resume", str(out), "--steps", "200")
    assert corrupted.returncode == 2 and "checkpoint" in corrupted.stderr and "Traceback" not in corrupted.stderr
    assert len(corrupted.stderr.strip().splitlines()) == 1
    for name, data in before.items():
        if name not in ("checkpoint.pt", "checkpoint.prev.pt", ".lock"):  # .lock holds the last pid
            assert (out / name).read_bytes() == data, f"{name} changed"


def test_overlapped_env_is_deterministic_and_a_resume_may_toggle_it(demo_file, tmp_path):
    """--overlap-env steps the env in a thread during the update: same seed, same run; and it is really on
    (each update samples without the transition being stepped, so the losses differ from the plain loop)."""
    losses = ("step", "updates", "critic_loss", "actor_loss", "q1", "target_q")

    def run(name: str, *extra: str) -> list[list[str]]:
        assert main(tiny(demo_file, "--method", "ferm", "--steps", "200", "--out", str(tmp_path / name), *extra)) == 0
        return [[r[k] for k in losses] for r in rows(tmp_path / name / "train.csv")]

    overlapped = run("a", "--overlap-env", "true")
    assert overlapped == run("b", "--overlap-env", "true")
    assert overlapped != run("plain")
    assert json.loads((tmp_path / "a" / "config.json").read_text())["overlap_env"] is True
    # an execution option, not a learning one: a resume may switch it
    assert (
        main(["train", "--resume", str(tmp_path / "plain"), "--steps", "300", "--overlap-env", "true", "--quiet"]) == 0
    )
    assert [int(r["step"]) for r in rows(tmp_path / "plain" / "eval.csv")] == [0, 100, 200, 300]


def test_a_dcct_run_saved_before_the_wiring_switch_still_resumes(demo_file, tmp_path):
    """Before 2026-12-16 dcct's actor read the critic's output, and config.json held a null wiring."""
    run = tmp_path / "old"
    assert main(tiny(demo_file, "--steps", "100", "--actor-own-head", "false", "--out", str(run))) == 0
    saved = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**saved, "actor_own_head": None}))
    assert main(["train", "--resume", str(run), "--steps", "200", "--quiet"]) == 0
    assert [int(r["step"]) for r in rows(run / "eval.csv")] == [0, 100, 200]
