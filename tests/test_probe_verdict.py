"""benchmarks/probe_verdict.py applies issue 29's pre-registered rule to a probe's eval.csv."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from dcct.errors import DcctError  # noqa: E402
from probe_verdict import judge, judge_choice, load_curve, pick_test_run, plot_curves  # noqa: E402


def write_curve(path: Path, curve: dict[int, float]) -> Path:
    rows = ["step,success_last,success_any,mean_return,train_s,wall_s"]
    rows += [f"{step},{s},{min(1.0, s + 0.05)},-40,1,1" for step, s in sorted(curve.items())]
    path.write_text("\n".join(rows) + "\n")
    return path


def floor(to: int, value: float = 0.05) -> dict[int, float]:
    return {step: value for step in range(0, to + 1, 1000)}


def test_a_probe_is_judged_only_at_60k_unless_it_reaches_the_bar(tmp_path):
    early = judge(load_curve(write_curve(tmp_path / "a_eval.csv", floor(40_000))))
    assert early["verdict"] == "not judged (ran to 40000 steps)"
    hit = judge(load_curve(write_curve(tmp_path / "b_eval.csv", {**floor(40_000), 33_000: 0.3})))
    assert (hit["verdict"], hit["best_at_step"], hit["best_success_last"]) == ("gain", 33_000, 0.3)
    late_hit = judge(load_curve(write_curve(tmp_path / "c_eval.csv", {**floor(65_000), 61_000: 0.5})))
    assert late_hit["verdict"] == "no gain"  # past the horizon: does not count
    assert late_hit["window_mean_last"] == pytest.approx(0.05)


def test_the_window_mean_decides_a_finished_probe(tmp_path):
    curve = floor(60_000)
    for step in range(52_000, 60_001, 1000):
        curve[step] = 0.15 if step % 2000 == 0 else 0.2  # mean 0.172, no evaluation at 0.30
    assert judge(load_curve(write_curve(tmp_path / "a_eval.csv", curve)))["verdict"] == "gain"
    for step in range(52_000, 60_001, 1000):
        curve[step] = 0.1
    assert judge(load_curve(write_curve(tmp_path / "b_eval.csv", curve)))["verdict"] == "no gain"


def test_a_choice_goes_on_only_by_the_margin(tmp_path):
    parent = load_curve(write_curve(tmp_path / "parent_eval.csv", floor(40_000)))
    ahead = load_curve(
        write_curve(tmp_path / "ahead_eval.csv", {**floor(30_000), **{s: 0.2 for s in range(20_000, 30_001, 1000)}})
    )
    close = load_curve(
        write_curve(tmp_path / "close_eval.csv", {**floor(30_000), **{s: 0.1 for s in range(20_000, 30_001, 1000)}})
    )
    short = load_curve(write_curve(tmp_path / "short_eval.csv", floor(25_000, 0.5)))
    assert judge_choice(ahead, parent)["verdict"] == "goes on to 60000 steps"
    assert judge_choice(close, parent)["verdict"] == "parent's choice stands"
    assert judge_choice(short, parent)["verdict"].startswith("not judged")


def test_a_file_that_is_not_an_eval_csv_is_refused(tmp_path):
    path = tmp_path / "train.csv"
    path.write_text("step,critic_loss\n100,1.0\n")
    with pytest.raises(DcctError, match="not an eval.csv"):
        load_curve(path)
    (tmp_path / "empty.csv").write_text("step,success_last,success_any\n")
    with pytest.raises(DcctError, match="no evaluations yet"):
        load_curve(tmp_path / "empty.csv")
    cli = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "probe_verdict.py"), str(path)], capture_output=True, text=True
    )
    assert cli.returncode != 0 and cli.stderr.strip().startswith("error:") and "not an eval.csv" in cli.stderr


def test_the_plot_draws_each_probe_the_bar_and_the_do_nothing_line(tmp_path):
    probes = [
        load_curve(write_curve(tmp_path / "a_s100_eval.csv", floor(60_000))),
        load_curve(write_curve(tmp_path / "b_s100_eval.csv", floor(12_000, 0.1))),
    ]
    fig = plot_curves(probes, tmp_path / "probes.png", do_nothing=0.05)
    assert (tmp_path / "probes.png").read_bytes().startswith(b"\x89PNG")
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(label.startswith("a (s100)") for label in labels)
    assert any(label.startswith("b (s100 unfinished)") for label in labels)
    assert sorted(round(float(line.get_ydata()[0]), 2) for line in ax.get_lines() if len(line.get_ydata()) == 2) == [
        0.05,
        0.3,
    ]


def test_the_test_run_takes_the_one_gain_else_the_best_floor_and_waits_for_every_verdict(tmp_path):
    def probe(name: str, window_value: float, to: int = 60_000) -> dict[str, object]:
        curve = {**floor(to), **{s: window_value for s in range(52_000, min(to, 60_000) + 1, 1000)}}
        return judge(load_curve(write_curve(tmp_path / f"{name}_eval.csv", curve)))

    low, lower, high = probe("low", 0.07), probe("lower", 0.05), probe("high", 0.2)
    assert pick_test_run([low, lower])["pick"] == "low"
    assert "did not leave the floor" in str(pick_test_run([low, lower])["why"])
    assert pick_test_run([low, high, lower])["pick"] == "high"
    both = pick_test_run([high, probe("higher", 0.25)])
    assert both["pick"] is None and "combination" in str(both["why"]) and "higher + high" in str(both["why"])
    waiting = pick_test_run([low, probe("young", 0.05, to=30_000)])
    assert waiting["pick"] is None and "young" in str(waiting["why"])


def test_a_choice_probe_is_unfinished_on_the_plot_only_until_its_planned_stop(tmp_path):
    probe = load_curve(write_curve(tmp_path / "p_s100_eval.csv", floor(33_000)))
    stopped = load_curve(write_curve(tmp_path / "c_s100_eval.csv", floor(30_000)))
    running = load_curve(write_curve(tmp_path / "r_s100_eval.csv", floor(8_000)))
    fig = plot_curves([probe], tmp_path / "probes.png", do_nothing=None, choices=(stopped, running))
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(label.startswith("p (s100 unfinished)") for label in labels)
    assert any(label.startswith("c (s100)") for label in labels)
    assert any(label.startswith("r (s100 unfinished)") for label in labels)
