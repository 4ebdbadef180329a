"""Files written whole: a reader, or a crash, sees the old file or the new one, never part of one."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def replacing(path: Path, tmp_name: str | None = None) -> Iterator[Path]:
    """A temporary path beside `path` (`tmp_name`, default NAME.tmp) to write; when the block ends
    without an error it replaces `path` in one rename, otherwise it is removed."""
    tmp = path.with_name(tmp_name or path.name + ".tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_whole(path: Path, text: str) -> None:
    """Write `text` to `path` through `replacing`, synced to disk before the rename."""
    with replacing(path) as tmp, open(tmp, "w", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
