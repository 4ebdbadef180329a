"""The policy file format: its metadata, the suffixes, and the check every reader makes.

`dcct.policy_file` writes and reads ``.safetensors`` policies, `dcct.policy_onnx` ``.onnx`` ones;
both carry this metadata (JSON) under `METADATA_KEY`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from dcct.errors import DcctError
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
        "views": list(config.views),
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


#: The largest rendered image a policy file may ask for (TrainConfig's own bound).
MAX_IMAGE_SIZE = 480


def _is_int(value: Any) -> TypeGuard[int]:
    return isinstance(value, int) and not isinstance(value, bool)


def check_metadata(meta: Any, path: Path) -> dict[str, Any]:
    """`meta` if it is a dcct policy's metadata with every field of the right type and range."""
    from dcct.views import ALL_VIEWS

    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise DcctError(
            f"{path} is not a dcct policy file (no {METADATA_KEY!r} metadata); write one with `dcct export`"
        )
    if meta.get("version") != FORMAT_VERSION:
        raise DcctError(
            f"{path}: dcct policy format {meta.get('version')} is not supported (this dcct reads "
            f"{FORMAT_VERSION}); export it again with this dcct"
        )

    def bad(field: str, expected: str) -> DcctError:
        return DcctError(
            f"{path}: its metadata's {field} is {str(meta.get(field))[:60]!r}, not {expected}; the file is damaged, "
            "export it again"
        )

    for field in ("method", "task", "saliency"):
        if not isinstance(meta.get(field), str):
            raise bad(field, "a string")
    views = meta.get("views")
    if (
        not isinstance(views, list)
        or not views
        or any(v not in ALL_VIEWS for v in views)
        or len(set(views)) < len(views)
    ):
        raise bad("views", f"a list of distinct views from {', '.join(ALL_VIEWS)}")
    size = meta.get("image_size")
    if not _is_int(size) or not 1 <= size <= MAX_IMAGE_SIZE:
        raise bad("image_size", f"a whole number of pixels in 1..{MAX_IMAGE_SIZE}")
    crop = meta.get("crop_size")
    if not _is_int(crop) or not 1 <= crop <= size:
        raise bad("crop_size", f"a whole number of pixels in 1..image_size {size}")
    dim = meta.get("action_dim")
    if not _is_int(dim) or not 1 <= dim <= 64:
        raise bad("action_dim", "a whole number in 1..64")
    for field in ("action_low", "action_high"):
        bounds = meta.get(field)
        if (
            not isinstance(bounds, list)
            or len(bounds) != dim
            or not all(isinstance(b, int | float) and not isinstance(b, bool) and math.isfinite(b) for b in bounds)
        ):
            raise bad(field, f"a list of {dim} finite numbers")
    for field, low in (("step", 0), ("action_repeat", 1)):
        if field in meta and (not _is_int(meta[field]) or meta[field] < low):
            raise bad(field, f"a whole number >= {low}")
    if not isinstance(meta.get("config"), dict):
        raise bad("config", "a config object")
    return meta


def check_observation(
    obs: Mapping[str, Any], views: tuple[str, ...], image_size: int
) -> tuple[dict[str, np.ndarray], bool]:
    """The uint8 arrays of `obs` for `views`, and whether it is one observation (C, H, W) rather than
    a batch (B, C, H, W); anything else is refused. Every policy, torch or ONNX, checks with this."""
    if not isinstance(obs, Mapping):
        raise DcctError(f"an observation is a dict of views ({', '.join(views)}), not a {type(obs).__name__}")
    missing = [v for v in views if v not in obs]
    if missing:
        raise DcctError(f"observation lacks the {missing[0]!r} view this policy needs ({', '.join(views)})")
    from dcct.views import VIEW_CHANNELS

    arrays = {v: np.asarray(obs[v]) for v in views}
    single = arrays[views[0]].ndim == 3
    batch = None
    for v, a in arrays.items():
        shape = (VIEW_CHANNELS[v], image_size, image_size)
        if a.dtype != np.uint8 or a.ndim != (3 if single else 4) or a.shape[-3:] != shape or a.size == 0:
            raise DcctError(
                f"view {v!r} is {a.dtype} {a.shape}; this policy takes uint8 {shape} images, or a batch of them"
            )
        if not single and batch is not None and a.shape[0] != batch:
            raise DcctError(f"view {v!r} has a batch of {a.shape[0]}, another view {batch}; pass equal batches")
        batch = batch if single else a.shape[0]
    return arrays, single


def is_policy_file(target: str | Path) -> bool:
    """Whether `target` names a `dcct export` file (by its suffix) rather than a run or a checkpoint."""
    return Path(target).suffix in SUFFIXES
