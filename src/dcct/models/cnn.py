"""The CNN baselines: FERM's encoder and SVEA's encoder, both with early fusion.

Early fusion: the views are concatenated as channels (3 + 3, plus 1 for a saliency view) into one
shared CNN, as FERM does with its two cameras.

- FERM (CURL's PixelEncoder): 3x3 conv, 32 filters, stride 2, then three 3x3 convs at stride 1, a
  ReLU after each conv, no padding; flatten -> Linear(50) -> LayerNorm (CURL's `output_logits`: no
  tanh). 84 px -> 35x35x32.
- SVEA (its SharedCNN + RLProjection): 11 3x3 convs of 32 filters, the first at stride 2, ReLU
  between them, no padding; flatten -> Linear -> LayerNorm -> Tanh. 84 px -> 21x21x32.

Init as both codebases: orthogonal Linear weights, delta-orthogonal convs (ReLU gain), zero biases.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from torch import nn

from dcct.errors import DcctError
from dcct.models.base import SplitEncoder
from dcct.models.config import EncoderConfig
from dcct.models.fusion import stack_views, stacked_channels
from dcct.views import check_views


def init_rl_weights(m: nn.Module) -> None:
    """DrQ/CURL/SVEA init: orthogonal Linear; delta-orthogonal Conv2d (only the kernel centre is set)."""
    if isinstance(m, nn.Linear):
        nn.init.orthogonal_(m.weight)
        if m.bias is not None:
            nn.init.zeros_(m.bias)
    elif isinstance(m, nn.Conv2d):
        nn.init.zeros_(m.weight)
        if m.bias is not None:
            nn.init.zeros_(m.bias)
        mid = m.weight.size(2) // 2
        nn.init.orthogonal_(m.weight.data[:, :, mid, mid], nn.init.calculate_gain("relu"))


def conv_stack_output_size(image_size: int, num_layers: int) -> int:
    """Side of the feature map after a 3x3 stride-2 conv and `num_layers - 1` 3x3 stride-1 convs, unpadded."""
    return (image_size - 3) // 2 + 1 - 2 * (num_layers - 1)


def conv_stack(in_channels: int, filters: int, num_layers: int, relu_after_last: bool) -> nn.Sequential:
    """3x3 conv at stride 2, then `num_layers - 1` 3x3 convs at stride 1, ReLU between (and after, if asked)."""
    layers: list[nn.Module] = []
    for i in range(num_layers):
        layers.append(nn.Conv2d(in_channels if i == 0 else filters, filters, 3, stride=2 if i == 0 else 1))
        if i < num_layers - 1 or relu_after_last:
            layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class _EarlyFusionCNN(SplitEncoder):
    """Shared pieces: channel-stacked views -> conv stack -> flatten -> head."""

    def __init__(
        self,
        name: str,
        views: Sequence[str],
        image_size: int,
        filters: int,
        num_layers: int,
        feature_dim: int,
        relu_after_last: bool,
        tanh: bool,
    ) -> None:
        super().__init__()
        self.views = check_views(views)
        self.image_size = image_size
        self.feature_dim = feature_dim
        side = conv_stack_output_size(image_size, num_layers)
        if side < 1:
            raise DcctError(
                f"image size {image_size} is too small for the {num_layers}-layer {name} CNN; "
                f"use images of at least {2 * (2 * num_layers - 1) + 1} px or fewer layers"
            )
        self.convs = conv_stack(stacked_channels(self.views), filters, num_layers, relu_after_last)
        head: list[nn.Module] = [nn.Linear(filters * side * side, feature_dim), nn.LayerNorm(feature_dim)]
        if tanh:
            head.append(nn.Tanh())
        self.head = nn.Sequential(*head)
        self.apply(init_rl_weights)

    def trunk(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return self.convs(stack_views(obs, self.views, self.image_size)).flatten(1)


class FermCNNEncoder(_EarlyFusionCNN):
    """FERM's encoder: views stacked as channels, 4 convs (first stride 2), Linear -> LayerNorm."""

    def __init__(self, views: Sequence[str], image_size: int, config: EncoderConfig) -> None:
        super().__init__(
            "FERM",
            views,
            image_size,
            config.cnn_filters,
            config.ferm_cnn_layers,
            config.feature_dim,
            relu_after_last=True,
            tanh=False,
        )


class SveaCNNEncoder(_EarlyFusionCNN):
    """SVEA's encoder: views stacked as channels, 11 convs (first stride 2), Linear -> LayerNorm -> Tanh."""

    def __init__(self, views: Sequence[str], image_size: int, config: EncoderConfig) -> None:
        super().__init__(
            "SVEA",
            views,
            image_size,
            config.cnn_filters,
            config.svea_cnn_layers,
            config.feature_dim,
            relu_after_last=False,
            tanh=True,
        )
