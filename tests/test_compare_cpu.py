"""benchmarks/compare_cpu.py sets methods side by side from their committed results."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from compare_cpu import compare, load_run, verdict  # noqa: E402


def write_run(folder: Path, method: str, seed: int, curve: list[float], final: float | None) -> None:
    record = {
        "task": "push",
        "method": method.split("-")[0],
        "seed": seed,
        "steps_run": 1000 * len(curve),
        "finished": True,
    }
    if final is not None:
        record["final_eval"] = {"episodes": 100, "seed_base": 0, "success_last": final, "success_any": final}
    (folder / f"{method}_s{seed}.json").write_text(json.dumps(record))
    rows = ["step,success_last,success_any,mean_return,train_s,wall_s"]
    rows += [f"{1000 * (i + 1)},{s},{s},-10,1,1" for i, s in enumerate(curve)]
    (folder / f"{method}_s{seed}_eval.csv").write_text("\n".join(rows) + "\n")


def test_a_clear_gap_is_a_loss_and_a_tie_is_not_resolved(tmp_path):
    for seed in (0, 1):
        write_run(tmp_path, "a", seed, [0.0, 0.9, 0.95, 0.9], 0.92)
        write_run(tmp_path, "b", seed, [0.0, 0.1, 0.05, 0.1], 0.08)
        write_run(tmp_path, "c", seed, [0.0, 0.9, 0.9, 0.95], 0.91)
    runs = {m: [load_run(tmp_path, m, s) for s in (0, 1)] for m in ("a", "b", "c")}
    rows = {(r.measure, r.method): r for r in compare(runs)}
    final_a = rows["final", "a"].success
    assert final_a is not None and abs(final_a.point - (0.9 + 0.95 + 0.9) / 3) < 1e-9
    assert rows["final", "a"].minus_first is None
    assert verdict(rows["final", "b"].minus_first) == "loss"
    assert verdict(rows["final_eval_last", "b"].minus_first) == "loss"
    assert verdict(rows["final", "c"].minus_first) == "not resolved"
    assert verdict(rows["final_eval_any", "c"].minus_first) == "not resolved"


def test_a_run_without_a_final_evaluation_has_no_such_measure(tmp_path):
    write_run(tmp_path, "a", 0, [0.5, 0.5, 0.5], 0.5)
    write_run(tmp_path, "b", 0, [0.5, 0.5, 0.5], None)
    runs = {m: [load_run(tmp_path, m, 0)] for m in ("a", "b")}
    rows = {(r.measure, r.method): r for r in compare(runs)}
    assert rows["final_eval_last", "b"].success is None and rows["final_eval_last", "b"].minus_first is None
    assert rows["final", "b"].success is not None


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--methods", "a"], "fewer than two methods"),
        (["--methods", "a,b", "--seeds", "x"], "not a comma-separated list"),
        (["--methods", "a,missing"], "missing_s0.json is missing"),
    ],
)
def test_bad_input_gets_one_line_that_names_it(tmp_path, argv, says):
    write_run(tmp_path, "a", 0, [0.5], 0.5)
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "compare_cpu.py"),
            "--task",
            "push",
            "--seeds",
            "0",
            "--results-dir",
            str(tmp_path),
            *argv,
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert result.returncode != 0
    assert says in result.stderr and len(result.stderr.strip().splitlines()) == 1
