"""`dcct sweep`: run a named experiment's grid, one `dcct train` per cell and seed, through Ray.

Layout of a sweep directory (format 1, read by `dcct.experiments.report`):

    SWEEP_DIR/sweep.json      what was asked for and every planned run
    SWEEP_DIR/configs/N.json  the resolved config of run N (passed to `dcct train --config`)
    SWEEP_DIR/runs/N/         run N's directory, as `dcct train` writes it
    SWEEP_DIR/logs/N.log      run N's output
    SWEEP_DIR/outcome.json    when the sweep ends: the runs that ran, and each failed one's error line

Ray does the scheduling: each run is a Ray task that asks for `cpus_per_run` CPUs and
`gpus_per_run` (possibly fractional) GPUs, and runs `dcct train` in a subprocess
(`dcct.experiments.sweep_cells`). Runs that finished are skipped and interrupted ones are resumed,
so repeating the command after a crash finishes the job. A run killed by a signal, or whose Ray
worker died, is resumed by its task; a run that fails is reported and the others go on; a full
disk stops the sweep. With `storage`, every run is kept in that URI as it goes
(`dcct.experiments.sweep_store`), so the sweep goes on from there on a new machine. With `address`,
the tasks go to an existing Ray cluster; the sweep directory must then be on a file system that
every node sees at the same path.
"""

from __future__ import annotations

import json
import logging
import math
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dcct.errors import DcctError
from dcct.experiments.grids import get_experiment
from dcct.experiments.sweep_cells import RESTARTS, CellJob, CellResult, run_cell
from dcct.experiments.sweep_store import SweepStore
from dcct.files import StorageError, write_text_whole
from dcct.registry import PRESETS
from dcct.train.config import TrainConfig, resolve_config
from dcct.train.run_dir import run_status

SWEEP_FORMAT = 1
SWEEP_FILE = "sweep.json"
STOP_FILE = "STOP"
"""Created in the sweep directory on Ctrl-C: running tasks see it, checkpoint and stop."""
OUTCOME_FILE = "outcome.json"
"""Written when the sweep ends: the runs that finished before, ran, and failed (with their error lines)."""


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep trains. Two invocations on one directory must agree on all of it."""

    experiment: str
    """A name in `dcct.experiments.grids.EXPERIMENTS`."""
    preset: str = "paper"
    """The training preset of every run: paper or cpu."""
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    """The seeds each cell runs with."""
    steps: int | None = None
    """Online env steps per run; None keeps the preset's."""
    tasks: tuple[str, ...] | None = None
    """A subset of the experiment's tasks; None runs them all."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Dotted config overrides applied to every run (e.g. {"eval_every": 2000})."""

    def __post_init__(self) -> None:
        get_experiment(self.experiment)
        if self.preset not in PRESETS:
            raise DcctError(f"unknown preset {self.preset!r}; choose from " + ", ".join(PRESETS))
        if not self.seeds:
            raise DcctError("a sweep needs at least one seed; pass --seeds 1 or more")
        if len(set(self.seeds)) != len(self.seeds):
            raise DcctError(f"seeds repeat in {list(self.seeds)}; give each seed once")
        if self.steps is not None and self.steps < 0:
            raise DcctError(f"--steps must be a non-negative integer, got {self.steps}")
        for key in ("task", "method", "seed", "preset", "device", "steps"):
            if key in self.overrides:
                raise DcctError(f"--{key} is set by the sweep itself, not as a config override; use the sweep option")

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out["seeds"] = list(self.seeds)
        out["tasks"] = None if self.tasks is None else list(self.tasks)
        return out


@dataclass(frozen=True)
class PlannedRun:
    """One `dcct train` of the sweep."""

    name: str
    task: str
    method: str
    label: str
    """The grid cell's label within its task (the method, or e.g. "100 iters")."""
    seed: int
    overrides: dict[str, Any]
    """This cell's own overrides (the grid variable), without the sweep-wide ones."""
    config: TrainConfig

    def entry(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "task": self.task,
            "method": self.method,
            "label": self.label,
            "seed": self.seed,
            "overrides": self.overrides,
        }


def plan(spec: SweepSpec, device: str = "auto") -> list[PlannedRun]:
    """Every run of the sweep, with its config resolved (so bad overrides fail before anything runs)."""
    runs = []
    for cell in get_experiment(spec.experiment).cells(spec.tasks):
        for seed in spec.seeds:
            values: dict[str, Any] = {**spec.overrides, **cell.overrides, "seed": seed, "device": device}
            if spec.steps is not None:
                values["steps"] = spec.steps
            config = resolve_config(spec.preset, None, {**values, "task": cell.task, "method": cell.method})
            runs.append(
                PlannedRun(cell.run_name(seed), cell.task, cell.method, cell.label, seed, cell.overrides, config)
            )
    return runs


def write_or_check_sweep_file(out: Path, spec: SweepSpec, runs: Sequence[PlannedRun]) -> None:
    """Create sweep.json, or check that the one there describes this same sweep."""
    path = out / SWEEP_FILE
    record = {"format": SWEEP_FORMAT, **spec.to_json(), "runs": [r.entry() for r in runs]}
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise DcctError(f"{path} is unreadable ({exc}); move it away or choose another --out") from None
        for key in ("format", "experiment", "preset", "seeds", "steps", "tasks", "overrides"):
            if old.get(key) != record[key]:
                raise DcctError(
                    f"{out} holds another sweep ({key}: {old.get(key)!r} there, {record[key]!r} now); "
                    "repeat the options it was started with, or choose another --out"
                )
        return
    out.mkdir(parents=True, exist_ok=True)
    write_text_whole(path, json.dumps(record, indent=2) + "\n")


def cell_job(run: PlannedRun, out: Path, device: str, threads: int, storage: str | None) -> CellJob:
    return CellJob(
        run.name,
        out / "runs" / run.name,
        run.config.to_dict(),
        out / "configs" / f"{run.name}.json",
        out / "logs" / f"{run.name}.log",
        device,
        threads,
        storage,
    )


@dataclass(frozen=True)
class Resources:
    """What each run asks Ray for."""

    cpus_per_run: float
    gpus_per_run: float

    @property
    def threads(self) -> int:
        return max(1, math.ceil(self.cpus_per_run))


def default_resources(cuda: bool) -> Resources:
    """1 CPU per run on a CPU machine; on a GPU machine 2 CPUs (env and rendering) and a quarter GPU."""
    return Resources(2.0, 0.25) if cuda else Resources(1.0, 0.0)


@dataclass
class SweepOutcome:
    finished_before: list[str]
    ran: list[str]
    failed: dict[str, CellResult]
    """Run name -> the result of each run whose `dcct train` failed."""

    def to_json(self) -> dict[str, Any]:
        return {
            "finished_before": self.finished_before,
            "ran": self.ran,
            "failed": {name: {"status": r.status, "error": r.error} for name, r in self.failed.items()},
        }


class SweepCellsFailed(DcctError):
    """Some cells of a sweep failed; the others finished. The exit status is 10 + how many failed."""

    def __init__(self, message: str, count: int):
        super().__init__(message)
        self.exit_status = min(10 + count, 99)


def _sync_sweep_file(out: Path, store: SweepStore | None) -> None:
    """On a machine without the sweep directory, take sweep.json from the store."""
    if store is not None and not (out / SWEEP_FILE).exists() and store.has(SWEEP_FILE):
        store.get(SWEEP_FILE, out / SWEEP_FILE)


def _write_outcome(out: Path, outcome: SweepOutcome, store: SweepStore | None, echo: Callable[[str], None]) -> None:
    try:
        write_text_whole(out / OUTCOME_FILE, json.dumps(outcome.to_json(), indent=2) + "\n")
        if store is not None:
            store.put(out / OUTCOME_FILE, OUTCOME_FILE)
    except DcctError as exc:  # a full disk: the sweep's own error says more than this one
        echo(f"warning: {exc}")


def run_sweep(
    spec: SweepSpec,
    out: Path,
    device: str = "auto",
    address: str | None = None,
    resources: Resources | None = None,
    echo: Callable[[str], None] = print,
    storage: str | None = None,
) -> SweepOutcome:
    """Train every run of `spec` that has not finished, as Ray tasks; see the module docstring."""
    runs = plan(spec, device)
    store = SweepStore(storage) if storage is not None else None
    _sync_sweep_file(out, store)
    write_or_check_sweep_file(out, spec, runs)
    if store is not None:
        store.put(out / SWEEP_FILE, SWEEP_FILE)
    done_before, todo = _take_stock(spec, runs, out, store, storage, echo)
    outcome = SweepOutcome(done_before, [], {})
    if todo:
        _run_on_ray(todo, out, device, address, resources, storage, store, outcome, echo)
    _write_outcome(out, outcome, store, echo)
    return outcome


def _take_stock(
    spec: SweepSpec,
    runs: Sequence[PlannedRun],
    out: Path,
    store: SweepStore | None,
    storage: str | None,
    echo: Callable[[str], None],
) -> tuple[list[str], list[PlannedRun]]:
    """(the runs that finished before, those still to run), with the finished ones brought from the
    store; one line says how many of each."""
    status = {
        r.name: run_status(out / "runs" / r.name) if store is None else store.cell_status(r.name, out / "runs" / r.name)
        for r in runs
    }
    done_before = [r.name for r in runs if status[r.name] == "finished"]
    if store is not None:
        for name in done_before:
            store.bring_finished(name, out / "runs" / name, out / "logs" / f"{name}.log")
    todo = [r for r in runs if status[r.name] != "finished"]
    resumed = sum(status[r.name] == "interrupted" for r in todo)
    echo(
        f"{spec.experiment}: {len(runs)} runs in {out}: {len(done_before)} finished, {resumed} to resume, "
        f"{len(todo) - resumed} to start" + (f"; stored in {storage}" if storage else "")
    )
    return done_before, todo


def _run_on_ray(
    todo: Sequence[PlannedRun],
    out: Path,
    device: str,
    address: str | None,
    resources: Resources | None,
    storage: str | None,
    store: SweepStore | None,
    outcome: SweepOutcome,
    echo: Callable[[str], None],
) -> None:
    """Run `todo` as Ray tasks, each one's end recorded in `outcome`; Ctrl-C, SIGTERM or a full disk
    stops the running ones (with a checkpoint) and raises."""
    import ray

    if resources is None:
        import torch

        resources = default_resources(torch.cuda.is_available())
    _start_ray(address)
    try:
        _check_resources(resources, echo)
        # A task whose worker dies is run again by Ray, and resumes its cell (`dcct.experiments.sweep_cells`).
        task = ray.remote(run_cell).options(
            num_cpus=resources.cpus_per_run, num_gpus=resources.gpus_per_run, max_retries=RESTARTS
        )
        stop_file = out / STOP_FILE
        stop_file.unlink(missing_ok=True)
        pending = {
            task.remote(cell_job(r, out, device, resources.threads, storage), str(stop_file.resolve())): r.name
            for r in todo
        }
        started = time.perf_counter()
        previous = _stop_on_signals()
        try:
            _collect(pending, len(todo), started, out, stop_file, store, outcome, echo)
        except KeyboardInterrupt:
            _stop_running(stop_file, pending)
            echo(f"sweep interrupted; the running runs saved checkpoints. Run the same command again to resume {out}")
            raise
        finally:
            _restore_signals(previous)
    finally:
        ray.shutdown()


def _collect(
    pending: dict[Any, str],
    total: int,
    started: float,
    out: Path,
    stop_file: Path,
    store: SweepStore | None,
    outcome: SweepOutcome,
    echo: Callable[[str], None],
) -> None:
    """Wait for the `pending` tasks (ref -> run name; taken out as they end), one line each; a full
    disk stops the others and raises `StorageError`."""
    import ray

    while pending:
        # Short waits: a KeyboardInterrupt reaches Python only between them.
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
        if not ready:
            continue
        name = pending.pop(ready[0])
        result = _result_of(ready[0], name)
        outcome.ran.append(name)
        where = f"{(time.perf_counter() - started) / 60:.1f} min into the sweep"
        if result.status == 0:
            echo(f"[{len(outcome.ran)}/{total}] {name} finished ({where})")
            continue
        outcome.failed[name] = result
        echo(
            f"[{len(outcome.ran)}/{total}] {name} FAILED with exit status {result.status} ({where}): "
            f"{result.error or 'no error line'}; see {out / 'logs' / (name + '.log')}"
        )
        if result.full_disk:
            _stop_running(stop_file, pending)
            _write_outcome(out, outcome, store, echo)
            raise StorageError(
                f"the disk is full: {name} stopped with {result.error!r}; the other runs saved their "
                f"checkpoints and stopped; free space and run the same command again to resume {out}"
            )


def _result_of(ref: Any, name: str) -> CellResult:
    """The task's result; a task that Ray gave up on (its worker died `RESTARTS` + 1 times) is a failure."""
    import ray

    try:
        result: CellResult = ray.get(ref)
    except ray.exceptions.RayError as exc:
        return CellResult(name, 1, f"error: its Ray task failed ({type(exc).__name__})")
    return result


def _stop_running(stop_file: Path, pending: dict[Any, str]) -> None:
    """Ask the running tasks to checkpoint and stop, cancel the queued ones, and wait for them."""
    import ray

    stop_file.touch()
    for ref in pending:
        ray.cancel(ref)
    ray.wait(list(pending), num_returns=len(pending), timeout=150)
    stop_file.unlink(missing_ok=True)


def _check_resources(resources: Resources, echo: Callable[[str], None]) -> None:
    import ray

    total = ray.cluster_resources()
    echo(
        f"ray: {total.get('CPU', 0):g} CPUs, {total.get('GPU', 0):g} GPUs; each run takes "
        f"{resources.cpus_per_run:g} CPUs and {resources.gpus_per_run:g} GPUs"
    )
    if resources.cpus_per_run > total.get("CPU", 0) or resources.gpus_per_run > total.get("GPU", 0):
        raise DcctError(
            f"no node can hold a run asking for {resources.cpus_per_run:g} CPUs and "
            f"{resources.gpus_per_run:g} GPUs "
            f"(the cluster has {total.get('CPU', 0):g} CPUs, {total.get('GPU', 0):g} GPUs); "
            "lower --cpus-per-run or --gpus-per-run"
        )


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _stop_on_signals() -> dict[int, Any]:
    """Ctrl-C and SIGTERM stop the sweep cleanly, even where the shell started us with SIGINT ignored."""
    return {sig: signal.signal(sig, _raise_interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}


def _restore_signals(previous: dict[int, Any]) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def _start_ray(address: str | None) -> None:
    import ray

    if address is None:
        # A private local instance; `ray start --head` plus --address joins machines instead.
        ray.init(include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
        return
    try:
        ray.init(address=address, log_to_driver=False, logging_level=logging.ERROR)
    except ConnectionError as exc:
        raise DcctError(
            f"cannot join the Ray cluster at {address} ({exc}); check `ray status` on its head node"
        ) from None
