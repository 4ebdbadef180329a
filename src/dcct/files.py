"""How dcct writes files: whole, through a private temporary, and with one error for a failed write.

Every file is written to a temporary made by `tempfile.mkstemp` in the target's folder (created with
``O_CREAT | O_EXCL``, so a symlink or another writer's file planted at a fixed name is never
followed or shared), synced, and renamed onto the target in one step. A reader, or a crash, sees
the old file or the new one, never part of one; a symlink at the target is replaced, not followed.
An `OSError` on the way becomes a `StorageError`, one line naming the file, the reason and the fix.
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from dcct.errors import DcctError

_UMASK = os.umask(0o022)
os.umask(_UMASK)

_FIXES = {
    errno.ENOSPC: "free space there or choose another folder",
    errno.EDQUOT: "free space there or choose another folder",
    errno.EFBIG: "the file is larger than this file system or ulimit allows; choose another folder",
    errno.EROFS: "the file system is read-only; choose a writable folder",
    errno.EACCES: "check the folder's permissions or choose another folder",
    errno.EPERM: "check the folder's permissions or choose another folder",
    errno.EISDIR: "a folder is in the way; name a file",
    errno.ENOTDIR: "a part of the path is a file, not a folder; fix the path",
    errno.ENOENT: "its folder does not exist; create it first",
    errno.ELOOP: "a symlink is in the way; remove it",
    errno.EEXIST: "a file is in the way; remove it",
}


class StorageError(DcctError):
    """A file could not be written (full, read-only or forbidden disk, a folder in the way)."""


def os_error_reason(exc: OSError) -> str:
    """`exc`'s reason and the fix, e.g. ``No space left on device; free space there ...``."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    fix = _FIXES.get(exc.errno or 0, "check the path and the disk")
    return f"{reason}; {fix}"


def storage_error(exc: OSError, path: str | os.PathLike[str] | None = None, what: str = "") -> StorageError:
    """The one-line `StorageError` for `exc`, raised while writing `path` (`what` names the file's role)."""
    where = path if path is not None else exc.filename
    name = f"{what} {where}" if what else str(where if where is not None else "a file")
    return StorageError(f"could not write {name.strip()} ({os_error_reason(exc)})")


@contextmanager
def writing(path: str | os.PathLike[str], what: str = "") -> Iterator[None]:
    """Turn an `OSError` raised in the block into `storage_error` for `path`."""
    try:
        yield
    except OSError as exc:
        raise storage_error(exc, path, what) from None


def new_temporary(path: Path, suffix: str = ".tmp") -> tuple[int, Path]:
    """A new, private, empty file beside `path` (``.NAME.XXXXXXXX<suffix>``), open for writing."""
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; a result file gets the usual mode
    return fd, Path(name)


def temporaries(path: Path, suffix: str = ".tmp") -> list[Path]:
    """Temporaries of `path` that a killed writer left behind (only its own writer may remove them)."""
    return [p for p in path.parent.glob(f".{path.name}.*{suffix}") if not p.is_symlink() and p.is_file()]


def sync_dir(directory: Path) -> None:
    """Make a rename in `directory` durable (POSIX); a no-op where directories can't be opened."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _sync_path(tmp: Path) -> None:
    fd = os.open(tmp, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def replacing(path: str | os.PathLike[str], suffix: str = ".tmp") -> Iterator[Path]:
    """A fresh private temporary beside `path` (its name ends in `suffix`), for a writer that takes a
    path (ffmpeg, safetensors, onnx); when the block ends without an error the temporary is synced
    and replaces `path` in one rename, otherwise it is removed. OSErrors become `StorageError`."""
    path = Path(path)
    with writing(path):
        fd, tmp = new_temporary(path, suffix)
        os.close(fd)
    try:
        with writing(path):
            yield tmp
            _sync_path(tmp)
            os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    sync_dir(path.parent)


@contextmanager
def open_replacing(path: str | os.PathLike[str], text: bool = False, suffix: str = ".tmp") -> Iterator[IO[Any]]:
    """`replacing`, but the block writes to an open file (binary, or text with `text`), the temporary's
    own descriptor, so nothing is opened by name."""
    path = Path(path)
    with writing(path):
        fd, tmp = new_temporary(path, suffix)
    f: IO[Any] = os.fdopen(fd, "w", newline="") if text else os.fdopen(fd, "wb")
    try:
        with writing(path), f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        with writing(path):
            os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    sync_dir(path.parent)


def write_text_whole(path: str | os.PathLike[str], text: str) -> None:
    """Write `text` to `path` through `open_replacing`, synced to disk before the rename."""
    with open_replacing(path, text=True) as f:
        f.write(text)


def write_bytes_whole(path: str | os.PathLike[str], data: bytes) -> None:
    """Write `data` to `path` through `open_replacing`, synced to disk before the rename."""
    with open_replacing(path) as f:
        f.write(data)


def open_append(path: str | os.PathLike[str]) -> IO[str]:
    """`path` opened for appending text, refusing to follow a symlink there (`StorageError`)."""
    path = Path(path)
    with writing(path):
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
        return os.fdopen(fd, "a", newline="")


def check_output_file(path: str | os.PathLike[str] | None, what: str = "--out") -> None:
    """Refuse, before any work, an output file that could not be written: a folder at `path`, a file
    where a folder should be, or a read-only or forbidden folder (None: no output asked for)."""
    if path is None:
        return
    path = Path(path)
    if path.is_dir():
        raise StorageError(f"{what} {path} is a folder; name a file in it instead")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise StorageError(f"{what} {path}: {folder} is a file, not a folder; fix the path")
    if folder != path.parent:  # created when written; the nearest existing folder must take it
        if not os.access(folder, os.W_OK | os.X_OK):
            raise StorageError(f"{what} {path}: cannot create folders in {folder} (not writable); choose another path")
        return
    with writing(path, what):
        fd, probe = new_temporary(path)
        os.close(fd)
        probe.unlink()
