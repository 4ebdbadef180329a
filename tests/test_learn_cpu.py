"""benchmarks/learn_cpu.py records the command it ran without this machine's paths."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
from learn_cpu import portable_command  # noqa: E402


def test_an_absolute_run_directory_is_recorded_by_its_name():
    out = Path("/some/machine/runs/push_state-sac_s0")
    command = ["/opt/venv/bin/python", "-m", "dcct.cli", "train", "--out", str(out), "--seed", "0"]
    assert portable_command(command, out) == "python -m dcct.cli train --out runs/push_state-sac_s0 --seed 0"


def test_a_relative_run_directory_is_kept():
    out = Path("benchmarks/runs/reach-dcct-cpu-s0")
    command = ["python3", "-m", "dcct.cli", "train", "--resume", str(out)]
    assert portable_command(command, out) == "python -m dcct.cli train --resume benchmarks/runs/reach-dcct-cpu-s0"
