"""A sweep's durable copy (``dcct sweep --storage URI``): the sweep directory's layout, kept in URI.

``URI/sweep.json``, ``URI/outcome.json`` and ``URI/logs/NAME.log`` are copied whole by the driver
and the tasks; ``URI/runs/NAME/`` is each run's `dcct.train.run_store.RunStore`, which `dcct train
--storage URI/runs` updates at every checkpoint. A sweep started again, on this machine or on a new
one, takes the status of each cell from the local directory or the store, whichever is further on:
finished cells are copied back, not run again, and interrupted ones resume from the stored copy.
"""

from __future__ import annotations

from pathlib import Path

from dcct.train.run_dir import run_status
from dcct.train.run_store import RunStore, StoredFolder

_ORDER = {"new": 0, "interrupted": 1, "finished": 2}


class SweepStore(StoredFolder):
    """The stored copy of one sweep directory."""

    def __init__(self, uri: str):
        super().__init__(uri, f"--storage {uri}")
        self.uri = uri

    def run(self, name: str) -> RunStore:
        return RunStore(f"{self.uri.rstrip('/')}/runs", name)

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
