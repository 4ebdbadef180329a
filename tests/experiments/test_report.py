"""`dcct.experiments.report`: sweep directories in, report.md and PNGs out."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dcct.errors import DcctError
from dcct.experiments.records import load_sweep
from dcct.experiments.report import write_report
from dcct.experiments.statistics import aligned_success, curve_band
from dcct.train.config import preset

# steps 0, 1000, ..., 5000. RISING reaches 0.9 at 3K; final = (0.9 + 0.95 + 0.95) / 3 = 0.933 (93%), and
# every evaluation from 3K on is within 0.05 of it, so it converges at 3K.
RISING = [0.0, 0.2, 0.5, 0.9, 0.95, 0.95]
# Never reaches 0.9; final 0.3 (30%); converges at 3K (0.2 at 2K is 0.1 away).
FLAT = [0.0, 0.1, 0.2, 0.3, 0.3, 0.3]
MS_PER_STEP = 10.0  # train_s grows by 0.01 s per env step
DEVICE = "cpu (Test CPU, 1 threads)"


@dataclass
class Run:
    """A fixture run: its sweep.json entry and what its run directory holds."""

    task: str
    method: str
    seed: int
    success: list[float] | None = None
    """success_last per evaluation (every 1000 steps from 0); None: no run directory (missing)."""
    finished: bool = True
    label: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    config_changes: dict[str, Any] = field(default_factory=dict)
    """Dotted keys set in config.json only (to build a mixed sweep)."""

    @property
    def name(self) -> str:
        return f"{self.task}-{(self.label or self.method).replace(' ', '_')}-s{self.seed}"


def _set(config: dict[str, Any], dotted: str, value: Any) -> None:
    *parents, leaf = dotted.split(".")
    for p in parents:
        config = config[p]
    config[leaf] = value


def make_sweep(root: Path, runs: list[Run], experiment: str = "table1", sweep_preset: str = "cpu") -> Path:
    """Write a sweep directory in `dcct sweep`'s format 1, with `dcct train`-format run directories."""
    root.mkdir(parents=True, exist_ok=True)
    entries = [
        {
            "name": r.name,
            "task": r.task,
            "method": r.method,
            "label": r.label or r.method,
            "seed": r.seed,
            "overrides": r.overrides,
        }
        for r in runs
    ]
    seeds = sorted({r.seed for r in runs})
    sweep = {
        "format": 1,
        "experiment": experiment,
        "preset": sweep_preset,
        "steps": None,
        "device": "auto",
        "seeds": seeds,
        "runs": entries,
    }
    (root / "sweep.json").write_text(json.dumps(sweep))
    for r in runs:
        if r.success is None:
            continue
        run_dir = root / "runs" / r.name
        run_dir.mkdir(parents=True)
        steps = [1000 * i for i in range(len(r.success))]
        config = dataclasses.asdict(preset("cpu", r.task, r.method))
        config["seed"] = r.seed
        config["steps"] = steps[-1]
        for key, value in {**r.overrides, **r.config_changes}.items():
            _set(config, key, value)
        versions = {"dcct": "0.1.0", "torch": "2.13.0", "mujoco": "3.3.7", "numpy": "2.4.6"}
        config.update(versions=versions, device_name=DEVICE)
        (run_dir / "config.json").write_text(json.dumps(config))
        lines = ["step,success_last,success_any,mean_return,train_s,wall_s"]
        lines += [
            f"{s},{p},{min(1.0, p + 0.05)},{-10 + p},{s * MS_PER_STEP / 1000},{s * 0.03 + 5}"
            for s, p in zip(steps, r.success, strict=True)
        ]
        (run_dir / "eval.csv").write_text("\n".join(lines) + "\n")
        if r.finished:
            summary = {
                "finished": True,
                "metrics": {},
                "device": DEVICE,
                "versions": versions,
                "timers": {
                    "train_s": steps[-1] * MS_PER_STEP / 1000,
                    "pretrain_s": 1.0,
                    "eval_s": 2.0,
                    "wall_s": 600.0,
                },
            }
            (run_dir / "summary.json").write_text(json.dumps(summary))
    return root


def two_task_runs() -> list[Run]:
    return [
        Run(task, method, seed, curve)
        for task in ("reach", "push")
        for method, curve in (("dcct", RISING), ("ferm", FLAT))
        for seed in (0, 1)
    ]


def table_row(text: str, label: str) -> str:
    """The first markdown table row starting with `label`."""
    return next(line for line in text.splitlines() if line.startswith(f"| {label} |"))


@pytest.fixture(scope="module")
def two_task_report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    sweep = make_sweep(tmp_path_factory.mktemp("sweep") / "table1", two_task_runs())
    path = write_report(sweep)
    return path, path.read_text()


def test_report_is_written_under_report_by_default(two_task_report):
    path, _ = two_task_report
    assert path.name == "report.md" and path.parent.name == "report"


def test_table1_cells_by_hand(two_task_report):
    _, text = two_task_report
    cell = "3K (2/2) / 3K (2/2) / 93 (n=2)"
    assert table_row(text, "dcct") == f"| dcct | {cell} | {cell} | 10.0 (n=4) | 98 / 98 |"
    # FLAT never reaches 90%: the paper's dash, without a count.
    assert table_row(text, "ferm").startswith("| ferm | \u2013 / 3K (2/2) / 30 (n=2) | \u2013 / 3K (2/2) / 30 (n=2) |")
    # Reach comes before Push, as in the paper's columns.
    assert "| method | Reach 90% / conv / final | Push 90% / conv / final | ms/step |" in text


def test_paper_numbers_for_present_methods_only(two_task_report):
    _, text = two_task_report
    assert "| Ours (dcct) | 5K / 12K / 100 | 95K / 151K / 94 | 91.4 |" in text
    assert "| FERM (ferm) | 8K / 19K / 100 | \u2013 / 203K / 65 | 32.2 |" in text
    assert "SVEA" not in text
    assert "FERM counted any step" in text


def test_header_counts_machines_and_settings(two_task_report):
    _, text = two_task_report
    assert "8 planned; 8 finished, 0 unfinished, 0 missing" in text
    assert f"`{DEVICE}`" in text
    assert "preset `cpu`" in text and "Seeds: 0, 1" in text and "Written: " in text


def test_the_report_names_the_sweep_without_its_absolute_path(two_task_report):
    path, text = two_task_report
    sweep_dir = path.parent.parent
    assert "- Sweep: `table1`" in text
    assert str(sweep_dir.parent) not in text, "a committed report would name this machine's directories"


def test_pngs_exist_and_are_embedded(two_task_report):
    path, text = two_task_report
    for name in ("curves_reach.png", "curves_push.png", "aggregates.png"):
        png = path.parent / name
        assert png.is_file() and png.stat().st_size > 1000
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({name})" in text
    assert "stratified bootstrap CIs" in text
    assert "Single seed" not in text  # two seeds everywhere: every line has a band, their range
    assert "the band is their range (min to max), not a CI: dcct, ferm." in text


def test_aggregates_iqm_and_probability_of_improvement(two_task_report):
    _, text = two_task_report
    assert "## Aggregates across tasks (rliable)" in text
    # All seeds and tasks score the same, so the IQM and its CI collapse onto the final success.
    assert table_row(text, "dcct") != table_row(text, "ferm")
    assert "| dcct | 93.3 | [93.3, 93.3] | 2 |" in text
    assert "| ferm | 30.0 | [30.0, 30.0] | 2 |" in text
    # dcct beats ferm on every run pair of every task.
    assert "| dcct > ferm | 1.00 | [1.00, 1.00] |" in text


def test_runs_table(two_task_report):
    _, text = two_task_report
    row = table_row(text, "reach-dcct-s0")
    assert row == f"| reach-dcct-s0 | Reach | dcct | 0 | finished | 5,000 | 93 | {DEVICE} | 2.13.0 | 3.3.7 | – | 10.0 |"


def test_unfinished_and_missing_runs(tmp_path):
    runs = [
        Run("reach", "dcct", 0, RISING),
        Run("reach", "dcct", 1, RISING[:4], finished=False),  # interrupted at 3K
        Run("reach", "dcct", 2, None),  # never started
    ]
    sweep_dir = make_sweep(tmp_path / "s", runs)
    sweep = load_sweep(sweep_dir)
    assert [r.status for r in sweep.runs] == ["finished", "unfinished", "missing"]
    interrupted = sweep.runs[1]
    assert interrupted.steps_done == 3000 and interrupted.metrics.steps_to_90 == 3000
    assert interrupted.metrics.ms_per_step == pytest.approx(MS_PER_STEP)  # last row's train_s / step
    assert interrupted.wall_s == pytest.approx(3000 * 0.03 + 5)
    text = write_report(sweep_dir).read_text()
    assert "3 planned; 1 finished, 1 unfinished, 1 missing" in text
    assert "| reach-dcct-s1 | Reach | dcct | 1 | unfinished | 3,000 |" in text
    assert "| reach-dcct-s2 | Reach | dcct | 2 | missing | \u2013 | \u2013 |" in text
    # The cell counts the unfinished seed and marks it.
    assert "| dcct | 3K (2/2) / " in text and "(n=2)*" in text


def test_single_label_aggregates_without_comparison(tmp_path):
    sweep_dir = make_sweep(tmp_path / "s", [Run("reach", "dcct", 0, RISING)])
    text = write_report(sweep_dir, tmp_path / "out").read_text()
    assert "| dcct | 93.3 |" in text
    assert "No probability of improvement: there is no other label to compare dcct with." in text
    assert "Single seed, so a line without a band: dcct." in text
    assert "| Ours (dcct) | 5K / 12K / 100 | 91.4 |" in text
    assert (tmp_path / "out" / "curves_reach.png").stat().st_size > 1000


def test_aggregates_skipped_when_no_label_covers_every_task(tmp_path):
    runs = [Run("reach", "dcct", 0, RISING), Run("push", "ferm", 0, FLAT)]
    path = write_report(make_sweep(tmp_path / "s", runs))
    text = path.read_text()
    assert "Skipped: no label has a seed with results on every task with results (Reach, Push)" in text
    assert "dcct: left out, no results on Push." in text
    assert not (path.parent / "aggregates.png").exists()
    # A task with no result for a label shows so in its cell.
    assert "| dcct | 3K (1/1) / 3K (1/1) / 93 (n=1) | no results yet |" in text


def test_ablation_pretrain_writes_iterations_figure(tmp_path):
    runs = [
        Run("pick_and_place", "dcct", seed, curve, label=f"{its} iters", overrides={"curl.iterations": its})
        for its, curve in ((0, FLAT), (100, RISING))
        for seed in (0, 1)
    ]
    path = write_report(make_sweep(tmp_path / "s", runs, experiment="ablation-pretrain"))
    text = path.read_text()
    assert "## Fig. 6: pretraining iterations" in text
    assert "| Pick-and-Place | 0 | \u2013 | 30 (n=2) |" in text
    assert "| Pick-and-Place | 100 | 3K (2/2) | 93 (n=2) |" in text
    for name in ("pretrain_iterations.png", "curves_pick_and_place.png"):
        assert (path.parent / name).stat().st_size > 1000 and f"]({name})" in text
    assert "Fig. 6: pretraining iterations, Pick-and-Place" in text  # the curve figure is the ablation figure
    assert "No label of this sweep is one of the paper's Table 1 methods" in text


def test_curves_align_on_shared_steps_and_band_brackets_mean(tmp_path):
    runs = [Run("reach", "dcct", 0, RISING), Run("reach", "dcct", 1, FLAT[:4], finished=False)]
    sweep = load_sweep(make_sweep(tmp_path / "s", runs))
    steps, scores = aligned_success(sweep.group("reach", "dcct"))
    assert steps.tolist() == [0, 1000, 2000, 3000]
    assert scores.shape == (2, 4) and scores[1].tolist() == FLAT[:4]
    mean, ci = curve_band(scores)
    assert np.allclose(mean, (np.array(RISING[:4]) + np.array(FLAT[:4])) / 2)
    assert ci.shape == (2, 4) and np.all(ci[0] <= mean + 1e-12) and np.all(mean <= ci[1] + 1e-12)
    assert ci[1, 3] - ci[0, 3] > 0.1  # two different seeds: a real band


def test_a_partly_written_last_row_is_ignored(tmp_path):
    sweep_dir = make_sweep(tmp_path / "s", [Run("reach", "dcct", 0, RISING, finished=False)])
    with open(sweep_dir / "runs" / "reach-dcct-s0" / "eval.csv", "a") as f:
        f.write("6000,0.9")
    assert load_sweep(sweep_dir).runs[0].steps_done == 5000


# ------------------------------------------------------------------ bad input


def test_missing_directory(tmp_path):
    with pytest.raises(DcctError, match="does not exist"):
        load_sweep(tmp_path / "nope")


def test_no_sweep_json(tmp_path):
    with pytest.raises(
        DcctError, match=r"is not a sweep directory \(no sweep.json\); pass a directory written by `dcct sweep`"
    ):
        write_report(tmp_path)


def test_invalid_sweep_json(tmp_path):
    (tmp_path / "sweep.json").write_text("{not json")
    with pytest.raises(DcctError, match="not valid JSON"):
        load_sweep(tmp_path)


def test_wrong_format_version(tmp_path):
    sweep_dir = make_sweep(tmp_path / "s", [Run("reach", "dcct", 0, RISING)])
    data = json.loads((sweep_dir / "sweep.json").read_text())
    (sweep_dir / "sweep.json").write_text(json.dumps({**data, "format": 2}))
    with pytest.raises(DcctError, match="has format 2, but this dcct reads format 1"):
        load_sweep(sweep_dir)


def test_bad_entry(tmp_path):
    sweep_dir = make_sweep(tmp_path / "s", [Run("reach", "dcct", 0, RISING)])
    data = json.loads((sweep_dir / "sweep.json").read_text())
    data["runs"][0]["task"] = "stack"
    (sweep_dir / "sweep.json").write_text(json.dumps(data))
    with pytest.raises(DcctError, match="unknown task 'stack'"):
        load_sweep(sweep_dir)


def test_empty_sweep(tmp_path):
    sweep_dir = make_sweep(tmp_path / "s", [Run("reach", "dcct", 0, None), Run("reach", "ferm", 0, None)])
    with pytest.raises(DcctError, match=r"has no runs with results yet; run `dcct sweep \.\.\.` first"):
        write_report(sweep_dir)


@pytest.mark.parametrize(
    ("changes", "sweep_preset", "expected"),
    [
        ({}, "paper", "has preset 'cpu' but sweep.json says 'paper'"),
        ({"task": "push"}, "cpu", "has task 'push' in config.json but 'reach' in sweep.json"),
        ({"method": "ferm"}, "cpu", "has method 'ferm' in config.json but 'dcct' in sweep.json"),
        ({"seed": 7}, "cpu", "has seed 7 in config.json but 1 in sweep.json"),
        ({"sac.batch_size": 128}, "cpu", "has sac.batch_size = 128 but run reach-dcct-s0 has 64"),
    ],
)
def test_mixed_configs(tmp_path, changes, sweep_preset, expected):
    runs = [Run("reach", "dcct", 0, RISING), Run("reach", "dcct", 1, RISING, config_changes=changes)]
    sweep_dir = make_sweep(tmp_path / "s", runs, sweep_preset=sweep_preset)
    with pytest.raises(DcctError, match="mixes configs: run reach-dcct-s") as info:
        load_sweep(sweep_dir)
    assert expected in str(info.value) and "\n" not in str(info.value)


def test_grid_variables_may_differ(tmp_path):
    # curl.iterations is one run's override, so it may differ; steps and device always may.
    runs = [
        Run("reach", "dcct", 0, RISING, label="a", overrides={"curl.iterations": 0}),
        Run("reach", "dcct", 0, RISING[:4], label="b", config_changes={"device": "cuda"}),
    ]
    assert len(load_sweep(make_sweep(tmp_path / "s", runs)).runs) == 2


def test_robustness_table_from_the_runs_robustness_json(tmp_path):
    runs = [Run("reach", m, s, RISING) for m in ("dcct", "ferm") for s in (0, 1)]
    root = make_sweep(tmp_path / "sweep", runs)
    rates = {("dcct", 0): (1.0, 0.5), ("dcct", 1): (0.8, 0.4), ("ferm", 0): (0.5, 0.0), ("ferm", 1): (0.5, 0.5)}
    for (method, seed), (clean, hard) in rates.items():
        data = {
            "episodes": 20,
            "seed_base": 2_000_000_000,
            "method": method,
            "task": "reach",
            "step": 5000,
            "clean": {"success_last": clean, "success_any": clean, "mean_return": -5.0},
            "perturbations": {"color-hard": {"success_last": hard, "success_any": hard, "mean_return": -9.0}},
        }
        (root / "runs" / f"reach-{method}-s{seed}" / "robustness.json").write_text(json.dumps(data))
    text = write_report(root).read_text()
    assert "## Robustness" in text
    row = table_row(text, "dcct | color-hard")
    # dcct: mean perturbed 0.45; kept 0.45 / 0.9 = 50%; the CI brackets the point
    assert "| 45 [" in row and "| 50 [" in row and row.rstrip().endswith("| 2 |")
    assert "| 25 [0, 50] | 50 [0, 100] | 2 |" in table_row(text, "ferm | color-hard")
    assert "| 90 [80, 100] | – | 2 |" in table_row(text, "dcct | clean")


def test_no_robustness_section_without_robustness_json(two_task_report):
    _, text = two_task_report
    assert "## Robustness" not in text
