"""dcct's lite ViT encoder and its CNN-only ablation.

Lite ViT (the method): per view, CCT's conv tokenizer -> pre-norm Transformer -> final LayerNorm,
with no positional embedding (the convs carry position) and no SeqPool; the streams are fused late
(flatten, concatenate, Linear, LayerNorm). Each view has its own weights.

CNN-only (the paper's "Transformer vs CNN" ablation): the same per-view conv tokenizers and the same
late fusion, with the Transformer removed.
"""

from __future__ import annotations

from collections.abc import Sequence

from dcct.models.config import EncoderConfig
from dcct.models.fusion import LateFusionEncoder
from dcct.models.tokenizer import ConvTokenizer
from dcct.models.transformer import TokenTransformerStream, TransformerEncoder
from dcct.views import VIEW_CHANNELS, check_views


def _tokenizer(view: str, image_size: int, config: EncoderConfig) -> ConvTokenizer:
    return ConvTokenizer(
        in_channels=VIEW_CHANNELS[view],
        image_size=image_size,
        embed_dim=config.transformer.embed_dim,
        num_layers=config.tokenizer_layers,
        hidden_filters=config.tokenizer_hidden_filters,
        first_conv_stride=config.first_conv_stride,
    )


class LiteViTEncoder(LateFusionEncoder):
    """dcct's multi-view lite ViT (CCT without positional embedding and SeqPool), fused late."""

    def __init__(self, views: Sequence[str], image_size: int, config: EncoderConfig) -> None:
        views = check_views(views)
        streams = {
            v: TokenTransformerStream(
                _tokenizer(v, image_size, config),
                TransformerEncoder.from_config(config.transformer),
            )
            for v in views
        }
        super().__init__(views, image_size, streams, config.feature_dim, config.fusion)


class CNNOnlyEncoder(LateFusionEncoder):
    """Ablation: dcct's conv section alone (per-view conv tokenizers), same late fusion, no Transformer."""

    def __init__(self, views: Sequence[str], image_size: int, config: EncoderConfig) -> None:
        views = check_views(views)
        streams = {v: _tokenizer(v, image_size, config) for v in views}
        super().__init__(views, image_size, streams, config.feature_dim, config.fusion)
