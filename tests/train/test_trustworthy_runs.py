"""End-to-end: the divergence guard, the previous checkpoint, safe loading, one writer per run, failing storage."""

from __future__ import annotations

import os
import pickle
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from tiny_runs import cli, record_demo_file, rows, tiny

from dcct.agents.sac import SACAgent
from dcct.cli import main
from dcct.train.checkpoint import load_checkpoint

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory) -> Path:
    return record_demo_file(tmp_path_factory.mktemp("demos"))


LOSSES = ("step", "updates", "critic_loss", "actor_loss", "alpha", "q1", "target_q")


def _ferm(demo_file: Path, out: Path, steps: int = 200) -> list[str]:
    return tiny(demo_file, "--method", "ferm", "--steps", str(steps), "--out", str(out))


@pytest.fixture(scope="module")
def reference(demo_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference") / "run"
    assert main(_ferm(demo_file, out)) == 0
    return out


def _checkpoint_step(path: Path) -> int:
    return int(load_checkpoint(path)["counters"]["step"])


def test_nan_at_update_n_stops_at_n_and_resume_goes_on_from_the_checkpoint_before(
    demo_file, reference, tmp_path, monkeypatch, capsys
):
    out = tmp_path / "run"
    real_update = SACAgent.update

    def poisoned(self, batch, step):
        if step == 99:  # the 100th update: a weight of the first Q head becomes NaN, as a blow-up would leave it
            with torch.no_grad():
                self.critic.q.q1[0].weight[0, 0] = float("nan")
        return real_update(self, batch, step)

    monkeypatch.setattr(SACAgent, "update", poisoned)
    assert main(_ferm(demo_file, out)) == 3
    monkeypatch.undo()
    err = capsys.readouterr().err.strip().splitlines()[-1:]  # after the progress lines
    # updates start at step 60 (init_random_steps), one per step: the 100th runs in step 159
    assert err == [
        f"error: training diverged at step 159 (update 100): critic_loss is nan; the last good checkpoint "
        f"is {out / 'checkpoint.pt'} (step 100), `dcct train --resume {out}` continues from it"
    ]
    assert _checkpoint_step(out / "checkpoint.pt") == 100, "the poisoned state was never saved"
    assert [int(r["step"]) for r in rows(out / "train.csv")][-1] == 140

    assert main(["train", "--resume", str(out), "--quiet"]) == 0
    assert [[r[k] for k in LOSSES] for r in rows(out / "train.csv")] == [
        [r[k] for k in LOSSES] for r in rows(reference / "train.csv")
    ]


def test_a_damaged_latest_checkpoint_falls_back_to_the_previous_one(demo_file, reference, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    latest, previous = out / "checkpoint.pt", out / "checkpoint.prev.pt"
    assert _checkpoint_step(latest) == 200 and _checkpoint_step(previous) == 100
    latest.write_bytes(latest.read_bytes()[:5000])

    assert main(["eval", str(out), "--episodes", "1"]) == 0
    warning = capsys.readouterr().err
    assert f"warning: {latest} unreadable" in warning and f"using the previous checkpoint {previous}" in warning

    assert main(["train", "--resume", str(out), "--steps", "300", "--quiet"]) == 0
    assert f"using the previous checkpoint {previous}" in capsys.readouterr().err
    assert [int(r["step"]) for r in rows(out / "eval.csv")] == [0, 100, 200, 300]
    # the damaged file was replaced, not kept as "previous"
    assert _checkpoint_step(latest) == 300 and _checkpoint_step(previous) == 200


class _Payload:
    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.parametrize("writer", ["torch.save", "pickle"])
def test_a_crafted_pickle_is_refused_and_its_payload_never_runs(reference, tmp_path, writer):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    marker = tmp_path / "payload-ran"
    evil = {"_meta": {"format": "dcct-checkpoint", "version": 2}, "agent": _Payload(marker)}
    with open(out / "checkpoint.pt", "wb") as f:
        torch.save(evil, f) if writer == "torch.save" else pickle.dump(evil, f, protocol=2)
    for args in (["eval", str(out / "checkpoint.pt")], ["train", "--resume", str(out), "--steps", "300"]):
        result = cli(*args)
        assert result.returncode == 2, result.stderr
        assert result.stderr.startswith(f"error: checkpoint {out / 'checkpoint.pt'}: ")
        assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    assert not marker.exists(), "the pickle's payload ran"
    assert "using the previous checkpoint" not in result.stderr, "a refused file is not silently replaced"


def test_an_old_format_checkpoint_is_refused_naming_its_version(tmp_path):
    import numpy as np

    path = tmp_path / "checkpoint.pt"
    torch.save({"_meta": {"format": "dcct-checkpoint", "version": 1}, "buffer": np.zeros(3)}, path)
    result = cli("eval", str(path))
    assert result.returncode == 2
    assert "written by dcct 0.1.0 in checkpoint format 1" in result.stderr


def test_a_second_writer_is_refused_and_a_killed_runs_lock_does_not_block(demo_file, tmp_path):
    out = tmp_path / "run"
    first = subprocess.Popen(
        [sys.executable, "-m", "dcct.cli", *_ferm(demo_file, out, steps=5000)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.time() + 300
        while time.time() < deadline and not (out / "checkpoint.pt").exists():
            time.sleep(0.05)
        for args in (["train", "--resume", str(out)], _ferm(demo_file, out)):
            second = cli(*args)
            assert second.returncode == 2, second.stderr
            assert len(second.stderr.strip().splitlines()) == 1
        assert f"{out} is in use by a live dcct run (pid {first.pid})" in cli("train", "--resume", str(out)).stderr
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    assert (out / ".lock").exists()
    step = str(_checkpoint_step(out / "checkpoint.pt"))  # a resume may not go below its step
    assert main(["train", "--resume", str(out), "--steps", step, "--quiet"]) == 0


def _mount_tmpfs(path: Path, options: str) -> bool:
    path.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True)
    return done.returncode == 0


@pytest.mark.parametrize(
    "options, message",
    [
        ("ro,size=1m", "cannot create --out"),
        ("size=512k", "is not writable (No space left on device; free space there"),
        ("size=8m", "but this run's checkpoints need about"),
    ],
)
def test_a_read_only_full_or_small_out_fails_before_training(demo_file, tmp_path, options, message):
    disk = tmp_path / "disk"
    if not _mount_tmpfs(disk, options):
        pytest.skip("mounting a tmpfs needs root")
    try:
        args = _ferm(demo_file, disk / "run") if options.startswith("ro") else _ferm(demo_file, disk / "run", 1000)
        started = time.perf_counter()
        result = cli(*args)
        assert result.returncode == 2 and message in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
        assert time.perf_counter() - started < 60, "it failed before demos and pretraining"
        assert not (disk / "run").exists(), "nothing is left behind"
    finally:
        subprocess.run(["umount", str(disk)], check=False)


def test_a_checkpoint_write_that_fails_midway_leaves_the_previous_whole(reference, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    before = (out / "checkpoint.pt").read_bytes()
    limit = len(before) + 10_000  # the step-300 checkpoint is larger: its write hits the file-size limit

    def limit_file_size():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    result = subprocess.run(
        [sys.executable, "-m", "dcct.cli", "train", "--resume", str(out), "--steps", "300", "--quiet"],
        capture_output=True,
        text=True,
        timeout=600,
        preexec_fn=limit_file_size,
    )
    assert result.returncode == 2, result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith(f"error: could not write checkpoint {out / 'checkpoint.pt'} (File too large)"), last
    assert "untouched" in last and "Traceback" not in result.stderr
    assert (out / "checkpoint.pt").read_bytes() == before
    assert not (out / "checkpoint.pt.tmp").exists()
    assert main(["train", "--resume", str(out), "--steps", "300", "--quiet"]) == 0
