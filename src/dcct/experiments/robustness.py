"""The robustness table: success under each visual perturbation, per method, across seeds.

Input: the `robustness.json` that `dcct eval RUN --perturb ...` writes into each run directory.
Per method and perturbation the table gives the mean last-step success over seeds and the
fraction of clean success kept (mean perturbed success / mean clean success), each with a 95%
percentile bootstrap CI. Where every seed's json holds its episodes' outcomes (`successes`), the
bootstrap is hierarchical: it resamples seeds, then episodes within each seed, the same episodes
for the clean and the perturbed condition (they share their reset seeds). Older files hold rates
only, and their bootstrap resamples seeds alone, keeping each seed's clean and perturbed rates
together; with 2 seeds those CIs are coarse.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dcct.errors import DcctError
from dcct.train.policy import ROBUSTNESS_FILE

BOOTSTRAP_REPS = 2000


@dataclass(frozen=True)
class RobustnessRow:
    label: str
    perturbation: str
    seeds: int
    success: tuple[float, float, float]
    """Mean last-step success over seeds, and its 95% CI (low, high)."""
    kept: tuple[float, float, float] | None
    """Mean perturbed / mean clean success with its CI; None when clean success is 0 for every seed."""


def read_robustness(run_dir: Path) -> dict[str, Any] | None:
    """A run's robustness.json, or None when it has none."""
    path = Path(run_dir) / ROBUSTNESS_FILE
    if not path.exists():
        return None
    try:
        data: dict[str, Any] = json.loads(path.read_text())
        data["clean"]["success_last"], data["perturbations"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as exc:
        raise DcctError(f"{path} is unreadable ({exc}); rerun `dcct eval {run_dir} --perturb ...`") from None
    return data


def _outcomes(per_seed: Sequence[dict[str, Any]], condition: str) -> np.ndarray | None:
    """(seeds, episodes) 0/1 last-step outcomes of `condition` ("clean" or a perturbation), or None
    when a seed's json has no outcomes or the seeds differ in episodes."""
    rows = []
    for r in per_seed:
        entry = r["clean"] if condition == "clean" else r["perturbations"].get(condition)
        if entry is None or "successes" not in entry:
            return None
        rows.append(entry["successes"])
    if len({len(x) for x in rows}) != 1:
        return None
    return np.asarray(rows, dtype=float)


def hierarchical_draws(
    clean: np.ndarray, perturbed: np.ndarray, reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> np.ndarray:
    """(reps, 2) bootstrap draws of (clean, perturbed) mean success from (seeds, episodes) outcomes:
    seeds resampled, then episodes within each, paired between the two conditions."""
    rng = np.random.default_rng(seed)
    seeds, episodes = clean.shape
    which = rng.integers(0, seeds, size=(reps, seeds))[..., None]
    picks = rng.integers(0, episodes, size=(reps, seeds, episodes))
    return np.stack([clean[which, picks].mean((1, 2)), perturbed[which, picks].mean((1, 2))], axis=1)


def _from_draws(point: float, draws: np.ndarray) -> tuple[float, float, float]:
    low, high = np.percentile(draws, [2.5, 97.5])
    return float(point), float(low), float(high)


def _interval(pairs: np.ndarray, statistic: Callable[[np.ndarray], np.ndarray]) -> tuple[float, float, float]:
    """`statistic` of (seeds, 2) [clean, perturbed] rates, with a 95% percentile bootstrap CI over seeds."""
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(pairs), size=(BOOTSTRAP_REPS, len(pairs)))
    low, high = np.percentile(statistic(pairs[idx]), [2.5, 97.5])  # pairs[idx]: (reps, seeds, 2)
    return float(statistic(pairs)), float(low), float(high)


def _mean_perturbed(x: np.ndarray) -> np.ndarray:
    return np.asarray(x[..., 1].mean(-1))


def _kept(x: np.ndarray) -> np.ndarray:
    return np.asarray(x[..., 1].mean(-1) / np.maximum(x[..., 0].mean(-1), 1e-9))


def robustness_rows(results: Mapping[str, Sequence[dict[str, Any]]]) -> list[RobustnessRow]:
    """Rows for each label (method) and condition ("clean" first), from each seed's robustness.json."""
    rows = []
    for label, per_seed in results.items():
        if not per_seed:
            continue
        names = list(dict.fromkeys(n for r in per_seed for n in r["perturbations"]))
        clean = np.array([r["clean"]["success_last"] for r in per_seed], dtype=float)
        outcomes = _outcomes(per_seed, "clean")
        if outcomes is not None:  # seeds, then episodes, as for every other condition
            success = _from_draws(outcomes.mean(), hierarchical_draws(outcomes, outcomes)[:, 0])
        else:
            success = _interval(np.c_[clean, clean], _mean_perturbed)
        kept = (1.0, 1.0, 1.0) if clean.mean() > 0 else None
        rows.append(RobustnessRow(label, "clean", len(per_seed), success, kept))
        for name in names:
            having = [r for r in per_seed if name in r["perturbations"]]
            rows.append(_row(label, name, having))
    return rows


def _row(label: str, name: str, having: Sequence[dict[str, Any]]) -> RobustnessRow:
    clean_outcomes, outcomes = _outcomes(having, "clean"), _outcomes(having, name)
    if clean_outcomes is not None and outcomes is not None and clean_outcomes.shape == outcomes.shape:
        draws = hierarchical_draws(clean_outcomes, outcomes)
        clean_mean, mean = clean_outcomes.mean(), outcomes.mean()
        kept = None
        if clean_mean > 0:
            kept = _from_draws(mean / clean_mean, draws[:, 1] / np.maximum(draws[:, 0], 1e-9))
        return RobustnessRow(label, name, len(having), _from_draws(mean, draws[:, 1]), kept)
    pairs = np.array([[r["clean"]["success_last"], r["perturbations"][name]["success_last"]] for r in having])
    kept = _interval(pairs, _kept) if pairs[:, 0].mean() > 0 else None
    return RobustnessRow(label, name, len(having), _interval(pairs, _mean_perturbed), kept)


def kept_difference(
    first: Sequence[dict[str, Any]], second: Sequence[dict[str, Any]], condition: str
) -> tuple[float, float, float] | None:
    """Clean success kept under `condition` by `first`'s seeds minus by `second`'s, with a 95% CI from
    independent hierarchical bootstraps; None without episode outcomes or without clean success."""
    kept = []
    for seed_offset, per_seed in enumerate((first, second)):
        clean, perturbed = _outcomes(per_seed, "clean"), _outcomes(per_seed, condition)
        if clean is None or perturbed is None or clean.mean() == 0:
            return None
        draws = hierarchical_draws(clean, perturbed, seed=seed_offset)
        kept.append((perturbed.mean() / clean.mean(), draws[:, 1] / np.maximum(draws[:, 0], 1e-9)))
    return _from_draws(kept[0][0] - kept[1][0], kept[0][1] - kept[1][1])


def retention_records(results: Mapping[str, Mapping[int, dict[str, Any]]]) -> list[dict[str, Any]]:
    """The machine-readable table: one record per method, seed and condition ("clean" first), with
    `method, seed, condition, episodes, success` (last-step success as a fraction)."""
    records = []
    for label, by_seed in results.items():
        for seed, data in sorted(by_seed.items()):
            conditions = {"clean": data["clean"], **data["perturbations"]}
            for condition, entry in conditions.items():
                records.append(
                    {
                        "method": label,
                        "seed": seed,
                        "condition": condition,
                        "episodes": int(data["episodes"]),
                        "success": float(entry["success_last"]),
                    }
                )
    return records


def _pct_ci(value: tuple[float, float, float] | None) -> str:
    if value is None:
        return "–"
    point, low, high = value
    return f"{100 * point:.0f} [{100 * low:.0f}, {100 * high:.0f}]"


def robustness_markdown(rows: Sequence[RobustnessRow]) -> list[str]:
    """The table as Markdown lines: one row per method and condition."""
    lines = [
        "| method | condition | success (%) [95% CI] | clean success kept (%) [95% CI] | seeds |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        kept = "–" if r.perturbation == "clean" else _pct_ci(r.kept)
        lines.append(f"| {r.label} | {r.perturbation} | {_pct_ci(r.success)} | {kept} | {r.seeds} |")
    return lines


def wide_markdown(rows: Sequence[RobustnessRow]) -> list[str]:
    """method x condition, the mean success (%) in each cell, for a compact view."""
    labels = list(dict.fromkeys(r.label for r in rows))
    conditions = list(dict.fromkeys(r.perturbation for r in rows))
    cell = {(r.label, r.perturbation): f"{100 * r.success[0]:.0f}" for r in rows}
    lines = ["| method | " + " | ".join(conditions) + " |", "|---" * (len(conditions) + 1) + "|"]
    for label in labels:
        lines.append(f"| {label} | " + " | ".join(cell.get((label, c), "–") for c in conditions) + " |")
    return lines
