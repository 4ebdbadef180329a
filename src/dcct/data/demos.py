"""Demonstration files: successful scripted-expert episodes with every view.

Format (version 1), documented in docs/demos.md: one NumPy ``.npz`` (zip) archive holding

- ``obs_<view>``: uint8, (E, T+1, C, H, W): the frame before the first step and after each step;
  every frame once, exactly as the agent's env renders it;
- ``action``: float32 (E, T, 4); ``reward``: float32 (E, T); ``success``: bool (E, T), the
  ``is_success`` flag after each step; ``seed``: int64 (E,), the reset seed of each episode;
- ``meta``: a JSON document (uint8 bytes) with the format name and version, task, views, image
  size, episode length, camera and saliency settings, library versions, and ``sha256``: the
  checksum of every other array (name, dtype, shape and bytes, in sorted name order).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dcct.envs.multisample import FETCH_MULTISAMPLE
from dcct.errors import DcctError
from dcct.files import open_replacing, writing

FORMAT_NAME = "dcct-demos"
FORMAT_VERSION = 1


@dataclass
class Demos:
    """A set of demonstration episodes, all of the same length."""

    task: str
    views: tuple[str, ...]
    image_size: int
    obs: dict[str, np.ndarray]
    """view -> uint8 (E, T+1, C, H, W)."""
    action: np.ndarray
    reward: np.ndarray
    success: np.ndarray
    seed: np.ndarray
    meta: dict[str, Any]

    @property
    def num_episodes(self) -> int:
        return int(self.action.shape[0])

    @property
    def episode_steps(self) -> int:
        return int(self.action.shape[1])


def _arrays(demos: Demos) -> dict[str, np.ndarray]:
    arrays = {f"obs_{v}": demos.obs[v] for v in demos.views}
    arrays.update(action=demos.action, reward=demos.reward, success=demos.success, seed=demos.seed)
    return arrays


def checksum(arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def save_demos(demos: Demos, path: str | os.PathLike[str]) -> Path:
    """Write atomically: a crash mid-write leaves any previous file at `path` whole."""
    path = Path(path)
    with writing(path, "demos"):
        path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, Any] = _arrays(demos)  # Any: savez's keywords also include allow_pickle: bool
    meta = dict(
        demos.meta,
        format=FORMAT_NAME,
        version=FORMAT_VERSION,
        task=demos.task,
        views=list(demos.views),
        image_size=demos.image_size,
        episodes=demos.num_episodes,
        episode_steps=demos.episode_steps,
        sha256=checksum(arrays),
    )
    with open_replacing(path) as f:
        np.savez_compressed(f, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8), **arrays)
    return path


def load_demos(
    path: str | os.PathLike[str],
    task: str | None = None,
    views: Sequence[str] | None = None,
    image_size: int | None = None,
    action_repeat: int | None = None,
    goal_marker: str | None = None,
    multisample: int | None = None,
) -> Demos:
    """Load and verify a demo file; the optional arguments are what the caller expects."""
    path = Path(path)

    def fail(problem: str) -> DcctError:
        return DcctError(f"demo file {path}: {problem}")

    contents, meta = _read_demo_file(path, fail)
    file_views = tuple(meta["views"])
    if task is not None and meta["task"] != task:
        raise fail(f"holds task {meta['task']!r}, expected {task!r}")
    if views is not None and tuple(views) != file_views:
        raise fail(f"holds views {list(file_views)}, expected {list(views)}; record demos with those views")
    if image_size is not None and meta["image_size"] != image_size:
        raise fail(f"holds {meta['image_size']}px images, expected {image_size}px; record demos at that size")
    file_repeat = int(meta.get("action_repeat", 1))  # files from before the option: one step per action
    if action_repeat is not None and file_repeat != action_repeat:
        raise fail(
            f"was recorded with action repeat {file_repeat}, expected {action_repeat}; "
            "record demos with that --action-repeat"
        )
    file_marker = meta.get("goal_marker", "fetch")  # files from before the option: Fetch's marker
    if goal_marker is not None and file_marker != goal_marker:
        raise fail(f"was rendered with the {file_marker!r} goal marker, expected {goal_marker!r}; record demos with it")
    file_samples = int(meta.get("multisample", FETCH_MULTISAMPLE))  # files from before the option: Fetch's
    if multisample is not None and file_samples != multisample:
        raise fail(
            f"was rendered with multisample {file_samples}, expected {multisample}; "
            "record demos with that --multisample"
        )
    return Demos(
        task=meta["task"],
        views=file_views,
        image_size=int(meta["image_size"]),
        obs={v: contents[f"obs_{v}"] for v in file_views},
        action=contents["action"],
        reward=contents["reward"],
        success=contents["success"],
        seed=contents["seed"],
        meta=meta,
    )


def _read_demo_file(path: Path, fail: Callable[[str], DcctError]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and the metadata of the demo file at `path`, refused (`fail`) unless it is a whole
    dcct demo file of this format."""
    if not path.is_file():
        raise fail("not found; record one with `dcct demos --task TASK --out FILE`")
    try:
        with np.load(path, allow_pickle=False) as archive:
            contents = {name: archive[name] for name in archive.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        raise fail(f"unreadable, truncated or corrupted ({type(exc).__name__}: {exc}); record it again") from None
    if "meta" not in contents:
        raise fail("has no metadata; it is not a dcct demo file")
    try:
        meta: dict[str, Any] = json.loads(contents.pop("meta").tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise fail("metadata is corrupted; record it again") from None
    if meta.get("format") != FORMAT_NAME:
        raise fail(f"format is {meta.get('format')!r}, not {FORMAT_NAME!r}")
    if meta.get("version") != FORMAT_VERSION:
        raise fail(
            f"format version {meta.get('version')} is not supported (this dcct reads {FORMAT_VERSION}); record it again"
        )
    if checksum(contents) != meta.get("sha256"):
        raise fail("checksum mismatch: the contents are corrupted; record it again")
    return contents, meta


def library_versions() -> dict[str, str]:
    from importlib.metadata import version

    from dcct.version import __version__

    out = {"dcct": __version__}
    for dist in ("mujoco", "gymnasium", "gymnasium-robotics", "numpy", "opencv-contrib-python-headless"):
        try:
            out[dist] = version(dist)
        except Exception:
            out[dist] = "not installed"
    return out


def expert_episodes(
    env: Any, task: str, keys: Sequence[str], episodes: int, first_seed: int, max_attempts: int
) -> tuple[list[dict[str, Any]], int]:
    """Run the scripted expert in `env` (pixel or state Fetch env) from seeds `first_seed`, ...;
    keep the first `episodes` that succeed at their last step. Returns them and the seeds tried.

    Each kept episode: seed, frames (key -> list of T+1 observations), actions, rewards, successes.
    """
    from dcct.envs.experts import make_expert

    if episodes < 1:
        raise DcctError(f"--episodes must be at least 1, got {episodes}")
    expert = make_expert(task)
    kept: list[dict[str, Any]] = []
    seed = first_seed
    for seed in range(first_seed, first_seed + max_attempts):
        obs, info = env.reset(seed=seed)
        expert.reset()
        frames = {k: [obs[k]] for k in keys}
        actions, rewards, successes = [], [], []
        truncated = False
        while not truncated:
            action = expert.act(info["robot_state"], info["desired_goal"])
            obs, reward, _, truncated, info = env.step(action)
            for k in keys:
                frames[k].append(obs[k])
            actions.append(action)
            rewards.append(reward)
            successes.append(info["is_success"])
        if successes[-1]:
            kept.append(dict(seed=seed, frames=frames, actions=actions, rewards=rewards, successes=successes))
            if len(kept) == episodes:
                break
    if len(kept) < episodes:
        raise DcctError(
            f"the {task} expert succeeded in only {len(kept)} of {max_attempts} episodes; "
            f"ask for fewer --episodes or try another --seed"
        )
    return kept, seed - first_seed + 1


def _stacked(
    task: str, keys: tuple[str, ...], image_size: int, kept: list[dict[str, Any]], meta: dict[str, Any]
) -> Demos:
    return Demos(
        task=task,
        views=keys,
        image_size=image_size,
        obs={k: np.stack([np.stack(e["frames"][k]) for e in kept]) for k in keys},
        action=np.stack([np.stack(e["actions"]) for e in kept]).astype(np.float32),
        reward=np.array([e["rewards"] for e in kept], np.float32),
        success=np.array([e["successes"] for e in kept], bool),
        seed=np.array([e["seed"] for e in kept], np.int64),
        meta=meta,
    )


def record_demos(
    task: str,
    episodes: int = 10,
    views: Sequence[str] | None = None,
    image_size: int = 100,
    first_seed: int = 0,
    max_attempts: int | None = None,
    **env_options: Any,
) -> Demos:
    """Run the scripted expert in the pixel env and keep the first `episodes` successful ones.

    Seeds are tried in order from `first_seed`; an episode counts when ``is_success`` holds at
    its last step. Failed episodes are dropped, and their seeds are skipped.
    """
    if episodes < 1:  # before the env (and MuJoCo) is imported
        raise DcctError(f"--episodes must be at least 1, got {episodes}")
    from dcct.envs import make_env
    from dcct.envs.cameras import CameraOptions
    from dcct.views import ALL_VIEWS

    env = make_env(task, views=views or ALL_VIEWS, image_size=image_size, **env_options)
    started = time.perf_counter()
    try:
        kept, attempts = expert_episodes(env, task, env.views, episodes, first_seed, max_attempts or 3 * episodes + 10)
    finally:
        env.close()
    cameras = env_options.get("cameras", CameraOptions())
    return _stacked(
        task,
        env.views,
        image_size,
        kept,
        dict(
            saliency=env_options.get("saliency", "spectral_residual"),
            goal_marker=env.goal_marker,
            multisample=env.multisample,
            action_repeat=env.action_repeat,
            cameras=asdict(cameras),
            versions=library_versions(),
            attempts=attempts,
            record_seconds=round(time.perf_counter() - started, 2),
        ),
    )


def record_state_demos(
    task: str, episodes: int = 10, first_seed: int = 0, max_attempts: int | None = None, action_repeat: int = 1
) -> Demos:
    """`record_demos` on the state env (`dcct.envs.fetch_state`): the same seeds give the same
    episodes; observations are the float32 "state" and "achieved_goal" entries, nothing is rendered.
    For the state-sac oracle's replay buffer; not saved (`save_demos` holds images)."""
    from dcct.envs.fetch_state import FetchStateEnv
    from dcct.envs.tasks import state_shapes

    env = FetchStateEnv(task, action_repeat)
    keys = tuple(state_shapes(task))
    started = time.perf_counter()
    try:
        kept, attempts = expert_episodes(env, task, keys, episodes, first_seed, max_attempts or 3 * episodes + 10)
    finally:
        env.close()
    return _stacked(
        task,
        keys,
        0,
        kept,
        dict(
            action_repeat=action_repeat,
            versions=library_versions(),
            attempts=attempts,
            record_seconds=round(time.perf_counter() - started, 2),
        ),
    )
