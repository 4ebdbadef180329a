"""What a training checkpoint must hold before a policy or a resumed run is built from it.

The checksum proves that a file is what its writer wrote; it cannot prove that the writer wrote a
dcct training checkpoint. A foreign or buggy writer can leave a checksummed file with a part
missing, a config that is not JSON, or replay arrays of another shape. These checks turn each of
those into a `DamagedCheckpointError`, so `load_latest` falls back to the previous checkpoint as it
does for any other damage, and the user sees one line instead of a KeyError from deep in a load.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dcct.errors import DcctError
from dcct.train.checkpoint import DamagedCheckpointError

#: What `Trainer.state_dict` writes and a resume reads (``hindsight_rng`` came later and is optional).
TRAINING_PARTS = (
    "config", "counters", "phase", "timers", "pretrain_losses", "window", "last_episode", "agent", "buffer",
    "env", "rng", "explore_rng", "curriculum_rng", "augment_rng",
)  # fmt: skip
COUNTERS = ("step", "episode", "updates")


def _damaged(path: Path, problem: str) -> DamagedCheckpointError:
    return DamagedCheckpointError(
        f"checkpoint {path}: {problem}, so it is not a whole dcct training checkpoint; "
        "resume from an older run, or start a new one"
    )


def saved_config(state: dict[str, Any], path: Path) -> dict[str, Any]:
    """The config a checkpoint was trained with, parsed from its JSON text."""
    text = state.get("config")
    if not isinstance(text, str):
        raise _damaged(path, f"its config is a {type(text).__name__}, not JSON text")
    try:
        config = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _damaged(path, f"its config is not valid JSON ({exc})") from None
    except (ValueError, RecursionError) as exc:  # Python's digit limit on ints, or nesting
        raise _damaged(path, f"its config cannot be read ({str(exc).split(';')[0]})") from None
    if not isinstance(config, dict):
        raise _damaged(path, f"its config is a JSON {type(config).__name__}, not an object")
    return config


def check_policy_state(state: dict[str, Any], path: Path) -> None:
    """What evaluation and export read: a JSON config, the agent's weights and the step counters."""
    saved_config(state, path)
    if not isinstance(state.get("agent"), dict):
        raise _damaged(path, "it holds no agent")
    counters = state.get("counters")
    if not isinstance(counters, dict):
        raise _damaged(path, "it holds no counters (step, episode, updates)")
    for name in COUNTERS:
        value = counters.get(name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise _damaged(path, f"its counter {name!r} is {value!r}, not a count")


def training_state_check(check_buffer: Callable[[Any], None]) -> Callable[[dict[str, Any], Path], None]:
    """The check of a checkpoint a run resumes from: every part `Trainer.state_dict` writes, and replay
    arrays that `check_buffer` (the run's `ReplayBuffer.check_state`) accepts."""

    def check(state: dict[str, Any], path: Path) -> None:
        check_policy_state(state, path)
        missing = [name for name in TRAINING_PARTS if name not in state]
        if missing:
            raise _damaged(path, f"it lacks the part {missing[0]!r}")
        try:
            check_buffer(state["buffer"])
        except DcctError as exc:
            raise _damaged(path, str(exc)) from None

    return check
