"""One cell of a sweep, as a Ray task runs it: `dcct train` in a subprocess, started or resumed,
restarted when it is killed, and reported by its exit status and its error line.

Whether a cell starts or resumes is decided when the task runs, not when it is queued, so a task
that Ray runs again after its worker died resumes the cell from its last checkpoint. The child
`dcct train` dies with the worker that started it (``PR_SET_PDEATHSIG`` on Linux, see
`die_with_parent_if_asked`), so that no orphan keeps the run locked, and the restarted task can
resume it at once.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dcct.files import write_text_whole
from dcct.train.run_dir import run_status

STOPPED_BEFORE_START = -1000
"""What a task returns when the sweep was stopped before its run began."""
RESTARTS = 3
"""How often a task starts its cell again after the child was killed by a signal it did not send."""
PARENT_ENV = "DCCT_EXIT_WITH_PARENT"
"""Set to the parent's pid, it makes `dcct` exit when that process dies (`die_with_parent_if_asked`)."""
FULL_BELOW = 1 << 20
"""A failed run whose disk has less than this free failed for want of space."""
_FULL_DISK = tuple(os.strerror(code) for code in (errno.ENOSPC, errno.EDQUOT))


def die_with_parent_if_asked() -> None:
    """When `PARENT_ENV` names this process's parent, have the kernel kill this process when the parent
    dies (Linux; elsewhere nothing happens). Called first thing by `dcct.cli.main`."""
    parent = os.environ.get(PARENT_ENV)
    if not parent or not sys.platform.startswith("linux"):
        return
    import ctypes

    pr_set_pdeathsig = 1
    try:
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL)
    except (OSError, AttributeError):
        return
    if str(os.getppid()) != parent:  # the parent died before the prctl took hold
        os._exit(137)


@dataclass(frozen=True)
class CellJob:
    """What a Ray task needs to run one cell: where it lives and how `dcct train` is called."""

    name: str
    run_dir: Path
    config: dict[str, Any]
    """The resolved config, written to `config_file` when the cell starts."""
    config_file: Path
    log_file: Path
    device: str
    threads: int
    storage: str | None
    """The sweep's --storage; the run's copy is ``storage/runs/NAME``."""

    @property
    def run_storage(self) -> str | None:
        return None if self.storage is None else f"{self.storage.rstrip('/')}/runs"

    def started(self) -> bool:
        """Whether the cell has begun, here or in the store: then it resumes."""
        if run_status(self.run_dir) != "new":
            return True
        if self.run_storage is None:
            return False
        from dcct.train.run_store import RunStore

        return RunStore(self.run_storage, self.name).holds_run()

    def argv(self) -> list[str]:
        """The `dcct train` command line that starts or resumes the cell, decided now."""
        dcct = [sys.executable, "-m", "dcct.cli", "train"]
        storage = [] if self.run_storage is None else ["--storage", self.run_storage]
        if self.started():
            return [*dcct, "--resume", str(self.run_dir), "--device", self.device, "--quiet", *storage]
        self.config_file.parent.mkdir(parents=True, exist_ok=True)
        write_text_whole(self.config_file, json.dumps(self.config, indent=2) + "\n")
        return [*dcct, "--config", str(self.config_file), "--out", str(self.run_dir), "--quiet", *storage]


@dataclass(frozen=True)
class CellResult:
    name: str
    status: int
    """`dcct train`'s exit status (`STOPPED_BEFORE_START` when it never started)."""
    error: str | None
    """The last ``error:`` line of its output, when it failed."""
    restarts: int = 0
    disk_free: int | None = None
    """Bytes free on the run's disk when it failed (its error line may not have reached a full disk)."""

    @property
    def full_disk(self) -> bool:
        said = self.error is not None and any(reason in self.error for reason in _FULL_DISK)
        return said or (
            self.status not in (0, STOPPED_BEFORE_START) and self.disk_free is not None and self.disk_free < FULL_BELOW
        )


def last_error_line(log_file: Path) -> str | None:
    try:
        with open(log_file, "rb") as f:
            f.seek(max(0, os.fstat(f.fileno()).st_size - 65536))
            lines = f.read().decode(errors="replace").splitlines()
    except OSError:
        return None
    errors = [line for line in lines if line.startswith("error:")]
    return errors[-1] if errors else None


def _run_once(job: CellJob, env: dict[str, str], stop_file: str) -> int:
    argv = job.argv()
    with open(job.log_file, "a") as log:
        log.write(f"$ {' '.join(argv)}\n")
        log.flush()
        proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env)
        try:
            while not os.path.exists(stop_file):
                try:
                    return proc.wait(timeout=0.5)
                except subprocess.TimeoutExpired:
                    continue
        except KeyboardInterrupt:
            pass
        proc.send_signal(signal.SIGINT)  # `dcct train` saves a checkpoint and exits
        try:
            return proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            return proc.wait()


def run_cell(job: CellJob, stop_file: str) -> CellResult:
    """Run one cell to its end (a Ray task's body). When the sweep asks it to stop (`stop_file` appears,
    on the sweep directory, which every node sees), the child gets SIGINT, saves a checkpoint and
    exits. A child killed by a signal from elsewhere is resumed, up to `RESTARTS` times."""
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    # One run per `threads` cores: without this, torch starts a thread per core. Mesa's software
    # renderer already keeps to the calling thread (dcct.envs.gl).
    env.update(OMP_NUM_THREADS=str(job.threads), MKL_NUM_THREADS=str(job.threads), **{PARENT_ENV: str(os.getpid())})
    if os.path.exists(stop_file):
        return CellResult(job.name, STOPPED_BEFORE_START, None)
    job.log_file.parent.mkdir(parents=True, exist_ok=True)
    restarts = 0
    while True:
        status = _run_once(job, env, stop_file)
        if status >= 0 or os.path.exists(stop_file) or restarts == RESTARTS:
            break
        restarts += 1
        with open(job.log_file, "a") as log:
            log.write(f"[sweep] dcct train was killed by signal {-status}; resuming it (restart {restarts})\n")
    if job.storage is not None:
        _store_log(job)
    if status == 0:
        return CellResult(job.name, status, None, restarts)
    try:
        free: int | None = shutil.disk_usage(job.run_dir if job.run_dir.exists() else job.log_file.parent).free
    except OSError:
        free = None
    return CellResult(job.name, status, last_error_line(job.log_file), restarts, free)


def _store_log(job: CellJob) -> None:
    from dcct.experiments.sweep_store import SweepStore

    try:
        SweepStore(str(job.storage)).put(job.log_file, f"logs/{job.log_file.name}")
    except Exception as exc:  # the run itself is stored; its log is a convenience
        with open(job.log_file, "a") as log:
            log.write(f"[sweep] warning: this log was not copied to --storage ({exc})\n")
