"""Statistics of a sweep: Table 1's cells over seeds, learning-curve bands, and rliable's aggregates
(IQM, probability of improvement) with stratified bootstrap confidence intervals (docs/metrics.md).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache, reduce
from types import ModuleType
from typing import Any

import numpy as np

from dcct.errors import DcctError
from dcct.experiments.records import RunRecord, Sweep
from dcct.registry import TABLE1_TASKS

#: Bootstrap replications for every CI: enough for stable 95% bounds, fast on a CPU.
BOOTSTRAP_REPS = 2000
CONFIDENCE = 0.95


@dataclass(frozen=True)
class CellStats:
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


def table_cell(runs: Sequence[RunRecord]) -> CellStats | None:
    """Aggregate one grid cell's runs (those with metrics); None when none has any."""
    runs = [r for r in runs if r.metrics is not None]
    if not runs:
        return None
    s90, reached = _median_step([r.evaluated_metrics.steps_to_90 for r in runs])
    conv, converged = _median_step([r.evaluated_metrics.steps_to_convergence for r in runs])
    return CellStats(
        n=len(runs),
        steps_to_90=s90,
        reached_90=reached,
        steps_to_convergence=conv,
        converged=converged,
        final_success=float(np.mean([r.evaluated_metrics.final_success for r in runs])),
        final_success_any=float(np.mean([r.final_success_any for r in runs if r.final_success_any is not None])),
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
        raise DcctError(
            f"rliable is not importable ({exc}); install dcct's pinned dependencies: pip install -e ."
        ) from None

    return library, metrics


def _bootstrap(
    scores: Mapping[str, Any], func: Callable[..., np.ndarray]
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    rly, _ = _rliable()
    with warnings.catch_warnings():
        # rliable hands arch the seeded RandomState through arch's deprecated `random_state` argument.
        warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
        estimates: tuple[dict[str, np.ndarray], dict[str, np.ndarray]] = rly.get_interval_estimates(
            scores,
            func,
            reps=BOOTSTRAP_REPS,
            confidence_interval_size=CONFIDENCE,
            random_state=np.random.RandomState(0),
        )
    return estimates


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
    by_task = [{r.entry.seed: r.evaluated_metrics.final_success for r in sweep.group(t, label)} for t in tasks]
    seeds = sorted(set(by_task[0]).intersection(*by_task[1:])) if by_task else []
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


def success_draws(rates: Sequence[float], episodes: int, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> np.ndarray:
    """(reps,) hierarchical bootstrap draws of the mean success over seeds: the seeds resampled,
    then the episodes within each. Each seed's rate is over `episodes` episodes, and a rate of k/n
    is k successes and n − k failures, so the rate alone gives its episodes' outcomes up to order."""
    if not rates or episodes < 1:
        raise DcctError(f"no success rates to bootstrap ({len(rates)} seeds, {episodes} episodes)")
    wins = np.rint(np.asarray(rates, dtype=float) * episodes).astype(int)
    if np.any(wins < 0) or np.any(wins > episodes):
        raise DcctError(f"success rates {list(rates)} are not fractions of {episodes} episodes")
    outcomes = (np.arange(episodes)[None, :] < wins[:, None]).astype(float)  # (seeds, episodes)
    rng = np.random.default_rng(seed)
    which = rng.integers(0, len(wins), size=(reps, len(wins)))[..., None]
    picks = rng.integers(0, episodes, size=(reps, len(wins), episodes))
    draws: np.ndarray = outcomes[which, picks].mean(axis=(1, 2))
    return draws


def draws_interval(point: float, draws: np.ndarray) -> Interval:
    """`point` with the 95% percentile interval of its bootstrap `draws`."""
    tail = 100 * (1 - CONFIDENCE) / 2
    low, high = np.percentile(draws, [tail, 100 - tail])
    return Interval(float(point), float(low), float(high))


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
    for (task, iterations), runs in sorted(groups.items(), key=lambda kv: (TABLE1_TASKS.index(kv[0][0]), kv[0][1])):
        s90, reached = _median_step([r.evaluated_metrics.steps_to_90 for r in runs])
        points.append(
            IterationPoint(
                task,
                iterations,
                len(runs),
                s90,
                reached,
                max(r.steps_done or 0 for r in runs),
                np.array([r.evaluated_metrics.final_success for r in runs]),
            )
        )
    return points
