"""One writer per run directory: an exclusive `flock` on the run directory itself while a run trains.

The lock is taken on the directory's own descriptor, which deleting or replacing a file inside it
cannot undo. ``RUN_DIR/.lock`` is locked too (what dcct before this lock took, so that an older
dcct and this one still exclude each other) and holds the pid of the holder, for the message. The
kernel drops both locks when the process exits, however it exits (SIGKILL included), so a lock left
by a killed run never blocks the next resume.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

from dcct.errors import DcctError
from dcct.files import os_error_reason

LOCK_FILE = ".lock"
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


def _holder(run_dir: Path) -> str:
    try:
        fd = os.open(run_dir / LOCK_FILE, os.O_RDONLY | _NOFOLLOW)
    except OSError:
        return "unknown"
    try:
        return os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
    finally:
        os.close(fd)


def _in_use(run_dir: Path) -> DcctError:
    return DcctError(
        f"{run_dir} is in use by a live dcct run (pid {_holder(run_dir)}); wait for it to finish or stop it "
        "first (a second writer would corrupt its logs and checkpoints)"
    )


def _open(path: Path, flags: int, what: str) -> int:
    try:
        return os.open(path, flags | _NOFOLLOW, 0o644)
    except OSError as exc:
        raise DcctError(f"cannot open {what} {path} ({os_error_reason(exc)})") from None


def _lock(fd: int, run_dir: Path) -> None:
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise _in_use(run_dir) from None


@contextmanager
def run_lock(run_dir: Path) -> Iterator[None]:
    """Hold `run_dir`'s lock for the block; refuse with a one-line error when a live run holds it."""
    with ExitStack() as stack:
        directory = _open(run_dir, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0), "the run directory")
        stack.callback(os.close, directory)  # closing releases the lock
        _lock(directory, run_dir)
        fd = _open(run_dir / LOCK_FILE, os.O_RDWR | os.O_CREAT, "the lock file")
        stack.callback(os.close, fd)
        _lock(fd, run_dir)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
