"""A sweep directory's report: ``report.md`` with Table 1, learning curves, rliable aggregates and figures.

`dcct sweep` writes the sweep directory (format 1)::

    SWEEP_DIR/
      sweep.json        the grid: experiment, preset, steps, seeds, and one entry per run
      runs/<name>/      a `dcct train` run directory (config.json, eval.csv, summary.json when finished)
      logs/<name>.log   the run's console output (not read here)

`load_sweep` reads and checks it; `write_report` writes ``report.md`` and its PNG figures. A run
without ``eval.csv`` is *missing*; one with ``eval.csv`` but no finished ``summary.json`` is
*unfinished*: its curve and its metrics (from the evaluations so far) are used and marked.

Statistics follow design.md ("Metrics"): each run's Table 1 metrics come from
`dcct.experiments.metrics.summarize`; bands and aggregates are rliable's stratified bootstrap CIs.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache, reduce
from pathlib import Path
from types import ModuleType
from typing import Any, Literal

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from dcct.errors import DcctError
from dcct.experiments.metrics import RunMetrics, final_success, format_steps, summarize
from dcct.experiments.sweep import SWEEP_FILE, SWEEP_FORMAT
from dcct.train.run_dir import CONFIG_FILE, SUMMARY_FILE
from dcct.train.run_dir import EVAL_FIELDS as EVAL_COLUMNS
from dcct.train.run_logs import read_rows

EVAL_FILE = "eval.csv"
REPORT_FILE = "report.md"

#: The tasks in the column order of the paper's Table 1, with their display names.
TASK_NAMES: dict[str, str] = {"reach": "Reach", "pick_and_place": "Pick-and-Place", "push": "Push"}

#: Figure titles, after the paper, of each experiment `dcct sweep` runs.
EXPERIMENT_TITLES: dict[str, str] = {
    "table1": "Table 1: methods compared",
    "ablation-patching": "Fig. 4: patching (patch16, patch8, conv tokenizer)",
    "ablation-transformer": "Fig. 5: Transformer versus CNN-only",
    "ablation-pretrain": "Fig. 6: pretraining iterations",
    "ablation-saliency": "Fig. 7: saliency on and off",
}

#: Config keys that differ between the runs of one sweep by design (the grid and the run's place).
GRID_KEYS = ("task", "method", "seed", "device", "steps", "demos")

#: Bootstrap replications for every CI: enough for stable 95% bounds, fast on a CPU.
BOOTSTRAP_REPS = 2000
CONFIDENCE = 0.95

Status = Literal["finished", "unfinished", "missing"]
Steps = int | None


@dataclass(frozen=True)
class PaperRow:
    """One method's row of the paper's Table 1."""

    method: str
    """The paper's name for the method."""
    cells: Mapping[str, tuple[Steps, Steps, float]]
    """Task -> (steps to 90%, steps to convergence, final success in %); None is the paper's "–"."""
    ms_per_step: float
    """The paper's average time per step, in ms, on the paper's hardware."""


#: The paper's Table 1 (design.md, "Paper's Table 1"), keyed by our method name.
PAPER_TABLE1: dict[str, PaperRow] = {
    "ferm": PaperRow(
        "FERM",
        {"reach": (8_000, 19_000, 100), "pick_and_place": (62_000, 78_000, 100), "push": (None, 203_000, 65)},
        32.2,
    ),
    "svea-cnn": PaperRow(
        "SVEA (CNN)",
        {"reach": (5_000, 10_000, 100), "pick_and_place": (51_000, 72_000, 100), "push": (None, 170_000, 78)},
        102.3,
    ),
    "svea-vit": PaperRow(
        "SVEA (ViT)",
        {"reach": (5_000, 12_000, 100), "pick_and_place": (64_000, 83_000, 100), "push": (None, 186_000, 81)},
        128.6,
    ),
    "dcct": PaperRow(
        "Ours",
        {"reach": (5_000, 12_000, 100), "pick_and_place": (62_000, 66_000, 100), "push": (95_000, 151_000, 94)},
        91.4,
    ),
}


# ------------------------------------------------------------------ the sweep, as read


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
        return [t for t in TASK_NAMES if t in listed]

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
    if raw["task"] not in TASK_NAMES:
        raise DcctError(f"{path}: run {name} has the unknown task {raw['task']!r}; use one of " + ", ".join(TASK_NAMES))
    return SweepEntry(name, raw["task"], raw["method"], raw["label"], raw["seed"], dict(raw["overrides"]))


def _read_sweep_file(sweep_dir: Path) -> tuple[dict[str, Any], list[SweepEntry]]:
    if not sweep_dir.is_dir():
        raise DcctError(f"{sweep_dir} does not exist or is not a directory; pass a directory written by `dcct sweep`")
    path = sweep_dir / SWEEP_FILE
    if not path.is_file():
        raise DcctError(f"{sweep_dir} is not a sweep directory (no {SWEEP_FILE}); pass a directory written by `dcct sweep`")
    fix = "rewrite it with `dcct sweep`"
    data = _read_json(path, fix)
    if data.get("format") != SWEEP_FORMAT:
        raise DcctError(
            f"{path} has format {data.get('format')!r}, but this dcct reads format {SWEEP_FORMAT}; "
            "report it with the dcct version that wrote it, or rerun the sweep"
        )
    for key, ok in (
        ("experiment", lambda v: isinstance(v, str)),
        ("preset", lambda v: isinstance(v, str)),
        ("steps", lambda v: v is None or _is_int(v)),
        ("seeds", lambda v: isinstance(v, list) and all(_is_int(s) for s in v)),
        ("runs", lambda v: isinstance(v, list)),
    ):
        if key not in data or not ok(data[key]):
            raise DcctError(f"{path}: field {key!r} is missing or invalid (got {data.get(key)!r}); {fix}")
    entries = [_parse_entry(raw, i, path) for i, raw in enumerate(data["runs"])]
    seen: dict[Any, str] = {}
    for e in entries:
        for key in (e.name, (e.task, e.label, e.seed)):
            if key in seen:
                raise DcctError(f"{path}: runs {seen[key]} and {e.name} are the same run (same name, or task, label and seed); {fix}")
            seen[key] = e.name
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
        raise DcctError(f"{path}: row {int(np.argmax(bad)) + 1} is damaged (empty or non-finite cells); delete it or rerun the run")
    return Curve(
        steps=cols["step"].astype(np.int64), success_last=cols["success_last"], success_any=cols["success_any"],
        train_s=cols["train_s"], wall_s=cols["wall_s"],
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
                sweep_dir, entry.name,
                f"has {key} {config.get(key)!r} in {CONFIG_FILE} but {getattr(entry, key)!r} in {SWEEP_FILE}",
            )


def _load_run(sweep_dir: Path, entry: SweepEntry, preset: str) -> RunRecord:
    run_dir = sweep_dir / "runs" / entry.name
    if not (run_dir / EVAL_FILE).is_file():
        return RunRecord(entry, "missing")
    if not (run_dir / CONFIG_FILE).is_file():
        raise DcctError(f"run {entry.name}: {run_dir} has {EVAL_FILE} but no {CONFIG_FILE}; delete it and rerun `dcct sweep`")
    config = _read_json(run_dir / CONFIG_FILE, f"delete {run_dir} and rerun `dcct sweep`")
    _check_entry(sweep_dir, entry, config, preset)
    summary: dict[str, Any] = {}
    if (run_dir / SUMMARY_FILE).is_file():
        summary = _read_json(run_dir / SUMMARY_FILE, f"delete it to count {entry.name} as unfinished, or rerun it")
    finished = summary.get("finished") is True
    timers = summary.get("timers") if isinstance(summary.get("timers"), dict) else {}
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
        entry, "finished" if finished else "unfinished", curve, metrics, final_any, config,
        config.get("device_name") or summary.get("device"), config.get("versions") or summary.get("versions") or {},
        float(wall_s) if isinstance(wall_s, (int, float)) else None,
    )


def _flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, Mapping):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def _check_same_settings(sweep_dir: Path, runs: Sequence[RunRecord]) -> None:
    """Every run's config must equal the others' in everything that is not a grid variable."""
    varied = {k for r in runs for k in r.entry.overrides}

    def settings(run: RunRecord) -> dict[str, Any]:
        config = {k: v for k, v in (run.config or {}).items() if k not in ("versions", "device_name")}
        return {
            k: v for k, v in _flatten(config).items()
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
                show = lambda v: "no value" if v is absent else repr(v)  # noqa: E731
                raise _mixed(sweep_dir, run.name, f"has {key} = {show(ours)} but run {started[0].name} has {show(theirs)}")


def load_sweep(sweep_dir: Path) -> Sweep:
    """Read a sweep directory and check it: a DcctError names any problem and its fix."""
    sweep_dir = Path(sweep_dir)
    data, entries = _read_sweep_file(sweep_dir)
    runs = tuple(_load_run(sweep_dir, e, data["preset"]) for e in entries)
    if not any(r.curve is not None for r in runs):
        raise DcctError(
            f"{sweep_dir} has no runs with results yet; run `dcct sweep ...` first (or wait for a run's first evaluation)"
        )
    _check_same_settings(sweep_dir, runs)
    return Sweep(
        sweep_dir, data["experiment"], data["preset"], data["steps"], str(data.get("device", "auto")),
        tuple(data["seeds"]), runs,
    )


# ------------------------------------------------------------------ statistics


@dataclass(frozen=True)
class Cell:
    """One (task, label) cell of Table 1, aggregated over its seeds."""

    n: int
    """Seeds with evaluations."""
    steps_to_90: int | None
    """Median steps to 90% over the seeds that reached it; None if none did."""
    reached_90: int
    """Seeds that reached 90%."""
    steps_to_convergence: int | None
    """Median steps to convergence over the seeds that converged; None if none did."""
    converged: int
    """Seeds that converged."""
    final_success: float
    """Mean final success (last step) over the seeds, in [0, 1]."""
    final_success_any: float
    """Mean final success (any step) over the seeds, in [0, 1]."""
    unfinished: int
    """How many of the seeds are unfinished (their metrics come from a partial curve)."""


def _median_step(values: Sequence[int | None]) -> tuple[int | None, int]:
    reached = np.array([v for v in values if v is not None], dtype=float)
    return (int(round(float(np.median(reached)))) if reached.size else None), int(reached.size)


def table_cell(runs: Sequence[RunRecord]) -> Cell | None:
    """Aggregate one grid cell's runs (those with metrics); None when none has any."""
    runs = [r for r in runs if r.metrics is not None]
    if not runs:
        return None
    s90, reached = _median_step([r.metrics.steps_to_90 for r in runs])
    conv, converged = _median_step([r.metrics.steps_to_convergence for r in runs])
    return Cell(
        n=len(runs), steps_to_90=s90, reached_90=reached, steps_to_convergence=conv, converged=converged,
        final_success=float(np.mean([r.metrics.final_success for r in runs])),
        final_success_any=float(np.mean([r.final_success_any for r in runs])),
        unfinished=sum(r.status == "unfinished" for r in runs),
    )


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval."""

    point: float
    low: float
    high: float


@cache
def _rliable() -> tuple[ModuleType, ModuleType]:
    """rliable's `library` and `metrics`, imported on first use (they pull in scipy and arch)."""
    try:
        from rliable import library, metrics
    except ImportError as exc:
        raise DcctError(f"rliable is not importable ({exc}); install dcct's pinned dependencies: pip install -e .") from None

    return library, metrics


def _bootstrap(scores: Mapping[str, Any], func: Callable[..., np.ndarray]) -> tuple[dict, dict]:
    rly, _ = _rliable()
    with warnings.catch_warnings():
        # rliable hands arch the seeded RandomState through arch's deprecated `random_state` argument.
        warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
        return rly.get_interval_estimates(
            scores, func, reps=BOOTSTRAP_REPS, confidence_interval_size=CONFIDENCE,
            random_state=np.random.RandomState(0),
        )


def aligned_success(runs: Sequence[RunRecord]) -> tuple[np.ndarray, np.ndarray]:
    """The eval steps all `runs` share, and their success_last there: shape (num_seeds, num_steps)."""
    curves = [r.curve for r in runs if r.curve is not None]
    common = reduce(np.intersect1d, [c.steps for c in curves])
    scores = np.stack([c.success_last[np.searchsorted(c.steps, common)] for c in curves])
    return common, scores


def curve_band(scores: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """The per-step mean over seeds of `scores` (num_seeds, num_steps), and its 95% CI (2, num_steps).

    The CI is None for a single seed, where a bootstrap has nothing to resample.
    """
    mean = scores.mean(axis=0)
    if scores.shape[0] < 2:
        return mean, None
    _, intervals = _bootstrap({"curve": scores[:, None, :]}, lambda x: x.mean(axis=0)[0])
    return mean, intervals["curve"]


def final_scores(sweep: Sweep, label: str, tasks: Sequence[str]) -> tuple[np.ndarray, list[int]]:
    """Final success (mean of the last 3 evals) of `label` on `tasks`: shape (num_seeds, num_tasks).

    Only the seeds that have results on every task are kept.
    """
    by_task = [{r.entry.seed: r.metrics.final_success for r in sweep.group(t, label)} for t in tasks]
    seeds = sorted(reduce(set.intersection, (set(d) for d in by_task)))
    return np.array([[d[s] for d in by_task] for s in seeds], dtype=float).reshape(len(seeds), len(tasks)), seeds


def iqm_intervals(matrices: Mapping[str, np.ndarray]) -> dict[str, Interval]:
    """IQM of each label's (num_seeds, num_tasks) final scores, with its 95% stratified bootstrap CI."""
    _, rl_metrics = _rliable()
    points, cis = _bootstrap(matrices, lambda x: np.array([rl_metrics.aggregate_iqm(x)]))
    return {k: Interval(float(points[k][0]), float(cis[k][0, 0]), float(cis[k][1, 0])) for k in matrices}


def improvement_intervals(x: np.ndarray, others: Mapping[str, np.ndarray]) -> dict[str, Interval]:
    """P(X > Y) of the scores `x` over each of `others`, with 95% stratified bootstrap CIs."""
    _, rl_metrics = _rliable()
    points, cis = _bootstrap(
        {k: [x, y] for k, y in others.items()}, lambda a, b: np.array([rl_metrics.probability_of_improvement(a, b)])
    )
    return {k: Interval(float(points[k][0]), float(cis[k][0, 0]), float(cis[k][1, 0])) for k in others}


# ------------------------------------------------------------------ figures


def _save(fig: Figure, path: Path) -> None:
    FigureCanvasAgg(fig)  # render with Agg, without touching pyplot's global backend
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _title(experiment: str) -> str:
    return EXPERIMENT_TITLES.get(experiment, experiment)


@dataclass(frozen=True)
class FigureInfo:
    """A PNG written beside report.md."""

    file: str
    """Its file name, relative to report.md."""
    title: str
    """Its title (also the alt text)."""
    caption: str
    """One line saying what it shows and what the band or bars are."""


def curve_figure(sweep: Sweep, task: str, out: Path) -> FigureInfo | None:
    """Success (last step) against env steps on `task`, one line per label; None without results."""
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot()
    single: list[str] = []
    drawn = 0
    for label in sweep.labels:
        runs = sweep.group(task, label)
        if not runs:
            continue
        steps, scores = aligned_success(runs)
        if steps.size == 0:
            continue
        mean, ci = curve_band(scores)
        line = ax.plot(steps, 100 * mean, marker="." if steps.size < 30 else None, label=f"{label} (n={len(runs)})")[0]
        if ci is None:
            single.append(label)
        else:
            ax.fill_between(steps, 100 * ci[0], 100 * ci[1], color=line.get_color(), alpha=0.2, linewidth=0)
        drawn += 1
    if not drawn:
        return None
    name = TASK_NAMES[task]
    title = f"{name}: learning curves" if sweep.experiment == "table1" else f"{_title(sweep.experiment)}, {name}"
    ax.set(title=title, xlabel="env steps", ylabel="success rate, last step (%)", ylim=(-3, 103))
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    file = f"curves_{task}.png"
    _save(fig, out / file)
    caption = (
        f"{title}. Lines: mean success rate (`is_success` at the episode's last step) over seeds, on the eval steps "
        f"the seeds share; bands: {CONFIDENCE:.0%} stratified bootstrap CIs of that mean (rliable, {BOOTSTRAP_REPS} reps)."
    )
    if single:
        caption += " Single seed, so a line without a band: " + ", ".join(single) + "."
    return FigureInfo(file, title, caption)


def _interval_panel(ax: Any, intervals: Mapping[str, Interval], title: str, xlabel: str, xlim: tuple[float, float]) -> None:
    names = list(intervals)
    points = np.array([intervals[k].point for k in names])
    errors = np.array([[intervals[k].point - intervals[k].low for k in names], [intervals[k].high - intervals[k].point for k in names]])
    ax.errorbar(points, np.arange(len(names)), xerr=np.clip(errors, 0, None), fmt="o", capsize=4)
    ax.set_yticks(np.arange(len(names)), names)
    ax.set(title=title, xlabel=xlabel, xlim=xlim, ylim=(len(names) - 0.5, -0.5))
    ax.grid(axis="x", alpha=0.3)


def aggregates_figure(iqm: Mapping[str, Interval], poi: Mapping[str, Interval], out: Path) -> FigureInfo:
    panels = 1 + bool(poi)
    fig = Figure(figsize=(4.2 * panels, 0.5 * max(len(iqm), len(poi)) + 1.8))
    _interval_panel(fig.add_subplot(1, panels, 1), {k: Interval(100 * v.point, 100 * v.low, 100 * v.high) for k, v in iqm.items()},
                    "IQM of final success", "final success (%)", (-3, 103))
    if poi:
        _interval_panel(fig.add_subplot(1, panels, 2), {f"dcct > {k}": v for k, v in poi.items()},
                        "Probability of improvement", "P(dcct > other)", (-0.03, 1.03))
    file = "aggregates.png"
    _save(fig, out / file)
    caption = (
        f"Aggregates across tasks: points are estimates, bars {CONFIDENCE:.0%} stratified bootstrap CIs "
        f"(rliable, {BOOTSTRAP_REPS} reps) over seeds."
    )
    return FigureInfo(file, "Aggregates across tasks", caption)


@dataclass(frozen=True)
class IterationPoint:
    """One (task, pretraining iterations) point of Fig. 6's second figure."""

    task: str
    iterations: int
    """CURL pretraining iterations (config.json `curl.iterations`)."""
    n: int
    """Seeds with results."""
    steps_to_90: int | None
    """Median steps to 90% over the seeds that reached it."""
    reached_90: int
    """Seeds that reached 90%."""
    max_steps: int
    """The most steps any of its seeds ran (where a never-reached point is drawn)."""
    final_success: np.ndarray
    """Each seed's final success, in [0, 1]."""


def iteration_points(sweep: Sweep) -> list[IterationPoint]:
    """Runs with results grouped by task and pretraining iterations, iterations ascending."""
    groups: dict[tuple[str, int], list[RunRecord]] = {}
    for run in sweep.runs:
        if run.metrics is not None and run.pretrain_iterations is not None:
            groups.setdefault((run.entry.task, run.pretrain_iterations), []).append(run)
    points = []
    for (task, iterations), runs in sorted(groups.items(), key=lambda kv: (list(TASK_NAMES).index(kv[0][0]), kv[0][1])):
        s90, reached = _median_step([r.metrics.steps_to_90 for r in runs])
        points.append(IterationPoint(
            task, iterations, len(runs), s90, reached, max(r.steps_done or 0 for r in runs),
            np.array([r.metrics.final_success for r in runs]),
        ))
    return points


def iterations_figure(points: Sequence[IterationPoint], out: Path) -> FigureInfo:
    fig = Figure(figsize=(9.6, 3.8))
    ax90, axfin = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for task in dict.fromkeys(p.task for p in points):
        mine = [p for p in points if p.task == task]
        its = np.array([p.iterations for p in mine])
        reached = np.array([p.steps_to_90 is not None for p in mine])
        line = ax90.plot(its[reached], [p.steps_to_90 for p in mine if p.steps_to_90 is not None], "o-", label=TASK_NAMES[task])[0]
        if (~reached).any():
            ax90.plot(its[~reached], [p.max_steps for p in mine if p.steps_to_90 is None], "x", color=line.get_color(),
                      markersize=9, label=f"{TASK_NAMES[task]}: no seed reached 90% (at its last step)")
        means = np.array([p.final_success.mean() for p in mine])
        axfin.plot(its, 100 * means, "o-", color=line.get_color(), label=f"{TASK_NAMES[task]} (mean)")
        seeds_x = np.concatenate([np.full(p.final_success.size, p.iterations) for p in mine])
        axfin.scatter(seeds_x, 100 * np.concatenate([p.final_success for p in mine]), color=line.get_color(), alpha=0.35, s=14)
    ticks = sorted({p.iterations for p in points})
    for ax in (ax90, axfin):
        ax.set_xscale("symlog", linthresh=100)  # 0 iterations sits on the linear part
        ax.set_xticks(ticks, [str(t) for t in ticks])
        ax.minorticks_off()
        ax.set_xlabel("CURL pretraining iterations")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    ax90.set(title="Steps to 90% success", ylabel="env steps (median over seeds that reached it)")
    axfin.set(title="Final success", ylabel="final success, last step (%)", ylim=(-3, 103))
    file = "pretrain_iterations.png"
    _save(fig, out / file)
    caption = (
        "Fig. 6, pretraining iterations: left, the median steps to 90% over the seeds that reached it "
        "(x: no seed did, drawn at its last step); right, final success (mean of the last 3 evaluations), "
        "the line the mean over seeds and dots the seeds, no CI band."
    )
    return FigureInfo(file, "Fig. 6: steps to 90% and final success against pretraining iterations", caption)


# ------------------------------------------------------------------ markdown


def _md(text: Any) -> str:
    return str(text).replace("|", "\\|")


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    lines = ["| " + " | ".join(map(_md, header)) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(_md, row)) + " |" for row in rows]
    return lines


def _pct(x: float) -> str:
    return f"{100 * x:.0f}"


def _steps_with_count(step: int | None, k: int, n: int) -> str:
    return format_steps(None) if step is None else f"{format_steps(step)} ({k}/{n})"


def _cell_text(cell: Cell | None) -> str:
    if cell is None:
        return "no results yet"
    text = (
        f"{_steps_with_count(cell.steps_to_90, cell.reached_90, cell.n)} / "
        f"{_steps_with_count(cell.steps_to_convergence, cell.converged, cell.n)} / "
        f"{_pct(cell.final_success)} (n={cell.n})"
    )
    return text + ("*" if cell.unfinished else "")


def _image(fig: FigureInfo) -> list[str]:
    return [f"![{fig.title}]({fig.file})", "", f"*{fig.caption}*", ""]


def _header_lines(sweep: Sweep, now: dt.datetime) -> list[str]:
    steps = "the preset's own" if sweep.steps is None else f"{sweep.steps:,}"
    machines = "; ".join(f"`{d}`" for d in sweep.device_names) or "unknown"
    return [
        f"# {_title(sweep.experiment)}: sweep report",
        "",
        f"- Sweep: `{sweep.path}`",
        f"- Experiment: `{sweep.experiment}`, preset `{sweep.preset}`, steps per run: {steps}, device: `{sweep.device}`",
        f"- Seeds: {', '.join(map(str, sweep.seeds)) or 'none'}",
        f"- Runs: {len(sweep.runs)} planned; {sweep.count('finished')} finished, {sweep.count('unfinished')} unfinished, "
        f"{sweep.count('missing')} missing",
        f"- Machine(s): {machines}",
        f"- Written: {now.strftime('%Y-%m-%d %H:%M %Z').strip()}",
        "",
        "Success means `is_success` at the last step of an evaluation episode (FERM counted any step; "
        "the any-step rate is reported beside it). Final success is the mean of the last 3 evaluations.",
        "",
    ]


def _our_table(sweep: Sweep) -> list[str]:
    tasks = sweep.tasks
    header = ["method", *(f"{TASK_NAMES[t]} 90% / conv / final" for t in tasks), "ms/step",
              "final, any step (" + " / ".join(TASK_NAMES[t] for t in tasks) + ")"]
    rows = []
    for label in sweep.labels:
        cells = [table_cell(sweep.group(t, label)) for t in tasks]
        runs = [r for t in tasks for r in sweep.group(t, label)]
        ms = [r.metrics.ms_per_step for r in runs]
        devices = {r.device_name for r in runs}
        ms_text = "–" if not ms else f"{np.mean(ms):.1f} (n={len(ms)})" + ("†" if len(devices) > 1 else "")
        any_text = " / ".join("–" if c is None else _pct(c.final_success_any) for c in cells)
        rows.append([label, *map(_cell_text, cells), ms_text, any_text])
    return [
        "### Ours",
        "",
        *_table(header, rows),
        "",
        "Each cell: steps to 90% / steps to convergence / final success (%). Steps are the median over the seeds "
        "that reached them, with how many did (k/n); – when none did, as in the paper. Final success is the mean "
        "over the n seeds. ms/step: training time per env step (evaluation excluded), mean over the label's runs on "
        "all tasks, on the machine(s) above. * includes unfinished runs (metrics of their curves so far). "
        "† runs on more than one machine.",
        "",
    ]


def _paper_table(sweep: Sweep) -> list[str]:
    present = [label for label in sweep.labels if label in PAPER_TABLE1]
    if not present:
        return ["No label of this sweep is one of the paper's Table 1 methods (ferm, svea-cnn, svea-vit, dcct).", ""]
    tasks = sweep.tasks
    rows = []
    for label in present:
        row = PAPER_TABLE1[label]
        cells = [" / ".join([format_steps(row.cells[t][0]), format_steps(row.cells[t][1]), f"{row.cells[t][2]:g}"]) for t in tasks]
        rows.append([f"{row.method} ({label})", *cells, f"{row.ms_per_step:g}"])
    header = ["method", *(f"{TASK_NAMES[t]} 90% / conv / final" for t in tasks), "ms/step"]
    return [
        "### The paper's Table 1",
        "",
        *_table(header, rows),
        "",
        "The paper's numbers, for the methods and tasks of this sweep; its ms/step is on the paper's hardware.",
        "",
    ]


def _aggregate_matrices(sweep: Sweep, tasks: Sequence[str]) -> tuple[dict[str, np.ndarray], list[str]]:
    """Each label's (num_seeds, num_tasks) final scores, and a note on every label left out."""
    matrices: dict[str, np.ndarray] = {}
    notes = []
    for label in sweep.labels:
        lacking = [TASK_NAMES[t] for t in tasks if not sweep.group(t, label)]
        if lacking:
            notes.append(f"{label}: left out, no results on {', '.join(lacking)}.")
            continue
        scores, seeds = final_scores(sweep, label, tasks)
        if seeds:
            matrices[label] = scores
        else:
            notes.append(f"{label}: left out, no seed has results on every task.")
    return matrices, notes


def _aggregate_lines(sweep: Sweep, out: Path) -> list[str]:
    lines = ["## Aggregates across tasks (rliable)", ""]
    tasks = sweep.tasks_with_results
    matrices, notes = _aggregate_matrices(sweep, tasks)
    if not matrices:
        return lines + [
            "Skipped: no label has a seed with results on every task with results ("
            + ", ".join(TASK_NAMES[t] for t in tasks) + "), so there is no score matrix to aggregate. " + " ".join(notes),
            "",
        ]
    iqm = iqm_intervals(matrices)
    lines += [
        f"Tasks: {', '.join(TASK_NAMES[t] for t in tasks)}. Score per run: final success (mean of the last 3 "
        "evaluations, last-step success; so far, for unfinished runs), over each label's seeds with results on every "
        f"task. CIs: {CONFIDENCE:.0%} stratified bootstrap over seeds (rliable, {BOOTSTRAP_REPS} reps).",
        "",
        *_table(["label", "IQM final success (%)", "95% CI", "seeds"],
                [[k, f"{100 * v.point:.1f}", f"[{100 * v.low:.1f}, {100 * v.high:.1f}]", matrices[k].shape[0]] for k, v in iqm.items()]),
        "",
    ]
    lines += [f"- {n}" for n in notes] + ([""] if notes else [])
    poi: dict[str, Interval] = {}
    others = {k: v for k, v in matrices.items() if k != "dcct"}
    if "dcct" in matrices and others:
        poi = improvement_intervals(matrices["dcct"], others)
        lines += [
            *_table(["comparison", "P(dcct > other)", "95% CI"],
                    [[f"dcct > {k}", f"{v.point:.2f}", f"[{v.low:.2f}, {v.high:.2f}]"] for k, v in poi.items()]),
            "",
        ]
    else:
        why = "dcct is not among the labels aggregated" if "dcct" not in matrices else "there is no other label to compare dcct with"
        lines += [f"No probability of improvement: {why}.", ""]
    return lines + _image(aggregates_figure(iqm, poi, out))


def _iteration_lines(sweep: Sweep, out: Path) -> list[str]:
    points = iteration_points(sweep)
    lines = ["## Fig. 6: pretraining iterations", ""]
    if not points:
        return lines + ["No run with results has `curl.iterations` in its config.json.", ""]
    rows = [[TASK_NAMES[p.task], p.iterations, _steps_with_count(p.steps_to_90, p.reached_90, p.n),
             f"{_pct(float(p.final_success.mean()))} (n={p.n})"] for p in points]
    return lines + [*_table(["task", "CURL iterations", "steps to 90%", "final success (%)"], rows), ""] + _image(
        iterations_figure(points, out)
    )


def _runs_table(sweep: Sweep) -> list[str]:
    rows = []
    for r in sweep.runs:
        e = r.entry
        rows.append([
            e.name, TASK_NAMES[e.task], e.label, e.seed, r.status,
            "–" if r.steps_done is None else f"{r.steps_done:,}",
            "–" if r.metrics is None else _pct(r.metrics.final_success),
            r.device_name or "–", r.versions.get("torch", "–"), r.versions.get("mujoco", "–"),
            r.versions.get("dcct_commit", "–"), "–" if r.wall_s is None else f"{r.wall_s / 60:.1f}",
        ])
    header = [
        "run", "task", "label", "seed", "status", "steps done", "final success (%)", "device", "torch", "mujoco",
        "dcct commit", "wall (min)",
    ]
    return ["## Runs", "", *_table(header, rows), ""]


def _robustness_lines(sweep: Sweep) -> list[str]:
    """The robustness table, from the runs that `dcct eval --perturb` has evaluated (none: no section)."""
    from dcct.experiments.robustness import read_robustness, robustness_markdown, robustness_rows

    results: dict[str, list[dict]] = {}
    for r in sweep.runs:
        data = read_robustness(sweep.path / "runs" / r.name)
        if data is not None:
            name = r.entry.label if len(sweep.tasks) == 1 else f"{r.entry.label} ({TASK_NAMES[r.entry.task]})"
            results.setdefault(name, []).append(data)
    if not results:
        return []
    episodes = sorted({d["episodes"] for per_seed in results.values() for d in per_seed})
    return [
        "## Robustness", "",
        f"Success under visual perturbations (docs/robustness.md), from `dcct eval RUN --perturb ...` on each run's "
        f"final policy, {', '.join(map(str, episodes))} episodes per condition on the same fixed seeds. Kept: mean "
        "perturbed success over mean clean success. CIs: 95% percentile bootstrap over seeds.", "",
        *robustness_markdown(robustness_rows(results)), "",
    ]


def render_report(sweep: Sweep, out: Path, now: dt.datetime | None = None) -> str:
    """report.md's text; writes its PNGs into `out` (which must exist)."""
    lines = _header_lines(sweep, now or dt.datetime.now().astimezone())
    lines += ["## Table 1, in the paper's layout", "", *_our_table(sweep), *_paper_table(sweep)]
    figures = [f for t in sweep.tasks if (f := curve_figure(sweep, t, out)) is not None]
    curves_title = "Learning curves" if sweep.experiment == "table1" else _title(sweep.experiment)
    lines += [f"## {curves_title}", ""] + [line for f in figures for line in _image(f)]
    lines += _aggregate_lines(sweep, out)
    if sweep.experiment == "ablation-pretrain":
        lines += _iteration_lines(sweep, out)
    lines += _robustness_lines(sweep)
    lines += _runs_table(sweep)
    return "\n".join(lines)


def write_report(sweep_dir: Path, out: Path | None = None) -> Path:
    """Write `out`/report.md and its PNGs (out defaults to `sweep_dir`/report); return report.md's path."""
    sweep = load_sweep(Path(sweep_dir))
    out = Path(sweep_dir) / "report" if out is None else Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DcctError(f"cannot create the report directory {out} ({exc}); pass another output directory") from None
    path = out / REPORT_FILE
    path.write_text(render_report(sweep, out))
    return path
