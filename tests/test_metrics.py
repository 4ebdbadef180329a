import math

import pytest

from dcct.errors import DcctError
from dcct.metrics import (
    RunMetrics,
    final_success,
    format_steps,
    ms_per_step,
    steps_to_convergence,
    steps_to_threshold,
    summarize,
)


def test_clean_rising_curve():
    steps = [1000, 2000, 3000, 4000, 5000, 6000]
    success = [0.1, 0.5, 0.8, 0.92, 1.0, 1.0]
    # final = mean(0.92, 1.0, 1.0) = 0.9733; 0.92 is 0.0533 away (out), so convergence starts at 5K.
    assert steps_to_threshold(steps, success) == 4000
    assert final_success(success) == pytest.approx(2.92 / 3)
    assert steps_to_convergence(steps, success) == 5000


def test_dip_after_reaching_90_percent():
    steps = [1000, 2000, 3000, 4000, 5000, 6000, 7000]
    success = [0.3, 0.9, 0.6, 0.95, 1.0, 1.0, 0.95]
    # steps to 90% is the first crossing (2K), not the one after the dip.
    # final = mean(1.0, 1.0, 0.95) = 0.9833; 0.95 (4K) is 0.0333 away, 0.6 (3K) is far: converged at 4K.
    assert steps_to_threshold(steps, success) == 2000
    assert steps_to_convergence(steps, success) == 4000


def test_curve_that_never_reaches_90_percent():
    steps = [1000, 2000, 3000, 4000, 5000]
    success = [0.2, 0.5, 0.6, 0.62, 0.6]
    m = summarize(steps, success, train_wall_seconds=40.0, env_steps=5000)
    assert m.steps_to_90 is None
    assert format_steps(m.steps_to_90) == "\u2013"
    # final = mean(0.6, 0.62, 0.6) = 0.6067; 3K-5K are within 0.05 of it, 0.5 (2K) is 0.107 away.
    assert m.steps_to_convergence == 3000
    assert m.final_success == pytest.approx(1.82 / 3)


def test_oscillating_curve_never_converges():
    steps = [1000, 2000, 3000, 4000, 5000, 6000]
    success = [0.0, 1.0, 0.0, 1.0, 0.0, 1.0]
    # final = mean(1, 0, 1) = 0.6667, and the last evaluation itself is 0.333 away: no settled suffix.
    assert steps_to_convergence(steps, success) is None
    assert steps_to_threshold(steps, success) == 2000


def test_single_evaluation():
    m = summarize([5000], [0.4], train_wall_seconds=10.0, env_steps=5000)
    assert m == RunMetrics(steps_to_90=None, steps_to_convergence=5000, final_success=0.4, ms_per_step=2.0, num_evals=1)
    assert summarize([5000], [0.9], 1.0, 5000).steps_to_90 == 5000


def test_fewer_evaluations_than_last_average_them_all():
    assert final_success([0.5, 1.0]) == 0.75
    assert final_success([0.1, 0.2, 0.5, 1.0], last=1) == 1.0


def test_ties_are_inclusive():
    # Exactly 0.9 counts as reaching 90%, also when it comes out of a float sum.
    assert steps_to_threshold([1, 2], [0.89, 0.9]) == 2
    assert steps_to_threshold([1], [0.3 * 3]) == 1  # 0.8999999999999999
    # Exactly 0.05 from final counts as within. With last=2, final = mean(1.0, 1.0) = 1.0, and
    # 1.0 - 0.95 comes out as 0.050000000000000044 in floats, which must still count.
    assert 1.0 - 0.95 > 0.05
    assert steps_to_convergence([1, 2, 3, 4], [0.5, 0.95, 1.0, 1.0], last=2) == 2
    assert summarize([1, 2, 3, 4, 5], [0.5, 0.95, 1.0, 1.0, 1.0], 1.0, 5).steps_to_convergence == 2
    # Just past the tolerance does not count.
    assert steps_to_convergence([1, 2, 3, 4], [0.5, 0.949, 1.0, 1.0], last=2) == 3


def test_the_first_cpu_probe_curve():
    steps = [3000, 6000, 9000, 10000, 11000, 12000, 13000]
    success = [0.4, 0.7, 0.9, 0.7, 0.4, 1.0, 0.9]
    # steps to 90%: 9K is the first evaluation with success >= 0.9.
    # final: mean(0.4, 1.0, 0.9) = 2.3 / 3 = 0.7667.
    # convergence: the last evaluation, 0.9, is |0.9 - 0.7667| = 0.133 > 0.05 from final, so no
    # suffix of the curve stays in the band [0.7167, 0.8167]: not converged (None, "–" in a table).
    # That matches the probe's own reading (docs/decisions.md): "not yet stable after 9K".
    m = summarize(steps, success, train_wall_seconds=27 * 60, env_steps=13000)
    assert m.steps_to_90 == 9000
    assert m.final_success == pytest.approx(0.7667, abs=1e-4)
    assert m.steps_to_convergence is None
    assert m.num_evals == 7
    assert m.to_dict() == {
        "steps_to_90": 9000,
        "steps_to_convergence": None,
        "final_success": m.final_success,
        "ms_per_step": pytest.approx(27 * 60 / 13000 * 1000),
        "num_evals": 7,
    }
    # Two more evaluations at 0.9 (14K, 15K): final = mean(1.0, 0.9, 0.9) = 0.9333. 13K-15K are
    # 0.033 away, 12K's 1.0 is 0.067 away: converged at 13K.
    assert steps_to_convergence(steps + [14000, 15000], success + [0.9, 0.9]) == 13000


def test_ms_per_step():
    assert ms_per_step(91.4, 1000) == pytest.approx(91.4)
    assert ms_per_step(0.0, 10) == 0.0
    with pytest.raises(DcctError, match="env_steps"):
        ms_per_step(1.0, 0)
    with pytest.raises(DcctError, match="wall time"):
        ms_per_step(-1.0, 10)
    with pytest.raises(DcctError, match="wall time"):
        ms_per_step(math.nan, 10)


@pytest.mark.parametrize(
    ("step", "text"),
    [
        (8000, "8K"),
        (62000, "62K"),
        (950, "950"),
        (12500, "12.5K"),
        (0, "0"),
        (1000, "1K"),
        (151000, "151K"),
        (1001, "1.001K"),
        (2_000_000, "2000K"),
        (None, "\u2013"),
    ],
)
def test_format_steps(step, text):
    assert format_steps(step) == text


def test_bad_curves_are_clear_errors():
    with pytest.raises(DcctError, match="3 evaluation steps but 2 success rates"):
        summarize([1, 2, 3], [0.1, 0.2], 1.0, 3)
    with pytest.raises(DcctError, match="must increase, but 2000 follows 2000"):
        steps_to_threshold([1000, 2000, 2000], [0.1, 0.2, 0.3])
    with pytest.raises(DcctError, match="must increase, but 1000 follows 2000"):
        steps_to_convergence([2000, 1000], [0.1, 0.2])
    with pytest.raises(DcctError, match="outside"):
        final_success([0.5, 90.0])
    with pytest.raises(DcctError, match="outside"):
        steps_to_threshold([1], [-0.1])
    with pytest.raises(DcctError, match="outside"):
        final_success([math.nan])
    with pytest.raises(DcctError, match="no evaluations"):
        summarize([], [], 1.0, 1)
    assert steps_to_threshold([], []) is None
    with pytest.raises(DcctError, match="last"):
        final_success([0.5], last=0)


def test_a_run_that_never_learns_has_not_converged():
    steps = [0, 1000, 2000, 3000]
    assert steps_to_convergence(steps, [0.0, 0.0, 0.0, 0.0]) is None
    assert steps_to_convergence(steps, [0.0, 0.05, 0.0, 0.05]) is None  # within 0.05 of 0
    assert steps_to_convergence(steps, [0.9, 0.0, 0.0, 0.0]) is None  # unlearned
    assert steps_to_convergence(steps, [0.0, 0.1, 0.1, 0.1]) == 1000
