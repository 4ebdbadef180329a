"""Training checkpoints: atomic save, safe load, the previous checkpoint, and the RNG state of a resume.

A checkpoint is one ``torch.save`` file holding the caller's state dict plus a marker under
``"_meta"`` (``{"format": "dcct-checkpoint", "version": 3, "dcct": VERSION, "sha256": HEX}``).
``sha256`` is the digest of the payload (every tensor's dtype, shape and bytes, every key and value;
`dcct.train.checkpoint_payload`), checked on load, because torch does not check its zip members'
CRCs: a flipped byte would otherwise load as a silently wrong weight. Version 2 files (before the
digest) load unchecked. Every floating-point tensor must be finite on load. It holds tensors,
numbers, strings, None and plain containers only, so it loads with
``torch.load(weights_only=True)``, which never runs code from the file. NumPy arrays are stored as
tensors under a one-key dict ``{"__ndarray__": tensor}`` and come back as arrays; NumPy scalars are
stored as Python numbers.

`save_checkpoint` writes a private temporary (``.checkpoint.pt.XXXXXXXX.tmp``, made with
``O_EXCL``, so a planted symlink is never followed), fsyncs it, moves the current ``<path>`` to the previous
slot (``checkpoint.prev.pt`` beside ``checkpoint.pt``), renames the new file onto `path` and fsyncs
the directory. A kill or a failed write at any moment leaves a whole checkpoint behind.
`load_checkpoint` reads one file; `load_latest` falls back to the previous one when the latest is
damaged (unreadable, failing its digest, or non-finite), with a warning that names both.
"""

from __future__ import annotations

import os
import pickletools
import random
import re
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
import torch

from dcct.errors import DcctError
from dcct.files import new_temporary, sync_dir, temporaries
from dcct.train.checkpoint_payload import META_KEY, from_safe, non_finite, payload_digest, to_safe
from dcct.version import __version__

FORMAT_NAME = "dcct-checkpoint"
FORMAT_VERSION = 3
#: Versions this dcct reads: 2 has no digest (it loads unchecked), 3 must carry one.
READABLE_VERSIONS = (2, 3)
#: Format 1 (the first dcct 0.1.0 checkpoints) pickled NumPy objects, which safe loading refuses.
LAST_UNSAFE_FORMAT = 1


class UnsafeCheckpointError(DcctError):
    """The file holds objects beyond tensors, numbers, strings and containers; it is refused unread."""


class DamagedCheckpointError(DcctError):
    """The file does not hold what dcct wrote: unreadable, truncated, failing its digest, or non-finite."""


class CheckpointWriteError(DcctError):
    """A checkpoint could not be written; the previous one is untouched."""


def previous_path(path: str | os.PathLike[str]) -> Path:
    """Where the checkpoint before `path` is kept: ``checkpoint.pt`` -> ``checkpoint.prev.pt``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.prev{path.suffix}")


class _Writer:
    """A file for torch.save that keeps the first OSError a write raised (torch replaces it with its own)."""

    def __init__(self, f: IO[bytes]):
        self.f = f
        self.error: OSError | None = None

    def write(self, data: bytes) -> int:
        try:
            return self.f.write(data)
        except OSError as exc:
            self.error = self.error or exc
            raise

    def flush(self) -> None:
        self.f.flush()


def save_checkpoint(path: str | os.PathLike[str], state: dict[str, Any], keep_previous: bool = True) -> Path:
    """Write `state` (plus the format marker) to `path` atomically and durably; return the path.

    `state` may hold tensors, NumPy arrays, numbers, strings, None, lists, tuples and dicts. The key
    ``"_meta"`` is reserved for the marker. With `keep_previous` the checkpoint that was at `path`
    becomes `previous_path(path)`; without it (the one at `path` is known to be damaged) it is replaced.
    A failed write raises `CheckpointWriteError` and leaves both files as they were.
    """
    path = Path(path)
    payload = _marked_payload(path, state)
    tmp: Path | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        for stale in temporaries(path):  # left by a killed write; the run lock makes this the only writer
            stale.unlink(missing_ok=True)
        fd, tmp = new_temporary(path)
        _write_payload(fd, payload)
        if keep_previous and path.exists():
            os.replace(path, previous_path(path))
        os.replace(tmp, path)
    except (OSError, RuntimeError) as exc:  # torch.save reports a failed write as a RuntimeError
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise _write_error(path, exc) from None
    except BaseException:
        # A kill or Ctrl-C mid-write: leave nothing half-written; the checkpoint at `path` is untouched.
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise
    sync_dir(path.parent)
    return path


def _marked_payload(path: Path, state: dict[str, Any]) -> dict[str, Any]:
    """`state` made safe to load (`to_safe`), with the format marker and its digest under ``"_meta"``."""
    if not isinstance(state, dict):
        raise DcctError(
            f"checkpoint {path}: state must be a dict, got {type(state).__name__}; pass a dict of named parts"
        )
    if META_KEY in state:
        raise DcctError(f"checkpoint {path}: the key {META_KEY!r} is reserved for dcct's marker; rename that entry")
    payload: dict[str, Any] = to_safe(dict(state), "checkpoint")
    payload[META_KEY] = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "dcct": __version__,
        "sha256": payload_digest(payload),
    }
    return payload


def _write_payload(fd: int, payload: dict[str, Any]) -> None:
    """`torch.save` the payload into the open file `fd`, flushed and fsynced; a failed write raises its OSError."""
    with os.fdopen(fd, "wb") as f:
        writer = _Writer(f)
        try:
            torch.save(payload, writer)  # type: ignore[arg-type]  # any object with write(); torch types it as IO
        except RuntimeError:
            if writer.error is not None:  # torch reports a failed write without its errno
                raise writer.error from None
            raise
        f.flush()
        os.fsync(f.fileno())


def _write_error(path: Path, exc: OSError | RuntimeError) -> CheckpointWriteError:
    """The one-line error of a failed write of `path`: why, and which checkpoints are untouched."""
    reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc).splitlines()[0]
    kept = [str(p) for p in (path, previous_path(path)) if p.is_file()]
    return CheckpointWriteError(
        f"could not write checkpoint {path} ({reason}); "
        + (
            f"{' and '.join(kept)} {'is' if len(kept) == 1 else 'are'} untouched"
            if kept
            else "no earlier checkpoint exists"
        )
        + "; free space or fix permissions, then resume with `dcct train --resume`"
    )


def _pickle_bytes(path: Path) -> bytes | None:
    """The pickle stream of a torch zip file, or of a legacy plain-pickle file; read, never run."""
    try:
        if zipfile.is_zipfile(path):
            with zipfile.ZipFile(path) as archive:
                name = next((n for n in archive.namelist() if n.endswith("data.pkl")), None)
                return archive.read(name) if name else None
        return path.read_bytes()
    except (OSError, zipfile.BadZipFile, KeyError):
        return None


def _unsafe_format_version(path: Path) -> int | None:
    """The format version of an old dcct checkpoint at `path`, found by reading its pickle's opcodes
    (pickletools only parses; nothing is unpickled); None when the file is not one."""
    data = _pickle_bytes(path)
    if data is None:
        return None
    previous: list[Any] = []
    try:
        for opcode, arg, _ in pickletools.genops(data):
            if "UNICODE" in opcode.name or "INT" in opcode.name or opcode.name.startswith("LONG1"):
                previous.append(arg)
                # the marker pickles as ... "format", "dcct-checkpoint", "version", N
                if len(previous) >= 4 and previous[-4:-1] == ["format", FORMAT_NAME, "version"]:
                    return previous[-1] if isinstance(previous[-1], int) else None
    except Exception:  # a damaged stream; what was read so far had no marker
        return None
    return None


def _reason(text: str) -> str:
    """The informative line of a load error (torch's weights-only errors open with a generic banner)."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    banner = ("Weights only load failed", "Please file an issue", "Check the documentation")
    useful = [line for line in lines if not line.startswith(banner)]
    return (useful or lines or [""])[0]


def load_checkpoint(path: str | os.PathLike[str], map_location: Any = "cpu") -> dict[str, Any]:
    """Load a checkpoint written by `save_checkpoint`; return its state without the ``"_meta"`` marker.

    ``torch.load(weights_only=True)``: a file that holds anything beyond tensors, numbers, strings
    and containers is refused (`UnsafeCheckpointError`) without running any of it.
    """
    path = Path(path)
    if not path.exists():
        raise _failure(path, "not found; check the path, or start a new run instead of resuming")
    if not path.is_file():
        raise _failure(path, "is not a file; point to a checkpoint file or its run directory")
    payload = _read_payload(path, map_location)
    _check_payload(path, payload)
    state: dict[str, Any] = from_safe({k: v for k, v in payload.items() if k != META_KEY})
    return state


def _failure(path: Path, problem: str, kind: type[DcctError] = DcctError) -> DcctError:
    return kind(f"checkpoint {path}: {problem}")


def _read_payload(path: Path, map_location: Any) -> Any:
    """What ``torch.load(weights_only=True)`` reads from `path`; a refused or unreadable file raises
    `UnsafeCheckpointError` or `DamagedCheckpointError`."""
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # a damaged pickle or zip can raise almost any exception type
        text = str(exc)
        called = re.search(r"unsupported global:? (?:GLOBAL )?([\w.]+)", text, re.IGNORECASE)
        if called:  # the file names a Python callable: what a code payload needs
            version = _unsafe_format_version(path)
            if version is not None and version <= LAST_UNSAFE_FORMAT:
                raise _failure(
                    path,
                    f"was written by dcct 0.1.0 in checkpoint format {version}, "
                    "which safe loading cannot read; resume or evaluate it with that dcct, or start a new run",
                    UnsafeCheckpointError,
                ) from None
            raise _failure(
                path,
                f"refused: it holds more than tensors, numbers, strings and containers "
                f"(it calls {called.group(1)}), so loading it could run code; "
                "load only checkpoints written by dcct",
                UnsafeCheckpointError,
            ) from None
        raise _failure(
            path,
            f"unreadable, truncated or corrupted ({type(exc).__name__}: {_reason(text)}); "
            "delete it to start over, or resume from an older run",
            DamagedCheckpointError,
        ) from None


def _check_payload(path: Path, payload: Any) -> None:
    """Refuse a loaded payload without dcct's marker, of a format this dcct does not read, failing its
    digest, or holding a non-finite value."""
    meta = payload.get(META_KEY) if isinstance(payload, dict) else None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise _failure(
            path, "has no dcct checkpoint marker, so it is not a dcct checkpoint; point to the run's checkpoint file"
        )
    if meta.get("version") not in READABLE_VERSIONS:
        raise _failure(
            path,
            f"format version {meta.get('version')} is not supported (this dcct reads "
            f"{', '.join(map(str, READABLE_VERSIONS))}); resume it with the dcct that wrote it, or start a new run",
        )
    stored = meta.get("sha256")
    if stored is not None or meta.get("version") != 2:
        found = payload_digest(payload)
        if stored != found:
            raise _failure(
                path,
                f"corrupted: its contents fail the checksum written with them (sha256 {str(stored)[:12]}..., "
                f"found {found[:12]}...); delete it to start over, or resume from an older run",
                DamagedCheckpointError,
            )
    bad = non_finite({k: v for k, v in payload.items() if k != META_KEY})
    if bad:
        raise _failure(
            path,
            f"non-finite: {bad} holds NaN or infinite values, so its networks cannot act or train; "
            "use an earlier checkpoint, or start a new run",
            DamagedCheckpointError,
        )


def load_latest(
    path: str | os.PathLike[str],
    map_location: Any = "cpu",
    check: Callable[[dict[str, Any], Path], None] | None = None,
) -> tuple[dict[str, Any], Path]:
    """Load the checkpoint at `path`, or, when that one is missing or damaged, the previous one.

    Returns the state and the file it came from. Falling back prints a warning naming both files.
    `check(state, file)` may refuse a whole file's content by raising `DamagedCheckpointError`
    (`dcct.train.checkpoint_content`); that counts as damage too. A refused unsafe file is not a
    damaged one: that error is raised, not fallen back from.
    """
    path = Path(path)
    previous = previous_path(path)

    def load(file: Path) -> dict[str, Any]:
        state = load_checkpoint(file, map_location)
        if check is not None:
            check(state, file)
        return state

    try:
        return load(path), path
    except UnsafeCheckpointError:
        raise
    except DcctError as exc:
        if not previous.is_file():
            raise
        reason = str(exc).removeprefix(f"checkpoint {path}: ")
        try:
            state = load(previous)
        except UnsafeCheckpointError:
            raise
        except DcctError as previous_exc:
            raise type(previous_exc)(
                f"checkpoint {path}: {reason.split(';')[0]}, and the previous one "
                f"{str(previous_exc).removeprefix('checkpoint ')}"
            ) from None
        print(
            f"warning: {path} {reason.split(';')[0]}; using the previous checkpoint {previous} instead", file=sys.stderr
        )
        return state, previous


def capture_rng_state() -> dict[str, Any]:
    """The state of every global RNG training uses: Python, NumPy, torch CPU and each CUDA device."""
    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
    }


def restore_rng_state(state: dict[str, Any]) -> None:
    """Put back what `capture_rng_state` returned (possibly through a checkpoint, which keeps
    tuples, arrays and tensors as they were).

    CUDA states are restored for the devices both the checkpoint and this machine have; a state
    saved without CUDA leaves the CUDA generators alone, and one saved with CUDA is skipped on a
    machine without it (such a resume cannot be bit-exact anyway).
    """
    missing = [k for k in ("python", "numpy", "torch") if k not in state]
    if missing:
        raise DcctError(f"RNG state lacks {missing[0]!r}; pass what capture_rng_state() returned")
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    np.random.set_state(tuple(state["numpy"]))
    # torch wants a CPU ByteTensor; a checkpoint loaded with map_location="cuda" would move it.
    torch.set_rng_state(state["torch"].cpu())
    cuda_states = state.get("cuda")
    if cuda_states and torch.cuda.is_available():
        for device, cuda_state in enumerate(cuda_states[: torch.cuda.device_count()]):
            torch.cuda.set_rng_state(cuda_state.cpu(), device)
