"""What a checkpoint holds of a replay buffer, and the check that refuses a saved state the buffer
cannot load whole (`ReplayBuffer.state_dict`, `check_state`, `load_state_dict`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from dcct.data.frames import FrameStore
from dcct.errors import DcctError

STATE_VERSION = 1

#: What every saved state holds (``obs_dtype`` came later: a state without it holds uint8).
STATE_KEYS = (
    "version", "obs_shapes", "action_dim", "capacity", "online", "head", "filled", "episode_open",
    "last_next", "demos", "rng",
)  # fmt: skip


def saved_dtypes(obs_dtypes: Mapping[str, np.dtype]) -> str | dict[str, str]:
    """The observation dtypes as checkpoints record them: one name when all entries share it."""
    names = {v: str(d) for v, d in obs_dtypes.items()}
    return next(iter(names.values())) if len(set(names.values())) == 1 else names


def check_replay_state(
    state: Any,
    obs_shapes: Mapping[str, tuple[int, ...]],
    obs_dtypes: Mapping[str, np.dtype],
    action_dim: int,
    capacity: int,
    online: FrameStore,
    demos: FrameStore,
) -> None:
    """Refuse `state` unless it is a state of a buffer with these shapes, dtypes and capacity, with
    arrays that fit its `online` ring and `demos` store."""
    if not isinstance(state, Mapping):
        raise DcctError("replay state is not a dict")
    missing = [k for k in STATE_KEYS if k not in state]
    if missing:
        raise DcctError(f"replay state lacks {missing[0]!r}")
    if state.get("version") != STATE_VERSION:
        raise DcctError(
            f"replay state has version {state.get('version')!r}, expected {STATE_VERSION}; it was saved by another dcct"
        )
    if not isinstance(state["obs_shapes"], Mapping):
        raise DcctError("replay state's obs_shapes is not a dict of view shapes")
    saved = {v: tuple(s) for v, s in state["obs_shapes"].items()}
    if state.get("obs_dtype", "uint8") != saved_dtypes(obs_dtypes):
        raise DcctError(
            f"replay state holds {state['obs_dtype']} observations; this buffer stores {saved_dtypes(obs_dtypes)}"
        )
    if saved != obs_shapes or state["action_dim"] != action_dim or state["capacity"] != capacity:
        raise DcctError(
            f"replay state holds {saved}, action_dim {state['action_dim']}, capacity {state['capacity']}; this "
            f"buffer has {dict(obs_shapes)}, {action_dim}, {capacity}; build it with the saved settings"
        )
    online.check_arrays(state["online"], "replay state.online", max_rows=capacity)
    demos.check_arrays(state["demos"], "replay state.demos", max_rows=None)
    filled, head = state["filled"], state["head"]
    if filled != len(state["online"]["valid"]) or not (isinstance(head, int) and 0 <= head < capacity):
        raise DcctError(
            f"replay state's counters (filled {filled!r}, head {head!r}) do not fit its "
            f"{len(state['online']['valid'])} online rows and capacity {capacity}"
        )
