"""Checks that a run directory can take what the run will write, before the run starts."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from dcct.errors import DcctError
from dcct.files import new_temporary, os_error_reason

PROBE_FILE = ".write-probe"
#: Written, fsynced and removed before training: a directory that cannot take this is full or read-only.
PROBE_BYTES = 1 << 20
#: Checkpoints on disk at the worst moment: latest and previous, and the next one being written.
CHECKPOINTS_AT_PEAK = 3


def make_run_dir(run_dir: Path) -> None:
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DcctError(f"cannot create --out {run_dir} ({os_error_reason(exc)})") from None


def check_writable(run_dir: Path) -> None:
    """Write, fsync and remove `PROBE_BYTES` in `run_dir`: fail now, not hours in, on a full or read-only disk.

    The probe is a private temporary (``.write-probe.XXXXXXXX.tmp``), so a symlink planted in the
    run directory is never written through."""
    probe: Path | None = None
    try:
        fd, probe = new_temporary(run_dir / PROBE_FILE)
        with os.fdopen(fd, "wb") as f:
            f.write(b"\0" * PROBE_BYTES)
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise DcctError(f"--out {run_dir} is not writable ({os_error_reason(exc)})") from None
    finally:
        if probe is not None:
            try:
                probe.unlink(missing_ok=True)
            except OSError:
                pass


def _gb(n: float) -> str:
    return f"{n / 1e9:.2f} GB" if n >= 1e8 else f"{n / 1e6:.1f} MB"


def check_free_space(run_dir: Path, checkpoint_bytes: int, existing: list[Path]) -> None:
    """Refuse to start when the disk cannot hold `CHECKPOINTS_AT_PEAK` checkpoints of the final size
    (`checkpoint_bytes`); `existing` checkpoint files will be replaced, so their space counts as free."""
    held = sum(p.stat().st_size for p in existing if p.is_file())
    needed = CHECKPOINTS_AT_PEAK * checkpoint_bytes - held
    free = shutil.disk_usage(run_dir).free
    if needed > free:
        raise DcctError(
            f"--out {run_dir} has {_gb(free)} free, but this run's checkpoints need about {_gb(needed)} more "
            f"({CHECKPOINTS_AT_PEAK} x {_gb(checkpoint_bytes)}: latest, previous and one being written); free space, "
            "lower --replay-capacity, or choose another --out"
        )
