"""`dcct bench --quick`: a well-formed timing table; and the hot path hands out uint8 until the crop."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from dcct.cli import main
from dcct.data.frames import observation_shapes
from dcct.data.replay import ReplayBuffer
from dcct.errors import DcctError
from dcct.paper import PAPER_TABLE1
from dcct.views import ALL_VIEWS

pytestmark = pytest.mark.slow


def test_quick_bench_writes_a_table_with_ratios_to_ferm(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--methods", "dcct,svea-cnn", "--out", str(out)]) == 0
    results = json.loads(out.read_text())
    rows = {r["method"]: r for r in results["rows"]}
    assert list(rows) == ["ferm", "dcct", "svea-cnn"]  # ferm first: the reference
    assert rows["ferm"]["ratio_to_ferm"] == 1.0
    for r in rows.values():
        for key in ("env_ms", "update_ms", "step_ms", "peak_mem_mb"):
            assert math.isfinite(r[key]) and r[key] >= 0, (r["method"], key)
        assert r["step_ms"] > 0 and r["update_ms"] > 0 and r["env_ms"] > 0
        assert r["ratio_to_ferm"] == pytest.approx(r["step_ms"] / rows["ferm"]["step_ms"])
    assert rows["dcct"]["pretrain_ms"] > 0 and rows["svea-cnn"]["pretrain_ms"] is None  # SVEA does not pretrain
    for method in ("dcct", "svea-cnn"):  # the paper's columns come from dcct.paper, beside this run's
        paper = PAPER_TABLE1[method].ms_per_step
        assert rows[method]["paper_ms"] == paper
        assert rows[method]["paper_ratio"] == pytest.approx(paper / PAPER_TABLE1["ferm"].ms_per_step)
    table = capsys.readouterr().out
    assert "ratio to ferm" in table and "paper ms/step" in table
    dcct_row = next(line for line in table.splitlines() if line.startswith("| dcct |"))
    assert f"| {rows['dcct']['ratio_to_ferm']:.2f} | {PAPER_TABLE1['dcct'].ms_per_step:.1f} | " in dcct_row


def test_bench_times_a_strong_augmentation_beside_the_plain_method(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--methods", "dcct", "--strong", "conv,overlay", "--out", str(out)]) == 0
    results = json.loads(out.read_text())
    rows = {r["method"]: r for r in results["rows"]}
    assert list(rows) == ["ferm", "dcct", "dcct-aug"] and results["strong"] == "conv,overlay"
    assert rows["dcct-aug"]["update_ms"] > 0 and rows["dcct-aug"]["paper_ms"] is None
    assert main(["bench", "--quick", "--methods", "dcct", "--strong", "none"]) == 2


def test_bench_times_whole_update_cycles_so_the_pixel_actor_is_in_every_sample(monkeypatch):
    """The privileged critic's pixel actor updates on every 2nd call only; a median of single calls
    could time none of them. Each timed sample must hold as many of its updates as of the critic's."""
    from dcct.agents.asym_sac import AsymmetricSACAgent
    from dcct.agents.state_sac import StateSACAgent
    from dcct.bench import QUICK_OVERRIDES, bench_method, update_cycle
    from dcct.train.config import preset

    config = preset("cpu", "push", "dcct").with_overrides(
        {**QUICK_OVERRIDES, "privileged_critic": True, "her_ratio": 0.8, "privileged_actor_rows": "all"}
    )
    assert update_cycle(config) == 2
    counts = {"critic": 0, "pixel actor": 0}

    def counting(name, fn):
        def wrapper(self, *args, **kwargs):
            counts[name] += 1
            return fn(self, *args, **kwargs)

        return wrapper

    monkeypatch.setattr(StateSACAgent, "update", counting("critic", StateSACAgent.update))
    monkeypatch.setattr(
        AsymmetricSACAgent, "_update_pixel_actor", counting("pixel actor", AsymmetricSACAgent._update_pixel_actor)
    )
    repeats, warmup = 3, 1
    timing = bench_method(config, repeats, warmup)
    assert timing.update_ms > 0
    # Each update and each training step (warm-up included) is a whole cycle of 2 updates: the
    # pixel actor ran on exactly half of them, not on none and not by luck of the draw.
    # The fill's last random step updates once first (update 0, with the pixel actor).
    timed_updates = 2 * (repeats + warmup) * 2  # the update's samples, then the training step's
    assert counts["critic"] == 1 + timed_updates
    assert counts["pixel actor"] == 1 + timed_updates // 2


def test_bench_times_named_variants_beside_the_plain_method(tmp_path):
    out = tmp_path / "bench.json"
    argv = ["bench", "--quick", "--methods", "dcct", "--variant", "ms0=--multisample 0", "--out", str(out)]
    assert main(argv) == 0
    results = json.loads(out.read_text())
    assert [r["method"] for r in results["rows"]] == ["ferm", "dcct", "dcct-ms0"]
    assert results["variants"] == {"ms0": {"multisample": 0}}
    assert main(["bench", "--quick", "--methods", "dcct", "--variant", "ms0"]) == 2
    assert main(["bench", "--quick", "--methods", "dcct", "--variant", "x=--no-such-field 1"]) == 2


def test_bench_rejects_an_unknown_method(capsys):
    assert main(["bench", "--quick", "--methods", "dcct,fern"]) == 2
    assert "unknown method 'fern'" in capsys.readouterr().err
    with pytest.raises(DcctError, match="--repeats"):
        from dcct.bench import BenchConfig

        BenchConfig(repeats=0)


def test_replay_hands_out_uint8_on_the_device_until_the_crop():
    """The hot path: frames stay uint8 from the env to the device; only the agent's crop converts them."""
    shapes = observation_shapes(ALL_VIEWS, 48)
    buffer = ReplayBuffer(shapes, 4, 64, torch.device("cpu"), seed=0)
    rng = np.random.default_rng(0)
    obs = {v: rng.integers(0, 255, s, dtype=np.uint8) for v, s in shapes.items()}
    for _ in range(20):
        buffer.add(obs, np.zeros(4, np.float32), -1.0, obs, False, False)
    batch = buffer.sample(8)
    for view in ALL_VIEWS:
        assert batch.obs[view].dtype == torch.uint8 and batch.next_obs[view].dtype == torch.uint8
    assert buffer.sample_observations(4, demos_only=False)["eye_to_hand"].dtype == torch.uint8
    from dcct.data.augment import random_crop

    cropped = random_crop({v: batch.obs[v] for v in ALL_VIEWS}, 44)
    assert all(c.dtype == torch.uint8 and c.shape[-1] == 44 for c in cropped.values())  # still uint8 after it
