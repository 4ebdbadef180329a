"""`dcct sweep`: run a named experiment's grid, one `dcct train` per cell and seed, through Ray.

Layout of a sweep directory (format 1, read by `dcct.experiments.report`):

    SWEEP_DIR/sweep.json      what was asked for and every planned run
    SWEEP_DIR/configs/N.json  the resolved config of run N (passed to `dcct train --config`)
    SWEEP_DIR/runs/N/         run N's directory, as `dcct train` writes it
    SWEEP_DIR/logs/N.log      run N's output

Ray does the scheduling: each run is a Ray task that asks for `cpus_per_run` CPUs and
`gpus_per_run` (possibly fractional) GPUs, and runs `dcct train` in a subprocess. Runs that
finished are skipped and interrupted ones are resumed, so repeating the command after a crash
finishes the job. With `address`, the tasks go to an existing Ray cluster; the sweep directory
must then be on a file system that every node sees at the same path.
"""

from __future__ import annotations

import json
import logging
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dcct.errors import DcctError
from dcct.experiments.grids import get_experiment
from dcct.files import write_text_whole
from dcct.registry import PRESETS
from dcct.train.config import TrainConfig, resolve_config

SWEEP_FORMAT = 1
SWEEP_FILE = "sweep.json"
STOP_FILE = "STOP"
"""Created in the sweep directory on Ctrl-C: running tasks see it, checkpoint and stop."""
STOPPED_BEFORE_START = -1
"""What a task returns when the sweep was stopped before its run began."""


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


def run_status(run_dir: Path) -> str:
    """`finished` (summary.json says so), `interrupted` (started, not finished) or `new`."""
    summary = run_dir / "summary.json"
    if summary.exists():
        try:
            if json.loads(summary.read_text()).get("finished"):
                return "finished"
        except (OSError, json.JSONDecodeError):
            pass
    return "interrupted" if (run_dir / "config.json").exists() else "new"


def write_or_check_sweep_file(out: Path, spec: SweepSpec, runs: Sequence[PlannedRun]) -> None:
    """Create sweep.json, or check that the one there describes this same sweep."""
    path = out / SWEEP_FILE
    record = {"format": SWEEP_FORMAT, **spec.to_json(), "runs": [r.entry() for r in runs]}
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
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


def train_argv(run: PlannedRun, out: Path, status: str, device: str) -> list[str]:
    """The `dcct train` command line that starts or resumes `run`."""
    run_dir = out / "runs" / run.name
    dcct = [sys.executable, "-m", "dcct.cli", "train"]
    if status == "interrupted":
        return [*dcct, "--resume", str(run_dir), "--device", device, "--quiet"]
    config_file = out / "configs" / f"{run.name}.json"
    config_file.parent.mkdir(parents=True, exist_ok=True)
    write_text_whole(config_file, json.dumps(run.config.to_dict(), indent=2) + "\n")
    return [*dcct, "--config", str(config_file), "--out", str(run_dir), "--quiet"]


def train_in_subprocess(argv: list[str], log_path: str, threads: int, stop_file: str) -> int:
    """Run one `dcct train`, output to `log_path`; when `stop_file` appears, let it checkpoint and stop.

    Runs inside a Ray worker. The driver asks running tasks to stop by creating `stop_file` (on the
    sweep directory, which every node sees) rather than through `ray.cancel`, which cannot interrupt
    a task blocked in a wait. The child then gets SIGINT, on which `dcct train` saves a checkpoint
    and exits.
    """
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    # One run per `threads` cores: without this, torch starts a thread per core. Mesa's software
    # renderer already keeps to the calling thread (dcct.envs.gl).
    env.update(OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    if os.path.exists(stop_file):
        return STOPPED_BEFORE_START
    Path(log_path).parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "a") as log:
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
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            return proc.wait()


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
    failed: dict[str, int]
    """Run name -> exit status, for runs whose `dcct train` failed."""


def run_sweep(
    spec: SweepSpec,
    out: Path,
    device: str = "auto",
    address: str | None = None,
    resources: Resources | None = None,
    echo: Callable[[str], None] = print,
) -> SweepOutcome:
    """Train every run of `spec` that has not finished, as Ray tasks; see the module docstring."""
    runs = plan(spec, device)
    write_or_check_sweep_file(out, spec, runs)
    status = {r.name: run_status(out / "runs" / r.name) for r in runs}
    todo = [r for r in runs if status[r.name] != "finished"]
    done_before = [r.name for r in runs if status[r.name] == "finished"]
    resumed = sum(status[r.name] == "interrupted" for r in todo)
    echo(
        f"{spec.experiment}: {len(runs)} runs in {out}: {len(done_before)} finished, {resumed} to resume, "
        f"{len(todo) - resumed} to start"
    )
    outcome = SweepOutcome(done_before, [], {})
    if not todo:
        return outcome

    import ray

    if resources is None:
        import torch

        resources = default_resources(torch.cuda.is_available())
    _start_ray(address)
    try:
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
        task = ray.remote(train_in_subprocess).options(
            num_cpus=resources.cpus_per_run, num_gpus=resources.gpus_per_run, max_retries=0
        )
        stop_file = out / STOP_FILE
        stop_file.unlink(missing_ok=True)
        pending = {
            task.remote(
                train_argv(r, out, status[r.name], device),
                str(out / "logs" / f"{r.name}.log"),
                resources.threads,
                str(stop_file.resolve()),
            ): r.name
            for r in todo
        }
        started = time.perf_counter()
        previous = _stop_on_signals()
        try:
            while pending:
                # Short waits: a KeyboardInterrupt reaches Python only between them.
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
                if not ready:
                    continue
                name = pending.pop(ready[0])
                code = ray.get(ready[0])
                outcome.ran.append(name)
                minutes = (time.perf_counter() - started) / 60
                if code == 0:
                    echo(f"[{len(outcome.ran)}/{len(todo)}] {name} finished ({minutes:.1f} min into the sweep)")
                else:
                    outcome.failed[name] = code
                    echo(
                        f"[{len(outcome.ran)}/{len(todo)}] {name} FAILED with exit status {code}; "
                        f"see {out / 'logs' / (name + '.log')}"
                    )
        except KeyboardInterrupt:
            stop_file.touch()  # the running runs checkpoint and return
            for ref in pending:  # the queued ones never start
                ray.cancel(ref)
            ray.wait(list(pending), num_returns=len(pending), timeout=150)
            stop_file.unlink(missing_ok=True)
            echo(f"sweep interrupted; the running runs saved checkpoints. Run the same command again to resume {out}")
            raise
        finally:
            _restore_signals(previous)
    finally:
        ray.shutdown()
    return outcome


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
