"""The robustness table: success under each visual perturbation, per method, across seeds.

Input: the `robustness.json` that `dcct eval RUN --perturb ...` writes into each run directory.
Per method and perturbation the table gives the mean last-step success over seeds and the
fraction of clean success kept (mean perturbed success / mean clean success), each with a 95%
percentile bootstrap CI over seeds. The bootstrap resamples seeds, keeping each seed's clean and
perturbed rates together. With 2 seeds these CIs are coarse.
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
        rows.append(
            RobustnessRow(
                label,
                "clean",
                len(per_seed),
                _interval(np.c_[clean, clean], _mean_perturbed),
                (1.0, 1.0, 1.0) if clean.mean() > 0 else None,
            )
        )
        for name in names:
            having = [r for r in per_seed if name in r["perturbations"]]
            pairs = np.array([[r["clean"]["success_last"], r["perturbations"][name]["success_last"]] for r in having])
            kept = _interval(pairs, _kept) if pairs[:, 0].mean() > 0 else None
            rows.append(RobustnessRow(label, name, len(having), _interval(pairs, _mean_perturbed), kept))
    return rows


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
