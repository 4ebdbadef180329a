"""The one way dcct builds an Adam optimizer: the fused kernel wherever PyTorch has one."""

from __future__ import annotations

from collections.abc import Iterable

import torch

#: Devices with a fused Adam kernel in the pinned PyTorch.
FUSED_DEVICES = ("cpu", "cuda")


def adam(params: Iterable[torch.Tensor], lr: float, betas: tuple[float, float] = (0.9, 0.999)) -> torch.optim.Adam:
    """Adam with `fused=True` when every parameter lives on a device that has the fused kernel.

    The same update rule as the default, in one kernel instead of a Python loop over tensors
    (several times faster for dcct's many small tensors; docs/performance.md).
    """
    params = list(params)
    fused = bool(params) and all(p.device.type in FUSED_DEVICES for p in params)
    return torch.optim.Adam(params, lr=lr, betas=betas, fused=fused or None)
