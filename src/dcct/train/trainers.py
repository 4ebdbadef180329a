"""The trainer of a method: `Trainer` from pixels, `StateTrainer` for the privileged-state oracle."""

from __future__ import annotations

from pathlib import Path

from dcct.methods import get_method
from dcct.train.config import TrainConfig
from dcct.train.loop import Trainer


def make_trainer(config: TrainConfig, run_dir: Path, quiet: bool = False) -> Trainer:
    """Build (but do not run) the trainer `config.method` needs."""
    if get_method(config.method).observation == "state":
        from dcct.train.state_loop import StateTrainer

        return StateTrainer(config, run_dir, quiet=quiet)
    return Trainer(config, run_dir, quiet=quiet)
