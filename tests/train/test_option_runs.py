"""dcct runs with the options beside the paper's recipe: SVEA's strong augmentation (`--svea.strong`)
and IBRL (`--ibrl.enabled`). Each trains, resumes, and its saved config says what was built."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from tiny_runs import record_demo_file, rows, tiny  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory) -> Path:
    return record_demo_file(tmp_path_factory.mktemp("demos"))


def test_a_dcct_run_with_a_mixed_strong_augmentation_trains_and_resumes(demo_file, tmp_path, capsys):
    from dcct.cli import main

    out = tmp_path / "run"
    args = tiny(demo_file, "--method", "dcct", "--out", str(out))
    assert main([*args, "--steps", "100", "--svea.strong", "conv,overlay"]) == 0
    assert json.loads((out / "config.json").read_text())["svea"]["strong"] == "conv,overlay"
    losses = [float(r["critic_loss"]) for r in rows(out / "train.csv") if r.get("critic_loss")]
    assert losses and all(math.isfinite(x) for x in losses)
    assert main(["train", "--resume", str(out), "--steps", "160", "--quiet"]) == 0
    assert json.loads((out / "summary.json").read_text())["finished"]
    assert main(["train", "--resume", str(out), "--svea.strong", "none", "--steps", "300", "--quiet"]) == 2
    capsys.readouterr()


def test_an_ibrl_run_clones_the_demos_trains_resumes_refuses_export_and_is_read_back(demo_file, tmp_path, capsys):
    from dcct.cli import main

    out = tmp_path / "ibrl"
    args = tiny(demo_file, "--method", "dcct", "--out", str(out))
    assert main([*args, "--steps", "100", "--ibrl.enabled", "true", "--ibrl.bc-iterations", "5"]) == 0
    assert len(rows(out / "ibrl_bc.csv")) == 5
    assert json.loads((out / "config.json").read_text())["ibrl"]["enabled"] is True
    shares = [float(r["ibrl_bc_share"]) for r in rows(out / "train.csv") if r["ibrl_bc_share"]]
    assert shares and all(0 <= s <= 1 for s in shares)
    sys.path.insert(0, str(Path(__file__).parents[2] / "benchmarks"))
    from ibrl_use import ibrl_use  # the same share, read back from the checkpoint's replay

    use = ibrl_use(out, batches=2, episodes=1)
    assert set(use["success"]) == {"bc_alone", "ibrl"} and use["episodes"] == 1
    assert use["step"] == 100 and use["rows"] == 2 * json.loads((out / "config.json").read_text())["sac"]["batch_size"]
    assert all(0 <= use[k] <= 1 for k in ("target_bc_share", "act_bc_share"))
    assert use["mean_action_distance"] > 0
    from hindsight_moves import hindsight_moves  # which of pixel HER's copies a travel threshold keeps

    every = hindsight_moves(out, episodes=1, copies=3, min_move=0.0)
    assert every["copies_kept_share"] == 1.0 and every["travel_furthest_mean_m"] >= every["travel_last_mean_m"]
    assert hindsight_moves(out, episodes=1, copies=3, min_move=10.0)["copies_kept_share"] == 0.0
    assert main(["train", "--resume", str(out), "--steps", "160", "--quiet"]) == 0
    assert main(["export", str(out)]) == 2
    assert "IBRL policy picks" in capsys.readouterr().err
    assert main(["eval", str(out), "--episodes", "1"]) == 0
