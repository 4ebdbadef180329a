"""Hierarchical bootstrap intervals of success rates (`dcct.experiments.statistics.success_draws`)."""

from __future__ import annotations

import numpy as np
import pytest

from dcct.errors import DcctError
from dcct.experiments.statistics import draws_interval, success_draws


def test_the_draws_centre_on_the_mean_rate_and_the_interval_holds_it():
    draws = success_draws([0.6, 0.8], episodes=100)
    assert draws.shape == (2000,)
    assert abs(draws.mean() - 0.7) < 0.01
    interval = draws_interval(0.7, draws)
    assert interval.low < 0.7 < interval.high
    assert 0.55 < interval.low and interval.high < 0.85


def test_more_episodes_narrow_the_interval():
    narrow = draws_interval(0.5, success_draws([0.5, 0.5], episodes=400))
    wide = draws_interval(0.5, success_draws([0.5, 0.5], episodes=20))
    assert narrow.high - narrow.low < (wide.high - wide.low) / 2


def test_seeds_that_disagree_widen_the_interval_over_seeds():
    agree = draws_interval(0.5, success_draws([0.5, 0.5], episodes=100))
    disagree = draws_interval(0.5, success_draws([0.1, 0.9], episodes=100))
    assert disagree.high - disagree.low > 2 * (agree.high - agree.low)


def test_a_sure_outcome_has_no_spread():
    assert np.all(success_draws([1.0, 1.0], episodes=50) == 1.0)
    assert np.all(success_draws([0.0], episodes=50) == 0.0)


def test_the_difference_of_two_clear_rates_excludes_zero():
    high, low = success_draws([0.9, 0.85], 100, seed=0), success_draws([0.2, 0.3], 100, seed=1)
    diff = draws_interval(0.625, high - low)
    assert diff.low > 0.4


@pytest.mark.parametrize(("rates", "episodes"), [([], 20), ([0.5], 0), ([1.5], 20), ([-0.1], 20)])
def test_rates_that_are_no_fractions_of_episodes_are_refused(rates, episodes):
    with pytest.raises(DcctError):
        success_draws(rates, episodes)
