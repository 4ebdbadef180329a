"""`dcct sweep`: the grids, the sweep file, and a real tiny sweep through local Ray (interrupt, resume, report)."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dcct.errors import DcctError
from dcct.experiments.grids import EXPERIMENTS, get_experiment
from dcct.experiments.sweep import SweepSpec, plan, write_or_check_sweep_file
from dcct.train.run_dir import run_status

sys.path.insert(0, str(Path(__file__).parents[1] / "train"))
from tiny_runs import eval_results, fill_disk, final_weights, mounted_tmpfs, same_weights  # noqa: E402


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


def tiny_with(**values: object) -> list[str]:
    """TINY with some flags' values changed, e.g. ``tiny_with(steps=200, cpus_per_run=1)``."""
    flags = {f"--{name.replace('_', '-')}": str(v) for name, v in values.items()}
    assert set(flags) <= set(TINY), flags
    return [flags.get(TINY[i - 1], a) if i else a for i, a in enumerate(TINY)]


def sweep_cli(out: Path, args: list[str] | None = None) -> list[str]:
    return [sys.executable, "-m", "dcct.cli", "sweep", "ablation-transformer", "--out", str(out), *(args or TINY)]


def eval_steps(run_dir: Path) -> list[int]:
    lines = (run_dir / "eval.csv").read_text().splitlines()[1:]
    return [int(line.split(",")[0]) for line in lines]


@pytest.mark.slow
def test_tiny_sweep_through_ray_interrupted_resumed_and_reported(tmp_path):
    out = tmp_path / "sweep"
    first, second = out / "runs" / "reach-dcct-s0", out / "runs" / "reach-cnn-only-s0"
    args = tiny_with(steps=200)
    proc = subprocess.Popen(sweep_cli(out, args), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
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

    result = subprocess.run(sweep_cli(out, args), capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "1 finished, 1 to resume, 0 to start" in result.stdout
    assert (done / "summary.json").stat().st_mtime_ns == finished_mtime  # not redone
    assert (done / "summary.json").read_text() == finished_summary
    assert run_status(interrupted) == "finished"
    steps_after = eval_steps(interrupted)
    assert steps_after == [0, 100, 200] and steps_after[: len(steps_before)] == steps_before  # no gap, no duplicate
    assert "resumed" in (out / "logs" / f"{interrupted.name}.log").read_text()

    again = subprocess.run(sweep_cli(out, args), capture_output=True, text=True, timeout=120)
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


# ---------------------------------------------------------------- faults: the machine, a worker, a cell, the disk

FAST = tiny_with(steps=200)
TWO_AT_ONCE = tiny_with(steps=200, cpus_per_run=1)
#: Two runs (one a cell) of 100 steps, side by side, each evaluated at 0, 50 and 100.
SHORT = tiny_with(steps=100, cpus_per_run=1, eval_every=50)


def _sweep(out: Path, *extra: str) -> list[str]:
    return sweep_cli(out, list(extra))


def _train_processes(out: Path) -> list[int]:
    found = subprocess.run(["pgrep", "-f", f"dcct.cli train .*{out}"], capture_output=True, text=True).stdout
    return [int(pid) for pid in found.split()]


def _wait(condition, proc: subprocess.Popen, what: str, seconds: float = 900) -> None:
    deadline = time.time() + seconds
    while not condition():
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended before {what}: {proc.stdout.read() if proc.stdout else ''}")
        if time.time() > deadline:
            proc.kill()
            pytest.fail(f"the sweep did not reach {what}")
        time.sleep(0.2)


@pytest.mark.slow
def test_a_sweep_that_loses_its_machine_goes_on_from_storage_as_if_never_stopped(tmp_path):
    import random

    from dcct.train.run_store import RunStore

    out, storage, reference = tmp_path / "sweep", tmp_path / "storage", tmp_path / "reference"
    names = [f"reach-{m}-s0" for m in ("dcct", "cnn-only")]
    args = [*SHORT, "--storage", str(storage)]
    proc = subprocess.Popen(_sweep(out, *args), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    stored = {name: RunStore(str(storage / "runs"), name) for name in names}
    _wait(lambda: all(s.stored_step() is not None for s in stored.values()), proc, "a checkpoint of every cell")
    time.sleep(random.uniform(0, 3))  # the kill lands anywhere: mid-step, mid-checkpoint, mid-copy
    proc.kill()  # the driver, with SIGKILL: nothing of it runs after this
    proc.wait()
    deadline = time.time() + 60
    while _train_processes(out) and time.time() < deadline:  # the runs die with their Ray workers
        time.sleep(0.2)
    assert not _train_processes(out), "a run outlived its sweep"
    shutil.rmtree(out)  # the machine is gone, and its disk with it

    again = subprocess.run(_sweep(out, *args), capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "2 runs" in again.stdout and "stored in" in again.stdout
    whole = subprocess.run(_sweep(reference, *SHORT), capture_output=True, text=True, timeout=900)
    assert whole.returncode == 0, whole.stdout + whole.stderr
    for name in names:
        run, ref = out / "runs" / name, reference / "runs" / name
        assert run_status(run) == "finished" and stored[name].finished()
        assert eval_results(run) == eval_results(ref), name
        assert same_weights(final_weights(run), final_weights(ref)), name
    outcome = json.loads((out / "outcome.json").read_text())
    assert outcome["failed"] == {} and sorted(outcome["ran"] + outcome["finished_before"]) == sorted(names)


@pytest.mark.slow
def test_a_killed_worker_costs_its_cell_only_and_a_failing_cell_is_reported(tmp_path):
    import os

    from dcct.train.run_store import local_checkpoint_step

    out = tmp_path / "sweep"
    victim, failing = out / "runs" / "reach-dcct-s0", out / "runs" / "reach-cnn-only-s0"
    failing.mkdir(parents=True)
    (failing / "not-a-run.txt").write_text("this folder is in the way\n")  # its `dcct train` refuses it
    proc = subprocess.Popen(_sweep(out, *TWO_AT_ONCE), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    _wait(lambda: (local_checkpoint_step(victim) or 0) >= 100 and bool(_train_processes(victim)), proc, "step 100")
    (child,) = _train_processes(victim)
    worker = int(open(f"/proc/{child}/stat").read().rsplit(")", 1)[1].split()[1])
    saved = local_checkpoint_step(victim)
    os.kill(worker, signal.SIGKILL)  # the Ray worker running the cell; its `dcct train` dies with it
    output = proc.communicate(timeout=900)[0]
    assert proc.returncode == 11, output  # 10 + one failed cell
    assert "1 of 2 runs failed" in output and "is not empty" in output
    outcome = json.loads((out / "outcome.json").read_text())
    assert list(outcome["failed"]) == ["reach-cnn-only-s0"] and outcome["failed"]["reach-cnn-only-s0"]["status"] == 2
    assert "exists and is not empty" in outcome["failed"]["reach-cnn-only-s0"]["error"]
    assert run_status(victim) == "finished"
    log = (out / "logs" / "reach-dcct-s0.log").read_text()
    resumed = [int(line.rsplit("at step", 1)[1]) for line in log.splitlines() if "resumed" in line]
    assert len(resumed) == 1 and resumed[0] >= saved, log  # from its last checkpoint, not from the start
    assert eval_steps(victim) == [0, 100, 200]


@pytest.mark.slow
def test_a_full_disk_stops_the_sweep_with_one_line_and_damages_no_cell(tmp_path):
    from dcct.train.checkpoint import load_latest

    with mounted_tmpfs(tmp_path / "disk", "200m") as disk:
        out = disk / "sweep"
        first, second = out / "runs" / "reach-dcct-s0", out / "runs" / "reach-cnn-only-s0"
        proc = subprocess.Popen(_sweep(out, *FAST), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait(lambda: (first / "checkpoint.pt").exists(), proc, "the first checkpoint")
        fill_disk(disk)
        stdout, stderr = proc.communicate(timeout=600)
        errors = [line for line in stderr.splitlines() if line.startswith("error:")]
        assert proc.returncode == 2, stdout + stderr
        assert len(errors) == 1 and "the disk is full" in errors[0] and "Traceback" not in stderr, stderr
        assert not (second / "checkpoint.pt").exists()  # the sweep stopped: the next cell never started
        state, _ = load_latest(first / "checkpoint.pt")
        assert state["counters"]["step"] >= 0  # whole, and loadable
