"""`dcct floor`: FLOP counts of real updates, scaled linearly from a small batch, and the floor table."""

from __future__ import annotations

import json

import pytest

from dcct.bench import QUICK_OVERRIDES
from dcct.cli import main
from dcct.flops import update_flops
from dcct.train.config import preset

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("method", ["ferm", "dcct"])
def test_update_flops_are_linear_in_the_batch(method):
    """The floor counts at a small batch and scales up; that is exact only if every counted op is linear in it."""
    config = preset("cpu", "reach", method).with_overrides({**QUICK_OVERRIDES, "sac.batch_size": 8})
    at_2 = update_flops(config, count_batch=2)
    at_8 = update_flops(config, count_batch=8)
    assert at_2.batch_size == at_8.batch_size == 8 and at_2.count_batch == 2
    assert at_8.gflop_per_update > 0
    assert at_2.gflop_per_update == pytest.approx(at_8.gflop_per_update, rel=1e-9)
    assert at_2.by_op_gflop == pytest.approx(at_8.by_op_gflop, rel=1e-9)


def test_floor_counts_attention_on_cpu_and_writes_a_table(tmp_path, capsys):
    bench = tmp_path / "bench.json"
    bench.write_text(json.dumps({"preset": "cpu", "rows": [{"method": "ferm", "update_ms": 10.0}]}))
    out = tmp_path / "floor.json"
    assert (
        main(["floor", "--quick", "--preset", "cpu", "--methods", "dcct", "--bench", str(bench), "--out", str(out)])
        == 0
    )
    results = json.loads(out.read_text())
    rows = {r["method"]: r for r in results["rows"]}
    assert list(rows) == ["ferm", "dcct"] and rows["ferm"]["ratio_to_ferm"] == 1.0
    assert results["peak_gflops"]["fp32"] > 0
    assert rows["dcct"]["floor_ms_fp32"] == pytest.approx(
        rows["dcct"]["gflop_per_update"] / results["peak_gflops"]["fp32"] * 1000
    )
    # the lite ViT's attention is counted (PyTorch's counter alone misses the CPU kernel); FERM has none
    assert any("attention" in op for op in rows["dcct"]["by_op_gflop"])
    assert not any("attention" in op for op in rows["ferm"]["by_op_gflop"])
    table = capsys.readouterr().out
    assert "| ferm |" in table and "measured / floor" in table and "| dcct |" in table


def test_floor_rejects_a_bench_file_of_another_preset(tmp_path, capsys):
    bench = tmp_path / "bench.json"
    bench.write_text(json.dumps({"preset": "paper", "rows": []}))
    assert main(["floor", "--quick", "--preset", "cpu", "--bench", str(bench)]) == 2
    assert "measured at preset 'paper'" in capsys.readouterr().err
