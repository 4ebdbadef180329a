"""benchmarks/learn_cpu.py records the command it ran without this machine's paths."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
from learn_cpu import portable_command  # noqa: E402


def test_an_absolute_run_directory_is_recorded_by_its_name():
    out = Path("/some/machine/runs/push_state-sac_s0")
    command = ["/opt/venv/bin/python", "-m", "dcct.cli", "train", "--out", str(out), "--seed", "0"]
    assert portable_command(command, out) == "python -m dcct.cli train --out runs/push_state-sac_s0 --seed 0"


def test_a_relative_run_directory_is_kept():
    out = Path("benchmarks/runs/reach-dcct-cpu-s0")
    command = ["python3", "-m", "dcct.cli", "train", "--resume", str(out)]
    assert portable_command(command, out) == "python -m dcct.cli train --resume benchmarks/runs/reach-dcct-cpu-s0"


def test_the_final_evaluation_uses_the_runs_own_evaluation_episodes(tmp_path, monkeypatch):
    """A probe evaluates on the validation episodes; its final evaluation must not touch the test ones."""
    import json

    import learn_cpu
    from dcct.train import policy
    from dcct.train.evaluate import EvalResult

    seen: list[int] = []

    def recorded_evaluation(out, episodes, seed_base, device):
        seen.append(seed_base)
        return EvalResult(success_last=0.25, success_any=0.5, mean_return=-40.0, episodes=episodes), None

    monkeypatch.setattr(policy, "evaluate_saved_policy", recorded_evaluation)
    (tmp_path / "config.json").write_text(json.dumps({"eval_seed_base": 2_500_000_000}))
    result = learn_cpu.final_evaluation(tmp_path, episodes=100)
    assert seen == [2_500_000_000] and result["seed_base"] == 2_500_000_000
    assert (result["success_last"], result["success_any"]) == (0.25, 0.5)


def test_stop_at_reaches_dcct_train_when_starting_and_when_resuming(tmp_path):
    from learn_cpu import train_command

    start = train_command(tmp_path, "push", "dcct", 100, 1, ["--goal-marker", "visible"], stop_at=30000)
    assert start is not None and start[start.index("--stop-at") + 1] == "30000"
    assert start[-2:] == ["--goal-marker", "visible"]
    (tmp_path / "config.json").write_text("{}")
    resume = train_command(tmp_path, "push", "dcct", 100, 1, [], stop_at=30000)
    assert resume is not None and "--resume" in resume and resume[resume.index("--stop-at") + 1] == "30000"
    assert "--stop-at" not in (train_command(tmp_path, "push", "dcct", 100, 1, []) or [])
    (tmp_path / "summary.json").write_text('{"finished": true}')
    assert train_command(tmp_path, "push", "dcct", 100, 1, [], stop_at=30000) is None


def test_the_json_records_the_command_that_started_the_run_even_when_only_reporting(tmp_path):
    from learn_cpu import record_invocation, recorded_command

    out = tmp_path / "push_dcct-ibrl_s0"
    first = ["benchmarks/learn_cpu.py", "--task", "push", "--method", "dcct", "--run-dir", str(out), "--threads", "2"]
    out.mkdir()
    record_invocation(out, [*first, "--steps", "-5"])  # refused before config.json: nothing recorded
    assert not any(out.iterdir())  # dcct train refuses a new run directory that holds anything
    (out / "config.json").write_text("{}")
    record_invocation(out, first)
    expected = "python benchmarks/learn_cpu.py --task push --method dcct --run-dir runs/push_dcct-ibrl_s0 --threads 2"
    record_invocation(out, ["benchmarks/learn_cpu.py", "--task", "push", "--run-dir", str(out), "--threads", "1"])
    assert recorded_command(out, None, finished=True) == expected
    assert recorded_command(out, None, finished=False) == f"{expected} (unfinished; rerun to resume)"


def test_a_run_without_a_recorded_start_says_so_or_shows_what_this_call_ran(tmp_path):
    from learn_cpu import recorded_command

    assert "does not say how it was started" in recorded_command(tmp_path, None, finished=False)
    resumed = ["/opt/venv/bin/python", "-m", "dcct.cli", "train", "--resume", str(tmp_path)]
    assert recorded_command(tmp_path, resumed, finished=True).startswith("python -m dcct.cli train --resume")


def test_the_start_is_recorded_after_dcct_train_has_made_the_run_directory(tmp_path):
    from learn_cpu import INVOCATION, call_recording

    out = tmp_path / "push_dcct_s0"
    # A stand-in for `dcct train` that, like it, refuses a new run directory holding anything.
    child = (
        "import pathlib, sys, time; out = pathlib.Path(sys.argv[1]);"
        "sys.exit(2) if out.exists() and any(out.iterdir()) else None;"
        "out.mkdir(parents=True, exist_ok=True); (out / 'config.json').write_text('{}'); time.sleep(0.5)"
    )
    argv = ["benchmarks/learn_cpu.py", "--task", "push", "--run-dir", str(out)]
    assert call_recording([sys.executable, "-c", child, str(out)], out, argv) == 0
    assert (out / INVOCATION).read_text() == "python benchmarks/learn_cpu.py --task push --run-dir runs/push_dcct_s0\n"
    refused = tmp_path / "refused"
    assert call_recording([sys.executable, "-c", "import sys; sys.exit(2)"], refused, argv) == 2
    assert not refused.exists()
