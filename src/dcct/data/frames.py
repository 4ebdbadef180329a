"""Where the replay buffer's frames live: slots of uint8 frames (or float32 states) with the
transition that leaves each one, on the CPU or the training device."""

from __future__ import annotations

import os
from collections.abc import Collection, Mapping, Sequence
from typing import Any, Literal

import numpy as np
import torch
from torch import Tensor

from dcct.errors import DcctError
from dcct.views import VIEW_CHANNELS, check_views

ObsShapes = Mapping[str, tuple[int, ...]]
Storage = Literal["auto", "cpu", "device"]

#: A CPU buffer may take at most this share of the RAM that is available when it is built.
RAM_SHARE = 0.8
#: storage="auto" keeps frames on the GPU only when they take at most this share of its free memory.
GPU_SHARE = 0.5


def available_ram_bytes() -> int:
    """Memory the OS can hand out now (MemAvailable), in bytes."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def gib(n: float) -> str:
    return f"{n / 2**30:.2f} GiB"


def observation_shapes(views: Sequence[str], image_size: int) -> dict[str, tuple[int, int, int]]:
    """(C, H, W) of each view rendered at `image_size` x `image_size`."""
    return {view: (VIEW_CHANNELS[view], image_size, image_size) for view in check_views(views)}


class FrameStore:
    """Frames in slots, with the transition (action, reward, not_done, valid) that leaves each one."""

    def __init__(
        self,
        obs_shapes: ObsShapes,
        action_dim: int,
        slots: int,
        device: torch.device,
        dtype: torch.dtype | Mapping[str, torch.dtype] = torch.uint8,
    ):
        dtypes = {v: dtype[v] if isinstance(dtype, Mapping) else dtype for v in obs_shapes}
        # Images: uninitialised, so a large ring commits no RAM before it fills. State vectors are small,
        # and zeroed so that the n-step and hindsight arithmetic on slots not yet written stays finite.
        self.frames = {
            v: (torch.zeros if dtypes[v].is_floating_point else torch.empty)(
                (slots, *shape), dtype=dtypes[v], device=device
            )
            for v, shape in obs_shapes.items()
        }
        self.action = np.zeros((slots, action_dim), dtype=np.float32)
        self.reward = np.zeros(slots, dtype=np.float32)
        self.not_done = np.zeros(slots, dtype=np.float32)
        self.valid = np.zeros(slots, dtype=bool)
        self._valid_index: np.ndarray | None = None
        self._invalid_index: np.ndarray | None = None

    @property
    def slots(self) -> int:
        return len(self.valid)

    @property
    def nbytes(self) -> int:
        frames = sum(t.nelement() * t.element_size() for t in self.frames.values())
        return frames + self.action.nbytes + self.reward.nbytes + self.not_done.nbytes + self.valid.nbytes

    def valid_index(self) -> np.ndarray:
        """Slots that start a transition (cached until the next write)."""
        if self._valid_index is None:
            self._valid_index = np.flatnonzero(self.valid)
        return self._valid_index

    def invalid_index(self) -> np.ndarray:
        """Slots that start no transition (episodes' last frames, the ring's newest, unwritten slots)."""
        if self._invalid_index is None:
            self._invalid_index = np.flatnonzero(~self.valid)
        return self._invalid_index

    def episode_last_frame(self, index: np.ndarray) -> np.ndarray:
        """The last frame of the episode of each valid slot in `index`: the first slot from it on that
        starts no transition, unwrapped (so > index, possibly >= `slots` in a ring)."""
        invalid = self.invalid_index()
        position = np.searchsorted(invalid, index)
        wrapped = position >= len(invalid)
        return np.where(wrapped, invalid[0] + self.slots, invalid[np.where(wrapped, 0, position)])

    def changed(self) -> None:
        self._valid_index = None
        self._invalid_index = None

    def next_slot(self, index: np.ndarray) -> np.ndarray:
        following: np.ndarray = (index + 1) % self.slots
        return following

    def arrays(self, upto: int) -> dict[str, Any]:
        return {
            "frames": {v: t[:upto].cpu().numpy() for v, t in self.frames.items()},
            "action": self.action[:upto].copy(),
            "reward": self.reward[:upto].copy(),
            "not_done": self.not_done[:upto].copy(),
            "valid": self.valid[:upto].copy(),
        }

    def check_arrays(self, state: Any, where: str, max_rows: int | None) -> None:
        """Refuse `state` (what `arrays` returned, read back from a file) unless its frames and
        transitions have this store's shapes, with at most `max_rows` rows (None: any number)."""
        if not isinstance(state, Mapping) or not isinstance(state.get("frames"), Mapping):
            raise DcctError(f"{where} is not a set of replay arrays")
        valid = state.get("valid")
        if not isinstance(valid, np.ndarray) or valid.ndim != 1:
            raise DcctError(f"{where}.valid is not a 1-d array")
        n = len(valid)
        if max_rows is not None and n > max_rows:
            raise DcctError(f"{where} holds {n} rows, more than the {max_rows} slots it is loaded into")
        wanted: dict[str, tuple[int, ...]] = {
            **{f"frames.{v}": (n, *t.shape[1:]) for v, t in self.frames.items()},
            "action": (n, self.action.shape[1]),
            "reward": (n,),
            "not_done": (n,),
        }
        for name, shape in wanted.items():
            head, _, view = name.partition(".")
            array = state["frames"].get(view) if view else state.get(head)
            if not isinstance(array, np.ndarray) or array.shape != shape:
                found = array.shape if isinstance(array, np.ndarray) else type(array).__name__
                raise DcctError(f"{where}.{name} has shape {found}, where this run's replay needs {shape}")

    def load_arrays(self, state: Mapping[str, Any]) -> None:
        n = len(state["valid"])
        for v, t in self.frames.items():
            copy_into(t[:n], state["frames"][v])
        self.action[:n] = state["action"]
        self.reward[:n] = state["reward"]
        self.not_done[:n] = state["not_done"]
        self.valid[:] = False
        self.valid[:n] = state["valid"]
        self.changed()


def gather_frames(
    parts: Sequence[tuple[FrameStore, np.ndarray]], device: torch.device, views: Collection[str] | None = None
) -> dict[str, Tensor]:
    """Frames of `views` (default all) at the given slots of each store (all alike, on one storage
    device), concatenated in order, on the training `device`."""
    total = sum(len(idx) for _, idx in parts)
    layout = parts[0][0].frames
    storage = next(iter(layout.values())).device
    pin = storage.type == "cpu" and device.type == "cuda"
    out: dict[str, Tensor] = {}
    for view, frames in layout.items():
        if views is not None and view not in views:
            continue
        gathered = torch.empty((total, *frames.shape[1:]), dtype=frames.dtype, device=storage, pin_memory=pin)
        start = 0
        for store, idx in parts:
            index = torch.from_numpy(idx).to(storage)
            torch.index_select(store.frames[view], 0, index, out=gathered[start : start + len(idx)])
            start += len(idx)
        out[view] = gathered.to(device, non_blocking=pin)
    return out


def copy_into(dst: Tensor, src: np.ndarray) -> None:
    """Copy a numpy array (possibly read-only) into a tensor slice, without a temporary on CPU."""
    if dst.device.type == "cpu":
        dst.numpy()[...] = src
    else:
        dst.copy_(torch.from_numpy(np.array(src)))


def choose_storage(
    storage: Storage, device: torch.device, ring_bytes: int, frame_bytes: int, capacity: int
) -> torch.device:
    """Where a buffer of `capacity` frames (`ring_bytes` in all) keeps them: on the training `device`
    (a GPU) when `storage` allows and they fit, else in RAM; a clear error when they fit nowhere."""
    on_gpu = device.type == "cuda"
    if on_gpu and storage in ("auto", "device"):
        free, _ = torch.cuda.mem_get_info(device)
        share = GPU_SHARE if storage == "auto" else RAM_SHARE
        if ring_bytes <= share * free:
            return device
        if storage == "device":
            raise DcctError(
                f"replay buffer needs {gib(ring_bytes)} but the GPU has {gib(free)} free; lower "
                f"--replay-capacity (about {int(share * free // frame_bytes):,} fits) or the image size, "
                "or keep the buffer in RAM"
            )
    available = available_ram_bytes()
    if ring_bytes > RAM_SHARE * available:
        raise DcctError(
            f"replay buffer needs {gib(ring_bytes)} ({capacity:,} frames of {frame_bytes:,} B) but "
            f"only {gib(available)} of RAM is available; lower --replay-capacity (about "
            f"{int(RAM_SHARE * available // frame_bytes):,} fits) or the image size"
        )
    return torch.device("cpu")
