"""Every kind of agent starts and updates as it did when `golden_agents.json` was recorded: a
change to how agents are assembled changes no weight and no loss."""

from __future__ import annotations

import json

import numpy as np
import pytest
from agent_cases import CASES, GOLDEN, fingerprint

RECORDED = json.loads(GOLDEN.read_text())


def test_the_recorded_cases_are_the_cases_made_now():
    assert sorted(RECORDED) == sorted(CASES)


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_agent_starts_and_updates_as_recorded(case):
    made, recorded = fingerprint(case), RECORDED[case]
    for stage in ("start", "after"):
        assert len(made[stage]) == len(recorded[stage]), f"{case}: another number of tensors {stage}"
        # Another CPU may round these float sums differently in their last digits; a change in what
        # an agent computes moves them by far more.
        np.testing.assert_allclose(made[stage], recorded[stage], rtol=1e-5, atol=1e-6, err_msg=f"{case} {stage}")
    assert [sorted(m) for m in made["metrics"]] == [sorted(m) for m in recorded["metrics"]]
    for got, want in zip(made["metrics"], recorded["metrics"], strict=True):
        np.testing.assert_allclose(
            [got[k] for k in sorted(want)], [want[k] for k in sorted(want)], rtol=1e-4, atol=1e-6
        )
