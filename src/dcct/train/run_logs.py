"""A run directory's logs: ``eval.csv`` and ``train.csv``, mirrored to TensorBoard under ``tb/``.

Every row has a ``step`` column (env steps). After a kill, a resumed run calls
`RunLogger(..., resume_step=step)` with the checkpoint's step: both CSVs drop the rows logged
after that step and TensorBoard purges its later events, so the logs continue without gaps or
duplicate steps.
"""

from __future__ import annotations

import csv
import io
import os
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

from dcct.errors import DcctError
from dcct.files import open_append, write_text_whole, writing

if TYPE_CHECKING:
    from torch.utils.tensorboard import SummaryWriter

Value = float | int | str


def read_rows(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """The rows of a log file (header excluded) as strings, without opening it for writing."""
    path = Path(path)
    if not path.is_file():
        raise DcctError(f"log {path}: not found; check the run directory")
    return list(csv.DictReader(io.StringIO(_read_text(path))))


def _read_text(path: Path) -> str:
    try:
        with open(path, newline="", encoding="utf-8") as f:
            return f.read()
    except UnicodeDecodeError as exc:
        raise DcctError(
            f"log {path}: not UTF-8 text (byte {exc.start} is {exc.object[exc.start : exc.start + 1]!r}), so it is "
            "damaged; delete it, or restore it from a copy"
        ) from None
    except OSError as exc:
        raise DcctError(f"log {path}: cannot be read ({exc.strerror or exc}); check its permissions") from None


class CsvLog:
    """An append-only CSV file with a fixed header, flushed after every row."""

    def __init__(self, path: str | os.PathLike[str], fieldnames: Sequence[str]) -> None:
        self.path = Path(path)
        self.fieldnames: tuple[str, ...] = tuple(fieldnames)
        if not self.fieldnames:
            raise DcctError(f"log {self.path}: no fields given; name at least one column")
        if len(set(self.fieldnames)) != len(self.fieldnames):
            raise DcctError(f"log {self.path}: a field is listed twice in {list(self.fieldnames)}; list each once")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        text = _read_text(self.path) if self.path.is_file() else ""
        if text:
            # A kill mid-row leaves a partial last line: drop it, or the next row would join it.
            whole = text[: text.rfind("\n") + 1]
            header = next(csv.reader(io.StringIO(whole)), [])
            if tuple(header) != self.fieldnames and (not header or tuple(header) != self.fieldnames[: len(header)]):
                raise DcctError(
                    f"log {self.path}: header {header} does not match the fields {list(self.fieldnames)}; "
                    "log into a new run directory, or delete the file"
                )
            if tuple(header) != self.fieldnames:
                self._widen(whole)
            elif whole != text:
                write_text_whole(self.path, whole)
        else:
            write_text_whole(self.path, self._header_text())
        self._open_for_append()

    def _widen(self, text: str) -> None:
        """Give a log written by an older version, whose header is a prefix of the fields, the new
        columns, empty in its old rows (atomically), so a run resumed by newer code keeps one file."""
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(self.fieldnames)
        for row in list(csv.reader(io.StringIO(text)))[1:]:
            writer.writerow(row + [""] * (len(self.fieldnames) - len(row)))
        write_text_whole(self.path, out.getvalue())

    def _open_for_append(self) -> None:
        self._file = open_append(self.path)
        self._writer = csv.DictWriter(self._file, self.fieldnames, restval="", lineterminator="\n")

    def _header_text(self) -> str:
        out = io.StringIO()
        csv.writer(out, lineterminator="\n").writerow(self.fieldnames)
        return out.getvalue()

    def append(self, row: Mapping[str, Value]) -> None:
        """Write one row (fields not in `row` stay empty) and flush it to the OS."""
        unknown = [k for k in row if k not in self.fieldnames]
        if unknown:
            raise DcctError(f"log {self.path}: unknown field {unknown[0]!r}; the fields are {list(self.fieldnames)}")
        with writing(self.path, "log"):
            self._writer.writerow(row)
            self._file.flush()

    def rows(self) -> list[dict[str, str]]:
        """Every row written so far, as strings, header excluded (readable after `close` too)."""
        if not self._file.closed:
            self._file.flush()
        return read_rows(self.path)

    def truncate_after(self, step: int) -> int:
        """Keep only the rows whose ``step`` is <= `step` (atomically); return how many were dropped.

        Damaged rows (a ``step`` that is not a number, or more cells than the header) are dropped too.
        """
        if "step" not in self.fieldnames:
            raise DcctError(f"log {self.path}: has no 'step' column to truncate by; add 'step' to its fields")
        rows = self.rows()
        kept = [r for r in rows if None not in r and (s := _step_of(r)) is not None and s <= step]
        out = io.StringIO()
        writer = csv.DictWriter(out, self.fieldnames, restval="", lineterminator="\n")
        writer.writeheader()
        writer.writerows(kept)
        self._file.close()
        write_text_whole(self.path, out.getvalue())
        self._open_for_append()
        return len(rows) - len(kept)

    def close(self) -> None:
        with writing(self.path, "log"):
            self._file.close()

    def __enter__(self) -> CsvLog:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _step_of(row: Mapping[str, str | None]) -> float | None:
    try:
        return float(row.get("step") or "")
    except ValueError:
        return None


def _wait_past_the_newest_event_file(tb_dir: Path) -> None:
    """Sleep until the clock's second is past the newest event file's.

    TensorBoard reads a folder's event files in name order, and a name starts with the second it was
    made in, then a per-process counter. A session that starts in the same second as the file it
    follows could sort before it (counter 10 before 9), and the purge would then drop the wrong
    events. Only a resume within one second (in one process) can meet this."""
    seconds = [
        int(p.name.split(".")[3]) for p in tb_dir.glob("events.out.tfevents.*") if p.name.split(".")[3].isdigit()
    ]
    while seconds and time.time() < max(seconds) + 1:
        time.sleep(0.05)


def _quiet_tensorboard_write_errors() -> None:
    """Keep TensorBoard's writer thread from printing a traceback when a write fails (a full disk).

    The thread keeps the error and TensorBoard raises it again at the next call from the training
    thread, where `writing` turns it into dcct's one-line storage error; the printed traceback only
    doubled that line. Other threads' errors go to the hook that was installed before."""
    previous = threading.excepthook
    if getattr(previous, "dcct_tensorboard", False):
        return

    def hook(args: threading.ExceptHookArgs) -> None:
        from_tensorboard = type(args.thread).__module__.startswith("tensorboard.")
        if not (from_tensorboard and args.exc_type is not None and issubclass(args.exc_type, OSError)):
            previous(args)

    hook.dcct_tensorboard = True  # type: ignore[attr-defined]
    threading.excepthook = hook


class RunLogger:
    """The logs of one run directory: ``eval.csv``, ``train.csv`` and TensorBoard events in ``tb/``.

    `eval_fields` and `train_fields` name the CSV columns after ``step`` (which is added first).
    A fresh run (`resume_step` None) refuses a directory whose CSVs already hold rows, so two runs
    never mix; a resumed run passes the checkpoint's step.
    """

    def __init__(
        self,
        run_dir: str | os.PathLike[str],
        eval_fields: Sequence[str],
        train_fields: Sequence[str],
        tensorboard: bool = True,
        resume_step: int | None = None,
    ) -> None:
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.eval = CsvLog(self.run_dir / "eval.csv", _with_step(eval_fields))
        self.train = CsvLog(self.run_dir / "train.csv", _with_step(train_fields))
        if resume_step is None:
            for log in (self.eval, self.train):
                if log.rows():
                    self.eval.close()
                    self.train.close()
                    raise DcctError(
                        f"run directory {self.run_dir} already holds logs ({log.path.name}); "
                        "resume that run, or choose a new run directory"
                    )
        else:
            self.eval.truncate_after(resume_step)
            self.train.truncate_after(resume_step)
        self.writer: SummaryWriter | None = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter  # imports tensorboard: slow, so only when asked

            # purge_step makes TensorBoard drop the earlier session's events at steps >= it.
            purge = None if resume_step is None else resume_step + 1
            _wait_past_the_newest_event_file(self.run_dir / "tb")
            _quiet_tensorboard_write_errors()
            with writing(self.run_dir / "tb", "TensorBoard log"):
                self.writer = SummaryWriter(log_dir=str(self.run_dir / "tb"), purge_step=purge)

    def log_eval(self, step: int, values: Mapping[str, Value]) -> None:
        """One evaluation: a row of eval.csv, and scalars ``eval/<name>`` in TensorBoard."""
        self._log(self.eval, "eval", step, values)
        if self.writer is not None:
            with writing(self.run_dir / "tb", "TensorBoard log"):
                self.writer.flush()  # evaluations are rare and worth seeing at once

    def log_train(self, step: int, values: Mapping[str, Value]) -> None:
        """Training metrics: a row of train.csv, and scalars ``train/<name>`` in TensorBoard."""
        self._log(self.train, "train", step, values)

    def _log(self, log: CsvLog, prefix: str, step: int, values: Mapping[str, Value]) -> None:
        log.append({**values, "step": step})
        if self.writer is not None:
            with writing(self.run_dir / "tb", "TensorBoard log"):
                for name, value in values.items():
                    if not isinstance(value, str) and name != "step":  # numbers, numpy's included
                        self.writer.add_scalar(f"{prefix}/{name}", float(value), step)

    def close(self) -> None:
        """Close every log, even when one fails; then raise the first failure (a `StorageError`)."""
        first: DcctError | None = None
        closers = [self.eval.close, self.train.close]
        if self.writer is not None:
            closers.append(self._close_tensorboard)
        for close in closers:
            try:
                close()
            except DcctError as exc:
                first = first or exc
        if first is not None:
            raise first

    def _close_tensorboard(self) -> None:
        assert self.writer is not None
        with writing(self.run_dir / "tb", "TensorBoard log"):
            self.writer.close()

    def __enter__(self) -> RunLogger:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _with_step(fields: Sequence[str]) -> list[str]:
    return ["step", *(f for f in fields if f != "step")]
