"""The patching ablation: ViT's linear patch embedding instead of dcct's conv tokenizer.

Per view: non-overlapping p x p patches, linearly projected (a conv with kernel = stride = p),
plus a learnable positional embedding (the patches carry no position of their own), then the same
Transformer and the same late fusion as the lite ViT. The Transformer sizes come from the same
config fields as the lite ViT, so the ablation changes only the tokenizer. Patch 16 and patch 8 are
the paper's two settings. Like ViT, a side that is not a multiple of p drops the last partial
patch (84 px with p = 16 -> 5x5 tokens).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from dcct.errors import DcctError
from dcct.models.base import TokenStream
from dcct.models.config import EncoderConfig
from dcct.models.fusion import LateFusionEncoder
from dcct.models.transformer import TokenTransformerStream, TransformerEncoder
from dcct.views import VIEW_CHANNELS, check_views


class PatchEmbedding(TokenStream):
    """(B, C, H, W) -> (B, N, embed_dim): linear patch projection plus a learnable positional embedding."""

    def __init__(self, in_channels: int, image_size: int, patch_size: int, embed_dim: int) -> None:
        super().__init__()
        if image_size < patch_size:
            raise DcctError(
                f"image size {image_size} is smaller than the patch size {patch_size}; "
                "use larger images or a smaller patch"
            )
        self.grid_size = image_size // patch_size
        self.num_tokens = self.grid_size**2
        self.token_dim = embed_dim
        self.proj = nn.Conv2d(in_channels, embed_dim, kernel_size=patch_size, stride=patch_size)
        self.pos_embed = nn.Parameter(torch.zeros(1, self.num_tokens, embed_dim))
        nn.init.trunc_normal_(self.pos_embed, std=0.02)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(x).flatten(2).transpose(1, 2) + self.pos_embed


class PatchViTEncoder(LateFusionEncoder):
    """Ablation: per-view patch ViTs (patch `patch_size`, learnable positions), fused late like dcct."""

    def __init__(self, views: Sequence[str], image_size: int, config: EncoderConfig, patch_size: int) -> None:
        views = check_views(views)
        streams = {
            v: TokenTransformerStream(
                PatchEmbedding(VIEW_CHANNELS[v], image_size, patch_size, config.transformer.embed_dim),
                TransformerEncoder.from_config(config.transformer),
            )
            for v in views
        }
        super().__init__(views, image_size, streams, config.feature_dim, config.fusion)
        self.patch_size = patch_size
