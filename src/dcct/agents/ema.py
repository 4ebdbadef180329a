"""Exponential moving averages of network weights (target networks, CURL's key encoder)."""

from __future__ import annotations

import torch
from torch import nn


@torch.no_grad()
def ema_update(source: nn.Module, target: nn.Module, tau: float) -> None:
    """target <- tau * source + (1 - tau) * target for every parameter (buffers are copied).

    One multi-tensor `lerp` over all parameters instead of a Python loop of small ones.
    """
    params, target_params = list(source.parameters()), list(target.parameters())
    if len(params) != len(target_params):
        raise ValueError("source and target modules have different parameter lists")
    if params:
        torch._foreach_lerp_([p.data for p in target_params], [p.data for p in params], tau)
    for b, b_target in zip(source.buffers(), target.buffers(), strict=True):
        b_target.copy_(b)
