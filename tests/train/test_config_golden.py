"""Every config a user makes (presets, tasks, methods, each lever) resolves to the values it did
when `golden_configs.json` was recorded: a change to how the config is built changes no run."""

from __future__ import annotations

import json

import pytest
from config_cases import GOLDEN, cases, resolved

RECORDED = json.loads(GOLDEN.read_text())


def test_the_recorded_cases_are_the_cases_made_now() -> None:
    assert sorted([RECORDED["base_case"], *RECORDED["cases"]]) == sorted(cases())


def test_the_base_case_resolves_to_its_recorded_values() -> None:
    assert resolved(cases()[RECORDED["base_case"]]) == RECORDED["base"]


@pytest.mark.parametrize("name", sorted(RECORDED["cases"]))
def test_each_case_resolves_to_its_recorded_values(name: str) -> None:
    recorded = RECORDED["cases"][name]
    expected = recorded if "error" in recorded else {**RECORDED["base"], **recorded}
    assert resolved(cases()[name]) == expected
