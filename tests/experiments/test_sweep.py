"""`dcct sweep`: the grids, the sweep file, and a real tiny sweep through local Ray (interrupt, resume, report)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dcct.errors import DcctError
from dcct.experiments.grids import EXPERIMENTS, get_experiment
from dcct.experiments.sweep import SweepSpec, plan, run_status, write_or_check_sweep_file


def test_table1_on_reach_plans_every_method_and_seed():
    runs = plan(SweepSpec("table1", preset="cpu", seeds=(0, 1), tasks=("reach",)))
    assert [r.name for r in runs] == [
        f"reach-{m}-s{s}" for m in ("dcct", "ferm", "svea-cnn", "svea-vit") for s in (0, 1)
    ]
    assert {r.config.preset for r in runs} == {"cpu"} and {r.config.task for r in runs} == {"reach"}
    assert [r.config.seed for r in runs[:2]] == [0, 1]


def test_every_experiment_has_the_grid_of_the_issue():
    cells = {name: e.cells() for name, e in EXPERIMENTS.items()}
    assert len(cells["table1"]) == 12
    assert {c.method for c in cells["ablation-patching"]} == {"patch16", "patch8", "dcct"}
    assert [(c.task, c.method) for c in cells["ablation-transformer"]] == [("reach", "dcct"), ("reach", "cnn-only")]
    assert [c.overrides["curl.iterations"] for c in cells["ablation-pretrain"]] == [0, 100, 1000, 2000, 4000]
    assert {c.task for c in cells["ablation-pretrain"]} == {"pick_and_place"}
    assert {c.method for c in cells["ablation-saliency"]} == {"dcct", "dcct-2view"} and len(
        cells["ablation-saliency"]
    ) == 6


def test_pretrain_ablation_sets_the_iterations_in_each_config():
    runs = plan(SweepSpec("ablation-pretrain", preset="cpu", seeds=(3,), steps=500))
    assert [r.config.curl.iterations for r in runs] == [0, 100, 1000, 2000, 4000]
    assert {r.config.steps for r in runs} == {500}
    assert runs[1].name == "pick_and_place-dcct-pre100-s3" and runs[1].label == "100 iters"


def test_bad_sweep_input_gets_a_clear_error():
    with pytest.raises(DcctError, match="unknown experiment 'tabel1'"):
        get_experiment("tabel1")
    with pytest.raises(DcctError, match="has no task 'push'"):
        plan(SweepSpec("ablation-transformer", tasks=("push",)))
    with pytest.raises(DcctError, match="seeds repeat"):
        SweepSpec("table1", seeds=(0, 0))
    with pytest.raises(DcctError, match="set by the sweep itself"):
        SweepSpec("table1", overrides={"method": "ferm"})
    with pytest.raises(DcctError, match="batch_size"):  # the configs are checked before anything runs
        plan(SweepSpec("table1", seeds=(0,), overrides={"sac.batch_size": 0}))


def test_a_directory_holding_another_sweep_is_refused(tmp_path):
    spec = SweepSpec("ablation-transformer", preset="cpu", seeds=(0,))
    write_or_check_sweep_file(tmp_path, spec, plan(spec))
    write_or_check_sweep_file(tmp_path, spec, plan(spec))  # the same sweep again: fine
    other = SweepSpec("ablation-transformer", preset="cpu", seeds=(0, 1))
    with pytest.raises(DcctError, match="holds another sweep \\(seeds"):
        write_or_check_sweep_file(tmp_path, other, plan(other))
    assert json.loads((tmp_path / "sweep.json").read_text())["seeds"] == [0]


TINY = [
    "--preset",
    "cpu",
    "--steps",
    "300",
    "--seeds",
    "1",
    "--cpus-per-run",
    "2",  # 2 CPUs each: one run at a time
    "--image-size",
    "48",
    "--crop-size",
    "44",
    "--init-random-steps",
    "60",
    "--eval-every",
    "100",
    "--eval-episodes",
    "1",
    "--log-every",
    "20",
    "--checkpoint-every",
    "50",
    "--video-every",
    "0",
    "--demo-episodes",
    "2",
    "--curl.iterations",
    "4",
    "--curl.batch-size",
    "8",
    "--sac.batch-size",
    "8",
    "--sac.hidden-dim",
    "32",
    "--encoder.transformer.embed-dim",
    "16",
    "--encoder.tokenizer-filters",
    "8",
    "--encoder.cnn-filters",
    "8",
    "--replay-capacity",
    "1000",
]


def sweep_cli(out: Path) -> list[str]:
    return [sys.executable, "-m", "dcct.cli", "sweep", "ablation-transformer", "--out", str(out), *TINY]


def eval_steps(run_dir: Path) -> list[int]:
    lines = (run_dir / "eval.csv").read_text().splitlines()[1:]
    return [int(line.split(",")[0]) for line in lines]


@pytest.mark.slow
def test_tiny_sweep_through_ray_interrupted_resumed_and_reported(tmp_path):
    out = tmp_path / "sweep"
    first, second = out / "runs" / "reach-dcct-s0", out / "runs" / "reach-cnn-only-s0"
    proc = subprocess.Popen(sweep_cli(out), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 900  # generous: a loaded 2-core machine can be 10x slower than an idle one
    while time.time() < deadline:  # interrupt once one run has finished and the other has begun training
        finished = [d for d in (first, second) if run_status(d) == "finished"]
        started = [d for d in (first, second) if d not in finished and (d / "checkpoint.pt").exists()]
        if finished and started:
            break
        assert proc.poll() is None, proc.stdout.read()
        time.sleep(0.5)
    else:
        proc.kill()
        pytest.fail("the sweep did not reach the point to interrupt it")
    done, interrupted = finished[0], started[0]
    proc.send_signal(signal.SIGINT)
    output = proc.communicate(timeout=200)[0]
    assert proc.returncode == 130, output
    assert "Run the same command again to resume" in output
    assert run_status(interrupted) == "interrupted"
    finished_summary = (done / "summary.json").read_text()
    finished_mtime = (done / "summary.json").stat().st_mtime_ns
    steps_before = eval_steps(interrupted)

    result = subprocess.run(sweep_cli(out), capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "1 finished, 1 to resume, 0 to start" in result.stdout
    assert (done / "summary.json").stat().st_mtime_ns == finished_mtime  # not redone
    assert (done / "summary.json").read_text() == finished_summary
    assert run_status(interrupted) == "finished"
    steps_after = eval_steps(interrupted)
    assert (
        steps_after == [0, 100, 200, 300] and steps_after[: len(steps_before)] == steps_before
    )  # no gap, no duplicate
    assert "resumed" in (out / "logs" / f"{interrupted.name}.log").read_text()

    again = subprocess.run(sweep_cli(out), capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and "2 finished, 0 to resume, 0 to start" in again.stdout

    report = subprocess.run(
        [sys.executable, "-m", "dcct.cli", "report", str(out)], capture_output=True, text=True, timeout=300
    )
    assert report.returncode == 0, report.stderr
    text = (out / "report" / "report.md").read_text()
    assert "| dcct |" in text and "| cnn-only |" in text and "2 finished, 0 unfinished, 0 missing" in text
    assert (out / "report" / "curves_reach.png").stat().st_size > 1000


@pytest.mark.slow
def test_sweep_cli_errors_are_one_line(tmp_path):
    for args, message in [
        (["sweep", "nope"], "unknown experiment 'nope'"),
        (["sweep"], "name an experiment"),
        (["sweep", "table1", "--seeds", "0"], "--seeds must be at least 1"),
        (["report", str(tmp_path / "missing")], "does not exist or is not a directory"),
        (["report", str(tmp_path)], "is not a sweep directory"),
    ]:
        result = subprocess.run([sys.executable, "-m", "dcct.cli", *args], capture_output=True, text=True, timeout=120)
        assert result.returncode == 2, (args, result.stderr)
        assert result.stderr.startswith("error: ") and message in result.stderr and result.stderr.count("\n") == 1
