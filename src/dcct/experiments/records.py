"""A sweep directory, read and checked: its grid, each run's state, curve and Table 1 metrics.

`dcct sweep` writes the sweep directory (format 1)::

    SWEEP_DIR/
      sweep.json        the grid: experiment, preset, steps, seeds, and one entry per run
      runs/<name>/      a `dcct train` run directory (config.json, eval.csv, summary.json when finished)
      logs/<name>.log   the run's console output (not read here)

`load_sweep` reads and checks it. A run without ``eval.csv`` is *missing*; one with ``eval.csv``
but no finished ``summary.json`` is *unfinished*: its curve and its metrics (from the evaluations
so far) are used and marked. Each run's Table 1 metrics come from `dcct.metrics.summarize`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from dcct.errors import DcctError
from dcct.experiments.sweep import SWEEP_FILE, SWEEP_FORMAT
from dcct.metrics import RunMetrics, final_success, summarize
from dcct.registry import TABLE1_TASKS, TASKS
from dcct.train.config import leaves
from dcct.train.run_dir import CONFIG_FILE, SUMMARY_FILE
from dcct.train.run_dir import EVAL_FIELDS as EVAL_COLUMNS
from dcct.train.run_logs import read_rows

EVAL_FILE = "eval.csv"


#: Config keys that differ between the runs of one sweep by design (the grid and the run's place).
GRID_KEYS = ("task", "method", "seed", "device", "steps", "demos")

Status = Literal["finished", "unfinished", "missing"]


@dataclass(frozen=True)
class SweepEntry:
    """One run as sweep.json lists it."""

    name: str
    """The run's directory name under ``runs/``."""
    task: str
    """Fetch task: reach, push or pick_and_place."""
    method: str
    """Method or ablation name, as `dcct train --method` takes it."""
    label: str
    """The grid cell within its task (the method for table1, e.g. "100 iters" for ablation-pretrain)."""
    seed: int
    """The run's seed."""
    overrides: Mapping[str, Any]
    """Dotted config keys this run sets on top of the preset (the grid variables)."""


@dataclass(frozen=True)
class Curve:
    """A run's evaluations (eval.csv), one element per evaluation, in step order."""

    steps: np.ndarray
    """Env steps of each evaluation (int64, strictly increasing)."""
    success_last: np.ndarray
    """Success rate with `is_success` at the episode's last step, in [0, 1]."""
    success_any: np.ndarray
    """Success rate with `is_success` at any step of the episode, in [0, 1] (FERM's definition)."""
    train_s: np.ndarray
    """Cumulative training seconds (evaluation excluded)."""
    wall_s: np.ndarray
    """Cumulative wall seconds of the run."""


@dataclass(frozen=True)
class RunRecord:
    """One run of the sweep: its entry, its state and what it has produced so far."""

    entry: SweepEntry
    """The run as sweep.json lists it."""
    status: Status
    """finished (summary.json says so), unfinished (eval.csv only) or missing (no eval.csv)."""
    curve: Curve | None = None
    """Its evaluations; None when missing or when it has not evaluated yet."""
    metrics: RunMetrics | None = None
    """Its Table 1 metrics (from the evaluations so far when unfinished); None without a curve."""
    final_success_any: float | None = None
    """Final success (mean of the last 3 evaluations) with the any-step success rate."""
    config: Mapping[str, Any] | None = None
    """config.json, the resolved TrainConfig (with `versions` and `device_name`); None when missing."""
    device_name: str | None = None
    """The machine it ran on, e.g. "cpu (AMD EPYC, 1 threads)"."""
    versions: Mapping[str, str] = field(default_factory=dict)
    """Library versions it ran with (torch, mujoco, ...)."""
    wall_s: float | None = None
    """Wall seconds so far: summary.json's timers when finished, else the last evaluation's."""

    @property
    def evaluated_metrics(self) -> RunMetrics:
        """`metrics`, of a run that has evaluations (as every run `Sweep.group` returns has)."""
        if self.metrics is None:
            raise DcctError(f"run {self.entry.name} has no evaluations yet; leave it out of the statistics")
        return self.metrics

    @property
    def name(self) -> str:
        return self.entry.name

    @property
    def steps_done(self) -> int | None:
        """The step of the last evaluation."""
        return None if self.curve is None else int(self.curve.steps[-1])

    @property
    def pretrain_iterations(self) -> int | None:
        """CURL pretraining iterations from config.json (`curl.iterations`)."""
        curl = (self.config or {}).get("curl")
        value = curl.get("iterations") if isinstance(curl, Mapping) else None
        return int(value) if isinstance(value, (int, float)) else None


@dataclass(frozen=True)
class Sweep:
    """A sweep directory, read and checked."""

    path: Path
    """The sweep directory."""
    experiment: str
    """table1 or one of the ablation-* experiments."""
    preset: str
    """The preset every run starts from."""
    steps: int | None
    """Env steps per run; None means the preset's own."""
    device: str
    """The --device the sweep asked for."""
    seeds: tuple[int, ...]
    """The seeds of the grid."""
    runs: tuple[RunRecord, ...]
    """Every run sweep.json lists, in its order."""

    @property
    def tasks(self) -> list[str]:
        """The tasks sweep.json lists, in the paper's column order."""
        listed = {r.entry.task for r in self.runs}
        return [t for t in TABLE1_TASKS if t in listed]

    @property
    def labels(self) -> list[str]:
        """The labels in the order sweep.json first lists them."""
        return list(dict.fromkeys(r.entry.label for r in self.runs))

    def count(self, status: Status) -> int:
        return sum(r.status == status for r in self.runs)

    def group(self, task: str, label: str) -> list[RunRecord]:
        """The runs of one grid cell that have evaluations, by seed."""
        runs = [r for r in self.runs if r.entry.task == task and r.entry.label == label and r.curve is not None]
        return sorted(runs, key=lambda r: r.entry.seed)

    @property
    def tasks_with_results(self) -> list[str]:
        return [t for t in self.tasks if any(self.group(t, label) for label in self.labels)]

    @property
    def device_names(self) -> list[str]:
        """The distinct machines the runs ran on, in run order."""
        return list(dict.fromkeys(r.device_name for r in self.runs if r.device_name))


def _read_json(path: Path, fix: str) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DcctError(f"{path} is unreadable or not valid JSON ({exc}); {fix}") from None
    if not isinstance(data, dict):
        raise DcctError(f"{path} holds a JSON {type(data).__name__}, not an object; {fix}")
    return data


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _parse_entry(raw: Any, index: int, path: Path) -> SweepEntry:
    fix = "rewrite it with `dcct sweep`"
    if not isinstance(raw, dict):
        raise DcctError(f"{path}: runs[{index}] is not an object; {fix}")
    types = {"name": str, "task": str, "method": str, "label": str, "seed": int, "overrides": dict}
    for key, tp in types.items():
        value = raw.get(key)
        if not isinstance(value, tp) or (tp is int and not _is_int(value)):
            raise DcctError(f"{path}: runs[{index}] has no valid {key!r} (got {value!r}); {fix}")
    name = raw["name"]
    if not name or "/" in name or name in (".", ".."):
        raise DcctError(f"{path}: runs[{index}] has the bad run name {name!r}; {fix}")
    if raw["task"] not in TASKS:
        raise DcctError(f"{path}: run {name} has the unknown task {raw['task']!r}; use one of " + ", ".join(TASKS))
    return SweepEntry(name, raw["task"], raw["method"], raw["label"], raw["seed"], dict(raw["overrides"]))


def _read_sweep_file(sweep_dir: Path) -> tuple[dict[str, Any], list[SweepEntry]]:
    if not sweep_dir.is_dir():
        raise DcctError(f"{sweep_dir} does not exist or is not a directory; pass a directory written by `dcct sweep`")
    path = sweep_dir / SWEEP_FILE
    if not path.is_file():
        raise DcctError(
            f"{sweep_dir} is not a sweep directory (no {SWEEP_FILE}); pass a directory written by `dcct sweep`"
        )
    fix = "rewrite it with `dcct sweep`"
    data = _read_json(path, fix)
    if data.get("format") != SWEEP_FORMAT:
        raise DcctError(
            f"{path} has format {data.get('format')!r}, but this dcct reads format {SWEEP_FORMAT}; "
            "report it with the dcct version that wrote it, or rerun the sweep"
        )
    checks: tuple[tuple[str, Callable[[Any], bool]], ...] = (
        ("experiment", lambda v: isinstance(v, str)),
        ("preset", lambda v: isinstance(v, str)),
        ("steps", lambda v: v is None or _is_int(v)),
        ("seeds", lambda v: isinstance(v, list) and all(_is_int(s) for s in v)),
        ("runs", lambda v: isinstance(v, list)),
    )
    for key, ok in checks:
        if key not in data or not ok(data[key]):
            raise DcctError(f"{path}: field {key!r} is missing or invalid (got {data.get(key)!r}); {fix}")
    entries = [_parse_entry(raw, i, path) for i, raw in enumerate(data["runs"])]
    seen: dict[Any, str] = {}
    for e in entries:
        for run_key in (e.name, (e.task, e.label, e.seed)):
            if run_key in seen:
                raise DcctError(
                    f"{path}: runs {seen[run_key]} and {e.name} are the same run "
                    f"(same name, or task, label and seed); {fix}"
                )
            seen[run_key] = e.name
    return data, entries


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        if f.tell() == 0:
            return True
        f.seek(-1, os.SEEK_END)
        return f.read(1) == b"\n"


def _read_curve(path: Path) -> Curve | None:
    rows = read_rows(path)
    if rows and not _ends_with_newline(path):
        rows = rows[:-1]  # the last row is being written (or its writer was killed mid-row)
    if not rows:
        return None
    missing = [c for c in EVAL_COLUMNS if c not in rows[0]]
    if missing:
        raise DcctError(f"{path} has no {missing[0]!r} column; it is not a `dcct train` eval log")
    try:
        # None (a short row) becomes NaN, caught below with the other non-finite values.
        cols = {c: np.array([r[c] for r in rows], dtype=float) for c in EVAL_COLUMNS}
    except ValueError as exc:
        raise DcctError(f"{path} has a damaged row ({exc}); delete that row or rerun the run") from None
    bad = ~np.isfinite(np.stack(list(cols.values()))).all(axis=0)
    if bad.any():
        raise DcctError(
            f"{path}: row {int(np.argmax(bad)) + 1} is damaged (empty or non-finite cells); delete it or rerun the run"
        )
    return Curve(
        steps=cols["step"].astype(np.int64),
        success_last=cols["success_last"],
        success_any=cols["success_any"],
        train_s=cols["train_s"],
        wall_s=cols["wall_s"],
    )


def _mixed(sweep_dir: Path, name: str, what: str) -> DcctError:
    return DcctError(
        f"sweep {sweep_dir} mixes configs: run {name} {what}; delete runs/{name} and rerun `dcct sweep`, "
        "or report those runs as a sweep of their own"
    )


def _check_entry(sweep_dir: Path, entry: SweepEntry, config: Mapping[str, Any], preset: str) -> None:
    if config.get("preset") != preset:
        raise _mixed(sweep_dir, entry.name, f"has preset {config.get('preset')!r} but {SWEEP_FILE} says {preset!r}")
    for key in ("task", "method", "seed"):
        if config.get(key) != getattr(entry, key):
            raise _mixed(
                sweep_dir,
                entry.name,
                f"has {key} {config.get(key)!r} in {CONFIG_FILE} but {getattr(entry, key)!r} in {SWEEP_FILE}",
            )


def _load_run(sweep_dir: Path, entry: SweepEntry, preset: str) -> RunRecord:
    run_dir = sweep_dir / "runs" / entry.name
    if not (run_dir / EVAL_FILE).is_file():
        return RunRecord(entry, "missing")
    if not (run_dir / CONFIG_FILE).is_file():
        raise DcctError(
            f"run {entry.name}: {run_dir} has {EVAL_FILE} but no {CONFIG_FILE}; delete it and rerun `dcct sweep`"
        )
    config = _read_json(run_dir / CONFIG_FILE, f"delete {run_dir} and rerun `dcct sweep`")
    _check_entry(sweep_dir, entry, config, preset)
    summary: dict[str, Any] = {}
    if (run_dir / SUMMARY_FILE).is_file():
        summary = _read_json(run_dir / SUMMARY_FILE, f"delete it to count {entry.name} as unfinished, or rerun it")
    finished = summary.get("finished") is True
    raw_timers = summary.get("timers")
    timers: dict[str, Any] = raw_timers if isinstance(raw_timers, dict) else {}
    curve = _read_curve(run_dir / EVAL_FILE)
    metrics = final_any = None
    wall_s = timers.get("wall_s") if finished else None
    if curve is not None:
        if finished and isinstance(timers.get("train_s"), (int, float)):
            train_s, env_steps = float(timers["train_s"]), int(config.get("steps") or curve.steps[-1])
        else:
            train_s, env_steps = float(curve.train_s[-1]), int(curve.steps[-1])
        try:
            metrics = summarize(curve.steps.tolist(), curve.success_last.tolist(), train_s, max(env_steps, 1))
            final_any = final_success(curve.success_any.tolist())
        except DcctError as exc:
            raise DcctError(f"run {entry.name} ({run_dir / EVAL_FILE}): {exc}") from None
        if wall_s is None:
            wall_s = float(curve.wall_s[-1])
    return RunRecord(
        entry,
        "finished" if finished else "unfinished",
        curve,
        metrics,
        final_any,
        config,
        config.get("device_name") or summary.get("device"),
        config.get("versions") or summary.get("versions") or {},
        float(wall_s) if isinstance(wall_s, (int, float)) else None,
    )


def _check_same_settings(sweep_dir: Path, runs: Sequence[RunRecord]) -> None:
    """Every run's config must equal the others' in everything that is not a grid variable."""
    varied = {k for r in runs for k in r.entry.overrides}

    def settings(run: RunRecord) -> dict[str, Any]:
        config = {k: v for k, v in (run.config or {}).items() if k not in ("versions", "device_name")}
        return {
            k: v
            for k, v in leaves(config).items()
            if k not in GRID_KEYS and not any(k == o or k.startswith(o + ".") for o in varied)
        }

    started = [r for r in runs if r.config is not None]
    if not started:
        return
    reference = settings(started[0])
    absent = object()
    for run in started[1:]:
        mine = settings(run)
        for key in sorted(reference.keys() | mine.keys()):
            theirs, ours = reference.get(key, absent), mine.get(key, absent)
            if theirs != ours:

                def show(v: object) -> str:
                    return "no value" if v is absent else repr(v)

                raise _mixed(
                    sweep_dir, run.name, f"has {key} = {show(ours)} but run {started[0].name} has {show(theirs)}"
                )


def load_sweep(sweep_dir: Path) -> Sweep:
    """Read a sweep directory and check it: a DcctError names any problem and its fix."""
    sweep_dir = Path(sweep_dir)
    data, entries = _read_sweep_file(sweep_dir)
    runs = tuple(_load_run(sweep_dir, e, data["preset"]) for e in entries)
    if not any(r.curve is not None for r in runs):
        raise DcctError(
            f"{sweep_dir} has no runs with results yet; run `dcct sweep ...` first "
            "(or wait for a run's first evaluation)"
        )
    _check_same_settings(sweep_dir, runs)
    return Sweep(
        sweep_dir,
        data["experiment"],
        data["preset"],
        data["steps"],
        str(data.get("device", "auto")),
        tuple(data["seeds"]),
        runs,
    )
