"""How the agents run their encoders: in fp32, or under bf16 autocast.

Only the encoders (where the FLOPs are) run under autocast; their output comes back as fp32, so the
Q heads, the policy's log-probabilities, the losses and the optimizer state stay in fp32.
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping
from typing import Literal

import torch
from torch import Tensor

from dcct.models.base import Encoder

Precision = Literal["fp32", "bf16"]
PRECISIONS: tuple[str, ...] = ("fp32", "bf16")


def autocast(device: torch.device, precision: str) -> contextlib.AbstractContextManager[object]:
    """bf16 autocast on `device` for "bf16"; a no-op for "fp32"."""
    if precision == "fp32":
        return contextlib.nullcontext()
    return torch.autocast(device.type, dtype=torch.bfloat16)


def encode(encoder: Encoder, obs: Mapping[str, Tensor], device: torch.device, precision: str) -> Tensor:
    """`encoder(obs)` in `precision`, returned as fp32 features."""
    with autocast(device, precision):
        features: Tensor = encoder(obs).float()
        return features
