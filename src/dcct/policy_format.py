"""The policy file format: its metadata, the suffixes, and the check every reader makes.

`dcct.policy_file` writes and reads ``.safetensors`` policies, `dcct.policy_onnx` ``.onnx`` ones;
both carry this metadata (JSON) under `METADATA_KEY`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dcct.errors import DcctError
from dcct.methods import get_method
from dcct.version import __version__

FORMAT_NAME = "dcct-policy"
FORMAT_VERSION = 1
METADATA_KEY = "dcct_policy"
SUFFIXES = (".safetensors", ".onnx")


def policy_metadata(config: Any, step: int, action_dim: int) -> dict[str, Any]:
    """What a policy file says about its policy (JSON-able); `config` is its `TrainConfig`."""
    from dcct.envs.tasks import action_space  # here: `import dcct.policy_file` stays light

    space = action_space()
    if space.shape != (action_dim,):
        raise DcctError(f"the agent acts in {action_dim} dimensions but the Fetch envs' action space is {space.shape}")
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "dcct": __version__,
        "method": config.method,
        "task": config.task,
        "step": int(step),
        "views": list(get_method(config.method).views),
        "image_size": config.image_size,
        "crop_size": config.crop_size,
        "action_dim": action_dim,
        "action_low": space.low.tolist(),
        "action_high": space.high.tolist(),
        "saliency": config.saliency,
        "action_repeat": config.action_repeat,
        "observation": "dict of uint8 (C, H, W) images at image_size, one per view",
        "config": config.to_dict(),
    }


def check_metadata(meta: Any, path: Path) -> dict[str, Any]:
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise DcctError(
            f"{path} is not a dcct policy file (no {METADATA_KEY!r} metadata); write one with `dcct export`"
        )
    if meta.get("version") != FORMAT_VERSION:
        raise DcctError(
            f"{path}: dcct policy format {meta.get('version')} is not supported (this dcct reads "
            f"{FORMAT_VERSION}); export it again with this dcct"
        )
    return meta


def is_policy_file(target: str | Path) -> bool:
    """Whether `target` names a `dcct export` file (by its suffix) rather than a run or a checkpoint."""
    return Path(target).suffix in SUFFIXES
