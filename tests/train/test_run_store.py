"""`--storage`: a run's durable copy, on a local path and on an S3 server (moto's, started here).

The layout and the order of a push, a copy cut short, which of the local and stored runs a resume
takes, and a real run that loses its directory and goes on from the copy in S3."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
import torch

from dcct.errors import DcctError
from dcct.train.checkpoint import load_checkpoint, save_checkpoint
from dcct.train.run_store import RunStore, local_checkpoint_step, prepare_resume


def _fake_run(run: Path, step: int) -> None:
    """A run directory as `dcct train` leaves it: config, logs, TensorBoard, the lock and a checkpoint."""
    (run / "tb").mkdir(parents=True, exist_ok=True)
    (run / "config.json").write_text('{"task": "reach"}\n')
    with open(run / "eval.csv", "a") as f:
        f.write(f"{step},0.5\n")
    (run / "tb" / "events.out").write_bytes(os.urandom(64))
    (run / ".lock").write_text("123\n")
    save_checkpoint(run / "checkpoint.pt", {"counters": {"step": step}, "w": torch.full((4,), float(step))})


def _files(root: Path) -> dict[str, bytes]:
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in root.rglob("*")
        if p.is_file() and not p.name.startswith(".")
    }


def test_a_push_keeps_the_run_and_a_pull_brings_it_back_whole(tmp_path):
    run, storage = tmp_path / "run", tmp_path / "storage"
    store = RunStore(str(storage), "run")
    _fake_run(run, 100)
    store.push(run)
    _fake_run(run, 200)
    store.push(run)
    stored = storage / "run"
    assert load_checkpoint(stored / "checkpoint.pt")["counters"]["step"] == 200
    assert load_checkpoint(stored / "checkpoint.prev.pt")["counters"]["step"] == 100
    assert store.stored_step() == 200 and store.holds_run() and not store.finished()
    assert not (stored / ".lock").exists() and not list(stored.rglob("*.partial"))
    (run / "summary.json").write_text('{"finished": true}\n')
    store.push(run)
    assert store.finished()
    again = tmp_path / "again"
    RunStore(str(storage), "run").pull(again)
    got = _files(again)
    assert got.pop("stored.json") == b'{"step": 200}'
    assert got == _files(run)


def test_a_copy_cut_short_never_replaces_the_stored_checkpoint(tmp_path, monkeypatch):
    run, storage = tmp_path / "run", tmp_path / "storage"
    store = RunStore(str(storage), "run")
    _fake_run(run, 100)
    store.push(run)
    before = (storage / "run" / "checkpoint.pt").read_bytes()
    _fake_run(run, 200)
    real_put = store.fs.put_file

    def cut_short(local, remote, **kwargs):
        if Path(local).name == "checkpoint.pt":
            with open(local, "rb") as src, open(remote, "wb") as dst:
                dst.write(src.read(1000))
            raise OSError(5, "Input/output error")
        return real_put(local, remote, **kwargs)

    monkeypatch.setattr(store.fs, "put_file", cut_short)
    with pytest.raises(DcctError, match=r"cannot update the stored copy .*Input/output error"):
        store.push(run)
    assert (storage / "run" / "checkpoint.pt").read_bytes() == before
    assert store.stored_step() == 100
    monkeypatch.setattr(store.fs, "put_file", real_put)
    store.push(run)  # the next push goes through
    assert store.stored_step() == 200


def test_a_resume_takes_the_stored_run_only_when_it_is_further_on(tmp_path):
    run, storage = tmp_path / "run", tmp_path / "storage"
    store = RunStore(str(storage), "run")
    _fake_run(run, 200)
    store.push(run)
    _fake_run(run, 300)  # the local run went on past the stored copy
    assert prepare_resume(run, store) is None and local_checkpoint_step(run) == 300
    behind = tmp_path / "behind"
    _fake_run(behind, 100)
    line = prepare_resume(behind, RunStore(str(storage), "run"))
    assert line and "step 200" in line and "at step 100" in line
    assert local_checkpoint_step(behind) == 200
    gone = tmp_path / "gone"
    assert "no local checkpoint" in str(prepare_resume(gone, RunStore(str(storage), "run")))
    assert local_checkpoint_step(gone) == 200


def test_an_unknown_storage_protocol_is_one_line():
    with pytest.raises(DcctError, match="--storage nosuch://x cannot be opened"):
        RunStore("nosuch://x", "run")


@pytest.fixture(scope="module")
def s3(tmp_path_factory):
    """moto's S3 server on a free local port, with a bucket, and the environment that reaches it."""
    pytest.importorskip("s3fs")
    server_module = pytest.importorskip("moto.server")
    server = server_module.ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    env = {
        "AWS_ACCESS_KEY_ID": "testing",
        "AWS_SECRET_ACCESS_KEY": "testing",
        "AWS_DEFAULT_REGION": "us-east-1",
        "AWS_ENDPOINT_URL": f"http://{host}:{port}",
    }
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    import fsspec

    fs = fsspec.filesystem("s3")
    fs.mkdir("dcct-runs")
    try:
        yield {**os.environ}
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        server.stop()


def test_an_s3_store_keeps_and_brings_back_the_same_files(s3, tmp_path):
    run = tmp_path / "run"
    store = RunStore("s3://dcct-runs/sweeps", "run")
    _fake_run(run, 100)
    store.push(run)
    _fake_run(run, 200)
    store.push(run)
    assert store.stored_step() == 200
    assert sorted(store.fs.ls("dcct-runs/sweeps/run", detail=False)) == sorted(
        f"dcct-runs/sweeps/run/{name}"
        for name in ("checkpoint.pt", "checkpoint.prev.pt", "config.json", "eval.csv", "stored.json", "tb")
    )
    again = tmp_path / "again"
    RunStore("s3://dcct-runs/sweeps", "run").pull(again)
    assert (again / "checkpoint.pt").read_bytes() == (run / "checkpoint.pt").read_bytes()
    assert (again / "eval.csv").read_bytes() == (run / "eval.csv").read_bytes()


@pytest.mark.slow
def test_a_run_that_loses_its_directory_goes_on_from_s3(s3, tmp_path):
    """The S3 leg of the storage: the stored checkpoint comes back byte for byte, the run resumes from
    it and finishes, and the store ends finished. (That a resume from a stored copy equals a run never
    stopped, bit for bit, tests/experiments/test_sweep.py shows on local storage.)"""
    import subprocess
    import sys

    from tiny_runs import eval_results, record_demo_file, tiny

    demos = record_demo_file(tmp_path)

    def train(*args: str) -> subprocess.CompletedProcess:
        argv = [sys.executable, "-m", "dcct.cli", *args]
        return subprocess.run(argv, capture_output=True, text=True, timeout=600, env=s3)

    cut = tmp_path / "cut"
    storage = ["--storage", "s3://dcct-runs/train"]
    first = train(*tiny(demos, "--steps", "150", "--stop-at", "100", "--out", str(cut), *storage))
    assert first.returncode == 0, first.stderr
    paused = (cut / "checkpoint.pt").read_bytes()
    shutil.rmtree(cut)  # the machine went away
    again = train("train", "--resume", str(cut), "--quiet", *storage)
    assert again.returncode == 0, again.stderr
    assert "its checkpoint at step 100" in again.stderr and "resumed" in again.stderr
    assert (cut / "checkpoint.prev.pt").read_bytes() == paused  # what the resume started from
    assert [r[0] for r in eval_results(cut)] == ["0", "100", "150"]
    stored = RunStore("s3://dcct-runs/train", "cut")
    assert stored.finished() and stored.stored_step() == 150
    refused = train(*tiny(demos, "--steps", "150", "--out", str(tmp_path / "x" / "cut"), *storage))
    assert refused.returncode == 2 and "--storage already holds a run" in refused.stderr
