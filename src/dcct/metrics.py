"""Table 1's metrics, computed from one run's evaluation curve (docs/metrics.md).

A curve is two sequences of equal length: the env step of each evaluation (strictly
increasing) and its success rate in [0, 1]. Definitions (docs/decisions.md, "Metrics"):

- steps to 90%: the first evaluation step whose success rate is >= 0.9;
- final success: the mean of the last 3 evaluations (all of them when there are fewer);
- steps to convergence: the first evaluation step from which every later evaluation, itself
  included, stays within 0.05 of the final success; undefined (None) when the final success is
  itself within 0.05 of 0;
- ms per step: training wall time (evaluation excluded) / env steps, in milliseconds.

Comparisons allow `EPS` of float rounding, so a success of exactly 0.9 counts as reaching 90%
and a distance of exactly 0.05 counts as within the tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from dcct.errors import DcctError

#: Slack for float rounding in the >= and <= comparisons (e.g. 0.95 - 0.9 = 0.05000000000000004).
EPS = 1e-9


def _check_success(success: Sequence[float]) -> list[float]:
    values = [float(s) for s in success]
    for i, s in enumerate(values):
        if not 0.0 <= s <= 1.0:  # also rejects NaN
            raise DcctError(
                f"success rate {s} at evaluation {i} is outside [0, 1]; pass rates, not percentages or counts"
            )
    return values


def _check_curve(steps: Sequence[int], success: Sequence[float]) -> tuple[list[int], list[float]]:
    if len(steps) != len(success):
        raise DcctError(f"{len(steps)} evaluation steps but {len(success)} success rates; pass one step per evaluation")
    steps = [int(s) for s in steps]
    for i in range(1, len(steps)):
        if steps[i] <= steps[i - 1]:
            raise DcctError(
                f"evaluation steps must increase, but {steps[i]} follows {steps[i - 1]}; "
                "pass the evaluations in order, once each"
            )
    return steps, _check_success(success)


def _check_last(last: int) -> None:
    if last < 1:
        raise DcctError(f"last must be at least 1, got {last}")


def steps_to_threshold(steps: Sequence[int], success: Sequence[float], threshold: float = 0.9) -> int | None:
    """The first evaluation step whose success rate is >= `threshold`; None if none is (or no evaluations)."""
    steps, success = _check_curve(steps, success)
    if not 0.0 <= threshold <= 1.0:
        raise DcctError(f"threshold {threshold} is outside [0, 1]; pass a success rate such as 0.9")
    for step, s in zip(steps, success, strict=True):
        if s >= threshold - EPS:
            return step
    return None


def final_success(success: Sequence[float], last: int = 3) -> float:
    """The mean success rate of the last `last` evaluations (of all of them when there are fewer)."""
    _check_last(last)
    values = _check_success(success)
    if not values:
        raise DcctError("no evaluations: final success needs at least one; evaluate the run first")
    tail = values[-last:]
    return sum(tail) / len(tail)


def steps_to_convergence(
    steps: Sequence[int], success: Sequence[float], tolerance: float = 0.05, last: int = 3
) -> int | None:
    """The first evaluation step from which every evaluation stays within `tolerance` of the final success.

    None when even the last evaluation is farther than `tolerance` from the final success (the mean
    of the last `last` evaluations, which the last one need not be close to): then no suffix of
    the curve has settled, and the run has not converged. Also None when the final success is within
    `tolerance` of 0: a run that never learns (or unlearned everything) has not converged to a policy,
    and "converged at step 0" would rank it first.
    """
    steps, success = _check_curve(steps, success)
    if tolerance < 0:
        raise DcctError(f"tolerance must be >= 0, got {tolerance}")
    final = final_success(success, last)
    if final <= tolerance + EPS:
        return None
    first: int | None = None
    # Walk back from the end: the answer is the start of the longest suffix that stays in the band.
    for step, s in zip(reversed(steps), reversed(success), strict=True):
        if abs(s - final) > tolerance + EPS:
            break
        first = step
    return first


def ms_per_step(train_wall_seconds: float, env_steps: int) -> float:
    """Average training time per env step in milliseconds (evaluation time must be excluded by the caller)."""
    if env_steps < 1:
        raise DcctError(f"env_steps must be at least 1, got {env_steps}")
    if not (math.isfinite(train_wall_seconds) and train_wall_seconds >= 0):
        raise DcctError(f"training wall time must be a finite number of seconds >= 0, got {train_wall_seconds}")
    return train_wall_seconds / env_steps * 1000.0


@dataclass(frozen=True)
class RunMetrics:
    """One run's row of Table 1."""

    steps_to_90: int | None
    """First evaluation step with success >= 0.9; None if never."""
    steps_to_convergence: int | None
    """First evaluation step from which all evaluations stay within 0.05 of `final_success`; None if none."""
    final_success: float
    """Mean success of the last 3 evaluations, in [0, 1]."""
    ms_per_step: float
    """Training wall time per env step, in ms, evaluation excluded."""
    num_evals: int
    """How many evaluations the curve holds."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def summarize(steps: Sequence[int], success: Sequence[float], train_wall_seconds: float, env_steps: int) -> RunMetrics:
    """All of Table 1's metrics for one run, with the paper's parameters (0.9, 0.05, last 3)."""
    steps, success = _check_curve(steps, success)
    return RunMetrics(
        steps_to_90=steps_to_threshold(steps, success, 0.9),
        steps_to_convergence=steps_to_convergence(steps, success, 0.05, 3),
        final_success=final_success(success, 3),
        ms_per_step=ms_per_step(train_wall_seconds, env_steps),
        num_evals=len(steps),
    )


def format_steps(step: int | None) -> str:
    """A step count as the paper's table writes it: 8000 -> "8K", 12500 -> "12.5K", 950 -> "950", None -> "–"."""
    if step is None:
        return "\u2013"  # en dash
    step = int(step)
    if step < 0:
        raise DcctError(f"step count must be >= 0, got {step}")
    if step < 1000:
        return str(step)
    thousands, rest = divmod(step, 1000)  # integer arithmetic: exact for any step count
    return f"{thousands}.{rest:03d}".rstrip("0").rstrip(".") + "K"
