"""Linear probes: how well a network's features hold a quantity (a position), read by a ridge regression
on held-out episodes. `benchmarks/probe_features.py` probes the critics' features with it."""

from __future__ import annotations

import numpy as np

RIDGE_PENALTIES = (1e-2, 1e-1, 1.0, 10.0, 100.0, 1000.0)


def ridge_probe(
    x: np.ndarray, targets: dict[str, np.ndarray], train: np.ndarray, test: np.ndarray, episode_len: int
) -> dict[str, dict[str, float]]:
    """Held-out fit of a ridge regression from the features `x` to each target position (metres,
    3 columns). Per target: `r2`, pooled over x, y, z, and `rmse_cm`, the root-mean-square distance
    between predicted and true position in centimetres, to set beside Fetch's 5 cm success radius.
    Each target's penalty is chosen on a split of `train` by whole episodes. Solved through an SVD,
    as features can have thousands of dimensions."""
    mean, std = x[train].mean(0), x[train].std(0) + 1e-6
    x = (x - mean) / std
    names = list(targets)
    y = np.concatenate([targets[n] for n in names], axis=1)
    y = y - y[train].mean(0)  # centred on the training rows, so the fit needs no intercept
    cut = int(0.8 * len(train)) // episode_len * episode_len  # whole episodes on each side
    fit, val = train[:cut], train[cut:]

    def predictions(rows: np.ndarray, at: np.ndarray) -> list[np.ndarray]:
        u, s, vt = np.linalg.svd(x[rows], full_matrices=False)
        uty = u.T @ y[rows]
        return [x[at] @ (vt.T @ ((s / (s**2 + p))[:, None] * uty)) for p in RIDGE_PENALTIES]

    def r2(rows: np.ndarray, predicted: np.ndarray, cols: slice) -> float:
        # Pooled over the coordinates: a coordinate that hardly varies (a block's height on the
        # table) then weighs as little as it varies, instead of dividing by almost zero.
        residual = ((y[rows, cols] - predicted[:, cols]) ** 2).sum()
        total = ((y[rows, cols] - y[rows, cols].mean(0)) ** 2).sum()
        return float(1.0 - residual / total)

    def rmse_cm(rows: np.ndarray, predicted: np.ndarray, cols: slice) -> float:
        squared = ((y[rows, cols] - predicted[:, cols]) ** 2).sum(1)
        return float(100.0 * np.sqrt(squared.mean()))

    on_val, on_test = predictions(fit, val), predictions(train, test)
    out = {}
    for i, name in enumerate(names):
        cols = slice(3 * i, 3 * i + 3)
        best = int(np.argmax([r2(val, pred, cols) for pred in on_val]))
        out[name] = {
            "r2": round(r2(test, on_test[best], cols), 3),
            "rmse_cm": round(rmse_cm(test, on_test[best], cols), 2),
        }
    return out
