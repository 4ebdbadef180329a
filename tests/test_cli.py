import subprocess
import sys

import pytest

from dcct.cli import main


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dcct.cli", *args], capture_output=True, text=True, timeout=300)


def test_help_lists_the_subcommands():
    result = run_cli("--help")
    assert result.returncode == 0
    for command in ("demos", "render", "experts"):
        assert command in result.stdout


@pytest.mark.slow
def test_demos_then_render(tmp_path):
    out = tmp_path / "reach.npz"
    assert main(["demos", "--task", "reach", "--episodes", "1", "--image-size", "40", "--out", str(out)]) == 0
    assert out.exists()
    picture = tmp_path / "views.png"
    assert main(["render", "--task", "reach", "--image-size", "40", "--out", str(picture)]) == 0
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_experts_runs_in_a_fresh_interpreter():
    # Nothing else has imported the pixel envs here, so this fails if the state env is not registered.
    result = run_cli("experts", "--task", "reach", "--episodes", "2")
    assert result.returncode == 0, result.stderr
    assert "reach           success 2/2 = 100%" in result.stdout


def test_existing_demo_file_is_not_overwritten(tmp_path):
    out = tmp_path / "keep.npz"
    out.write_bytes(b"precious")
    result = run_cli("demos", "--task", "reach", "--out", str(out))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"error: {out} exists; pass --force to overwrite it or choose another --out"
    ]
    assert out.read_bytes() == b"precious"


@pytest.mark.parametrize(
    "args, message",
    [
        (["demos", "--task", "stack", "--out", "x.npz"], "invalid choice: 'stack'"),
        (["demos", "--task", "reach", "--out", "x.npz", "--views", "eye_in_hand,depth"], "unknown view 'depth'"),
        (["demos", "--task", "reach", "--out", "x.npz", "--image-size", "8"], "image size 8 is out of range"),
    ],
)
def test_bad_input_exits_non_zero_with_one_clear_line(tmp_path, args, message):
    result = subprocess.run(
        [sys.executable, "-m", "dcct.cli", *args], capture_output=True, text=True, cwd=tmp_path, timeout=300
    )
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "x.npz").exists()


def test_the_paper_preset_on_a_cpu_says_what_a_step_costs(capsys):
    from dcct.commands import warn_if_paper_on_cpu

    warn_if_paper_on_cpu("paper", on_cuda=False, what="this run")
    note = capsys.readouterr().err
    assert note.count("\n") == 1 and "14.6 s" in note and "--preset cpu" in note
    warn_if_paper_on_cpu("paper", on_cuda=True, what="this run")
    warn_if_paper_on_cpu("cpu", on_cuda=False, what="this run")
    assert capsys.readouterr().err == ""


def test_evaluation_seeds_past_the_last_one_are_refused_first(tmp_path, capsys):
    assert main(["eval", str(tmp_path / "nowhere"), "--seed", "4294967295", "--episodes", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "runs past the last seed 4294967295" in err and "--seed 4294967294" in err


def test_a_run_without_evaluations_says_so_instead_of_printing_nan():
    from dcct.commands import run_outcome

    base = {"steps": 40, "finished": True, "timers": {"train_s": 2.0}, "device": "cpu"}
    line = run_outcome({**base, "metrics": {}}, steps=40, eval_every=0)
    assert "no evaluation ran (--eval-every 0)" in line and "50.0 ms/step" in line and "nan" not in line
    evaluated = run_outcome({**base, "metrics": {"final_success": 0.25, "ms_per_step": 48.0}}, steps=40, eval_every=20)
    assert "final success 0.25" in evaluated and "48.0 ms/step" in evaluated
    paused = run_outcome({**base, "finished": False, "metrics": {}}, steps=100, eval_every=0)
    assert paused.startswith("paused at 40 of 100 steps")
