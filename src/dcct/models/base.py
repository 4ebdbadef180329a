"""The encoder contract that every image encoder in dcct follows.

An encoder maps a batched observation dict (view name -> (B, C, H, W) tensor, already cropped)
to a feature tensor of shape (B, feature_dim). Inputs may be uint8 (scaled by 1/255 inside the
encoder, on the device) or float already in [0, 1] (e.g. after SVEA's random conv).
"""

from __future__ import annotations

import abc
from collections.abc import Mapping

import torch
from torch import nn


def to_conv_input(x: torch.Tensor) -> torch.Tensor:
    """Images -> float32 in [0, 1] in channels_last layout, in one copy (none if already so).

    The values are the same as `dcct.data.pixels.to_unit_float`'s; only the memory layout differs. oneDNN's and
    cuDNN's convolutions and the CPU max-pool are fastest in channels_last (docs/performance.md).
    """
    if x.dtype == torch.uint8:
        return x.to(torch.float32, memory_format=torch.channels_last).div_(255.0)
    return x.contiguous(memory_format=torch.channels_last)


class TokenStream(nn.Module):
    """A module from a (B, C, H, W) float image to (B, `num_tokens`, `token_dim`) tokens."""

    num_tokens: int
    token_dim: int


class Encoder(nn.Module, abc.ABC):
    """Base class: subclasses set `views` and `feature_dim` and implement `forward`."""

    views: tuple[str, ...]
    feature_dim: int

    @abc.abstractmethod
    def forward(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Return features of shape (B, feature_dim)."""


class SplitEncoder(Encoder):
    """An encoder that is a trunk (the conv or Transformer layers) followed by a small `head`
    (Linear -> LayerNorm [-> Tanh]). FERM's and SVEA's actors keep a head of their own over the
    critic's trunk, so these encoders expose the split."""

    head: nn.Module

    @abc.abstractmethod
    def trunk(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """The trunk's output, flattened to (B, D): the input of `head`."""

    def forward(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return self.head(self.trunk(obs))
