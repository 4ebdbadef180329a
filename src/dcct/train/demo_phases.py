"""The phases on the demos alone, before the first env step: CURL's pretraining and the levers'
(`dcct.train.levers.base.DemoPhase`). None of them makes a checkpoint: a stop inside one restarts
the run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dcct.files import write_text_whole
from dcct.train.guard import TrainingDiverged
from dcct.train.levers.base import DemoPhase
from dcct.train.progress import RunProgress
from dcct.train.stop import StopRequested

#: Steps between progress updates and stop checks.
PHASE_CHUNK = 50


def write_losses(path: Path, column: str, losses: list[float]) -> None:
    """A loss curve as CSV: iteration, `column`."""
    rows = "".join(f"{i + 1},{loss:.6f}\n" for i, loss in enumerate(losses))
    write_text_whole(path, f"iteration,{column}\n{rows}")


def run_demo_phase(phase: DemoPhase, progress: RunProgress, stop: StopRequested, run_dir: Path) -> list[float]:
    """`phase`'s steps in chunks, its losses written to its csv in `run_dir`; its losses. A loss
    that is not finite raises `TrainingDiverged`, and a stop request `KeyboardInterrupt`."""
    progress.phase(phase.name, phase.iterations)
    losses: list[float] = []
    while len(losses) < phase.iterations and not stop.flag:
        chunk = phase.steps(min(PHASE_CHUNK, phase.iterations - len(losses)))
        bad = next((i for i, loss in enumerate(chunk) if not np.isfinite(loss)), None)
        if bad is not None:
            raise TrainingDiverged(
                f"training diverged in {phase.name} iteration {len(losses) + bad + 1}: {phase.column} is {chunk[bad]}"
            )
        losses += chunk
        progress.advance(len(losses))
    if stop.flag:
        progress.log(f"stopped during {phase.name}, before the first checkpoint; --resume {run_dir} starts it over")
        raise KeyboardInterrupt
    write_losses(run_dir / phase.csv_name, phase.column, losses)
    progress.log(
        f"{phase.name}: {len(losses)} {phase.unit}, {phase.loss_name} {losses[0]:.3f} -> {np.mean(losses[-50:]):.3f}"
    )
    phase.finish()
    return losses
