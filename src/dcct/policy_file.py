"""Deployable policies: `export_policy` writes one, `load_policy` reads one back as a callable.

A policy file holds what acting needs and nothing else: the critic's encoder and the actor's
weights, and JSON metadata with the views, rendered image size, centre-crop size, action bounds,
the saliency method, the dcct version and the training config the networks are built from.

- ``.safetensors`` (the default): the weights as safetensors, the metadata under the key
  ``"dcct_policy"``. safetensors has no code path at all, so loading one is safe.
- ``.onnx``: encoder and actor as one graph (uint8 views in, actions out), the same metadata in
  the model's ``metadata_props``. Optional: needs the ``onnx`` extra (`dcct.policy_onnx`).

The policy acts as `dcct eval` scores it: the mean action (tanh of the Gaussian's mean) on the
centre crop. Loading and acting need torch, safetensors, gymnasium (the task vocabulary's action
space) and dcct's model code, and never import MuJoCo or load an OpenGL library, so they run on a
machine that cannot render (tests/test_no_gl.py); only `evaluate_policy_file` makes an env.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from dcct.errors import DcctError
from dcct.files import check_output_file, replacing, write_bytes_whole
from dcct.policy_format import METADATA_KEY, SUFFIXES, check_metadata, check_observation, policy_metadata

if TYPE_CHECKING:
    from dcct.models.base import Encoder
    from dcct.train.evaluate import EvalResult


def _check_target(out: Path) -> None:
    if out.is_dir():
        raise DcctError(f"--out {out} is a directory; name a file such as {out / 'policy.safetensors'}")
    if out.suffix not in SUFFIXES:
        raise DcctError(
            f"--out {out}: unknown policy format {out.suffix or '(no suffix)'!r}; use .safetensors (default) or .onnx"
        )
    if not out.parent.is_dir():
        raise DcctError(f"--out {out}: folder {out.parent} does not exist; create it first")
    check_output_file(out)


def _check_exportable(config: Any, target: str | os.PathLike[str]) -> None:
    """Refuse what `load_policy` could not load back: a policy file holds an image encoder and its actor."""
    if config.spec.observation != "pixels":
        raise DcctError(
            f"{target}: method {config.method} acts on the privileged state, not on images, and a policy file "
            "holds an image policy; evaluate the run with `dcct eval RUN_DIR` instead"
        )
    if config.ibrl.enabled:
        raise DcctError(
            f"{target}: an IBRL policy picks between its RL and BC actors with its critic, and a policy file "
            "holds one actor; evaluate the run with `dcct eval RUN_DIR` instead"
        )


def export_policy(target: str | os.PathLike[str], out: str | os.PathLike[str]) -> dict[str, Any]:
    """Write the policy of a run directory or checkpoint to `out` (.safetensors or .onnx), atomically."""
    from dcct.train.policy import load_checkpoint_policy

    out = Path(out)
    _check_target(out)
    run = load_checkpoint_policy(Path(target), device="cpu")
    agent, config, counters = run.agent, run.config, run.counters
    _check_exportable(config, target)
    meta = policy_metadata(config, counters["step"], agent.action_dim)
    if out.suffix == ".onnx":
        from dcct.policy_onnx import write_onnx

        with replacing(out) as tmp:
            write_onnx(agent, meta, tmp)
    else:
        from safetensors.torch import save

        tensors = {f"encoder.{k}": v for k, v in agent.acting_encoder().state_dict().items()}
        tensors.update({f"actor.{k}": v for k, v in agent.actor.state_dict().items()})
        data = save(
            {k: v.detach().cpu().contiguous().clone() for k, v in tensors.items()},
            metadata={METADATA_KEY: json.dumps(meta)},
        )
        write_bytes_whole(out, data)
    return meta


class Policy:
    """A deployed policy: ``policy(obs) -> action``.

    `obs` maps each of `views` to a uint8 image, (C, H, W) for one observation or (B, C, H, W) for a
    batch, at `image_size`; the policy takes the centre `crop_size` crop itself. The action is
    float32, (4,) or (B, 4), within `action_low`..`action_high`.
    """

    def __init__(self, encoder: Encoder, actor_trunk: torch.nn.Module, meta: dict[str, Any], device: torch.device):
        self.encoder, self.actor_trunk, self.meta, self.device = encoder.eval(), actor_trunk.eval(), meta, device
        self.views: tuple[str, ...] = tuple(meta["views"])
        self.image_size: int = int(meta["image_size"])
        self.crop_size: int = int(meta["crop_size"])
        self.action_low = np.asarray(meta["action_low"], np.float32)
        self.action_high = np.asarray(meta["action_high"], np.float32)
        self.precision: str = meta["config"]["sac"]["precision"]

    def _batch(self, obs: Mapping[str, Any]) -> tuple[dict[str, torch.Tensor], bool]:
        from dcct.data.augment import center_crop

        arrays, single = check_observation(obs, self.views, self.image_size)
        batch = {v: torch.from_numpy(np.ascontiguousarray(a)).to(self.device) for v, a in arrays.items()}
        if single:
            batch = {v: t.unsqueeze(0) for v, t in batch.items()}
        return center_crop(batch, self.crop_size), single

    @torch.no_grad()
    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        from dcct.agents.precision import encode

        batch, single = self._batch(obs)
        mu, _ = self.actor_trunk(encode(self.encoder, batch, self.device, self.precision)).chunk(2, dim=-1)
        action: np.ndarray = torch.tanh(mu).cpu().numpy()
        return action[0] if single else action

    def act(self, obs: Mapping[str, Any], eval_mode: bool = True) -> np.ndarray:
        """The agent interface `dcct.train.evaluate.evaluate` calls; a deployed policy is always deterministic."""
        return self(obs)


def _read_safetensors(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    from safetensors import SafetensorError, safe_open
    from safetensors.torch import load_file

    try:
        with safe_open(str(path), framework="pt") as f:
            raw = (f.metadata() or {}).get(METADATA_KEY)
        tensors = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DcctError(
            f"{path} is unreadable, truncated or not a safetensors file ({first}); export it again"
        ) from None
    if raw is None:
        raise DcctError(
            f"{path} is not a dcct policy file (no {METADATA_KEY!r} metadata); write one with `dcct export`"
        )
    bad = next((k for k, t in tensors.items() if t.is_floating_point() and not bool(torch.isfinite(t).all())), None)
    if bad is not None:
        raise DcctError(f"{path}: its weight {bad} holds NaN or infinite values, so it cannot act; export it again")
    try:
        meta = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise DcctError(f"{path}: its {METADATA_KEY!r} metadata is not JSON ({exc}); export it again") from None
    return tensors, check_metadata(meta, path)


def load_policy(path: str | os.PathLike[str], device: str = "cpu") -> Any:
    """The policy in a `dcct export` file, as a callable from an observation dict to an action.

    ``.safetensors`` gives a `Policy` (torch); ``.onnx`` an `dcct.policy_onnx.OnnxPolicy` (onnxruntime).
    """
    from dcct.agents.factory import make_acting_networks
    from dcct.train.config import config_from_dict
    from dcct.train.run_dir import resolve_device

    path = Path(path)
    if not path.is_file():
        raise DcctError(f"{path}: no policy file found (expected a .safetensors or .onnx file from `dcct export`)")
    if path.suffix == ".onnx":
        from dcct.policy_onnx import load_onnx

        return load_onnx(path)
    if path.suffix != ".safetensors":
        raise DcctError(f"{path}: unknown policy format {path.suffix!r}; pass a .safetensors or .onnx file")
    tensors, meta = _read_safetensors(path)
    torch_device = resolve_device(device)
    config = config_from_dict(meta["config"])
    if config.method != meta["method"]:
        raise DcctError(
            f"{path}: its metadata names method {meta['method']} but its config {config.method}; export it again"
        )
    _check_exportable(config, path)
    encoder, actor = make_acting_networks(
        config.spec, config.crop_size, config.encoder, config.sac, int(meta["action_dim"])
    )
    try:
        encoder.load_state_dict({k[len("encoder.") :]: v for k, v in tensors.items() if k.startswith("encoder.")})
        actor.load_state_dict({k[len("actor.") :]: v for k, v in tensors.items() if k.startswith("actor.")})
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0]
        raise DcctError(f"{path}: its weights do not fit method {config.method} ({first}); export it again") from None
    return Policy(encoder.to(torch_device), actor.trunk.to(torch_device), meta, torch_device)


def evaluate_policy_file(path: Path, episodes: int, seed_base: int, video: bool, device: str) -> tuple[EvalResult, str]:
    """`dcct eval FILE` for a `dcct export` file: the same episodes as a checkpoint's evaluation."""
    from dcct.envs import make_env
    from dcct.train.evaluate import evaluate
    from dcct.train.video import write_episode_video
    from dcct.views import ALL_VIEWS

    if episodes < 1:
        raise DcctError(f"--episodes must be at least 1, got {episodes}")
    policy = load_policy(path, device="cpu" if path.suffix == ".onnx" else device)
    meta = policy.meta
    env = make_env(
        meta["task"],
        views=ALL_VIEWS,
        image_size=meta["image_size"],
        saliency=meta["saliency"],
        action_repeat=int(meta.get("action_repeat", 1)),  # files from before the option held each action once
        # The scene as the policy was trained to see it (files from before these options: Fetch's own).
        goal_marker=str(meta["config"].get("goal_marker", "fetch")),
        multisample=int(meta["config"].get("multisample", 4)),
    )
    try:
        result = evaluate(policy, env, episodes, record_first=video, seed_base=seed_base)
    finally:
        env.close()
    if video:
        write_episode_video(path.parent / "videos" / f"eval_cli_{path.stem}_seed{seed_base}.mp4", result.frames)
    return result, f"{path} ({meta['method']} on {meta['task']}, step {meta['step']}, exported)"
