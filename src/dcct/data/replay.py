"""Replay buffer: uint8 frames stored once, demonstrations kept apart and never evicted.

Layout. Episodes are written frame after frame into slots. Slot i holds the frame o_i and, when
`valid[i]`, the transition that leaves it: (o_i, a_i, r_i, not_done_i, o_{i+1} = frame in slot
i+1). So next_obs is never a second copy; an episode of T steps costs T+1 frames (50-step Fetch
episodes: 1.02 frames per transition). The last frame of an episode has no transition (valid is
False), so a sample never crosses an episode boundary.

Online steps go into a ring of `capacity` slots that overwrites its oldest frames. Overwriting a
slot invalidates the transition that left it; the transition that entered it belongs to the slot
just before, which is always the frame written last, so no stale transition survives.
Demonstrations live in a separate store that only grows.

Sampling is uniform over all valid transitions (demo and online) by default, or takes a fixed
fraction of every batch from the demonstrations (`demo_fraction`). With `nstep` > 1 a sampled
transition carries the discounted sum of up to n rewards and the frame n steps later, cut short
where its episode ends (a truncation still bootstraps, from the last frame). Frames stay uint8 all the way
to the training device; the agent crops and scales them there.

The same buffer holds float32 state vectors for the `state-sac` oracle (`obs_dtype=np.float32`, one
entry per observation key, any shape), and then may relabel goals in hindsight (`hindsight`, see
`dcct.data.her`): the n-step sums use the relabelled rewards.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor

from dcct.data.batch import Batch
from dcct.data.frames import FrameStore, ObsShapes, Storage, choose_storage, copy_into, gather_frames
from dcct.data.her import HindsightGoals, hindsight_goals
from dcct.data.nstep import nstep_returns
from dcct.data.replay_state import STATE_KEYS, STATE_VERSION, check_replay_state, saved_dtypes
from dcct.errors import DcctError

if TYPE_CHECKING:
    from dcct.data.demos import Demos


class ReplayBuffer:
    """Online ring plus a demonstration store; samples `Batch`es on `device`.

    capacity: slots of the online ring, one frame each. A full ring of T-step episodes holds
        capacity * T / (T + 1) transitions (98% for Fetch's 50 steps).
    demo_fraction: None samples uniformly over all transitions; a number in [0, 1] takes that
        fraction of each batch from the demonstrations (rounded), the rest from online steps. While
        one of the two is empty, the whole batch comes from the other.
    storage: where frames live. "cpu" (pinned copies to a GPU); "device" (on `device`, fastest on a
        GPU); "auto" picks "device" on a GPU when the frames take at most half its free memory.
    nstep: rewards summed per sampled transition (1: the one-step transition).
    discount: gamma, used to sum the n rewards and in `Batch.discount`.
    obs_dtype: dtype of the stored observations: uint8 images, or float32 state vectors; a mapping
        gives each entry its own (images and the state vector side by side, for a privileged critic).
    hindsight: relabel that share of each batch's online transitions with future achieved goals
        (vector goals only; None: off). Demo transitions keep their goals.
    next_views: the observations whose next frame the agent reads (None: all). A batch's `next_obs`
        holds only these; a privileged critic's agent reads no next pixel frame, so its batches
        skip gathering them.
    """

    def __init__(
        self,
        obs_shapes: ObsShapes,
        action_dim: int,
        capacity: int,
        device: torch.device | str = "cpu",
        demo_fraction: float | None = None,
        storage: Storage = "auto",
        seed: int | np.random.SeedSequence | None = None,
        nstep: int = 1,
        discount: float = 0.99,
        obs_dtype: np.dtype | type | Mapping[str, np.dtype | type] = np.uint8,
        hindsight: HindsightGoals | None = None,
        next_views: Collection[str] | None = None,
    ):
        if capacity < 2:
            raise DcctError(f"replay capacity must be at least 2, got {capacity}; raise --replay-capacity")
        if demo_fraction is not None and not 0.0 <= demo_fraction <= 1.0:
            raise DcctError(f"demo fraction must be in [0, 1], got {demo_fraction}; use e.g. 0.25, or none for uniform")
        if storage not in ("auto", "cpu", "device"):
            raise DcctError(f"unknown replay storage {storage!r}; choose auto, cpu or device")
        if not isinstance(nstep, int) or nstep < 1:
            raise DcctError(f"n-step must be a positive integer, got {nstep!r}; use 1 for one-step returns")
        self.nstep = nstep
        self.discount = float(discount)
        self.obs_dtypes = {
            v: np.dtype(obs_dtype[v] if isinstance(obs_dtype, Mapping) else obs_dtype) for v in obs_shapes
        }
        self._torch_dtypes = {v: torch.from_numpy(np.empty(0, d)).dtype for v, d in self.obs_dtypes.items()}
        if hindsight is not None:
            missing = [v for v in (hindsight.state_view, hindsight.achieved_view) if v not in obs_shapes]
            floats = not missing and all(
                self.obs_dtypes[v].kind == "f" for v in (hindsight.state_view, hindsight.achieved_view)
            )
            if missing or not floats or not 0.0 <= hindsight.ratio <= 1.0:
                raise DcctError(
                    "hindsight relabelling needs float observations holding "
                    f"{hindsight.state_view!r} and {hindsight.achieved_view!r} and a ratio in [0, 1]"
                )
        self.hindsight = hindsight
        self.obs_shapes = {v: tuple(int(d) for d in s) for v, s in obs_shapes.items()}
        unknown = sorted(set(next_views or ()) - set(obs_shapes))
        if unknown:
            raise DcctError(f"next_views {unknown} are not observations of this buffer ({', '.join(obs_shapes)})")
        self.next_views = tuple(self.obs_shapes if next_views is None else (v for v in obs_shapes if v in next_views))
        self.action_dim = action_dim
        self.capacity = capacity
        self.device = torch.device(device)
        self.demo_fraction = demo_fraction
        self._rng = np.random.default_rng(seed)

        frame_bytes = self.bytes_per_slot - (4 * action_dim + 4 + 4 + 1)
        ring_bytes = capacity * self.bytes_per_slot
        storage_device = choose_storage(storage, self.device, ring_bytes, frame_bytes, capacity)
        self._online = self._store(capacity, storage_device)
        self._demos = self._store(0, storage_device)
        self._head = 0  # next online slot to write
        self._filled = 0  # online slots ever written, at most capacity
        self._episode_open = False  # the last add() left its episode running
        self._last_next: dict[str, np.ndarray] | None = None

    def _store(self, slots: int, device: torch.device) -> FrameStore:
        return FrameStore(self.obs_shapes, self.action_dim, slots, device, self._torch_dtypes)

    @property
    def storage_device(self) -> torch.device:
        """Where the frames live."""
        return self._online.frames[next(iter(self.obs_shapes))].device

    @property
    def bytes_per_slot(self) -> int:
        """Bytes one slot holds: its frame (every view, at the observation dtype's size), the action,
        the reward, not_done and the valid flag."""
        frame = sum(int(np.prod(s)) * self.obs_dtypes[v].itemsize for v, s in self.obs_shapes.items())
        return frame + 4 * self.action_dim + 4 + 4 + 1

    @property
    def nbytes(self) -> int:
        """Bytes held by all stored arrays (frames and per-transition data), demos included."""
        return self._online.nbytes + self._demos.nbytes

    # ----------------------------------------------------------------- sizes

    @property
    def num_online(self) -> int:
        """Online transitions that can be sampled now."""
        return len(self._online.valid_index())

    @property
    def num_demos(self) -> int:
        """Demonstration transitions (never evicted)."""
        return len(self._demos.valid_index())

    def __len__(self) -> int:
        return self.num_online + self.num_demos

    # ----------------------------------------------------------------- adding

    def _check_obs(self, obs: Mapping[str, np.ndarray], what: str, leading: tuple[int, ...] = ()) -> None:
        for view, shape in self.obs_shapes.items():
            if view not in obs:
                raise DcctError(f"{what} lacks the {view!r} view; the buffer stores {', '.join(self.obs_shapes)}")
            frame, dtype = obs[view], self.obs_dtypes[view]
            if frame.dtype != dtype or tuple(frame.shape) != (*leading, *shape):
                layout = "CHW, rendered at the buffer's image size" if dtype == np.uint8 else "a state vector"
                raise DcctError(
                    f"{what} view {view!r} is {frame.dtype} {tuple(frame.shape)}; the buffer expects {dtype} "
                    f"{(*leading, *shape)} ({layout})"
                )

    def _write_online_frame(self, obs: Mapping[str, np.ndarray]) -> int:
        slot = self._head
        for view, frames in self._online.frames.items():
            copy_into(frames[slot], obs[view])
        self._online.valid[slot] = False  # the transition that left the old frame is gone
        self._head = (slot + 1) % self.capacity
        self._filled = min(self._filled + 1, self.capacity)
        return slot

    def add(
        self,
        obs: Mapping[str, np.ndarray],
        action: np.ndarray,
        reward: float,
        next_obs: Mapping[str, np.ndarray],
        terminated: bool,
        truncated: bool,
    ) -> None:
        """Store one online step (o, a, r, o'). Views beyond the buffer's are ignored.

        Within an episode, `obs` must be the previous call's `next_obs`: it is not stored again.
        `terminated` stops bootstrapping from o'; `terminated or truncated` ends the episode, and
        the next call starts a new one.
        """
        self._check_obs(obs, "obs")
        self._check_obs(next_obs, "next_obs")
        if self._episode_open:
            assert self._last_next is not None
            if any(not np.array_equal(obs[v], self._last_next[v]) for v in self.obs_shapes):
                raise DcctError(
                    "add() got an obs that is not the previous next_obs; pass terminated or truncated=True "
                    "on the last step of each episode"
                )
            slot = (self._head - 1) % self.capacity
        else:
            slot = self._write_online_frame(obs)
        self._write_online_frame(next_obs)
        store = self._online
        store.action[slot] = action
        store.reward[slot] = reward
        store.not_done[slot] = 0.0 if terminated else 1.0
        store.valid[slot] = True
        store.changed()
        self._episode_open = not (terminated or truncated)
        self._last_next = {v: np.array(next_obs[v]) for v in self.obs_shapes} if self._episode_open else None

    def _checked_episode(
        self, observations: Mapping[str, np.ndarray], actions: np.ndarray, rewards: np.ndarray, what: str
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """An episode's actions as (T, action_dim) and rewards as (T,) float32, and T, checked against
        its T+1 frames."""
        actions = np.asarray(actions, dtype=np.float32).reshape(-1, self.action_dim)
        rewards = np.asarray(rewards, dtype=np.float32).reshape(-1)
        steps = len(actions)
        if steps < 1 or len(rewards) != steps:
            raise DcctError(f"{what} episode has {steps} actions and {len(rewards)} rewards; give T >= 1 of each")
        self._check_obs(observations, f"{what} observations", leading=(steps + 1,))
        return actions, rewards, steps

    def add_episode(self, observations: Mapping[str, np.ndarray], actions: np.ndarray, rewards: np.ndarray) -> None:
        """Store a whole online episode of T steps that ended by truncation (e.g. one relabelled in
        hindsight): view -> (T+1, C, H, W) frames, (T, action_dim) actions, (T,) rewards. It goes into
        the ring like T calls of `add`, after the episode in progress has ended."""
        if self._episode_open:
            raise DcctError("add_episode() inside an open episode; end the running episode first")
        actions, rewards, steps = self._checked_episode(observations, actions, rewards, "online")
        if steps + 1 > self.capacity:
            raise DcctError(
                f"an episode of {steps + 1} frames does not fit {self.capacity} replay slots; raise --replay-capacity"
            )
        store = self._online
        slot = self._write_online_frame({v: observations[v][0] for v in self.obs_shapes})
        for t in range(steps):
            following = self._write_online_frame({v: observations[v][t + 1] for v in self.obs_shapes})
            store.action[slot], store.reward[slot], store.not_done[slot] = actions[t], rewards[t], 1.0
            store.valid[slot] = True
            slot = following
        store.changed()

    def add_demo_episode(
        self,
        observations: Mapping[str, np.ndarray] | Sequence[Mapping[str, np.ndarray]],
        actions: np.ndarray,
        rewards: np.ndarray,
        terminated: bool = False,
    ) -> None:
        """Store one demonstration episode of T steps, kept for the whole run.

        observations: T+1 frames, either view -> uint8 (T+1, C, H, W) or a list of T+1 obs dicts.
        actions: (T, action_dim); rewards: (T,). `terminated`: whether the last step terminated.
        """
        if not isinstance(observations, Mapping):
            observations = {v: np.stack([o[v] for o in observations]) for v in self.obs_shapes}
        actions, rewards, steps = self._checked_episode(observations, actions, rewards, "demo")

        old, new = self._demos, self._store(self._demos.slots + steps + 1, self.storage_device)
        n = old.slots
        for view, frames in new.frames.items():
            frames[:n].copy_(old.frames[view])
            copy_into(frames[n:], observations[view])
        new.action[:n], new.reward[:n], new.not_done[:n], new.valid[:n] = (
            old.action,
            old.reward,
            old.not_done,
            old.valid,
        )
        new.action[n : n + steps] = actions
        new.reward[n : n + steps] = rewards
        new.not_done[n : n + steps] = 1.0
        new.not_done[n + steps - 1] = 0.0 if terminated else 1.0
        new.valid[n : n + steps] = True  # the episode's last frame (slot n + steps) stays invalid
        self._demos = new

    def add_demos(self, demos: Demos) -> None:
        """Add every episode of a loaded demonstration file (`dcct.data.demos.load_demos`)."""
        missing = [v for v in self.obs_shapes if v not in demos.obs]
        if missing:
            raise DcctError(
                f"the demos lack the {missing[0]!r} view; record demos with views {', '.join(self.obs_shapes)}"
            )
        for episode in range(demos.num_episodes):
            self.add_demo_episode(
                {v: demos.obs[v][episode] for v in self.obs_shapes}, demos.action[episode], demos.reward[episode]
            )

    # ----------------------------------------------------------------- sampling

    def _split(self, batch_size: int) -> tuple[int, int]:
        """How many of a batch come from the demos and from the online ring."""
        n_demo, n_online = self.num_demos, self.num_online
        if n_demo + n_online == 0:
            raise DcctError("the replay buffer is empty; add demonstrations or steps before sampling")
        if n_online == 0:
            return batch_size, 0
        if n_demo == 0:
            return 0, batch_size
        if self.demo_fraction is None:
            from_demos = int(self._rng.binomial(batch_size, n_demo / (n_demo + n_online)))
        else:
            from_demos = int(round(self.demo_fraction * batch_size))
        return from_demos, batch_size - from_demos

    def _draw(self, store: FrameStore, count: int) -> np.ndarray:
        valid = store.valid_index()
        return valid[self._rng.integers(0, len(valid), size=count)]

    def sample(self, batch_size: int, demos_only: bool = False) -> Batch:
        """A batch of transitions, mixed from demos and online steps as `demo_fraction` says, or
        from the demos alone (`demos_only`, e.g. to pretrain the actor by behaviour cloning)."""
        if demos_only and self.num_demos == 0:
            raise DcctError("no demonstrations in the replay buffer; load the demos before pretraining")
        n_demo, n_online = (batch_size, 0) if demos_only else self._split(batch_size)
        demo_idx, online_idx = self._draw(self._demos, n_demo), self._draw(self._online, n_online)
        relabel = hindsight_goals(self._rng, self._online, online_idx, self.hindsight)
        demo_reward, demo_not_done, demo_discount, demo_next = nstep_returns(
            self._demos, demo_idx, self.nstep, self.discount
        )
        online_reward, online_not_done, online_discount, online_next = nstep_returns(
            self._online, online_idx, self.nstep, self.discount, None if relabel is None else relabel[2]
        )
        # obs and next_obs in one gather per view: [demo obs, online obs, demo next, online next];
        # the views whose next frame nothing reads (`next_views`) gather their obs only.
        now = [(self._demos, demo_idx), (self._online, online_idx)]
        later = [(self._demos, demo_next), (self._online, online_next)]
        frames = gather_frames(now + later, self.device, self.next_views)
        frames.update(gather_frames(now, self.device, [v for v in self.obs_shapes if v not in self.next_views]))
        obs = {v: frames[v][:batch_size] for v in self.obs_shapes}
        next_obs = {v: frames[v][batch_size:] for v in self.next_views}
        own_goal_obs = None
        if self.hindsight is not None:
            own_goal_obs = {self.hindsight.state_view: obs[self.hindsight.state_view].clone()}
        if relabel is not None and self.hindsight is not None:
            rows, goals = relabel[0], relabel[1]
            rows_t = torch.from_numpy(n_demo + rows).to(self.device)
            goals_t = torch.from_numpy(goals).to(self.device)
            g = self.hindsight.goal_dim
            for half in (obs, next_obs):  # views into one tensor: writes land in the batch
                half[self.hindsight.state_view][rows_t, -g:] = goals_t

        def column(name: str) -> Tensor:
            values = np.concatenate([getattr(self._demos, name)[demo_idx], getattr(self._online, name)[online_idx]])
            return torch.from_numpy(values).to(self.device)

        is_demo = torch.zeros(batch_size, dtype=torch.bool)
        is_demo[:n_demo] = True
        relabelled = torch.zeros(batch_size, dtype=torch.bool)
        if relabel is not None:
            relabelled[n_demo + relabel[0]] = True

        def joined(demo: np.ndarray, online: np.ndarray) -> Tensor:
            return torch.from_numpy(np.concatenate([demo, online]).astype(np.float32)).to(self.device).unsqueeze(1)

        return Batch(
            obs=obs,
            action=column("action"),
            reward=joined(demo_reward, online_reward),
            next_obs=next_obs,
            not_done=joined(demo_not_done, online_not_done),
            is_demo=is_demo.to(self.device),
            discount=joined(demo_discount, online_discount),
            relabelled=relabelled.to(self.device),
            own_goal_obs=own_goal_obs,
        )

    def sample_observations(self, batch_size: int, demos_only: bool = True) -> dict[str, Tensor]:
        """Observations only (uint8, uncropped, on the device), e.g. for contrastive pretraining.

        demos_only: draw from the demonstrations alone (CURL pretraining), else like `sample`.
        """
        if demos_only:
            if self.num_demos == 0:
                raise DcctError("no demonstrations in the replay buffer; load the demos before pretraining")
            n_demo, n_online = batch_size, 0
        else:
            n_demo, n_online = self._split(batch_size)
        return gather_frames(
            [(self._demos, self._draw(self._demos, n_demo)), (self._online, self._draw(self._online, n_online))],
            self.device,
        )

    # ----------------------------------------------------------------- checkpoints

    #: What every saved state holds (``obs_dtype`` came later: a state without it holds uint8).
    state_dict_keys = STATE_KEYS

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: numpy arrays (the filled part only) and counters."""
        return {
            "version": STATE_VERSION,
            "obs_shapes": dict(self.obs_shapes),
            "obs_dtype": saved_dtypes(self.obs_dtypes),
            "action_dim": self.action_dim,
            "capacity": self.capacity,
            "online": self._online.arrays(self._filled),
            "head": self._head,
            "filled": self._filled,
            "episode_open": self._episode_open,
            "last_next": self._last_next,
            "demos": self._demos.arrays(self._demos.slots),
            "rng": self._rng.bit_generator.state,
        }

    def check_state(self, state: Any) -> None:
        """Refuse a `state_dict()` read back from a file unless `load_state_dict` can take it whole:
        this buffer's version, shapes, dtypes and capacity, and arrays of those shapes."""
        check_replay_state(
            state, self.obs_shapes, self.obs_dtypes, self.action_dim, self.capacity, self._online, self._demos
        )

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore a `state_dict()`; the buffer must have been built with the same shapes and capacity."""
        self.check_state(state)
        self._online.load_arrays(state["online"])
        self._head, self._filled = int(state["head"]), int(state["filled"])
        self._episode_open = bool(state["episode_open"])
        self._last_next = state["last_next"]
        demos = state["demos"]
        self._demos = self._store(len(demos["valid"]), self.storage_device)
        self._demos.load_arrays(demos)
        self._rng.bit_generator.state = state["rng"]
