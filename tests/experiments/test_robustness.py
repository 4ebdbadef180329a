"""Retention with hierarchical bootstrap intervals, the saliency comparison and the CSV records."""

from __future__ import annotations

import numpy as np
import pytest

from dcct.experiments.robustness import hierarchical_draws, kept_difference, retention_records, robustness_rows


def run(clean: list[int], **perturbed: list[int]) -> dict:
    """One seed's robustness.json, with its episodes' outcomes."""

    def entry(outcomes: list[int]) -> dict:
        return {"success_last": float(np.mean(outcomes)), "successes": outcomes}

    return {
        "episodes": len(clean),
        "clean": entry(clean),
        "perturbations": {name.replace("_", "-"): entry(o) for name, o in perturbed.items()},
    }


def test_paired_draws_keep_a_condition_equal_to_clean_at_exactly_one():
    clean = np.random.default_rng(0).integers(0, 2, (2, 50)).astype(float)
    draws = hierarchical_draws(clean, clean.copy(), reps=500)
    assert draws.shape == (500, 2) and np.array_equal(draws[:, 0], draws[:, 1])


def test_rows_use_episode_outcomes_and_their_intervals_hold_the_point():
    rng = np.random.default_rng(1)
    seeds = [
        run(list(rng.binomial(1, 0.9, 50)), color_hard=list(rng.binomial(1, 0.4, 50)), texture=[1] * 50)
        for _ in range(2)
    ]
    rows = {r.perturbation: r for r in robustness_rows({"dcct": seeds})}
    clean = np.mean([s["clean"]["successes"] for s in seeds])
    hard = rows["color-hard"]
    assert hard.success[1] <= hard.success[0] <= hard.success[2]
    assert hard.kept is not None and hard.kept[0] == pytest.approx(hard.success[0] / clean)
    assert hard.kept[2] - hard.kept[1] < 0.5  # 100 episodes: narrower than a 2-seed bootstrap of rates
    assert rows["texture"].success == (1.0, 1.0, 1.0)


def test_clean_success_of_one_seed_gets_an_interval_over_its_episodes():
    rows = {r.perturbation: r for r in robustness_rows({"dcct": [run([1] * 37 + [0] * 13, texture=[0] * 50)]})}
    low, point, high = rows["clean"].success[1], rows["clean"].success[0], rows["clean"].success[2]
    assert point == pytest.approx(0.74)
    assert low < point < high  # a single seed's 50 episodes still vary


def test_rows_fall_back_to_seed_rates_without_outcomes():
    seed = {"episodes": 20, "clean": {"success_last": 0.8}, "perturbations": {"lighting": {"success_last": 0.4}}}
    rows = robustness_rows({"ferm": [seed, seed]})
    assert rows[1].kept == pytest.approx((0.5, 0.5, 0.5))


def test_the_difference_in_kept_success_has_the_right_sign_and_covers_the_truth():
    rng = np.random.default_rng(2)
    robust = [run(list(rng.binomial(1, 0.9, 50)), texture=list(rng.binomial(1, 0.85, 50))) for _ in range(2)]
    fragile = [run(list(rng.binomial(1, 0.9, 50)), texture=list(rng.binomial(1, 0.3, 50))) for _ in range(2)]
    point, low, high = kept_difference(robust, fragile, "texture")
    assert 0 < low < point < high and low < 0.85 / 0.9 - 0.3 / 0.9 < high
    assert kept_difference(robust, [{"clean": {"success_last": 1.0}, "perturbations": {}}], "texture") is None


def test_records_have_the_csv_columns_for_every_seed_and_condition():
    records = retention_records({"dcct": {1: run([1, 0], lighting=[0, 0]), 0: run([1, 1], lighting=[1, 0])}})
    assert [(r["seed"], r["condition"]) for r in records] == [
        (0, "clean"),
        (0, "lighting"),
        (1, "clean"),
        (1, "lighting"),
    ]
    assert set(records[0]) == {"method", "seed", "condition", "episodes", "success"}
    assert records[1] == {"method": "dcct", "seed": 0, "condition": "lighting", "episodes": 2, "success": 0.5}


def test_the_retention_chart_shows_the_highest_interval_and_labels_privileged_training_above_the_bars(tmp_path):
    from dcct.experiments.robustness import RobustnessRow
    from dcct.experiments.robustness_figures import retention_chart

    rows = [
        RobustnessRow("dcct", "clean", 1, (0.5, 0.4, 0.6), None),
        RobustnessRow("dcct", "texture", 1, (0.7, 0.6, 0.8), (1.4, 1.2, 1.62)),
        RobustnessRow("ferm-asym", "clean", 1, (0.5, 0.4, 0.6), None),
        RobustnessRow("ferm-asym", "texture", 1, (0.2, 0.1, 0.3), (0.4, 0.2, 0.6)),
    ]
    fig = retention_chart(rows, tmp_path / "chart.png")
    (ax,) = fig.axes
    assert (tmp_path / "chart.png").stat().st_size > 0
    assert ax.get_ylim()[1] >= 162  # the top of dcct's interval is drawn
    legend = ax.get_legend().get_window_extent()
    assert legend.y0 >= ax.get_window_extent().y1 - 1  # above the plotting area
    names = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "dcct" in names and "ferm-asym (PRIVILEGED TRAINING)" in names
