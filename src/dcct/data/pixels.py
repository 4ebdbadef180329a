"""Image values: what a uint8 frame from the replay buffer becomes before a network reads it."""

from __future__ import annotations

import torch


def to_unit_float(x: torch.Tensor) -> torch.Tensor:
    """uint8 images -> float32 in [0, 1]; float images pass through unchanged."""
    if x.dtype == torch.uint8:
        return x.float().div_(255.0)
    return x
