"""Exponential moving averages of network weights (target networks, CURL's key encoder)."""

from __future__ import annotations

import torch
from torch import nn


@torch.no_grad()
def ema_update(source: nn.Module, target: nn.Module, tau: float) -> None:
    """target <- tau * source + (1 - tau) * target, parameter by parameter (buffers are copied)."""
    for p, p_target in zip(source.parameters(), target.parameters(), strict=True):
        p_target.lerp_(p, tau)
    for b, b_target in zip(source.buffers(), target.buffers(), strict=True):
        b_target.copy_(b)
