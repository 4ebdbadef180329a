"""The expert-state reset curriculum's schedule, as the training loop applies it."""

from __future__ import annotations

import numpy as np
import pytest

from dcct.train.build import make_trainer
from dcct.train.config import preset
from dcct.train.levers.expert_reset import ExpertResetConfig, ExpertResetSchedule


def test_share_falls_linearly_to_zero_at_its_end():
    schedule = ExpertResetSchedule(ExpertResetConfig(share=0.6, until=0.5), 1000, np.random.default_rng(0))
    shares = {step: schedule.share(step) for step in (0, 250, 499, 500, 900)}
    assert shares[0] == pytest.approx(0.6) and shares[250] == pytest.approx(0.3)
    assert 0 < shares[499] < 0.01 and shares[500] == shares[900] == 0.0


def test_early_episodes_start_from_expert_states_and_late_ones_do_not():
    schedule = ExpertResetSchedule(ExpertResetConfig(share=1.0, until=0.5, max_steps=3), 1000, np.random.default_rng(0))
    early = [schedule.reset_options(0) for _ in range(20)]
    assert all(o is not None and 1 <= o["expert_steps"] <= 3 for o in early)
    assert all(schedule.reset_options(step) is None for step in (500, 999))


@pytest.mark.slow
def test_a_run_gets_the_schedule_only_when_its_share_is_above_zero(tmp_path):
    config = preset("cpu", "reach", "ferm").with_overrides(
        {"steps": 1000, "expert_reset_share": 0.6, "expert_reset_until": 0.5, "replay_capacity": 100}
    )
    (schedule,) = make_trainer(config, tmp_path).hooks.hooks
    assert isinstance(schedule, ExpertResetSchedule) and schedule.share(250) == pytest.approx(0.3)
    assert make_trainer(config.with_overrides({"expert_reset_share": 0.0}), tmp_path).hooks.hooks == []
