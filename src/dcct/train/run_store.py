"""A run's durable copy: ``--storage URI`` keeps each run directory where a lost machine cannot take it.

The copy of the run directory ``D`` lives at ``URI/<D's name>/``. ``URI`` is a local path, a
mounted network file system, or any URL fsspec opens (``s3://bucket/dcct`` with s3fs installed,
``gs://`` with gcsfs, ...); credentials and endpoints come from the file system's usual
environment (for S3: ``AWS_*`` variables, ``AWS_ENDPOINT_URL`` for a server of one's own).

`RunStore.push` runs after every checkpoint and once more at the end of the run. It copies, in
this order:

1. the logs and everything else in the run directory that changed since the last push (eval.csv,
   train.csv, config.json, tb/, videos/, ...);
2. the checkpoint: whole, to ``.checkpoint.pt.partial``; then the stored ``checkpoint.pt`` becomes
   ``checkpoint.prev.pt`` and the partial copy is renamed onto ``checkpoint.pt``;
3. ``stored.json``, the step of that checkpoint; then ``summary.json``.

Every file goes to a ``.partial`` name first and is renamed into place (on object stores, one PUT
is whole anyway), so a copy cut short never replaces a whole file. Logs go before the checkpoint:
if a push is cut between them, the stored logs run past the stored checkpoint, and a resume drops
the extra rows as it does after any kill. ``summary.json`` goes last, so a stored run that reads
"finished" holds its final checkpoint.

`RunStore.pull` brings a stored run into a local run directory; ``--resume`` does so when the
stored checkpoint is newer than the local one, or the local one is missing (a new machine).
"""

from __future__ import annotations

import json
import posixpath
from pathlib import Path
from typing import Any

from dcct.errors import DcctError
from dcct.files import replacing
from dcct.train.checkpoint import previous_path
from dcct.train.run_dir import CHECKPOINT_FILE, CONFIG_FILE, SUMMARY_FILE

STORED_FILE = "stored.json"
"""Written after each stored checkpoint: ``{"step": N}``, the step it holds."""
PARTIAL = ".partial"


def open_file_system(uri: str) -> tuple[Any, str]:
    """The fsspec file system of `uri` and the path in it (a local path gives the local file system)."""
    import fsspec

    try:
        fs, root = fsspec.core.url_to_fs(uri)
    except (ImportError, ValueError) as exc:  # an unknown protocol, or its package missing
        raise DcctError(
            f"--storage {uri} cannot be opened ({str(exc).splitlines()[0]}); pass a local path, or install the "
            "file system's package (s3fs for s3://, gcsfs for gs://)"
        ) from None
    return fs, root.rstrip("/") or "/"


def _step_in(checkpoint: Path) -> int | None:
    """The step a local checkpoint holds, read without loading its tensors; None if it cannot be read."""
    import torch

    try:
        state = torch.load(checkpoint, map_location="cpu", weights_only=True, mmap=True)
        step = state["counters"]["step"]
    except Exception:  # any damage: the file is not a usable checkpoint, and the stored copy may be
        return None
    return step if isinstance(step, int) and not isinstance(step, bool) else None


def local_checkpoint_step(run_dir: Path) -> int | None:
    """The newest step among the run directory's two checkpoints, or None when neither is readable."""
    latest = run_dir / CHECKPOINT_FILE
    steps = [s for s in (_step_in(latest), _step_in(previous_path(latest))) if s is not None]
    return max(steps) if steps else None


class StoredFolder:
    """A folder in a file system that `open_file_system` opens, written file by file, each whole.

    The folder is `below` (a relative path, "" for itself) under `uri`, the user's ``--storage``;
    `label` names it in errors; every file-system error becomes one `DcctError` line."""

    def __init__(self, uri: str, label: str, below: str = ""):
        self.fs, base = open_file_system(uri)
        self.root = posixpath.join(base, below) if below else base
        self.label = label

    def _path(self, relative: str) -> str:
        return posixpath.join(self.root, relative)

    def _fail(self, doing: str, exc: Exception) -> DcctError:
        text = str(exc).strip()
        reason = getattr(exc, "strerror", None) or (text.splitlines()[0] if text else type(exc).__name__)
        return DcctError(f"cannot {doing} {self.label} ({reason}); check that --storage is reachable and writable")

    def _partial(self, relative: str) -> str:
        folder, name = posixpath.split(relative)
        return self._path(posixpath.join(folder, f".{name}{PARTIAL}"))

    def _exists(self, relative: str) -> bool:
        self.fs.invalidate_cache(self.root)
        return bool(self.fs.exists(self._path(relative)))

    def _upload(self, local: Path, relative: str) -> str:
        """Copy `local` to the partial name of `relative`; return that name."""
        partial = self._partial(relative)
        self.fs.makedirs(posixpath.dirname(partial), exist_ok=True)
        self.fs.put_file(str(local), partial)
        return partial

    def _put_whole(self, local: Path, relative: str) -> None:
        self.fs.mv(self._upload(local, relative), self._path(relative))

    def _pipe_whole(self, relative: str, data: bytes) -> None:
        """Write `data` to `relative` whole: a reader sees the old bytes or the new ones, never a part."""
        partial = self._partial(relative)
        self.fs.pipe_file(partial, data)
        self.fs.mv(partial, self._path(relative))

    def _read_json(self, relative: str) -> Any:
        """The JSON at `relative`, or None when there is no such file."""
        if not self._exists(relative):
            return None
        return json.loads(self.fs.cat_file(self._path(relative)))

    def _get(self, remote: str, local: Path) -> None:
        local.parent.mkdir(parents=True, exist_ok=True)
        with replacing(local) as tmp:
            self.fs.get_file(remote, str(tmp))

    def has(self, relative: str) -> bool:
        try:
            return self._exists(relative)
        except Exception as exc:
            raise self._fail("read", exc) from None

    def put(self, local: Path, relative: str) -> None:
        """Copy `local` to `relative`, whole: to a partial name first, then renamed into place."""
        try:
            self._put_whole(local, relative)
        except Exception as exc:
            raise self._fail("write", exc) from None

    def get(self, relative: str, local: Path) -> None:
        """Copy `relative` to `local`, whole, through a local temporary."""
        try:
            self._get(self._path(relative), local)
        except DcctError:
            raise
        except Exception as exc:
            raise self._fail("read", exc) from None


class RunStore(StoredFolder):
    """The stored copy of one run directory: `name` under `uri` (what the user passed as ``--storage``)."""

    def __init__(self, uri: str, name: str):
        self.uri, self.name = uri, name
        super().__init__(uri, f"the stored copy {self.where}", below=name)
        self._pushed: dict[str, tuple[int, int]] = {}
        """Relative path -> (size, mtime_ns) of each local file as last copied."""

    @property
    def where(self) -> str:
        return f"{self.uri.rstrip('/')}/{self.name}"

    # ------------------------------------------------------------------ reading

    def holds_run(self) -> bool:
        """Whether a run was stored here (its config.json is)."""
        return self.has(CONFIG_FILE)

    def stored_step(self) -> int | None:
        """The step of the stored checkpoint, or None when none is stored."""
        try:
            stored = self._read_json(STORED_FILE)
        except Exception as exc:
            raise self._fail("read", exc) from None
        step = stored.get("step") if isinstance(stored, dict) else None
        return step if isinstance(step, int) else None

    def finished(self) -> bool:
        """Whether the stored run's summary says it finished."""
        try:
            summary = self._read_json(SUMMARY_FILE)
        except Exception as exc:
            raise self._fail("read", exc) from None
        return isinstance(summary, dict) and bool(summary.get("finished"))

    def pull(self, run_dir: Path) -> int:
        """Copy every stored file into `run_dir` (each whole, through a temporary); return how many."""
        try:
            self.fs.invalidate_cache(self.root)
            stored = [p for p in self.fs.find(self.root) if not posixpath.basename(p).endswith(PARTIAL)]
            for remote in stored:
                relative = posixpath.relpath(remote, self.root)
                local = run_dir.joinpath(*relative.split("/"))
                self._get(remote, local)
                st = local.stat()
                self._pushed[relative] = (st.st_size, st.st_mtime_ns)
        except DcctError:
            raise
        except Exception as exc:
            raise self._fail("copy from", exc) from None
        return len(stored)

    # ------------------------------------------------------------------ writing

    def _changed(self, run_dir: Path) -> list[tuple[Path, str]]:
        skip = {CHECKPOINT_FILE, previous_path(Path(CHECKPOINT_FILE)).name, SUMMARY_FILE, STORED_FILE}
        out = []
        for local in sorted(run_dir.rglob("*")):
            relative = local.relative_to(run_dir).as_posix()
            if local.is_symlink() or not local.is_file() or local.name.startswith(".") or relative in skip:
                continue  # the lock, temporaries, and what step 2 and 3 copy
            st = local.stat()
            if self._pushed.get(relative) != (st.st_size, st.st_mtime_ns):
                out.append((local, relative))
        return out

    def push(self, run_dir: Path) -> None:
        """Copy what changed in `run_dir` since the last push, in the order the module docstring gives."""
        try:
            for local, relative in self._changed(run_dir):
                stat = local.stat()
                self._put_whole(local, relative)
                self._pushed[relative] = (stat.st_size, stat.st_mtime_ns)
            checkpoint = run_dir / CHECKPOINT_FILE
            step = _step_in(checkpoint) if checkpoint.is_file() else None
            held = checkpoint.stat() if step is not None else None
            if held is not None and self._pushed.get(CHECKPOINT_FILE) != (held.st_size, held.st_mtime_ns):
                partial = self._upload(checkpoint, CHECKPOINT_FILE)
                if self._exists(CHECKPOINT_FILE):
                    self.fs.mv(self._path(CHECKPOINT_FILE), self._path(previous_path(Path(CHECKPOINT_FILE)).name))
                self.fs.mv(partial, self._path(CHECKPOINT_FILE))
                self._pushed[CHECKPOINT_FILE] = (held.st_size, held.st_mtime_ns)
                self._pipe_whole(STORED_FILE, json.dumps({"step": step}).encode())
            summary = run_dir / SUMMARY_FILE
            if summary.is_file():
                self._put_whole(summary, SUMMARY_FILE)
        except Exception as exc:
            raise self._fail("update", exc) from None


def prepare_resume(run_dir: Path, store: RunStore) -> str | None:
    """Before a resume: copy the stored run into `run_dir` when its checkpoint is newer than the local
    one (or no local one is readable), or when only the store holds the run's config. Returns a line
    saying what was copied, or None when the local run directory is used as it is."""
    stored = store.stored_step()
    local = local_checkpoint_step(run_dir) if run_dir.is_dir() else None
    if stored is None:
        if (run_dir / CONFIG_FILE).exists() or not store.holds_run():
            return None
    elif local is not None and local >= stored:
        return None
    count = store.pull(run_dir)
    held = "no local checkpoint" if local is None else f"the local checkpoint is at step {local}"
    at = "no checkpoint" if stored is None else f"its checkpoint at step {stored}"
    return f"copied {count} files of {store.where} ({at}) into {run_dir}, which had {held}"
