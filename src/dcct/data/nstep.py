"""n-step returns over a replay store: the discounted sum of up to n rewards from each sampled
transition, cut short where its episode ends, and the frame to bootstrap from."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dcct.data.frames import FrameStore

#: Slots (one per batch row) -> the rewards of the transitions leaving them, for that row.
RewardAt = Callable[[np.ndarray], np.ndarray]


def nstep_returns(
    store: FrameStore, index: np.ndarray, nstep: int, discount: float, reward_at: RewardAt | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """n-step (reward sum, 1 - d of the last transition, bootstrap factor, slot of the bootstrap
    frame) of the transitions at `index`.

    The chain stops at the first frame that starts no transition (an episode's last frame, or
    the ring's newest) and after a terminal transition. Vectorised over the batch; loops over n.
    reward_at: the stored rewards when None (hindsight relabelling passes its own).
    """
    if reward_at is None:

        def reward_at(slots: np.ndarray) -> np.ndarray:
            return np.asarray(store.reward[slots])

    gamma = np.float32(discount)
    reward = reward_at(index).astype(np.float32)
    last = index.copy()
    factor = np.full(len(index), gamma, dtype=np.float32)
    going = np.ones(len(index), dtype=bool)
    for k in range(1, nstep):
        nxt = (index + k) % store.slots
        going &= store.valid[nxt] & (store.not_done[last] > 0)
        reward += np.where(going, factor * reward_at(nxt), np.float32(0))
        factor = np.where(going, factor * gamma, factor)
        last = np.where(going, nxt, last)
    not_done = store.not_done[last]
    return reward, not_done, factor * not_done, store.next_slot(last)
