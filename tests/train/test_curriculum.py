"""The expert-state reset curriculum's schedule, as the training loop applies it."""

from __future__ import annotations

import pytest

from dcct.train.build import make_trainer
from dcct.train.config import preset

pytestmark = pytest.mark.slow


def test_share_falls_linearly_to_zero_at_its_end(tmp_path):
    config = preset("cpu", "reach", "ferm").with_overrides(
        {"steps": 1000, "expert_reset_share": 0.6, "expert_reset_until": 0.5, "replay_capacity": 100}
    )
    trainer = make_trainer(config, tmp_path)
    shares = {}
    for step in (0, 250, 499, 500, 900):
        trainer.step = step
        shares[step] = trainer.expert_reset_share()
    assert shares[0] == pytest.approx(0.6) and shares[250] == pytest.approx(0.3)
    assert 0 < shares[499] < 0.01 and shares[500] == shares[900] == 0.0
    off = make_trainer(config.with_overrides({"expert_reset_share": 0.0}), tmp_path)
    assert off.expert_reset_share() == 0.0
