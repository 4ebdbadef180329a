import pytest

from dcct.envs.experts import evaluate_expert, make_expert
from dcct.errors import DcctError

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("task, needed", [("reach", 5), ("pick_and_place", 5), ("push", 4)])
def test_expert_solves_a_few_seeds(task, needed):
    # The full 100-seed rates are a benchmark: `dcct experts` / benchmarks/experts.py.
    results = evaluate_expert(task, range(1000, 1005))
    assert sum(r.success for r in results) >= needed


def test_unknown_task_has_no_expert():
    with pytest.raises(DcctError, match="unknown task"):
        make_expert("stack")
