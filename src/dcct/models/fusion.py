"""How views meet: late fusion of per-view token streams, and channel stacking for early fusion.

Late fusion (the paper's): every view has its own stream (own weights) that turns its image into
tokens (B, N, D); each stream's tokens are flattened (or mean-pooled), the streams are
concatenated, and one Linear -> LayerNorm maps the result to the feature vector.
Early fusion (FERM, SVEA): the views are concatenated as channels and go through one network.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from torch import nn

from dcct.data.pixels import to_unit_float
from dcct.errors import DcctError
from dcct.models.base import SplitEncoder, TokenStream, to_conv_input
from dcct.models.config import FUSIONS
from dcct.views import VIEW_CHANNELS, check_views


def _checked_view(obs: Mapping[str, torch.Tensor], view: str, image_size: int) -> torch.Tensor:
    """One view of a batched observation, as it is (uint8 or float), after checking its shape."""
    try:
        x = obs[view]
    except KeyError:
        raise DcctError(
            f"observation has no {view!r} view (it has {sorted(obs)}); build the encoder with the views the env renders"
        ) from None
    expected = (VIEW_CHANNELS[view], image_size, image_size)
    if x.ndim != 4 or tuple(x.shape[1:]) != expected:
        raise DcctError(
            f"view {view!r} has shape {tuple(x.shape)}, the encoder expects (B, {expected[0]}, {image_size}, "
            f"{image_size}); crop to the encoder's image_size or rebuild the encoder for this size"
        )
    return x


def view_image(obs: Mapping[str, torch.Tensor], view: str, image_size: int) -> torch.Tensor:
    """Fetch one view from a batched observation, check its shape, and return it as float in [0, 1]
    (channels_last, the layout the convs run fastest in)."""
    return to_conv_input(_checked_view(obs, view, image_size))


def stack_views(obs: Mapping[str, torch.Tensor], views: Sequence[str], image_size: int) -> torch.Tensor:
    """Early fusion: the views concatenated as channels, float in [0, 1], shape (B, sum C, H, W), channels_last."""
    raw = [_checked_view(obs, v, image_size) for v in views]
    if all(x.dtype == torch.uint8 for x in raw):  # concatenate the small uint8 images, convert once
        return to_conv_input(torch.cat(raw, dim=1))
    return to_conv_input(torch.cat([to_unit_float(x) for x in raw], dim=1))


def stacked_channels(views: Sequence[str]) -> int:
    """Channels of the early-fusion input for these views (a saliency view adds 1)."""
    return sum(VIEW_CHANNELS[v] for v in views)


class LateFusion(nn.Module):
    """Per-stream tokens -> (B, feature_dim): flatten (or mean-pool), concatenate, Linear, LayerNorm."""

    def __init__(self, token_shapes: Sequence[tuple[int, int]], feature_dim: int, mode: str = "flatten") -> None:
        """`token_shapes` holds (num_tokens, token_dim) for each stream, in stream order."""
        super().__init__()
        if mode not in FUSIONS:
            raise DcctError(f"unknown fusion {mode!r}; choose from " + ", ".join(FUSIONS))
        self.mode = mode
        in_dim = sum(n * d if mode == "flatten" else d for n, d in token_shapes)
        self.linear = nn.Linear(in_dim, feature_dim)
        self.norm = nn.LayerNorm(feature_dim)
        nn.init.orthogonal_(self.linear.weight)  # as FERM/SVEA's projection heads
        nn.init.zeros_(self.linear.bias)

    def pool(self, tokens: Sequence[torch.Tensor]) -> torch.Tensor:
        """Each stream's tokens flattened (or mean-pooled), concatenated: (B, the Linear's input)."""
        if self.mode == "flatten":
            return torch.cat([t.flatten(1) for t in tokens], dim=1)
        return torch.cat([t.mean(dim=1) for t in tokens], dim=1)

    def forward(self, tokens: Sequence[torch.Tensor]) -> torch.Tensor:
        return self.norm(self.linear(self.pool(tokens)))


class LateFusionEncoder(SplitEncoder):
    """One token stream per view, each with its own weights, fused late by `LateFusion`.

    A stream is any module mapping a (B, C, H, W) float image to (B, N, D) tokens and exposing
    `num_tokens` and `token_dim`. Subclasses build the streams; this class runs and fuses them.
    The trunk is the streams and the pooling; the head is the fusion's Linear -> LayerNorm, so an
    actor may keep a head of its own, as FERM's does over its CNN (`--actor-own-head true`).
    """

    def __init__(
        self,
        views: Sequence[str],
        image_size: int,
        streams: Mapping[str, TokenStream],
        feature_dim: int,
        fusion: str = "flatten",
    ) -> None:
        super().__init__()
        self.views = check_views(views)
        self.image_size = image_size
        self.feature_dim = feature_dim
        self.streams = nn.ModuleDict({v: streams[v] for v in self.views})
        shapes = [(streams[v].num_tokens, streams[v].token_dim) for v in self.views]
        self.fusion = LateFusion(shapes, feature_dim, fusion)

    def stream_tokens(self, obs: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Each view's tokens before fusion, (B, N, D) per view (for inspection and attention maps)."""
        return {v: stream(view_image(obs, v, self.image_size)) for v, stream in self.streams.items()}

    @property
    def head(self) -> nn.Module:  # type: ignore[override]  # read-only here, an attribute in SplitEncoder
        # A view of the fusion's own layers, so that the parameter names (`fusion.linear.*`) of saved
        # checkpoints and policy files stay as they were.
        return nn.Sequential(self.fusion.linear, self.fusion.norm)

    def trunk(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return self.fusion.pool(list(self.stream_tokens(obs).values()))

    def forward(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return self.fusion(list(self.stream_tokens(obs).values()))
