"""The ridge probe (`dcct.experiments.probes`): R² and the error in cm on features with a known answer."""

from __future__ import annotations

import numpy as np

from dcct.experiments.probes import ridge_probe

EPISODES, EPISODE_LEN, DIM = 40, 10, 64


def _split() -> tuple[np.ndarray, np.ndarray]:
    n = EPISODES * EPISODE_LEN
    cut = int(0.7 * EPISODES) * EPISODE_LEN
    return np.arange(cut), np.arange(cut, n)


def test_features_that_hold_a_position_linearly_read_it_back_to_the_millimetre() -> None:
    rng = np.random.default_rng(0)
    n = EPISODES * EPISODE_LEN
    goal = rng.uniform(-0.15, 0.15, size=(n, 3))
    mixing = rng.normal(size=(3, DIM))
    x = goal @ mixing + 1e-4 * rng.normal(size=(n, DIM))
    train, test = _split()
    out = ridge_probe(x, {"goal": goal}, train, test, EPISODE_LEN)
    assert out["goal"]["r2"] > 0.99
    assert out["goal"]["rmse_cm"] < 0.5


def test_features_blind_to_a_position_score_no_r2_and_its_spread_in_cm() -> None:
    rng = np.random.default_rng(1)
    n = EPISODES * EPISODE_LEN
    goal = rng.uniform(-0.15, 0.15, size=(n, 3))
    block = rng.uniform(-0.15, 0.15, size=(n, 3))
    x = np.concatenate([block @ rng.normal(size=(3, DIM)), rng.normal(size=(n, DIM))], axis=1)
    train, test = _split()
    out = ridge_probe(x, {"goal": goal, "block": block}, train, test, EPISODE_LEN)
    assert out["goal"]["r2"] < 0.1
    # Guessing the mean misses a point uniform in a 30 cm cube by sqrt(3) * 30 / sqrt(12) = 15 cm.
    assert 13.0 < out["goal"]["rmse_cm"] < 18.0
    assert out["block"]["r2"] > 0.99  # each target gets its own fit
