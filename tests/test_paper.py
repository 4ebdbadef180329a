"""The paper's numbers: one module, read by the report, the bench and the GPU script."""

from __future__ import annotations

import pytest

from dcct.methods import METHODS
from dcct.paper import PAPER_TABLE1, paper_ms_per_step, paper_ratio_to_ferm


def test_table1_rows_are_dcct_methods_with_every_task():
    assert set(PAPER_TABLE1) <= set(METHODS)
    for row in PAPER_TABLE1.values():
        assert set(row.cells) == {"reach", "pick_and_place", "push"}
        for steps_to_90, steps_to_convergence, final in row.cells.values():
            assert 0 <= final <= 100
            assert steps_to_90 is None or steps_to_convergence is None or steps_to_90 <= steps_to_convergence


def test_ratios_are_to_ferm_and_absent_for_methods_the_paper_does_not_time():
    assert paper_ratio_to_ferm("ferm") == 1.0
    assert paper_ratio_to_ferm("dcct") == pytest.approx(paper_ms_per_step("dcct") / paper_ms_per_step("ferm"))
    assert paper_ratio_to_ferm("dcct") > 1  # the paper's dcct is slower per step than FERM
    assert paper_ms_per_step("patch16") is None and paper_ratio_to_ferm("patch16") is None
