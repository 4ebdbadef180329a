"""Tiny `dcct train` runs for the end-to-end tests: the sizes, the command line and its logs."""

from __future__ import annotations

import csv
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

IMAGE, CROP = 48, 44  # SVEA's 11-layer CNN needs at least 43 px
TINY = [
    "--preset",
    "cpu",
    "--image-size",
    str(IMAGE),
    "--crop-size",
    str(CROP),
    "--init-random-steps",
    "60",
    "--eval-every",
    "100",
    "--eval-episodes",
    "1",
    "--log-every",
    "20",
    "--checkpoint-every",
    "100",
    "--video-every",
    "0",
    "--pretrain-iters",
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
    "--encoder.svea-vit.embed-dim",
    "16",
    "--encoder.svea-vit.depth",
    "1",
    "--encoder.svea-vit.num-heads",
    "2",
    "--encoder.cnn-filters",
    "8",
    "--replay-capacity",
    "1000",
    "--quiet",
]


def record_demo_file(folder: Path) -> Path:
    """Two Reach demos at the tiny size, as the `demo_file` fixture of each module records them."""
    from dcct.data.demos import record_demos, save_demos

    demos = record_demos("reach", episodes=2, image_size=IMAGE, first_seed=3_000_000_000)
    return save_demos(demos, folder / "reach.npz")


def tiny(demo_file: Path, *extra: str) -> list[str]:
    return ["train", "--task", "reach", *TINY, "--demos", str(demo_file), *extra]


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "dcct.cli", *args], capture_output=True, text=True, timeout=600, cwd=cwd
    )


def eval_results(run: Path) -> list[tuple[str, ...]]:
    """A run's eval.csv without its clock columns (train_s, wall_s), which no two runs share."""
    return [(r["step"], r["success_last"], r["success_any"], r["mean_return"]) for r in rows(run / "eval.csv")]


def final_weights(run: Path) -> dict:
    """The actor's and critic's tensors in a run's latest checkpoint, by name."""
    from dcct.train.checkpoint import load_checkpoint

    agent = load_checkpoint(run / "checkpoint.pt")["agent"]
    return {f"{part}.{k}": v for part in ("actor", "critic") for k, v in agent[part].items()}


def same_weights(a: dict, b: dict) -> bool:
    import torch

    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@contextmanager
def mounted_tmpfs(folder: Path, size: str) -> Iterator[Path]:
    """A tmpfs of `size` (e.g. "256k") mounted at `folder`, for filling a disk; skips the test
    where mounting is not allowed (it needs root)."""
    import pytest

    folder.mkdir(parents=True, exist_ok=True)
    if subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)], capture_output=True
    ).returncode:
        pytest.skip("mounting a tmpfs needs root")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=False)


def fill_disk(disk: Path) -> None:
    """Write zeros into `disk`/filler until the disk is full."""
    import os

    fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        while os.write(fd, b"\0" * 65536):
            pass
    except OSError:
        pass
    finally:
        os.close(fd)
