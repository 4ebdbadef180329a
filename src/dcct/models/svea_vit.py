"""SVEA's ViT baseline (svea-vit's SharedTransformer + RLProjection).

Patch 8, embedding 128, depth 4, 8 heads, MLP ratio 1, pre-norm, a CLS token and a learnable
positional embedding; the feature is the CLS token after the final LayerNorm, then
Linear -> LayerNorm -> Tanh.

Multiple views: svea-vit feeds its frame stack to one ViT by stacking the frames as channels of the
patch embedding (in_chans = 3 x frames). We do the same with views: they are concatenated as
channels (early fusion, as FERM and our SVEA CNN do), so every token sees the same patch in all
views and the token count (and cost) does not grow with the number of views. 84 px -> 10x10 = 100
patch tokens + CLS.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from torch import nn

from dcct.errors import DcctError
from dcct.models.base import SplitEncoder
from dcct.models.cnn import init_rl_weights
from dcct.models.config import EncoderConfig
from dcct.models.fusion import stack_views, stacked_channels
from dcct.models.transformer import TransformerEncoder
from dcct.views import check_views


class SveaViTEncoder(SplitEncoder):
    """One ViT over the channel-stacked views; CLS -> Linear -> LayerNorm -> Tanh."""

    def __init__(self, views: Sequence[str], image_size: int, config: EncoderConfig) -> None:
        super().__init__()
        self.views = check_views(views)
        self.image_size = image_size
        self.feature_dim = config.feature_dim
        patch, dim = config.svea_vit.patch_size, config.svea_vit.embed_dim
        if image_size < patch:
            raise DcctError(
                f"image size {image_size} is smaller than SVEA's ViT patch size {patch}; "
                "use larger images or a smaller --encoder.svea-vit.patch-size"
            )
        self.num_patches = (image_size // patch) ** 2
        self.patch_embed = nn.Conv2d(stacked_channels(self.views), dim, kernel_size=patch, stride=patch)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, self.num_patches + 1, dim))
        nn.init.trunc_normal_(self.cls_token, std=0.02)
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        self.transformer = TransformerEncoder.from_config(config.svea_vit)
        self.head = nn.Sequential(nn.Linear(dim, config.feature_dim), nn.LayerNorm(config.feature_dim), nn.Tanh())
        self.head.apply(init_rl_weights)

    def trunk(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        x = self.patch_embed(stack_views(obs, self.views, self.image_size)).flatten(2).transpose(1, 2)
        x = torch.cat([self.cls_token.expand(x.shape[0], -1, -1), x], dim=1) + self.pos_embed
        return self.transformer(x)[:, 0]
