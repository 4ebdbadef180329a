"""benchmarks/robustness_reach_cpu.py rebuilds its table, CSV, chart and page from committed copies."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dcct.envs.perturb import PERTURBATIONS

pytestmark = pytest.mark.slow  # the perturbation registry imports MuJoCo

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "robustness_reach_cpu.py"


def copy(rng: np.random.Generator, clean: float, perturbed: float, episodes: int = 50) -> dict:
    def entry(p: float) -> dict:
        outcomes = [int(x) for x in rng.binomial(1, p, episodes)]
        return {
            "success_last": float(np.mean(outcomes)),
            "success_any": 1.0,
            "mean_return": -5.0,
            "successes": outcomes,
        }

    return {
        "episodes": episodes,
        "step": 10000,
        "clean": entry(clean),
        "perturbations": {name: entry(perturbed) for name in PERTURBATIONS},
    }


def test_the_page_is_rebuilt_from_the_copies_alone(tmp_path):
    rng = np.random.default_rng(0)
    for label, (clean, perturbed) in {"dcct": (0.9, 0.4), "dcct-2view": (0.9, 0.8), "dcct-aug": (0.9, 0.85)}.items():
        for seed in (0, 1):
            (tmp_path / f"{label}_s{seed}_robustness.json").write_text(json.dumps(copy(rng, clean, perturbed)))
    args = ["--report-only", "--out", str(tmp_path), "--methods", "dcct,dcct-2view,dcct-aug,svea-cnn"]
    done = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    with open(tmp_path / "retention.csv", newline="") as f:
        records = list(csv.DictReader(f))
    assert list(records[0]) == ["method", "seed", "condition", "episodes", "success"]
    assert len(records) == 3 * 2 * (1 + len(PERTURBATIONS)) and {r["episodes"] for r in records} == {"50"}
    page = (tmp_path / "README.md").read_text()
    assert "## Does the saliency view help or hurt?" in page and "| texture | −" not in page
    saliency = next(line for line in page.splitlines() if line.startswith("| texture | "))
    assert saliency.split("|")[2].strip().startswith("-"), "dcct kept less than dcct-2view under texture"
    assert "Clean success" in page and (tmp_path / "retention.png").stat().st_size > 0


def test_a_privileged_training_run_is_labelled_on_another_tasks_page(tmp_path):
    (tmp_path / "dcct-asym_s0_robustness.json").write_text(json.dumps(copy(np.random.default_rng(1), 0.9, 0.6)))
    args = ["--report-only", "--task", "push", "--out", str(tmp_path), "--methods", "dcct-asym", "--seeds", "0"]
    done = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    page = (tmp_path / "README.md").read_text()
    assert page.startswith("# Robustness on Push") and "**PRIVILEGED TRAINING**" in page
    assert "| dcct-asym (PRIVILEGED TRAINING) | 0 |" in page


def test_dcct_aug_misses_are_given_by_how_much_and_svea_cnn_is_compared_with_an_interval(tmp_path):
    def exact(clean: int, perturbed: int, episodes: int = 50) -> dict:
        def entry(hits: int) -> dict:
            outcomes = [1] * hits + [0] * (episodes - hits)
            return {"success_last": hits / episodes, "success_any": 1.0, "mean_return": -5.0, "successes": outcomes}

        perturbations = {name: entry(perturbed) for name in PERTURBATIONS}
        return {"episodes": episodes, "step": 10000, "clean": entry(clean), "perturbations": perturbations}

    for seed in (0, 1):
        (tmp_path / f"dcct-aug_s{seed}_robustness.json").write_text(json.dumps(exact(30, 15)))
        (tmp_path / f"svea-cnn_s{seed}_robustness.json").write_text(json.dumps(exact(40, 10)))
    args = ["--report-only", "--out", str(tmp_path), "--methods", "dcct-aug,svea-cnn"]
    done = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    page = (tmp_path / "README.md").read_text()
    assert "- Clean success 60% (bar 85%): missed by 25 points." in page
    assert "missed under color-easy (50%), color-hard (50%)" in page
    verdict = next(line for line in page.splitlines() if line.startswith("- texture: "))
    assert verdict.startswith("- texture: dcct-aug keeps 50%, svea-cnn 25% (difference +25 [")
    assert verdict.endswith("points): ahead.")
