"""One writer per run directory: an exclusive `flock` on ``RUN_DIR/.lock`` while a run trains.

The kernel drops the lock when its process exits, however it exits (SIGKILL included), so a lock
left by a killed run never blocks the next resume; the file itself stays, holding the last pid.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from dcct.errors import DcctError

LOCK_FILE = ".lock"


@contextmanager
def run_lock(run_dir: Path) -> Iterator[None]:
    """Hold `run_dir`'s lock for the block; refuse with a one-line error when a live run holds it."""
    path = run_dir / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise DcctError(
            f"cannot create the lock file {path} ({exc.strerror}); check that {run_dir} is writable"
        ) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            raise DcctError(
                f"{run_dir} is in use by a live dcct run (pid {holder}); wait for it to finish or stop it "
                "first (a second writer would corrupt its logs and checkpoints)"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)  # closing releases the lock
