"""benchmarks/gpu_check.py, the Python steps of benchmarks/gpu.sh, on CPU: the step budget, the curve, the summary."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
import gpu_check  # noqa: E402
from dcct.paper import paper_ratio_to_ferm  # noqa: E402

BENCH = {
    "rows": [
        {"method": "ferm", "env_ms": 10.0, "update_ms": 5.0, "step_ms": 20.0, "pretrain_ms": 4.0},
        {"method": "dcct", "env_ms": 10.0, "update_ms": 8.0, "step_ms": 25.0, "pretrain_ms": None},
    ]
}


def test_training_steps_fit_the_limit_in_eval_sized_increments():
    steps, why = gpu_check.training_steps(200, BENCH, pretrain_iters=500, eval_every=500, eval_episodes=10)
    assert gpu_check.LOW_STEPS <= steps <= gpu_check.HIGH_STEPS and (steps - gpu_check.LOW_STEPS) % 500 == 0
    cost = gpu_check.training_cost_s(steps, 10.0, 25.0, 8.0, 500, 500, 10)  # no CURL time: the update's
    assert cost <= gpu_check.LIMIT_SHARE * 200 < gpu_check.training_cost_s(steps + 500, 10.0, 25.0, 8.0, 500, 500, 10)
    assert f"{cost:.0f} s of 200 s" in why
    more, _ = gpu_check.training_steps(2000, BENCH, 500, 500, 10)
    assert more == gpu_check.HIGH_STEPS > steps


def test_training_steps_default_without_a_dcct_row():
    assert gpu_check.training_steps(200, None, 500, 500, 10)[0] == 3000
    assert gpu_check.training_steps(200, {"rows": BENCH["rows"][:1]}, 500, 500, 10)[0] == 3000


def _eval_csv(path: Path) -> None:
    path.write_text(
        "step,success_last,success_any,mean_return,train_s,wall_s\n"
        "0,0.0,0.1,-50,0,1\n500,0.5,0.6,-30,10,20\n1000,0.9,1.0,-10,20,40\n"
    )


def test_curve_is_a_png(tmp_path):
    _eval_csv(tmp_path / "eval.csv")
    gpu_check.write_curve(tmp_path / "eval.csv", tmp_path / "curve.png", "dcct, FetchReach")
    assert (tmp_path / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "empty.csv").write_text("step,success_last\n")
    with pytest.raises(SystemExit, match="no rows"):
        gpu_check.write_curve(tmp_path / "empty.csv", tmp_path / "x.png", "empty")


def test_summary_reads_every_step_and_checks_issue_6(tmp_path):
    out, work = tmp_path / "out", tmp_path / "work"
    (work / "run").mkdir(parents=True)
    out.mkdir()
    (work / "steps.tsv").write_text("install\tok\t0\t12\t45\nbench_paper\ttimeout\t124\t130\t130\n")
    (work / "peaks.json").write_text(json.dumps({"device": "H100", "peak_flops": {"fp32": 5e13}}))
    (out / "bench_paper.json").write_text(json.dumps({"device": "H100", **BENCH}))
    _eval_csv(work / "run" / "eval.csv")
    (work / "run" / "train.csv").write_text("step,steps_per_s\n1000,50\n1200,40\n1400,20\n")

    result = gpu_check.summary(out, work, 300.0)

    assert result["ok"] is False and [s["status"] for s in result["steps"]] == ["ok", "timeout"]
    assert result["device"] == "H100" and result["matmul_peak_tflops"] == {"fp32": 50.0}
    six = result["issue6"]
    assert six["paper_ratio"] == round(paper_ratio_to_ferm("dcct"), 2)
    assert six["paper"]["ratio"] == pytest.approx(25.0 / 20.0) and six["paper"]["meets_target"] is True
    assert six["cpu"] == "no results"
    train = result["train"]
    assert train["evaluations"] == 3 and train["finished"] is False
    assert train["ms_per_updating_step_median"] == round(1000 / 30, 2)  # rows after step 1100: 40 and 20
