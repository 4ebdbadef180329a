"""A run's summary.json: Table 1's metrics of its evaluations, with its config, timers and machine."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dcct.files import write_text_whole
from dcct.metrics import summarize
from dcct.train.config import TrainConfig
from dcct.train.run_dir import SUMMARY_FILE, device_name, versions
from dcct.train.run_logs import read_rows


def write_summary(
    run_dir: Path,
    config: TrainConfig,
    step: int,
    timers: dict[str, float],
    pretrain_iterations: int,
    device: torch.device,
) -> dict[str, Any]:
    """Table 1's metrics of the run in `run_dir` at `step` (docs/metrics.md), written to summary.json."""
    rows = read_rows(run_dir / "eval.csv")
    steps = [int(r["step"]) for r in rows]
    success = [float(r["success_last"]) for r in rows]
    metrics = summarize(steps, success, timers["train_s"], max(step, 1)).to_dict() if rows else {}
    summary = {
        "task": config.task,
        "method": config.method,
        "preset": config.preset,
        "seed": config.seed,
        "steps": step,
        "finished": step >= config.steps,
        "metrics": metrics,
        "success_rate_definition": "is_success at the last step of each evaluation episode",
        "final_success_any_step": float(np.mean([float(r["success_any"]) for r in rows[-3:]])) if rows else None,
        "timers": timers,
        "device": device_name(device),
        "versions": versions(),
        "pretrain_iterations": pretrain_iterations,
        "config": dataclasses.asdict(config),
    }
    write_text_whole(run_dir / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
    return summary
