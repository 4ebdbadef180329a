"""Fault injection: nothing corrupt passes silently, no symlink is followed, a full disk is one line,
and the run lock holds when its file is deleted."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from dcct.errors import DcctError
from dcct.files import StorageError, write_text_whole
from dcct.train.checkpoint import (
    DamagedCheckpointError,
    UnsafeCheckpointError,
    load_checkpoint,
    load_latest,
    previous_path,
    save_checkpoint,
)
from dcct.train.run_lock import LOCK_FILE, run_lock
from dcct.train.run_logs import CsvLog
from dcct.train.storage import check_writable

sys.path.insert(0, str(Path(__file__).parent))
from tiny_runs import fill_disk, mounted_tmpfs  # noqa: E402


def _state(seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {
        "agent": {"w": torch.randn(64, 64, generator=g), "b": torch.randn(64, generator=g)},
        "buffer": {"obs": np.arange(4096, dtype=np.uint8).reshape(16, 256), "n": 16},
        "counters": {"step": 100 + seed},
        "config": json.dumps({"method": "dcct"}),
    }


def _members(path: Path) -> list[tuple[str, int, int]]:
    """(name, first data byte, size) of each zip member of a torch file."""
    raw = path.read_bytes()
    out = []
    for info in zipfile.ZipFile(path).infolist():
        name_len, extra_len = struct.unpack("<HH", raw[info.header_offset + 26 : info.header_offset + 30])
        out.append((info.filename, info.header_offset + 30 + name_len + extra_len, info.file_size))
    return out


def _equal(a, b) -> bool:
    if isinstance(a, torch.Tensor | np.ndarray):
        return type(a) is type(b) and a.shape == b.shape and bool((np.asarray(a) == np.asarray(b)).all())
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    return a == b


def test_a_flipped_byte_in_any_member_is_caught_or_changes_nothing(tmp_path):
    path = save_checkpoint(tmp_path / "checkpoint.pt", _state())
    original = load_checkpoint(path)
    raw = path.read_bytes()
    caught = []
    for name, start, size in _members(path):
        for offset in sorted({0, size // 2, size - 1}):
            flipped = bytearray(raw)
            flipped[start + offset] ^= 0x01
            damaged = tmp_path / "flipped.pt"
            damaged.write_bytes(bytes(flipped))
            try:
                loaded = load_checkpoint(damaged)
            except (DamagedCheckpointError, UnsafeCheckpointError):  # a flipped global's name looks crafted: refused
                caught.append(name)
                continue
            assert _equal(loaded, original), f"a flip in {name} at {offset} loaded silently changed state"
    for member in ("data.pkl", "byteorder", "data/0", "data/1", "data/2"):
        assert any(c.endswith(member) for c in caught), f"no flip in {member} was caught"


def test_a_checksum_mismatch_falls_back_to_the_previous_checkpoint_naming_both(tmp_path, capsys):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, _state(0))
    save_checkpoint(path, _state(1))
    name, start, size = next(m for m in _members(path) if m[0].endswith("data/0"))
    data = bytearray(path.read_bytes())
    data[start + size // 2] ^= 0x10
    path.write_bytes(bytes(data))
    state, source = load_latest(path)
    assert source == previous_path(path) and state["counters"]["step"] == 100
    err = capsys.readouterr().err
    assert "checksum" in err and str(path) in err and str(previous_path(path)) in err


def test_a_non_finite_checkpoint_is_named_and_the_previous_used(tmp_path, capsys):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, _state(0))
    poisoned = _state(1)
    poisoned["agent"]["w"][3, 5] = float("nan")
    save_checkpoint(path, poisoned)
    with pytest.raises(DamagedCheckpointError, match=r"non-finite: agent\.w holds NaN"):
        load_checkpoint(path)
    state, source = load_latest(path)
    assert source == previous_path(path) and state["counters"]["step"] == 100
    assert "non-finite" in capsys.readouterr().err


def test_when_both_checkpoints_are_damaged_the_error_names_both(tmp_path):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, _state(0))
    save_checkpoint(path, _state(1))
    for p in (path, previous_path(path)):
        p.write_bytes(p.read_bytes()[:1000])
    with pytest.raises(DcctError) as info:
        load_latest(path)
    assert str(path) in str(info.value) and str(previous_path(path)) in str(info.value)


@pytest.mark.parametrize("planted", ["checkpoint.pt", "checkpoint.pt.tmp", "checkpoint.prev.pt", ".write-probe"])
def test_a_planted_symlink_in_the_run_directory_is_never_written_through(tmp_path, planted):
    run = tmp_path / "run"
    run.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("precious\n")
    (run / planted).symlink_to(victim)
    check_writable(run)
    save_checkpoint(run / "checkpoint.pt", _state(0))
    save_checkpoint(run / "checkpoint.pt", _state(1))
    assert victim.read_text() == "precious\n"
    assert not (run / "checkpoint.pt").is_symlink() and not previous_path(run / "checkpoint.pt").is_symlink()
    assert load_checkpoint(run / "checkpoint.pt")["counters"]["step"] == 101


def test_a_killed_writes_temporary_is_cleared_by_the_next_save(tmp_path):
    path = tmp_path / "checkpoint.pt"
    stale = tmp_path / ".checkpoint.pt.abcd1234.tmp"
    stale.write_bytes(b"half a checkpoint")
    save_checkpoint(path, _state())
    assert not stale.exists()


def test_deleting_the_lock_file_does_not_let_a_second_writer_in(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    with run_lock(run):
        (run / LOCK_FILE).unlink()
        with pytest.raises(DcctError, match="in use by a live dcct run"), run_lock(run):
            pass
        (run / LOCK_FILE).write_text("1\n")  # replaced by another file: still held
        with pytest.raises(DcctError, match="in use by a live dcct run"), run_lock(run):
            pass
    with run_lock(run):  # released on exit
        pass


def test_a_symlinked_lock_file_is_refused(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("precious\n")
    (run / LOCK_FILE).symlink_to(victim)
    with pytest.raises(DcctError, match="symlink"), run_lock(run):
        pass
    assert victim.read_text() == "precious\n"


@pytest.fixture
def full_disk(tmp_path):
    with mounted_tmpfs(tmp_path / "disk", "256k") as disk:
        yield disk


def test_every_write_on_a_full_disk_is_one_error_and_nothing_on_disk_is_truncated(full_disk):
    from dcct.train.checkpoint import CheckpointWriteError

    save_checkpoint(full_disk / "checkpoint.pt", {"w": torch.zeros(100)})
    write_text_whole(full_disk / "summary.json", '{"old": 1}\n')
    log = CsvLog(full_disk / "train.csv", ["step", "loss"])
    log.append({"step": 1, "loss": 0.5})
    before = {p.name: p.read_bytes() for p in full_disk.iterdir()}
    fill_disk(full_disk)

    with pytest.raises(CheckpointWriteError, match="No space left on device"):
        save_checkpoint(full_disk / "checkpoint.pt", {"w": torch.zeros(200_000)})
    with pytest.raises(StorageError, match=r"summary\.json \(No space left on device; free space"):
        write_text_whole(full_disk / "summary.json", "x" * 1_000_000)
    with pytest.raises(StorageError, match=r"train\.csv \(No space left on device"):
        for _ in range(100):
            log.append({"step": 2, "loss": "x" * 10_000})
    try:
        log.close()  # what is left to flush fails as a StorageError, if at all
    except StorageError:
        pass
    with pytest.raises(DcctError, match=r"is not writable \(No space left on device"):
        check_writable(full_disk)
    for name in ("checkpoint.pt", "summary.json"):
        assert (full_disk / name).read_bytes() == before[name], f"{name} was touched"
    assert (full_disk / "train.csv").read_bytes().startswith(before["train.csv"])
    assert sorted(p.name for p in full_disk.iterdir()) == sorted([*before, "filler"]), "a temporary was left"


def test_resume_steps_below_the_checkpoint_are_refused_and_an_extension_is_saved(tmp_path):
    from dcct.train.config import preset, save_config
    from dcct.train.run_dir import CONFIG_FILE, check_resume_steps, load_run_config

    config = preset("cpu", "reach", "ferm").with_overrides({"steps": 300})
    save_config(config, tmp_path / CONFIG_FILE, extra={"versions": {"torch": "x"}})
    state = {"counters": {"step": 200}}
    with pytest.raises(DcctError, match="--steps 100 is below the step 200"):
        check_resume_steps(tmp_path, config.with_overrides({"steps": 100}), state, tmp_path / "checkpoint.pt")
    check_resume_steps(tmp_path, config.with_overrides({"steps": 500}), state, tmp_path / "checkpoint.pt")
    assert load_run_config(tmp_path).steps == 500
    assert json.loads((tmp_path / CONFIG_FILE).read_text())["versions"] == {"torch": "x"}


def test_export_refuses_what_load_policy_cannot_load():
    from dcct.policy_file import _check_exportable
    from dcct.train.config import preset

    with pytest.raises(DcctError, match="state-sac acts on the privileged state"):
        _check_exportable(preset("cpu", "reach", "state-sac"), "run")
    _check_exportable(preset("cpu", "reach", "dcct"), "run")


class _Session:
    def run(self, names, feed):
        return [np.zeros((next(iter(feed.values())).shape[0], 4), np.float32)]


@pytest.mark.parametrize(
    "obs, message",
    [
        ({"eye_in_hand": np.zeros((3, 48, 48), np.float32)}, "float32"),
        ({"eye_in_hand": np.zeros((3, 48, 48), np.int64)}, "int64"),
        ({"eye_in_hand": np.zeros((3, 40, 40), np.uint8)}, r"\(3, 40, 40\)"),
        ({"eye_in_hand": np.zeros((1, 48, 48), np.uint8)}, r"\(1, 48, 48\)"),
        ({}, "lacks the 'eye_in_hand' view"),
    ],
)
def test_onnx_and_torch_policies_refuse_the_same_observations(obs, message):
    from dcct.policy_onnx import OnnxPolicy

    meta = {"views": ["eye_in_hand"], "image_size": 48, "crop_size": 44, "action_low": [-1] * 4, "action_high": [1] * 4}
    policy = OnnxPolicy(_Session(), meta)
    with pytest.raises(DcctError, match=message):
        policy(obs)
    assert policy({"eye_in_hand": np.zeros((3, 48, 48), np.uint8)}).shape == (4,)


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory) -> Path:
    from tiny_runs import record_demo_file

    return record_demo_file(tmp_path_factory.mktemp("integrity_demos"))


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, demo_file) -> Path:
    from tiny_runs import cli, tiny

    out = tmp_path_factory.mktemp("integrity") / "run"
    result = cli(*tiny(demo_file, "--steps", "100", "--out", str(out)))
    assert result.returncode == 0, result.stderr
    return out


def _copy_run(run: Path, to: Path) -> Path:
    import shutil

    shutil.copytree(run, to, ignore=shutil.ignore_patterns(LOCK_FILE))
    return to


@pytest.mark.slow
def test_eval_of_a_run_with_a_flipped_byte_uses_the_previous_checkpoint(tiny_run, tmp_path):
    from tiny_runs import cli

    run = _copy_run(tiny_run, tmp_path / "run")
    latest = run / "checkpoint.pt"
    name, start, size = max(_members(latest), key=lambda m: m[2])  # the replay frames
    data = bytearray(latest.read_bytes())
    data[start + size // 3] ^= 0x04
    latest.write_bytes(bytes(data))
    result = cli("eval", str(run), "--episodes", "1")
    assert result.returncode == 0, result.stderr
    assert "checksum" in result.stderr and str(latest) in result.stderr and str(previous_path(latest)) in result.stderr
    assert "step 0" in result.stdout


@pytest.mark.slow
def test_resume_below_the_current_step_is_refused_and_nothing_changes(tiny_run, tmp_path):
    from tiny_runs import cli

    run = _copy_run(tiny_run, tmp_path / "run")
    before = (run / "config.json").read_text()
    result = cli("train", "--resume", str(run), "--steps", "60", "--quiet")
    assert result.returncode == 2 and "--steps 60 is below the step 100" in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert (run / "config.json").read_text() == before


def test_a_bad_value_is_refused_before_anything_is_written_and_a_retry_may_use_the_same_out(tmp_path):
    from dcct.cli import main
    from dcct.train.run_dir import check_new_run_dir

    out = tmp_path / "run"
    assert main(["train", "--preset", "cpu", "--saliency", "bogus", "--out", str(out)]) == 2
    assert not out.exists()
    check_new_run_dir(out)  # a corrected retry is not refused as "already holds a run"


def _rewrite_latest(run: Path, change) -> None:
    """Replace the run's latest checkpoint by a changed copy with a valid checksum, as a foreign or
    buggy writer would leave it; checkpoint.prev.pt stays whole."""
    state = load_checkpoint(run / "checkpoint.pt")
    change(state)
    save_checkpoint(run / "checkpoint.pt", state, keep_previous=False)


def _no_counters(state: dict) -> None:
    del state["counters"]


def _config_not_json(state: dict) -> None:
    state["config"] = "{not json"


def _replay_of_another_shape(state: dict) -> None:
    frames = state["buffer"]["online"]["frames"]
    view = next(iter(frames))
    frames[view] = frames[view][:, :, :-4]


CONTENT_DAMAGE = {
    "counters missing": (_no_counters, "holds no counters"),
    "config not JSON": (_config_not_json, "its config is not valid JSON"),
    "replay of another shape": (_replay_of_another_shape, r"replay state\.online\.frames\.\w+ has shape"),
}


CONTENT_CASES = [(damage, verb) for damage in CONTENT_DAMAGE for verb in ("eval", "resume")]
CONTENT_CASES.remove(("replay of another shape", "eval"))  # evaluation reads no replay


@pytest.mark.slow
@pytest.mark.parametrize("damage, verb", CONTENT_CASES)
def test_a_checksummed_checkpoint_with_wrong_content_is_one_line_or_a_fallback(
    tiny_run, tmp_path, capsys, damage, verb
):
    import re

    from dcct.cli import main

    change, message = CONTENT_DAMAGE[damage]
    # the fallback resumes at step 0 (the previous checkpoint's); one step and a checkpoint show it went on
    command = ["eval", "--episodes", "1"] if verb == "eval" else ["train", "--stop-at", "1", "--quiet", "--resume"]
    # With the previous checkpoint whole, it is used, with a warning that names the damage.
    run = _copy_run(tiny_run, tmp_path / "run")
    _rewrite_latest(run, change)
    assert main([*command, str(run)]) == 0
    err = capsys.readouterr().err
    assert re.search(message, err) and "using the previous checkpoint" in err, err
    # Without it, one error line and status 2, and the files are untouched.
    run = _copy_run(tiny_run, tmp_path / "alone")
    previous_path(run / "checkpoint.pt").unlink()
    _rewrite_latest(run, change)
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and p.name != LOCK_FILE}
    assert main([*command, str(run)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and re.search(message, lines[0]), lines
    assert before == {p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and p.name != LOCK_FILE}


@pytest.fixture
def roomy_disk(tmp_path):
    """Room for a tiny run's checkpoints at the start, filled later by the test."""
    with mounted_tmpfs(tmp_path / "disk", "100m") as disk:
        yield disk


@pytest.mark.slow
def test_a_disk_that_fills_mid_run_ends_it_with_one_line_and_the_checkpoint_whole(roomy_disk, demo_file):
    import sys
    import time

    from tiny_runs import tiny

    run = roomy_disk / "run"
    argv = tiny(demo_file, "--steps", "3000", "--checkpoint-every", "1000", "--out", str(run))
    proc = subprocess.Popen([sys.executable, "-m", "dcct.cli", *argv], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        while not (run / "checkpoint.pt").exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.5)  # the step-0 checkpoint is renamed into place before the first step
        saved = (run / "checkpoint.pt").read_bytes()
        fill_disk(roomy_disk)
        _, err = proc.communicate(timeout=300)
    finally:
        proc.kill()
    lines = err.strip().splitlines()
    assert proc.returncode == 2, err
    assert lines[-1].startswith("error:") and "No space left on device" in lines[-1], err
    assert "Traceback" not in err and sum(line.startswith("error:") for line in lines) == 1, err
    assert (run / "checkpoint.pt").read_bytes() == saved
