"""A sweep's durable copy (``dcct sweep --storage URI``): the sweep directory's layout, kept in URI.

``URI/sweep.json``, ``URI/outcome.json`` and ``URI/logs/NAME.log`` are copied whole by the driver
and the tasks; ``URI/runs/NAME/`` is each run's `dcct.train.run_store.RunStore`, which `dcct train
--storage URI/runs` updates at every checkpoint. A sweep started again, on this machine or on a new
one, takes the status of each cell from the local directory or the store, whichever is further on:
finished cells are copied back, not run again, and interrupted ones resume from the stored copy.
"""

from __future__ import annotations

import posixpath
from pathlib import Path

from dcct.errors import DcctError
from dcct.files import replacing
from dcct.train.run_dir import run_status
from dcct.train.run_store import RunStore, open_file_system

_ORDER = {"new": 0, "interrupted": 1, "finished": 2}


class SweepStore:
    """The stored copy of one sweep directory."""

    def __init__(self, uri: str):
        self.uri = uri
        self.fs, self.root = open_file_system(uri)

    def _path(self, relative: str) -> str:
        return posixpath.join(self.root, relative)

    def _fail(self, doing: str, exc: Exception) -> DcctError:
        text = str(exc).strip()
        reason = getattr(exc, "strerror", None) or (text.splitlines()[0] if text else type(exc).__name__)
        return DcctError(f"cannot {doing} --storage {self.uri} ({reason}); check that it is reachable and writable")

    def run(self, name: str) -> RunStore:
        return RunStore(f"{self.uri.rstrip('/')}/runs", name)

    def has(self, relative: str) -> bool:
        try:
            self.fs.invalidate_cache()
            return bool(self.fs.exists(self._path(relative)))
        except Exception as exc:
            raise self._fail("read", exc) from None

    def put(self, local: Path, relative: str) -> None:
        """Copy `local` to `relative`, whole: to a partial name first, then renamed into place."""
        target = self._path(relative)
        partial = posixpath.join(posixpath.dirname(target), f".{posixpath.basename(target)}.partial")
        try:
            self.fs.makedirs(posixpath.dirname(target), exist_ok=True)
            self.fs.put_file(str(local), partial)
            self.fs.mv(partial, target)
        except Exception as exc:
            raise self._fail("write", exc) from None

    def get(self, relative: str, local: Path) -> None:
        try:
            local.parent.mkdir(parents=True, exist_ok=True)
            with replacing(local) as tmp:
                self.fs.get_file(self._path(relative), str(tmp))
        except DcctError:
            raise
        except Exception as exc:
            raise self._fail("read", exc) from None

    def cell_status(self, name: str, run_dir: Path) -> str:
        """The further on of the local run's status and the stored one's."""
        local = run_status(run_dir)
        if local == "finished":
            return local
        stored = self.run(name)
        remote = "finished" if stored.finished() else "interrupted" if stored.holds_run() else "new"
        return max(local, remote, key=_ORDER.__getitem__)

    def bring_finished(self, name: str, run_dir: Path, log_file: Path) -> None:
        """Copy a cell that finished elsewhere into the local sweep directory, for `dcct report`."""
        if run_status(run_dir) == "finished":
            return
        self.run(name).pull(run_dir)
        relative = f"logs/{log_file.name}"
        if self.has(relative):
            self.get(relative, log_file)
