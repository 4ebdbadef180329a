"""Training checkpoints: atomic save, checked load, and the RNG state that makes a resume exact.

A checkpoint is one ``torch.save`` file holding the caller's state dict plus a marker under
``"_meta"`` (``{"format": "dcct-checkpoint", "version": 1}``). `save_checkpoint` writes it to
``<path>.tmp``, fsyncs it, renames it onto `path` and fsyncs the directory, so a kill at any
moment leaves either the previous checkpoint or the new one under `path`, never a half file.
`load_checkpoint` refuses files without the marker and returns the state without it.
"""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dcct.errors import DcctError

FORMAT_NAME = "dcct-checkpoint"
FORMAT_VERSION = 1
META_KEY = "_meta"


def _fsync_dir(directory: Path) -> None:
    """Make a rename in `directory` durable (POSIX); a no-op where directories can't be opened."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return  # e.g. Windows: the rename is still atomic, only its durability is the OS's business
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def save_checkpoint(path: str | os.PathLike, state: dict[str, Any]) -> Path:
    """Write `state` (plus the format marker) to `path` atomically and durably; return the path.

    `state` may hold tensors, numpy arrays and picklable Python objects. The key ``"_meta"`` is
    reserved for the marker.
    """
    path = Path(path)
    if not isinstance(state, dict):
        raise DcctError(f"checkpoint {path}: state must be a dict, got {type(state).__name__}; pass a dict of named parts")
    if META_KEY in state:
        raise DcctError(f"checkpoint {path}: the key {META_KEY!r} is reserved for dcct's marker; rename that entry")
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = dict(state)
    payload[META_KEY] = {"format": FORMAT_NAME, "version": FORMAT_VERSION}
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        # Leave nothing half-written behind; the previous checkpoint at `path` is untouched.
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)
    return path


def load_checkpoint(path: str | os.PathLike, map_location: Any = "cpu") -> dict[str, Any]:
    """Load a checkpoint written by `save_checkpoint`; return its state without the ``"_meta"`` marker.

    This uses ``torch.load(weights_only=False)``: a trainer's state holds numpy arrays (replay
    buffer, RNG states) and plain Python objects (configs), which the restricted ``weights_only``
    unpickler refuses. Full unpickling can run code from the file, so load only checkpoints you
    wrote yourself.
    """
    path = Path(path)

    def fail(problem: str) -> DcctError:
        return DcctError(f"checkpoint {path}: {problem}")

    if not path.is_file():
        raise fail("not found; check the path, or start a new run instead of resuming")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as exc:  # a damaged pickle or zip can raise almost any exception type
        detail = str(exc).splitlines()[0] if str(exc) else ""
        raise fail(
            f"unreadable, truncated or corrupted ({type(exc).__name__}: {detail}); "
            "delete it to start over, or resume from an older run"
        ) from None
    meta = payload.get(META_KEY) if isinstance(payload, dict) else None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise fail("has no dcct checkpoint marker, so it is not a dcct checkpoint; point to the run's checkpoint file")
    if meta.get("version") != FORMAT_VERSION:
        raise fail(
            f"format version {meta.get('version')} is not supported (this dcct reads {FORMAT_VERSION}); "
            "resume it with the dcct that wrote it, or start a new run"
        )
    return {k: v for k, v in payload.items() if k != META_KEY}


def capture_rng_state() -> dict[str, Any]:
    """The state of every global RNG training uses: Python, NumPy, torch CPU and each CUDA device."""
    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
    }


def restore_rng_state(state: dict[str, Any]) -> None:
    """Put back what `capture_rng_state` returned.

    CUDA states are restored for the devices both the checkpoint and this machine have; a state
    saved without CUDA leaves the CUDA generators alone, and one saved with CUDA is skipped on a
    machine without it (such a resume cannot be bit-exact anyway).
    """
    missing = [k for k in ("python", "numpy", "torch") if k not in state]
    if missing:
        raise DcctError(f"RNG state lacks {missing[0]!r}; pass what capture_rng_state() returned")
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    # torch wants a CPU ByteTensor; a checkpoint loaded with map_location="cuda" would move it.
    torch.set_rng_state(state["torch"].cpu())
    cuda_states = state.get("cuda")
    if cuda_states and torch.cuda.is_available():
        for device, cuda_state in enumerate(cuda_states[: torch.cuda.device_count()]):
            torch.cuda.set_rng_state(cuda_state.cpu(), device)
